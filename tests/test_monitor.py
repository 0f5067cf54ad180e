"""monitor.self: each finished phase's checkpoint analysed against the previous one, off the training thread."""

from __future__ import annotations

import csv
import json

import pytest
from conftest import ROOT, run_app
from hydra import compose, initialize_config_dir

from selfexp import monitor
from selfexp.config import register_configs
from selfexp.study import register_resolvers
from selfexp.training.app import to_train_config

register_configs()
register_resolvers()
# two phases (walk -> wiggle), so the analysis app's run holds exactly the pair the monitor analysed
PAIR_RUN = ("profile=smoke", "logger=none", "profile.cycles=1", "curriculum.behaviors=[walk,wiggle]")
RUN_REL = "quadruped/walk_wiggle_bob/smoke/seed_0"


@pytest.fixture(scope="module")
def monitored_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("monitor")
    proc = run_app("launch/train.py", *PAIR_RUN, "monitor.self=true", f"runs_root={root}", cwd=root)
    return root, root / RUN_REL, proc


def _app_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_monitor_numbers_equal_the_analysis_apps_for_the_pair(monitored_run, tmp_path):
    root, run, proc = monitored_run
    records = monitor.read_records(run)
    assert [(r["source_behavior"], r["target_behavior"]) for r in records] == [("walk", "wiggle")]
    rec = records[0]
    assert "selfexp: monitor: walk (phase 0) -> wiggle (phase 1)" in proc.stdout + proc.stderr
    out = tmp_path / "analysis"
    # one thread, as the monitor's worker: float32 sums are split per thread, so thread counts differ in the last bits
    run_app(
        "analysis/run.py",
        f"runs=[{run}]",
        f"runs_root={root}",
        f"tau={rec['tau']}",
        f"num_states={rec['num_states']}",
        f"seed={rec['seed']}",
        "logger=none",
        "progress=false",
        "bootstrap_resamples=0",
        f"hydra.run.dir={out}",
        cwd=root,
        OMP_NUM_THREADS="1",
    )
    target_rows = [r for r in _app_rows(out / "checkpoints.csv") if r["checkpoint"] == rec["target"]]
    trans_rows = [r for r in _app_rows(out / "transitions.csv") if r["target"] == rec["target"]]
    assert {r["layer"] for r in target_rows} == {"hidden_0", "hidden_1"}
    assert {r["layer"] for r in trans_rows} == {"hidden_0", "hidden_1", "all"} == set(rec["layers"])
    for r in target_rows:
        mine = rec["layers"][r["layer"]]
        for key in ("alive", "blocks", "self_size", "task_size"):
            assert mine[key] == int(r[key]), (r["layer"], key)
        for key in ("self_persistence", "task_persistence"):
            assert mine[key] == float(r[key]), (r["layer"], key)
    for r in trans_rows:
        mine = rec["layers"][r["layer"]]
        assert (mine["self_size"], mine["task_size"]) == (int(r["self_size"]), int(r["task_size"]))
        for key in ("change_self", "change_task", "delta"):
            assert mine[key] == float(r[key]), (r["layer"], key)
    assert rec["counted"] is True


@pytest.mark.slow
def test_a_failing_analysis_is_one_line_and_training_finishes(tmp_path):
    # the network has 2 hidden layers: the worker's analysis fails on layer 5 and the run trains on
    proc = run_app(
        "launch/train.py",
        *PAIR_RUN,
        "monitor.self=true",
        "monitor.layers=[5]",
        f"runs_root={tmp_path}",
        cwd=tmp_path,
    )
    out = proc.stdout + proc.stderr
    failed = [line for line in out.splitlines() if "monitor:" in line and "not analysed" in line]
    assert len(failed) == 1 and "layers=[5]" in failed[0] and "training goes on" in failed[0]
    assert "Traceback" not in out
    manifest = json.loads((tmp_path / RUN_REL / "manifest.json").read_text())
    assert manifest["status"] == "finished" and len(manifest["phases"]) == 2
    assert monitor.read_records(tmp_path / RUN_REL) == []


@pytest.mark.slow
def test_a_resumed_run_analyses_the_pairs_a_killed_run_left(monitored_run, tmp_path):
    import shutil

    _, run, _ = monitored_run
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    (copy / monitor.MONITOR_FILE).unlink()
    cfg = _compose("monitor.self=true")
    lines: list[str] = []
    watch = monitor.SelfMonitor(cfg, copy, echo=lines.append)
    watch.after_phase(json.loads((copy / "manifest.json").read_text()))
    watch.close()
    assert [(r["source"], r["target"]) for r in monitor.read_records(copy)] == [
        (r["source"], r["target"]) for r in monitor.read_records(run)
    ]
    assert monitor.read_records(copy)[0]["layers"] == monitor.read_records(run)[0]["layers"]
    assert sum("monitor: walk (phase 0) -> wiggle (phase 1)" in line for line in lines) == 1


