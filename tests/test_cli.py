"""The apps' command lines: the design card's lines verbatim, and overrides on both sides of -m."""

from __future__ import annotations

import json
import time

import pytest

from selfexp.sweeps import overrides_last
from tests.conftest import ROOT, run_app

# appended at the END of a printed command line, never inserted into it: seconds-long training jobs
SMOKE = ("profile=smoke", "logger=none", "profile.cycles=1")


@pytest.mark.parametrize(
    ("argv", "want"),
    [
        (["a=1", "-m", "b=2"], ["-m", "a=1", "b=2"]),
        (["a=1", "b=2", "--multirun"], ["--multirun", "a=1", "b=2"]),
        (["a=1", "--cfg", "job", "-p", "robot", "b=2"], ["--cfg", "job", "-p", "robot", "a=1", "b=2"]),
        (["-cn", "x", "a=1", "--config-dir=/d", "b=2"], ["-cn", "x", "--config-dir=/d", "a=1", "b=2"]),
        # --info takes a value only when it is one of Hydra's choices
        (["--info", "a=1"], ["--info", "a=1"]),
        (["a=1", "--info", "defaults", "b=2"], ["--info", "defaults", "a=1", "b=2"]),
        (["+x=1", "~y", "++z=2", "-m", "seed=-1"], ["-m", "+x=1", "~y", "++z=2", "seed=-1"]),
        (["--experimental-rerun", "c.pickle", "a=1"], ["--experimental-rerun", "c.pickle", "a=1"]),
    ],
)
def test_overrides_move_after_hydras_flags_and_flag_values_stay_with_their_flag(argv, want):
    assert overrides_last(["app.py", *argv]) == ["app.py", *want]


def _finished_runs(sweep_dir):
    runs = sorted(p for p in sweep_dir.iterdir() if (p / "manifest.json").is_file())
    return [(p, json.loads((p / "manifest.json").read_text())) for p in runs]


@pytest.mark.slow
def test_design_card_lines_verbatim_train_analyse_and_replay(tmp_path):
    """`train.py robot=hexapod curriculum=walk_wiggle_bob -m seed=0-9`, then `analysis/run.py tau=0.7` and
    `hardware_replay/play.py`, each in its printed form from the same working directory."""
    tic = time.perf_counter()
    run_app("launch/train.py", "robot=hexapod", "curriculum=walk_wiggle_bob", "-m", "seed=0-9", *SMOKE,
            cwd=tmp_path)  # fmt: skip
    train_s = time.perf_counter() - tic
    runs = _finished_runs(tmp_path / "runs" / "multirun" / "hexapod-walk_wiggle_bob-smoke")
    assert sorted(m["seed"] for _, m in runs) == list(range(10)), [p.name for p, _ in runs]
    for _, m in runs:
        assert m["status"] == "finished" and m["robot"]["name"] == "hexapod"
        assert m["network"]["width"] == 250, "robot=hexapod brings the hexapod network"
        assert [p["behavior"] for p in m["phases"]] == ["walk", "wiggle", "bob"]

    tic = time.perf_counter()
    run_app("analysis/run.py", "tau=0.7", cwd=tmp_path)
    analysis_s = time.perf_counter() - tic
    (report,) = (tmp_path / "runs" / "analysis").glob("*/report.html")
    assert report.stat().st_size > 10_000

    tic = time.perf_counter()
    played = run_app("hardware_replay/play.py", cwd=tmp_path)
    replay_s = time.perf_counter() - tic
    assert "completed: 150/150 frames" in played.stderr + played.stdout
    print(f"design card: train {train_s:.0f} s, analysis {analysis_s:.0f} s, replay {replay_s:.0f} s")


@pytest.mark.slow
def test_training_overrides_before_and_after_multirun_and_multirun_last(tmp_path):
    run_app("launch/train.py", "curriculum=walk_only", "--multirun", "seed=1,2", *SMOKE, cwd=tmp_path)
    run_app("launch/train.py", "curriculum=walk_only", "seed=3", *SMOKE, "-m", cwd=tmp_path)
    runs = _finished_runs(tmp_path / "runs" / "multirun" / "quadruped-walk_only-smoke")
    assert sorted(m["seed"] for _, m in runs) == [1, 2, 3]
    assert {m["curriculum"]["name"] for _, m in runs} == {"walk_only"}


