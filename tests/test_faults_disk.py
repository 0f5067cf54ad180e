"""A full disk at every writer of every app (issue 26, docs/reliability.md): the real app in a subprocess on a
small tmpfs, filled just before the chosen write (tests/diskfull.py), so each writer meets its library's real
error. Each must end in one line naming the file and the space needed, with no traceback, nothing half-written,
and the same command, rerun with the space given back, must resume."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from test_hardware_record import synthetic_run

from selfexp import rundir
from selfexp.monitor import read_records
from tests.conftest import ROOT, app_env

DISK_MIB = 64


@pytest.fixture
def disk(tmp_path) -> Path:
    """A tmpfs of DISK_MIB MiB mounted for this test (root only; skipped elsewhere)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    probe = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={DISK_MIB}m", "tmpfs", str(mount)], capture_output=True
    )
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({probe.stderr.decode().strip()})")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def run(app: str, *args: str, cwd: Path, full_at: str | None = None, filler: Path | None = None):
    """The app, with its disk filled before the write `full_at` names (tests/diskfull.py), or as it is."""
    head = [str(ROOT / "tests" / "diskfull.py"), str(filler), full_at] if full_at else []
    return subprocess.run(
        [sys.executable, *head, *([app] if full_at else [str(ROOT / app)]), *args],
        cwd=cwd,
        env=app_env(MPLBACKEND="Agg"),
        capture_output=True,
        text=True,
        timeout=600,
    )


def one_line(proc: subprocess.CompletedProcess, *, code: int = 1, stream: str = "stderr") -> str:
    """The one message line of a failed command: no traceback, no logging error report, no other message."""
    text = proc.stdout + proc.stderr
    assert proc.returncode == code, text[-3000:]
    assert "Traceback" not in text and "Logging error" not in text, text[-3000:]
    lines = [ln for ln in getattr(proc, stream).splitlines() if "disk full" in ln]
    assert len(lines) == 1, text[-3000:]
    if stream == "stderr":  # nothing else on stderr but the progress bars
        others = [ln for ln in proc.stderr.splitlines() if ln.strip() and "%|" not in ln]
        assert others == lines, proc.stderr
    return lines[0]


def hidden_leftovers(folder: Path) -> list[str]:
    """Temporary files and folders (`.name.xxxx.tmp`) a writer left; the lock file is the run's own."""
    return sorted(
        str(p.relative_to(folder))
        for p in folder.rglob(".*")
        if p.name != ".lock" and "wandb" not in p.parts and ".hydra" not in p.parts
    )


# a two-phase run of the smoke profile, watched by the monitor and logged to W&B (offline)
TRAIN = (
    "profile=smoke",
    "profile.cycles=1",
    "curriculum=walk_only",
    "curriculum.behaviors=[walk,walk]",
    "plateau.max_steps=480",
    "logger=wandb",
    "monitor.self=true",
)
# every writer of a training run, in the order a run reaches them: (file name pattern, message start)
TRAIN_WRITES = [
    ("config.yaml", "{run}/config.yaml: disk full while writing it (it needs about"),
    ("manifest.json", "{run}/manifest.json: disk full while writing it (it needs about"),
    ("wandb", "{run}/wandb: disk full while writing the dashboard's files (it needs about 1.0 MiB"),
    (
        rundir.ACTOR_FILE,
        "{run}/phases/p000_c00_walk_a0: disk full while writing the checkpoint's actor.safetensors (it needs about",
    ),
    (
        rundir.REFERENCE_FILE,
        "{run}/phases/p000_c00_walk_a0: disk full while writing the checkpoint's reference.npz (it needs about",
    ),
    (
        rundir.META_FILE,
        "{run}/phases/p000_c00_walk_a0: disk full while writing the checkpoint's meta.json (it needs about",
    ),
    ("monitor.jsonl", "{run}/monitor.jsonl: disk full while writing it (it needs about"),
]


@pytest.mark.slow
def test_a_full_disk_at_every_training_writer_is_one_line_and_the_run_resumes(disk, tmp_path):
    run_dir, filler = disk / "run", disk / "filler"
    args = (*TRAIN, f"hydra.run.dir={run_dir}")
    for pattern, message in TRAIN_WRITES:
        proc = run("launch/train.py", *args, cwd=tmp_path, full_at=pattern, filler=filler)
        line = one_line(proc)
        assert line.startswith("selfexp: " + message.format(run=run_dir)), (pattern, line)
        assert line.endswith(
            "B free); the manifest is intact: free some space and rerun the same command to resume"
        ), line
        assert hidden_leftovers(run_dir) == [], pattern  # no half-written file or checkpoint folder
        if rundir.is_run_dir(run_dir):
            rundir.read_manifest(run_dir)  # whole, and as the last complete step left it
        filler.unlink()  # the space back, for the next writer's turn
    # the same command, with space: the run resumes, finishes, and the monitor holds every pair once
    proc = run("launch/train.py", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    manifest = rundir.read_manifest(run_dir)
    assert manifest["status"] == "finished" and [p["index"] for p in manifest["phases"]] == [0, 1]
    assert [(r["source"], r["target"]) for r in read_records(run_dir)] == [
        ("p000_c00_walk_a0", "p001_c00_walk_a0")
    ]
    assert hidden_leftovers(run_dir) == []


ANALYSIS_QUICK = ("num_states=500", "bootstrap_resamples=0", "progress=false")
ANALYSIS_WRITES = [
    ("*.png", "figures/"),  # the first figure
    ("report.html", "report.html"),  # the last output
    ("wandb", "wandb"),  # the dashboard, after the outputs
]


@pytest.mark.parametrize(("pattern", "names"), ANALYSIS_WRITES)
def test_a_full_disk_at_every_analysis_writer_is_one_line_and_leaves_no_output(
    disk, tmp_path, pattern, names
):
    from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run

    runs = tmp_path / "runs"
    write_synthetic_run(runs / "r", SyntheticSpec(width=24, self_sizes=(8, 4), cycles=2, seed=1))
    out, filler = disk / "analysis", disk / "filler"
    logger = "logger=wandb" if pattern == "wandb" else "logger=none"
    args = (f"runs=[{runs / 'r'}]", *ANALYSIS_QUICK, logger, f"hydra.run.dir={out}")
    line = one_line(run("analysis/run.py", *args, cwd=tmp_path, full_at=pattern, filler=filler))
    assert line.startswith(f"analysis: {out}/{names}"), line
    assert "disk full while writing" in line and "(it needs about" in line, line
    assert line.endswith("no output was kept: free some space and rerun the same command"), line
    assert not out.exists()  # nothing of the failed job is left
    filler.unlink()
    proc = run("analysis/run.py", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "report.html").is_file() and (out / "stats.json").is_file()


def test_a_full_disk_while_a_tape_is_recorded_is_one_line_and_writes_no_tape(disk, tmp_path):
    source, tape, filler = synthetic_run(tmp_path), disk / "t.npz", disk / "filler"
    args = ("mode=record", f"record.source={source}", "record.steps=20", f"tape={tape}",
            f"hydra.run.dir={tmp_path / 'hydra'}")  # fmt: skip
    proc = run("hardware_replay/play.py", *args, cwd=tmp_path, full_at="t.npz", filler=filler)
    line = one_line(proc, code=2, stream="stdout")
    assert f"refused: {tape}: disk full while writing it (it needs about" in line, line
    assert line.endswith("no tape was written: free some space and rerun the same command"), line
    assert sorted(p.name for p in disk.iterdir()) == ["filler"]  # no tape, no temporary file
    filler.unlink()
    proc = run("hardware_replay/play.py", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert tape.is_file()
