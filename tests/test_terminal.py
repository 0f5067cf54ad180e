"""What a newcomer's terminal shows at the end of a training run: the closing table and the run directory last,
and nothing the project does not mean to say (W&B's banners and run summary, torch's CUDA_HOME warning)."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from selfexp import rundir
from tests.conftest import ROOT, app_env

CUDA_WARNING = "No CUDA runtime is found"


@pytest.mark.slow
def test_a_smoke_run_ends_with_the_table_and_the_run_directory(tmp_path):
    run = tmp_path / "run"
    env = app_env()
    env.pop("WANDB_SILENT")  # as a user's shell has it: W&B's own settings decide what it prints
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "launch/train.py"),
            "profile=smoke",
            "curriculum=walk_only",
            "profile.cycles=1",
            f"hydra.run.dir={run}",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,  # one stream, in the order the terminal shows it
        text=True,
        timeout=600,
    )
    out = proc.stdout
    assert proc.returncode == 0, out[-3000:]
    phases = len(rundir.read_manifest(run)["phases"])
    lines = [ln for ln in out.splitlines() if ln.strip()]
    table = lines[-(phases + 3) : -1]
    assert table[0].split()[:3] == ["phase", "cycle", "behavior"], out[-3000:]
    assert set(table[1].replace(" ", "")) == {"-"}
    assert [r.split()[0] for r in table[2:]] == [str(i) for i in range(phases)]
    assert lines[-1] == f"selfexp: finished; checkpoints and manifest in {run}"
    assert "wandb:" not in out and "Run history" not in out and "Run summary" not in out
    assert CUDA_WARNING not in out
    # W&B still records the run offline, and the app says where, in its own words
    (sync_dir,) = (run / "wandb").glob("offline-run-*")
    assert (sync_dir / f"run-{sync_dir.name.rsplit('-', 1)[1]}.wandb").stat().st_size > 0
    assert f"selfexp: dashboard: W&B offline, in {sync_dir}" in out


@pytest.mark.skipif(torch.cuda.is_available(), reason="torch says it only where no GPU is visible")
def test_the_cuda_home_warning_is_dropped_and_other_warnings_stay(tmp_path):
    script = (
        "import logging, selfexp, torch.utils.cpp_extension\n"
        "logging.getLogger('torch.utils.cpp_extension').warning('another warning')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env=app_env(CUDA_HOME=str(tmp_path)),  # a toolkit path that exists, and no GPU: torch warns
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert CUDA_WARNING not in proc.stderr and "another warning" in proc.stderr
    bare = subprocess.run(
        [sys.executable, "-c", "import torch.utils.cpp_extension"],
        env=app_env(CUDA_HOME=str(tmp_path)),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert CUDA_WARNING in bare.stderr  # the filter, not torch, is what drops it
