"""mode=record: checkpoint -> deterministic rollout in simulation -> tape, checked against quadruped_hw's ranges."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hardware_fixtures import train_odd_run

import robot_assets
from selfexp import rundir
from selfexp.hardware.config import RecordConfig
from selfexp.hardware.errors import RecordError
from selfexp.hardware.record import find_checkpoint, range_excursions, record
from selfexp.hardware.tape import load_tape
from selfexp.policy import NetworkSpec, PolicyNet

REPO = Path(__file__).resolve().parents[1]
QUAD = robot_assets.constants("quadruped")
HW = robot_assets.constants("quadruped_hw")
OBS_DIM = 36


def synthetic_run(tmp_path: Path, robot: str = "quadruped", behaviors=("walk", "wiggle")) -> Path:
    """A run directory written with rundir's writers: one accepted, randomly initialised phase per behaviour."""
    const = robot_assets.constants(robot)
    run = tmp_path / "run"
    run.mkdir()
    spec = NetworkSpec(obs_dim=OBS_DIM, act_dim=len(const.JOINT_NAMES), depth=2, width=16)
    robot_info = {
        "name": robot,
        "joint_names": list(const.JOINT_NAMES),
        "obs_dim": OBS_DIM,
        "action_dim": len(const.JOINT_NAMES),
    }
    manifest = rundir.new_manifest(
        seed=0,
        robot=robot_info,
        network=spec,
        curriculum={"name": "_".join(behaviors), "behaviors": list(behaviors), "cycles": 1},
    )
    torch.manual_seed(0)
    for index, behavior in enumerate(behaviors):
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, 0, behavior, 0)}"
        steps = 30
        reference = {
            "observations": np.random.default_rng(index).normal(size=(steps, OBS_DIM)).astype(np.float32),
            "joint_pos": np.tile([0.0, 0.0, 0.0, 0.0, 1.0, -1.0, -1.0, 1.0], (steps, 1)).astype(np.float32),
            "actions": np.zeros((steps, len(const.JOINT_NAMES)), np.float32),
        }
        rundir.write_checkpoint(
            run,
            rel,
            actor=PolicyNet(spec).state_dict(),
            critic=None,
            meta={"cycle": 0, "behavior": behavior, "attempt": 0, "status": "success"},
            reference=reference,
        )
        attempt = {"attempt": 0, "checkpoint": rel, "status": "success"}
        manifest["phases"].append(
            {
                "index": index,
                "cycle": 0,
                "behavior": behavior,
                "status": "success",
                "checkpoint": rel,
                "attempts": [attempt],
            }
        )
    manifest["status"] = "finished"
    rundir.write_manifest(run, manifest)
    return run


def replayed_reference(checkpoint, manifest, steps, seed, env=None):
    """A rollout stand-in: the policy acts on the checkpoint's reference observations; joints come from there."""
    ref = checkpoint.reference()
    policy = rundir.load_actor(checkpoint.path, manifest)
    actions = policy.act_deterministic(torch.as_tensor(ref["observations"][:steps])).numpy()
    q = ref["joint_pos"][:steps].astype(np.float64)
    q[:, 0] += 0.2 * np.tanh(np.cumsum(actions[:, 0])) / len(q)  # the policy's actions move a hip a little
    return {"joint_pos": q, "actions": actions, "dones": np.zeros(len(q), bool)}, 1 / 60


def test_record_logic_on_a_synthetic_run(tmp_path):
    run = synthetic_run(tmp_path)
    path, tape, excursions, _ = record(
        RecordConfig(source=str(run), phase="last", steps=20), rollout=replayed_reference, log=lambda s: None
    )
    assert path == run / "tapes" / "p001_c00_wiggle_a0.npz"
    back = load_tape(path)
    assert back.joint_names == QUAD.JOINT_NAMES and back.num_frames == 20 and back.dt == pytest.approx(1 / 60)
    assert back.meta["source_checkpoint"] == str((run / "phases" / "p001_c00_wiggle_a0").resolve())
    assert back.meta["robot"] == "quadruped" and back.meta["behavior"] == "wiggle"
    assert excursions == [] and back.meta["range_excursions"] == []


