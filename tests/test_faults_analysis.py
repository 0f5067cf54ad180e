"""Faults a user meets in the analysis app (issue 15): one line each, exit codes, nothing left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from safetensors.torch import load_file, save_file

from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from tests.conftest import app_env, default_sigint

REPO = Path(__file__).resolve().parents[1]
APP = [sys.executable, str(REPO / "analysis" / "run.py")]
SMALL = dict(
    width=40, self_sizes=(16, 8), dead_units=(0, 2), task_blocks=2, cycles=2, states_per_checkpoint=100
)
QUICK = ["num_states=500", "bootstrap_resamples=0", "logger=none", "progress=false"]


def app(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*APP, *args], cwd=cwd, env=app_env(MPLBACKEND="Agg"), capture_output=True, text=True, timeout=300
    )


def one_line_failure(res: subprocess.CompletedProcess, *needles: str) -> str:
    assert res.returncode == 1, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    line = res.stderr.strip().splitlines()[-1]
    for n in needles:
        assert n in line, line
    return line


@pytest.fixture()
def run(tmp_path) -> Path:
    return write_synthetic_run(tmp_path / "runs" / "r", SyntheticSpec(**SMALL, seed=1))


def test_non_finite_weights_name_the_checkpoint_and_tensor(run, tmp_path):
    ckpt = sorted((run / "phases").iterdir())[2]
    weights = load_file(ckpt / "actor.safetensors")
    weights["hidden_1.linear.weight"][3, 5] = float("nan")
    weights["hidden_1.linear.weight"][0, 0] = float("inf")
    save_file(weights, ckpt / "actor.safetensors")
    line = one_line_failure(app([f"runs=[{run}]", *QUICK], tmp_path), "non-finite weights", ckpt.name)
    assert "hidden_1.linear.weight holds 2 NaN/Inf value(s)" in line and "dead" not in line
    assert not (tmp_path / "runs" / "analysis").exists()  # the failed job left no output folder


def test_a_missing_runs_root_says_train_first_and_is_not_created(tmp_path):
    one_line_failure(app(QUICK, tmp_path), "train first")
    assert not (tmp_path / "runs").exists()
    one_line_failure(app([f"runs_root={tmp_path / 'nowhere'}", *QUICK], tmp_path), "train first")
    assert not (tmp_path / "nowhere").exists()


def test_an_output_folder_that_cannot_be_created_is_one_line(run, tmp_path):
    res = app([f"runs=[{run}]", *QUICK, "hydra.run.dir=/proc/selfexp_analysis"], tmp_path)
    one_line_failure(res, "cannot create the output folder /proc/selfexp_analysis", "writable folder")


def test_a_manifest_missing_a_key_is_one_line(run, tmp_path):
    manifest = json.loads((run / "manifest.json").read_text())
    del manifest["network"]
    (run / "manifest.json").write_text(json.dumps(manifest))
    one_line_failure(app([f"runs=[{run}]", *QUICK], tmp_path), str(run), "network")


@pytest.mark.parametrize(
    "override, needle",
    [
        ("seed=-1", "seed=-1 must be >= 0"),
        ("num_states=1", "num_states=1 is too small"),
        ("comparison_level=1.5", "comparison_level=1.5 must lie in (0.5, 1)"),
        ("min_source_cycle=-2", "min_source_cycle=-2 must be >= 0"),
        ("+tua=0.5", "tua"),  # Hydra's own hint for a misspelt key: `+` must not slip it through
    ],
)
def test_bad_values_and_unknown_keys_are_refused_before_any_work(run, tmp_path, override, needle):
    one_line_failure(app([f"runs=[{run}]", *QUICK, override], tmp_path), needle)
    assert not (tmp_path / "runs" / "analysis").exists()


def test_a_run_still_being_written_is_analysed_with_a_notice(run, tmp_path):
    from selfexp.runlock import RunLock

    with RunLock(run):
        res = app([f"runs=[{run}]", *QUICK], tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"{run} is still being written (pid {os.getpid()} on host" in res.stderr


def test_ctrl_c_stops_cleanly_with_exit_130(tmp_path):
    big = write_synthetic_run(tmp_path / "runs" / "big", SyntheticSpec(cycles=12, seed=2))
    proc = subprocess.Popen(
        [*APP, f"runs=[{big}]", "num_states=50000", "logger=none", "progress=true"],
        cwd=tmp_path,
        env=app_env(MPLBACKEND="Agg"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=default_sigint,
    )
    err = bytearray()

    def read_stderr() -> None:
        while chunk := proc.stderr.read1(256):
            err.extend(chunk)

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while b"checkpoints:" not in err and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)  # the progress bar shows the job is inside the analysis
    proc.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=120)
    reader.join(timeout=10)
    text = err.decode(errors="replace")
    assert rc == 130, text[-2000:]
    assert "Traceback" not in text and "analysis: interrupted; no output was written" in text
    assert not (tmp_path / "runs" / "analysis").exists()
