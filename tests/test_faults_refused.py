"""A refused command creates nothing (issue 26, docs/reliability.md): sizes whose arrays cannot fit in the memory
available are refused in one line before anything is allocated or written, and the folders Hydra made for a
refused command (a single job's, a sweep's multirun.yaml and job folders, the replay app's log folder) go again,
while everything that was there before stays as it was. Each case runs the real app in a subprocess."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.memory import Need, cannot_fit
from tests.conftest import ROOT, app_env


def app(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / script), *args],
        cwd=cwd,
        env=app_env(MPLBACKEND="Agg"),
        capture_output=True,
        text=True,
        timeout=300,
    )


def one_line(proc: subprocess.CompletedProcess, stream: str = "stderr") -> str:
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    lines = [ln for ln in getattr(proc, stream).splitlines() if ln.strip() and "%|" not in ln]
    lines = [ln for ln in lines if "OpenGL_accelerate" not in ln]  # PyOpenGL's import notice
    assert len(lines) == 1, text[-3000:]
    return lines[0]


def tree(root: Path) -> dict[str, bytes | None]:
    """Every entry under `root` with its bytes (None for a folder)."""
    return {str(p.relative_to(root)): None if p.is_dir() else p.read_bytes() for p in root.rglob("*")}


SMOKE = ("profile=smoke", "logger=none")


def test_a_replay_buffer_that_cannot_fit_is_refused_before_any_folder_is_made(tmp_path):
    line = one_line(app("launch/train.py", *SMOKE, "profile.buffer_size=100000000000", cwd=tmp_path))
    assert line.startswith("selfexp: profile.buffer_size=100000000000: ~"), line
    assert "TiB for the replay buffer" in line and "this machine has" in line and "available" in line, line
    assert list(tmp_path.iterdir()) == []  # no runs/ folder, no run directory


def test_worlds_that_cannot_fit_are_refused_naming_the_key(tmp_path):
    line = one_line(app("launch/train.py", *SMOKE, "profile.num_envs=1000000000", cwd=tmp_path))
    assert line.startswith("selfexp: profile.num_envs=1000000000: ~"), line
    assert "available; choose a smaller value" in line, line
    assert list(tmp_path.iterdir()) == []


def test_analysis_states_that_cannot_fit_are_refused_before_any_allocation(tmp_path):
    run = write_synthetic_run(tmp_path / "runs" / "r", SyntheticSpec(width=24, self_sizes=(8, 4), cycles=2))
    before = tree(tmp_path)
    start = time.perf_counter()
    proc = app("analysis/run.py", f"runs=[{run}]", "num_states=2000000000", "logger=none", cwd=tmp_path)
    seconds = time.perf_counter() - start
    line = one_line(proc)
    assert line.startswith("analysis: num_states=2000000000: ~"), line
    assert "for the shared states' traces" in line and "available" in line, line
    assert tree(tmp_path) == before  # no analysis folder
    # refused before drawing the 2e9 state indices (16 GB), which took minutes before (the app's start-up aside)
    assert seconds < 120


def test_the_refusal_names_the_largest_need_and_the_total_and_sizes_that_fit_pass():
    huge = Need("profile.buffer_size=9", "the replay buffer", 2**50)
    line = cannot_fit([Need("profile.num_envs=4", "the physics of 4 worlds", 2**46), huge])
    assert line.startswith(
        "profile.buffer_size=9: ~1024.0 TiB for the replay buffer (1088.0 TiB with the rest)"
    )
    assert cannot_fit([Need("num_states=500", "the shared states", 500 * 150)]) is None


def test_a_multirun_whose_jobs_are_all_refused_leaves_no_sweep_folder(tmp_path):
    proc = app("launch/train.py", *SMOKE, f"runs_root={tmp_path / 'runs'}", "-m", "seed=-1,-2", cwd=tmp_path)
    assert "seed=-1: must be >= 0" in one_line(proc)
    assert not (tmp_path / "runs").exists()  # no multirun.yaml, no job folder, no runs_root


def test_a_refused_multirun_puts_back_the_sweep_folder_it_found(tmp_path):
    sweep = tmp_path / "runs" / "multirun" / "quadruped-walk_wiggle_bob-smoke"
    (sweep / "seed=0").mkdir(parents=True)
    (sweep / "seed=0" / "manifest.json").write_text("{}")
    (sweep / "multirun.yaml").write_text("# the sweep that ran here before\n")
    before = tree(tmp_path)
    proc = app("launch/train.py", *SMOKE, f"runs_root={tmp_path / 'runs'}", "-m", "seed=-1,-2", cwd=tmp_path)
    assert "seed=-1: must be >= 0" in one_line(proc)
    assert tree(tmp_path) == before  # the old multirun.yaml is back, byte for byte


def test_a_refused_replay_leaves_no_log_folder(tmp_path):
    proc = app("hardware_replay/play.py", "rate_hz=0", cwd=tmp_path)
    assert proc.returncode == 2
    assert "refused: rate_hz=0.0" in one_line(proc, stream="stdout")
    assert list(tmp_path.iterdir()) == []  # no outputs/replay/<time>/ with its .hydra/ and play.log


def test_a_refused_replay_keeps_a_log_folder_that_was_there(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "notes.txt").write_text("mine\n")
    proc = app("hardware_replay/play.py", "rate_hz=0", f"hydra.run.dir={logs}", cwd=tmp_path)
    assert proc.returncode == 2
    assert (logs / "notes.txt").read_text() == "mine\n"