def test_range_excursions_say_which_joints_and_by_how_much(tmp_path):
    run = synthetic_run(tmp_path)

    def too_far(checkpoint, manifest, steps, seed, env):
        data, dt = replayed_reference(checkpoint, manifest, steps, seed)
        data["joint_pos"][5:8, 4] = HW.JOINT_RANGES["front_left_ankle"][1] + math.radians(7)
        return data, dt

    lines = []
    _, tape, excursions, _ = record(
        RecordConfig(source=str(run), phase="0", steps=20),
        str(tmp_path / "t.npz"),
        rollout=too_far,
        log=lines.append,
    )
    assert [e.joint for e in excursions] == ["front_left_ankle"]
    assert excursions[0].frames == 3 and math.degrees(excursions[0].by) == pytest.approx(7.0, abs=1e-4)
    assert any("front_left_ankle" in line and "by 7.0 deg" in line for line in lines)
    assert range_excursions(tape, "quadruped_hw") == excursions


def test_tape_is_cut_at_the_first_episode_end(tmp_path):
    run = synthetic_run(tmp_path)

    def ends_early(checkpoint, manifest, steps, seed, env):
        data, dt = replayed_reference(checkpoint, manifest, steps, seed)
        data["dones"][11] = True
        return data, dt

    _, tape, _, _ = record(
        RecordConfig(source=str(run), steps=20),
        str(tmp_path / "t.npz"),
        rollout=ends_early,
        log=lambda s: None,
    )
    assert tape.num_frames == 12


def test_checkpoint_selection(tmp_path):
    run = synthetic_run(tmp_path)
    assert find_checkpoint(run, "last")[0].behavior == "wiggle"
    assert find_checkpoint(run, "0")[0].behavior == "walk"
    assert find_checkpoint(run, "p000_c00_walk_a0")[0].index == 0
    assert find_checkpoint(run / "phases" / "p000_c00_walk_a0")[0].behavior == "walk"  # a checkpoint folder
    with pytest.raises(
        RecordError, match="no checkpoint 'p009' .phases: p000_c00_walk_a0, p001_c00_wiggle_a0"
    ):
        find_checkpoint(run, "p009")
    with pytest.raises(RecordError, match="neither a run directory nor a checkpoint folder"):
        find_checkpoint(tmp_path)
    with pytest.raises(RecordError, match="needs record.source"):
        find_checkpoint("")


def test_a_robot_without_hardware_counterpart_is_refused(tmp_path):
    run = synthetic_run(tmp_path, robot="hexapod", behaviors=("walk",))
    with pytest.raises(RecordError, match="robot 'hexapod' has joints with no counterpart on quadruped_hw"):
        record(RecordConfig(source=str(run)), rollout=replayed_reference, log=lambda s: None)


def check_recorded_tape(path: Path, steps: int) -> None:
    tape = load_tape(path)
    assert tape.joint_names == HW.JOINT_NAMES and 1 <= tape.num_frames <= steps
    assert tape.dt == pytest.approx(1 / 60)
    # the tape's own record of joints outside the hardware ranges matches a fresh check
    assert tape.meta["range_excursions"] == [str(e) for e in range_excursions(tape, "quadruped_hw")]