def _compose(*overrides: str):
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        return to_train_config(compose("train", overrides=list(overrides)))


@pytest.mark.parametrize(
    ("overrides", "on"),
    [((), True), (("logger=none",), False), (("logger=none", "monitor.self=true"), True),
     (("monitor.self=false",), False), (("source=runs/x", "transfer.family=lesion"), False)],
)  # fmt: skip
def test_monitor_self_default_follows_the_dashboard(overrides, on):
    assert monitor.enabled(_compose(*overrides)) is on


@pytest.mark.parametrize(
    "override",
    ["monitor.tau=1.5", "monitor.num_states=1", "monitor.subnetwork_side=both", "monitor.layers=[]"],
)
def test_bad_monitor_settings_are_one_line_naming_the_key(override):
    with pytest.raises(SystemExit) as err:
        _compose(override)
    msg = str(err.value)
    assert msg.startswith("selfexp: invalid config:") and override.split("=")[0] in msg and "\n" not in msg


def test_monitor_settings_default_to_the_analysis_apps_and_the_studys_tau():
    from selfexp.analysis.config import AnalysisConfig

    plain = monitor.settings_for(_compose())
    assert (plain.tau, plain.num_states) == (AnalysisConfig().tau, AnalysisConfig().num_states)
    study = _compose("+experiment=hexapod_study")
    assert monitor.settings_for(study).tau == study.study.tau


@pytest.mark.slow
def test_ctrl_c_stops_the_worker_with_the_run_and_the_resume_analyses_every_pair_once(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import app_env

    args = [
        sys.executable,
        str(ROOT / "launch/train.py"),
        "profile=smoke",
        "logger=none",
        "monitor.self=true",
    ]
    args.append(f"runs_root={tmp_path}")
    # its own process group, as a terminal's foreground job: Ctrl-C reaches the run and its worker alike
    proc = subprocess.Popen(
        args, cwd=tmp_path, env=app_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if "selfexp: phase 2 (cycle 0, bob)" in line:
            sent = time.monotonic()
            os.killpg(proc.pid, signal.SIGINT)
            break
    out = "".join(seen) + proc.stdout.read()
    assert proc.wait(timeout=60) == 130, out
    assert time.monotonic() - sent < 30 and "Traceback" not in out and "not analysed" not in out
    run = tmp_path / "quadruped/walk_wiggle_bob/smoke/seed_0"
    assert rundir_phases(run) < 6
    resumed = run_app("launch/train.py", *args[2:], cwd=tmp_path)
    assert "resuming" in resumed.stdout + resumed.stderr
    pairs = [(r["source_index"], r["target_index"]) for r in monitor.read_records(run)]
    assert sorted(pairs) == [(i, i + 1) for i in range(5)]


def rundir_phases(run) -> int:
    return len(json.loads((run / "manifest.json").read_text())["phases"])


def test_a_signal_while_the_worker_starts_reaches_the_run_and_the_worker_ignores_it():
    """A Ctrl-C that arrives while the monitor's worker starts is the run's to handle (it was lost when the run
    ignored the signals for the start); the worker, started meanwhile, ignores the run's signals and holds none."""
    import multiprocessing
    import os
    import signal
    import time
    from concurrent.futures import ProcessPoolExecutor

    got = []
    before = signal.signal(signal.SIGUSR1, lambda sig, frame: got.append(sig))
    pool = ProcessPoolExecutor(
        1, mp_context=multiprocessing.get_context("spawn"), initializer=monitor._worker_init
    )
    try:
        with monitor._signals_held_from_the_worker():
            handler = pool.submit(signal.getsignal, signal.SIGINT)
            blocked = pool.submit(signal.pthread_sigmask, signal.SIG_BLOCK, [])
            os.kill(os.getpid(), signal.SIGUSR1)
        for _ in range(100):
            if got:
                break
            time.sleep(0.01)
        assert got == [signal.SIGUSR1]
        assert handler.result(timeout=120) == signal.SIG_IGN
        assert not set(monitor._PARENT_SIGNALS) & set(blocked.result(timeout=120))
    finally:
        pool.shutdown()
        signal.signal(signal.SIGUSR1, before)
