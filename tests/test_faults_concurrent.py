"""Jobs beside jobs (issue 26, docs/reliability.md): the analysis reading runs while they are written, two studies
into one runs_root, a `local_cores` sweep whose parent dies, and a transfer sweep interrupted and resumed. Each
runs the real apps in subprocesses with the smoke profile."""

from __future__ import annotations

import csv
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from selfexp import cores, rundir
from selfexp.runlock import active_writer
from tests.conftest import ROOT, app_env, run_app

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="watches processes through /proc"),
]

TRAIN = [sys.executable, str(ROOT / "launch/train.py")]
QUICK_ANALYSIS = ("num_states=500", "bootstrap_resamples=0", "logger=none", "progress=false")


def wait_for(predicate, what: str, proc: subprocess.Popen | None = None, timeout: float = 300) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the job ended (exit {proc.returncode}) before {what}")
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def next_phase(run: Path) -> int:
    try:
        return rundir.read_manifest(run)["next_phase"]
    except rundir.RunDirError:  # not written yet
        return -1


def one_line(text: str) -> str:
    assert "Traceback" not in text, text[-3000:]
    lines = [ln for ln in text.splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1, text[-3000:]
    return lines[0]


def refusal(args: list[str], cwd: Path) -> str:
    """Run an app expecting a refusal: exit 1 and its one line."""
    proc = subprocess.run(
        args, cwd=cwd, env=app_env(MPLBACKEND="Agg"), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 1, proc.stdout[-3000:]
    return one_line(proc.stderr)


def alive(pid: int, start: str) -> bool:
    """The process `pid` still runs (the same one: its start time unchanged) and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[19] == start and fields[0] != "Z"


def start_time(pid: int) -> str:
    stat = Path(f"/proc/{pid}/stat").read_text()
    return stat[stat.rindex(")") + 2 :].split()[19]


def analyse(runs: list[Path], out: Path, *extra: str) -> dict:
    """The analysis app on `runs`; its stats.json (training runs) or interventions.json (transfer runs)."""
    run_app(
        "analysis/run.py",
        f"runs=[{','.join(map(str, runs))}]",
        *QUICK_ANALYSIS,
        *extra,
        f"hydra.run.dir={out}",
        cwd=out.parent,
        MPLBACKEND="Agg",
    )
    name = "stats.json" if (out / "stats.json").is_file() else "interventions.json"
    return json.loads((out / name).read_text())


# --------------------------------------------------------------------------------- the analysis beside a writer

# the training app, frozen (SIGSTOP) at two moments of phase 2's commit: inside the attempt's unpublished folder
# between its files (actor, critic and reference written, meta.json not yet), and after the folder is published
# but before the manifest names it
FREEZING_TRAIN = """
import os, runpy, signal, sys
from pathlib import Path
from selfexp import rundir

marks = Path(os.environ["FREEZE_MARKS"])
write_json, publish = rundir.atomic_write_json, rundir.atomic_publish_dir

def freeze(point):
    (marks / point).touch()
    os.kill(os.getpid(), signal.SIGSTOP)

def frozen_write_json(path, obj):
    if Path(path).name == rundir.META_FILE and obj.get("phase") == 2:
        freeze("between_files")
    write_json(path, obj)

def frozen_publish(tmp, final):
    publish(tmp, final)
    if final.name.startswith("p002_"):
        freeze("before_manifest")

rundir.atomic_write_json, rundir.atomic_publish_dir = frozen_write_json, frozen_publish
sys.argv = [sys.argv[1], *sys.argv[2:]]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def test_the_analysis_beside_a_writer_reads_only_committed_phases(tmp_path):
    run = tmp_path / "runs" / "run"
    marks = tmp_path / "marks"
    marks.mkdir()
    writer = subprocess.Popen(
        [
            sys.executable,
            "-c",
            FREEZING_TRAIN,
            str(ROOT / "launch/train.py"),
            "profile=smoke",
            "profile.cycles=1",
            "logger=none",
            f"hydra.run.dir={run}",
        ],  # fmt: skip
        cwd=tmp_path,
        env=app_env(FREEZE_MARKS=str(marks)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        for point in ("between_files", "before_manifest"):
            wait_for(
                lambda p=point: (marks / p).exists() and _stopped(writer.pid), f"the freeze {point}", writer
            )
            names = sorted(p.name for p in (run / rundir.PHASES_DIR).iterdir())
            if point == "between_files":  # phase 2's folder exists only under its hidden temporary name
                assert [n for n in names if not n.startswith(".")] == [
                    "p000_c00_walk_a0",
                    "p001_c00_wiggle_a0",
                ]
                (half,) = [run / rundir.PHASES_DIR / n for n in names if n.startswith(".p002_")]
                assert (half / rundir.ACTOR_FILE).is_file() and not (half / rundir.META_FILE).exists()
            else:  # published whole, not yet in the manifest
                assert "p002_c00_bob_a0" in names
            stats = analyse([run], tmp_path / f"analysis_{point}")
            (row,) = stats["runs"]
            assert row["checkpoints"] == 2, (point, row)  # phases 0 and 1; phase 2 is not committed yet
            assert [c.index for c in rundir.checkpoints(run, status=rundir.CARRIED)] == [0, 1]
            writer.send_signal(signal.SIGCONT)
        assert writer.wait(timeout=300) == 0, writer.stderr.read().decode()[-3000:]
    finally:
        if writer.poll() is None:
            writer.kill()
            writer.wait()
    assert [c.index for c in rundir.checkpoints(run, status=rundir.CARRIED)] == [0, 1, 2]


def _stopped(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat").read_text()
    return stat[stat.rindex(")") + 2] == "T"


def test_a_committed_phase_whose_files_are_missing_is_one_line(smoke_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    (run / rundir.checkpoints(run)[1].path.relative_to(run) / rundir.META_FILE).unlink()
    line = refusal(
        [sys.executable, str(ROOT / "analysis/run.py"), f"runs=[{run}]", *QUICK_ANALYSIS], tmp_path
    )
    assert f"{rundir.META_FILE}: missing, though manifest.json lists the checkpoint" in line


# --------------------------------------------------------------------------------- two studies, one runs_root

# three cycles, so the first study is still writing its first run when the second has started (~20 s here)
STUDY = ("+experiment=quadruped_demo_study", "profile=smoke", "profile.cycles=3", "logger=none")


def test_two_studies_into_one_runs_root_never_share_a_run(tmp_path):
    root = tmp_path / "runs"
    cmd = [*TRAIN, "-m", *STUDY, f"runs_root={root}"]
    first = subprocess.Popen(
        [*cmd, "study.seeds=[1]"],
        cwd=tmp_path,
        env=app_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    shared = root / "studies" / "quadruped_demo_study" / "walk_wiggle_bob" / "seed_1"
    try:
        wait_for(lambda: active_writer(shared) is not None and rundir.is_run_dir(shared), "the lock", first)
        config = (shared / rundir.CONFIG_FILE).read_bytes()
        # the same study started again: its first job is the run the first study is writing, refused in one line
        line = refusal([*cmd, "study.seeds=[1]"], tmp_path)
        assert f"{shared}: another training job is writing this run (pid {first.pid} on host" in line
        # a study with more seeds is another study: its settings differ from the run's, and it says which
        line = refusal([*cmd, "study.seeds=[1,2]"], tmp_path)
        assert f"{shared}" in line and "study.seeds: run [1], now [1, 2]" in line
        assert (shared / rundir.CONFIG_FILE).read_bytes() == config
        assert first.wait(timeout=600) == 0, first.stderr.read().decode()[-3000:]
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    for curriculum in ("walk_wiggle_bob", "walk_only"):
        m = rundir.read_manifest(shared.parent.parent / curriculum / "seed_1")
        assert m["status"] == "finished" and [p["index"] for p in m["phases"]] == list(range(9))
        assert all(len(p["attempts"]) == 1 for p in m["phases"])  # no attempt written by another job
    assert not (shared.parent / "seed_2").exists()  # the refused study stopped before its other jobs


# --------------------------------------------------------------------------------- a local_cores sweep's parent dies

SWEEP = ("profile=smoke", "curriculum=walk_only", "logger=none", "hydra/launcher=local_cores")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_local_cores_sweep_whose_parent_dies_leaves_no_job_running_and_resumes(tmp_path, sig):
    root = tmp_path / "runs"
    cmd = [*TRAIN, "-m", *SWEEP, "seed=0-1", f"runs_root={root}"]
    runs = [root / "multirun" / "quadruped-walk_only-smoke" / f"seed={s}" for s in (0, 1)]
    parent = subprocess.Popen(
        cmd, cwd=tmp_path, env=app_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        # both jobs have committed a phase and are training the next one
        wait_for(lambda: all(next_phase(r) >= 1 for r in runs), "a finished phase in each job", parent)
        assert all(active_writer(r) is not None for r in runs)
        jobs = {pid: start_time(pid) for pid in cores.descendants(parent.pid)}
        assert len(jobs) >= 2
        kept = {r: rundir.checkpoints(r)[0].path for r in runs}
        kept_bytes = {r: (p / rundir.ACTOR_FILE).read_bytes() for r, p in kept.items()}
        parent.send_signal(sig)
        parent.wait(timeout=60)
        # every process the sweep started is gone soon after its parent: nothing trains on as an orphan
        wait_for(lambda: not [p for p, t in jobs.items() if alive(p, t)], "the jobs to end", timeout=120)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
    assert all(active_writer(r) is None for r in runs)
    again = subprocess.run(cmd, cwd=tmp_path, env=app_env(), capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    for r in runs:
        m = rundir.read_manifest(r)
        assert m["status"] == "finished" and [p["index"] for p in m["phases"]] == list(range(6))
        assert (kept[r] / rundir.ACTOR_FILE).read_bytes() == kept_bytes[
            r
        ]  # a finished phase is not retrained
        assert "resuming" in (r / "train.log").read_text()


# --------------------------------------------------------------------------------- a transfer sweep interrupted


def test_an_interrupted_transfer_sweep_resumes_and_counts_every_pair_once(smoke_run, tmp_path):
    root = tmp_path / "runs"
    # the sources of the smoke run's last cycle (3 checkpoints x 2 targets a job), each transfer short
    cmd = [*TRAIN, "-m", "+experiment=freeze", f"source={smoke_run}", "seed=0-1", "profile=smoke", "logger=none",
           "transfer.min_source_cycle=1", "profile.transfer_steps=320", f"runs_root={root}"]  # fmt: skip
    sweep = root / "transfers" / smoke_run.relative_to(smoke_run.anchor)
    first_job = sweep / "freeze_self" / "seed_0"
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=app_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        wait_for(lambda: next_phase(first_job) >= 2, "two transfers of the first job", proc)
        proc.kill()  # mid-job, mid-transfer: kill -9 of the sweep (the basic launcher runs its jobs in-process)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rundir.read_manifest(first_job)["status"] == "running"
    done = {
        c.path: (c.path / rundir.ACTOR_FILE).read_bytes() for c in rundir.checkpoints(first_job, status=None)
    }
    again = subprocess.run(cmd, cwd=tmp_path, env=app_env(), capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stderr[-3000:]
    assert {p: (p / rundir.ACTOR_FILE).read_bytes() for p in done} == done  # finished transfers not redone
    assert "resuming" in (first_job / "train.log").read_text()
    jobs = sorted(p.parent for p in sweep.rglob(rundir.MANIFEST))
    assert [f"{j.parent.name}/{j.name}" for j in jobs] == [
        "freeze_self/seed_0", "freeze_self/seed_1", "freeze_task/seed_0", "freeze_task/seed_1"
    ]  # fmt: skip
    per_job = [len(rundir.read_manifest(j)["phases"]) for j in jobs]
    assert len(set(per_job)) == 1 and per_job[0] > 0  # every job trained its whole plan once
    results = analyse([sweep], tmp_path / "transfer_analysis")
    assert results["transfers"] == sum(per_job)
    assert results["pairs"] == sum(per_job) // 2 and results["unpaired"] == []
    with open(tmp_path / "transfer_analysis" / "pairs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == results["pairs"]
    # each transfer (its run and phase folder) in one pair only, and every transfer folder of the sweep in one
    transfers = [r[side] for r in rows for side in ("primary_run", "reference_run")]
    assert len(set(transfers)) == len(transfers) == results["transfers"]