@pytest.mark.slow
def test_record_then_play_with_the_app(tmp_path):
    """The real path: the app records a synthetic run's checkpoint in the simulator, then plays the tape."""
    run = synthetic_run(tmp_path)
    out_tape = tmp_path / "rec.npz"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    play = [sys.executable, str(REPO / "hardware_replay" / "play.py"), f"hydra.run.dir={tmp_path / 'h'}"]
    rec = subprocess.run(
        [
            *play,
            "mode=record",
            f"record.source={run}",
            "record.phase=0",
            "record.steps=90",
            f"tape={out_tape}",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert f"wrote {out_tape}" in rec.stdout
    check_recorded_tape(out_tape, 90)
    # a random policy twitches: clamp mode plays it inside the limits and says how much it clamped
    played = subprocess.run(
        [*play, f"tape={out_tape}", "rate_hz=200", "ramp_s=0.1", "safety.on_violation=clamp"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert played.returncode == 0, played.stdout + played.stderr
    assert "completed:" in played.stdout


def test_record_on_the_smoke_run(request, tmp_path):
    """Record mode on a real training run's checkpoint (the `smoke_run` fixture of tests/conftest.py)."""
    try:
        run = request.getfixturevalue("smoke_run")
    except pytest.FixtureLookupError:
        pytest.skip("the smoke_run fixture (tests/conftest.py) is not available yet")
    lines = []
    path, tape, excursions, _ = record(
        RecordConfig(source=str(run), phase="last", steps=120), str(tmp_path / "t.npz"), log=lines.append
    )
    print("\n".join(lines))
    check_recorded_tape(path, 120)
    assert tape.meta["source_checkpoint"] == str(rundir.checkpoints(run)[-1].path.resolve())
    # in range, or every joint that leaves quadruped_hw's range is named with the amount
    for e in excursions:
        assert any(e.joint in line and "leaves the range" in line for line in lines)


@pytest.fixture(scope="module")
def odd_run(tmp_path_factory) -> Path:
    return train_odd_run(tmp_path_factory.mktemp("odd"))


def record_app(tmp_path, *overrides: str):
    cmd = [
        sys.executable,
        str(REPO / "hardware_replay" / "play.py"),
        f"hydra.run.dir={tmp_path / 'h'}",
        *overrides,
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


def test_record_rolls_out_in_the_env_the_run_was_trained_in(odd_run, tmp_path):
    """Episode length, reset noise and reward weights come from the run's saved config, not the defaults."""
    from selfexp.envs import deterministic_rollout, make_env
    from selfexp.envs.rewards import behavior

    out_tape = tmp_path / "t.npz"
    rec = record_app(
        tmp_path, "mode=record", f"record.source={odd_run}", "record.steps=100", f"tape={out_tape}"
    )
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert f"env settings from {odd_run / 'config.yaml'}" in rec.stdout
    assert "the episode ended at step 30" in rec.stdout  # the run's 30-step episodes, not the profile's 40
    tape = load_tape(out_tape)
    env_meta = tape.meta["env"]
    assert env_meta["max_episode_steps"] == 30 and env_meta["reset_noise_scale"] == 0.05
    assert env_meta["behavior"]["weights"]["alive"] == 0.25
    # the tape is the rollout of that env (an independent rollout with the same settings), and not the defaults'
    manifest = rundir.read_manifest(odd_run)
    policy = rundir.load_actor(rundir.checkpoints(odd_run)[-1].path, manifest)
    walk = behavior("walk")
    walk = type(walk)(**{**walk.__dict__, "weights": {**walk.weights, "alive": 0.25}})

    def joints(**options):
        env = make_env("quadruped", walk, num_envs=1, seed=0, **options)
        try:
            return deterministic_rollout(env, policy, 30, 0)["joint_pos"].astype(np.float64)
        finally:
            env.close()

    np.testing.assert_allclose(tape.q, joints(max_episode_steps=30, reset_noise_scale=0.05), atol=1e-6)
    assert not np.allclose(tape.q, joints(max_episode_steps=30))  # default reset noise: another start


def narrow_calibration(path: Path, joint: str, half_window: int) -> Path:
    """The bundled calibration with one servo's window shrunk to neutral +- half_window."""
    import yaml

    from selfexp.hardware.calibration import bundled_calibration_path

    data = yaml.safe_load(bundled_calibration_path().read_text())
    for s in data["servos"]:
        if s["joint"] == joint:
            s["min"], s["max"] = s["neutral"] - half_window, s["neutral"] + half_window
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def preflight_lines(text: str) -> list[str]:
    return sorted(re.findall(r"\w+ \(servo \d+\): frames? [\d-]+ leave the window \[\d+, \d+\][^\n]*", text))


def test_record_checks_the_calibration_play_will_use_and_play_agrees(odd_run, tmp_path):
    # the default calibration: record says the tape plays, and the command it prints plays it
    good = tmp_path / "good.npz"
    rec = record_app(tmp_path, "mode=record", f"record.source={odd_run}", f"tape={good}")
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert "play check: every frame inside the windows of" in rec.stdout
    command = re.search(r"play it with: python hardware_replay/play.py (.*)", rec.stdout).group(1).split()
    played = record_app(tmp_path, *command, "rate_hz=240", "ramp_s=0.1", "bus.timeout_s=0.5", "live=false")
    assert played.returncode == 0 and "completed: 30/30 frames" in played.stdout, (
        played.stdout + played.stderr
    )
    # a calibration whose window servo 6 leaves: record names the servo and frames, and play refuses the same
    tape = load_tape(good)
    joint = "front_right_ankle"
    moved = int(
        np.abs(tape.q[:, tape.joint_names.index(joint)] - tape.q[0, tape.joint_names.index(joint)]).max()
        * 238
    )
    assert moved > 4, "the rollout should move this joint by more than the narrow window"
    cal = narrow_calibration(tmp_path / "narrow.yaml", joint, 2)
    bad = tmp_path / "bad.npz"
    rec = record_app(tmp_path, "mode=record", f"record.source={odd_run}", f"tape={bad}", f"calibration={cal}")
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert f"play check: play with {cal} would refuse this tape" in rec.stdout
    said = preflight_lines(rec.stdout)
    assert said and all(line.startswith(f"{joint} (servo 6)") for line in said), rec.stdout
    played = record_app(tmp_path, f"tape={bad}", f"calibration={cal}")
    assert played.returncode == 2, played.stdout + played.stderr
    assert preflight_lines(played.stdout) == said
