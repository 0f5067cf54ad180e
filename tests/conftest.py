"""Shared fixtures: a finished smoke-profile training run, made once per test session."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def default_sigint() -> None:
    """Popen preexec_fn: Ctrl-C reaches the child as KeyboardInterrupt even when this test run was started in
    the background (where a shell sets SIGINT to 'ignore', and children inherit it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def app_env(**extra: str) -> dict[str, str]:
    """Environment for app subprocesses: offline W&B, no GUI, the repo importable."""
    env = dict(os.environ)
    env.update(
        {
            "WANDB_MODE": "offline",
            "WANDB_SILENT": "true",
            "MUJOCO_GL": env.get("MUJOCO_GL", "egl"),
            "HYDRA_FULL_ERROR": "0",
            "PYTHONPATH": str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""),
        }
    )
    env.pop("WANDB_API_KEY", None)
    env.update(extra)
    return env


def run_app(script: str, *args: str, cwd: Path, timeout: float = 600, check: bool = True, **env_extra: str):
    """Run one of the apps (`launch/train.py`, ...) in a subprocess and return the CompletedProcess."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / script), *args],
        cwd=cwd,
        env=app_env(**env_extra),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"{script} {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
        )
    return proc


def pytest_xdist_auto_num_workers(config) -> int:
    """`-n auto`: one worker per core this process may use (the cgroup quota and affinity, as the apps count)."""
    from selfexp.cores import allowed_cores

    return allowed_cores()


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory, worker_id) -> Path:
    """Path of a finished `launch/train.py profile=smoke` run directory (quadruped, walk->wiggle->bob x2), made
    once per test session: under pytest-xdist the first worker trains it and the others wait and read it."""
    from filelock import FileLock

    shared = (
        tmp_path_factory.getbasetemp() if worker_id == "master" else tmp_path_factory.getbasetemp().parent
    )
    root = shared / "smoke"
    run_dir = root / "run"
    with FileLock(str(shared / "smoke.lock")):
        if not (run_dir / "manifest.json").is_file() or rundir_status(run_dir) != "finished":
            root.mkdir(exist_ok=True)
            run_app(
                "launch/train.py",
                "profile=smoke",
                "logger=csv",
                f"runs_root={root}",
                f"hydra.run.dir={run_dir}",
                cwd=root,
            )
    return run_dir


def rundir_status(run_dir: Path) -> str:
    import json

    return json.loads((run_dir / "manifest.json").read_text()).get("status", "")
