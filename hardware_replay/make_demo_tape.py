"""Regenerate the bundled demo tape (selfexp/data/demo_tape.npz): a 3 s trot at 50 Hz inside quadruped_hw's ranges.

python hardware_replay/make_demo_tape.py [--out PATH]
"""

from __future__ import annotations

import argparse

import robot_assets
from selfexp.hardware.tape import Tape, bundled_tape_path, demo_gait, make_meta, save_tape

RATE_HZ = 50.0
DURATION_S = 3.0


def demo_tape() -> Tape:
    """The demo gait as a tape (joint names and ranges from quadruped_hw's constants)."""
    hw = robot_assets.constants("quadruped_hw")
    q = demo_gait(hw.JOINT_NAMES, hw.JOINT_RANGES, rate_hz=RATE_HZ, duration_s=DURATION_S)
    meta = make_meta(hw.NAME, None, generator="hardware_replay/make_demo_tape.py", gait="trot 1 Hz")
    return Tape(hw.JOINT_NAMES, 1.0 / RATE_HZ, q, meta)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(bundled_tape_path()))
    path = save_tape(parser.parse_args().out, demo_tape())
    print(f"wrote {path}")
