"""Cluster sweeps: a submitit sweep (local executor, the Slurm launcher's machinery) requeues a preempted job into
the same run directory, which resumes from its last finished phase."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from conftest import ROOT, app_env

pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
SWEEP = "multirun/quadruped-walk_wiggle_bob-smoke"


def _manifest(run):
    try:
        return json.loads((run / "manifest.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


@pytest.mark.slow
def test_submitit_sweep_requeues_a_preempted_job_which_resumes_from_its_last_finished_phase(tmp_path):
    from submitit.core.job_environment import JobEnvironment

    args = ["-m", "hydra/launcher=submitit_local", "profile=smoke", "logger=none", "seed=0,1"]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "launch/train.py"), *args, f"runs_root={tmp_path}"],
        cwd=tmp_path,
        env=app_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    run = tmp_path / SWEEP / "seed=0"
    deadline = time.monotonic() + 300
    preempted_at = None
    while preempted_at is None and time.monotonic() < deadline and proc.poll() is None:
        m = _manifest(run)
        if m and m["next_phase"] >= 1:
            # the run lock names the training process: the submitit task (the job's own process)
            pid = int((run / ".lock").read_text().split()[0])
            os.kill(pid, JobEnvironment._usr_sig())  # what Slurm sends before preemption or the time limit
            preempted_at = m["next_phase"]
        time.sleep(0.05)
    out, _ = proc.communicate(timeout=max(10.0, deadline - time.monotonic()))
    assert proc.returncode == 0, out
    assert preempted_at is not None and preempted_at < 6, out
    logs = "".join(p.read_text() for p in (tmp_path / SWEEP / ".submitit").glob("*/*_log.out"))
    assert "this job is preempted" in logs and "Requeued job" in logs
    assert f"resuming {run} at phase {preempted_at}/6" in logs
    for seed in (0, 1):
        m = _manifest(tmp_path / SWEEP / f"seed={seed}")
        assert m["status"] == "finished"
        # every phase trained once: one record per phase, one attempt each, no folder of a killed attempt left
        assert [p["index"] for p in m["phases"]] == list(range(6))
        assert all(len(p["attempts"]) == 1 for p in m["phases"])
        folders = sorted(p.name for p in (tmp_path / SWEEP / f"seed={seed}" / "phases").iterdir())
        assert folders == sorted(p["checkpoint"].split("/")[-1] for p in m["phases"])
