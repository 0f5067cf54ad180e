"""Record a joint-angle tape from a checkpoint in simulation, or stream one safely to Hiwonder bus servos.

python hardware_replay/play.py                                   # demo tape on the simulated bus
python hardware_replay/play.py tape=T.npz calibration=C.yaml port=/dev/ttyUSB0
python hardware_replay/play.py mode=record record.source=runs/<run> record.phase=last
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from selfexp.hardware import app  # its import registers the `replay_schema`
from selfexp.sweeps import app_argv


@hydra.main(config_path="../conf", config_name="replay", version_base="1.3")
def main(cfg: DictConfig) -> None:
    code = app.main(cfg)
    if code == app.REFUSED:  # nothing moved and nothing was written: the log folder Hydra made goes too
        app.discard_log_folder()
    if code:
        sys.exit(code)


if __name__ == "__main__":
    sys.argv = app_argv(sys.argv)
    main()