def test_analysis_and_replay_take_overrides_on_both_sides_of_multirun(smoke_run, tmp_path):
    run_app("analysis/run.py", f"runs=[{smoke_run}]", "logger=none", "-m", "tau=0.6,0.7", "num_states=2000",
            cwd=tmp_path)  # fmt: skip
    (sweep,) = (tmp_path / "runs" / "analysis").glob("multirun_*")
    assert sorted(p.parent.name for p in sweep.glob("*/report.html")) == ["0", "1"]

    played = run_app(
        "hardware_replay/play.py", "ramp_s=0.1", "-m", "sim.seed=0,1", "rate_hz=100", cwd=tmp_path
    )
    assert (played.stderr + played.stdout).count("completed: 150/150 frames") == 2


@pytest.mark.slow
def test_demo_study_launches_every_job_into_the_study_layout(tmp_path):
    """`python launch/train.py -m +experiment=quadruped_demo_study` (two jobs side by side with local_cores, each
    with its live monitor), then the analysis of the study."""
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    out = run_app("launch/train.py", "-m", "+experiment=quadruped_demo_study", "hydra/launcher=local_cores", *SMOKE,
                  "monitor.self=true", cwd=tmp_path)  # fmt: skip
    # the monitor's worker starts inside a joblib (loky) worker: it once died there at its start, every pair
    assert "not analysed" not in out.stdout + out.stderr
    study = tmp_path / "runs" / "studies" / "quadruped_demo_study"
    manifests = {p.parent.relative_to(study).as_posix(): json.loads(p.read_text())
                 for p in study.glob("*/*/manifest.json")}  # fmt: skip
    assert sorted(manifests) == ["walk_only/seed_0", "walk_wiggle_bob/seed_0"]
    for where, m in manifests.items():
        assert m["status"] == "finished" and f"{m['curriculum']['name']}/seed_{m['seed']}" == where
        # one monitored transition per pair of neighbouring checkpoints (3 phases: 2 pairs)
        monitored = (study / where / "monitor.jsonl").read_text().splitlines()
        assert len(monitored) == len(m["phases"]) - 1 == 2
    assert manifests["walk_only/seed_0"]["curriculum"]["control"] is True
    assert manifests["walk_wiggle_bob/seed_0"]["curriculum"]["control"] is False
    # ... and `python analysis/run.py +experiment=quadruped_demo_study` finds both and compares them
    out = run_app("analysis/run.py", "+experiment=quadruped_demo_study", cwd=tmp_path)
    said = out.stdout + out.stderr
    assert "continual (walk_wiggle_bob) vs walk_only" in said
    (report,) = (tmp_path / "runs" / "analysis").glob("*/report.html")
    assert "walk_only" in report.read_text()


def _listed(*groups: str) -> list[str]:
    """How --help lists each group: its options are the YAML files of conf/<group>/."""
    conf = ROOT / "conf"
    return [f"{g}: {', '.join(sorted(p.stem for p in (conf / g).glob('*.yaml')))}" for g in groups]


@pytest.mark.parametrize(
    ("script", "says", "groups", "not_listed"),
    [
        ("launch/train.py", "train one SAC policy", _listed("robot", "curriculum", "profile", "experiment"),
         ["variant:"]),
        ("analysis/run.py", "self subnetwork", _listed("variant", "logger"), ["robot:", "curriculum:", "profile:"]),
        ("hardware_replay/play.py", "bus servos", ["mode=play"], ["robot:", "curriculum:", "profile:", "logger:"]),
    ],
)  # fmt: skip
def test_help_says_what_the_app_does_and_lists_its_own_groups_only(
    tmp_path, script, says, groups, not_listed
):
    out = run_app(script, "--help", cwd=tmp_path).stdout
    assert says in out and "Keys changed most" in out
    for line in groups:
        assert line in out, line
    assert "_schema" not in out
    for line in not_listed:
        assert line not in out, line
