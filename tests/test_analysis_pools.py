"""Where the reference states come from (state_pool) and the robustness table of a study's verdicts."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from selfexp import rundir
from selfexp.analysis import AnalysisConfig, run_analysis
from selfexp.analysis.study import load_variants
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.dashboard import LoggerConfig
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.settings import STATE_POOLS

REPO = Path(__file__).resolve().parents[1]
SMALL = dict(width=40, self_sizes=(16, 8), dead_units=(0, 2), task_blocks=2, cycles=3)
TEST = "walk_wiggle_bob - walk_only"


def write_pair(root: Path, seeds: int = 1) -> tuple[list[Path], list[Path]]:
    """Continual runs with a planted self and walk_only runs without, of different reference lengths."""
    cont, ctrl = [], []
    for s in range(seeds):
        cont.append(root / "walk_wiggle_bob" / f"seed_{s}")
        write_synthetic_run(cont[-1], SyntheticSpec(**SMALL, states_per_checkpoint=120, seed=s))
        ctrl.append(root / "walk_only" / f"seed_{s}")
        write_synthetic_run(
            ctrl[-1],
            SyntheticSpec(
                **{**SMALL, "cycles": 9},
                behaviors=("walk",),
                structure="none",
                states_per_checkpoint=70,
                seed=40 + s,
            ),
        )
    return cont, ctrl


def analyse(out: Path, runs: list[Path], **kw):
    cfg = AnalysisConfig(
        runs=[str(r) for r in runs],
        num_states=800,
        min_source_cycle=1,
        bootstrap_resamples=0,
        logger=LoggerConfig(backend="none"),
        progress=False,
        **kw,
    )
    return run_analysis(cfg, out, load_variants(REPO / "conf") if cfg.robustness else None)


def rows_of(out: Path, table: str, run: Path) -> list[dict]:
    label = f"{run.parent.name}/{run.name}"
    return [r for r in csv.DictReader((out / table).open()) if r["run"] == label]


def reference_states(run: Path) -> int:
    return sum(len(c.reference()["observations"]) for c in rundir.checkpoints(run, status=rundir.CARRIED))


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    return write_pair(tmp_path_factory.mktemp("runs"))


def test_all_pools_every_analysed_run_and_records_it(pair, tmp_path):
    (cont,), (ctrl,) = pair
    res = analyse(tmp_path / "a", [cont, ctrl])
    pool = res.stats["state_pool"]
    assert pool["choice"] == "all" and pool["runs"] == ["walk_only/seed_0", "walk_wiggle_bob/seed_0"]
    assert pool["size"] == reference_states(cont) + reference_states(ctrl)
    assert json.loads((tmp_path / "a" / "stats.json").read_text())["state_pool"] == pool


def test_continual_pool_evaluates_the_controls_on_the_continual_runs_states(pair, tmp_path):
    """The notebooks' choice: the control's rows equal an analysis of the control alone on the named continual pool."""
    (cont,), (ctrl,) = pair
    both = analyse(tmp_path / "both", [cont, ctrl], state_pool="continual")
    assert both.stats["state_pool"]["runs"] == ["walk_wiggle_bob/seed_0"]
    assert both.stats["state_pool"]["size"] == reference_states(cont)
    analyse(tmp_path / "alone", [ctrl], state_pool="named", state_pool_runs=[str(cont)])
    for table in ("checkpoints.csv", "transitions.csv"):
        assert rows_of(tmp_path / "both", table, ctrl) == rows_of(tmp_path / "alone", table, ctrl)
    # and the pool changed what the control's units look like
    shared = analyse(tmp_path / "all", [cont, ctrl])
    assert rows_of(tmp_path / "all", "checkpoints.csv", ctrl) != rows_of(
        tmp_path / "both", "checkpoints.csv", ctrl
    )
    assert shared.stats["state_pool"]["size"] > both.stats["state_pool"]["size"]


def test_own_pool_analyses_each_run_as_if_alone(pair, tmp_path):
    (cont,), (ctrl,) = pair
    own = analyse(tmp_path / "own", [cont, ctrl], state_pool="own")
    assert own.stats["state_pool"]["sizes"] == {
        "walk_wiggle_bob/seed_0": reference_states(cont),
        "walk_only/seed_0": reference_states(ctrl),
    }
    for run in (cont, ctrl):
        analyse(tmp_path / run.parent.name, [run])
        for table in ("checkpoints.csv", "transitions.csv"):
            assert rows_of(tmp_path / "own", table, run) == rows_of(tmp_path / run.parent.name, table, run)
    assert "each run&#x27;s own reference episodes" in (tmp_path / "own" / "report.html").read_text()


def test_a_pool_that_cannot_be_formed_is_one_line(pair, tmp_path):
    (cont,), (ctrl,) = pair
    with pytest.raises(AnalysisError, match="state_pool=continual: the analysed runs hold no continual run"):
        analyse(tmp_path / "x", [ctrl], state_pool="continual")
    with pytest.raises(AnalysisError, match="state_pool=named only, and name at least one"):
        analyse(tmp_path / "x", [ctrl], state_pool="named")
    with pytest.raises(AnalysisError, match="state_pool='union' is not one of all, own, continual, named"):
        analyse(tmp_path / "x", [ctrl], state_pool="union")
    assert not (tmp_path / "x").exists()


@pytest.fixture(scope="module")
def robust(tmp_path_factory):
    cont, ctrl = write_pair(tmp_path_factory.mktemp("study"), seeds=3)
    return analyse(tmp_path_factory.mktemp("out") / "r", [*cont, *ctrl], robustness=True)


def test_robustness_table_repeats_the_main_test_under_every_choice(robust):
    rows = robust.stats["robustness"]["rows"]
    variants = [v.name for v in load_variants(REPO / "conf")]
    assert variants[0] == "paper" and "authors_code" in variants
    taus = [0.5, 0.6, 0.7, 0.8, 0.9]
    keys = {(r["state_pool"], r["variant"], r["tau"], r["layer"]) for r in rows}
    pools = [p for p in STATE_POOLS if p != "named"]
    assert keys == {
        (p, v, t, s) for p in pools for v in variants for t in taus for s in ("hidden_0", "hidden_1", "all")
    }
    assert len(rows) == len(keys)  # one continual-control test per combination
    # the main analysis (pool all, paper variant, tau 0.7) is one of the rows, with the same numbers
    for scope, sc in robust.stats["comparison"]["scopes"].items():
        main = next(
            r
            for r in rows
            if (r["state_pool"], r["variant"], r["tau"], r["layer"]) == ("all", "paper", 0.7, scope)
        )
        t = sc["tests"][TEST]
        assert main["difference (pp)"] == pytest.approx(t["diff"]) and main["p (two-sided)"] == pytest.approx(
            t["p"]
        )
        assert main["verdict"] == "continual above control"  # the planted self against no structure
    # the file, the report and the terminal carry it
    with (robust.output_dir / "robustness.csv").open() as f:
        assert len(list(csv.DictReader(f))) == len(rows)
    assert "Robustness: the run-level verdicts" in (robust.output_dir / "report.html").read_text()
    counts = robust.stats["robustness"]["counts"]
    assert all(sum(c.values()) == len(pools) * len(variants) * len(taus) for c in counts.values())
    assert any(line.startswith("robustness hidden_0: ") for line in robust.summary.splitlines())


def test_robustness_verdicts_follow_each_rows_own_test(robust):
    for r in robust.stats["robustness"]["rows"]:
        p, d = r["p (two-sided)"], r["difference (pp)"]
        if not math.isfinite(p):
            assert r["verdict"] == "too few runs"
        elif p < 0.05:
            assert r["verdict"] == (
                "continual above control" if d > 0 else "continual below control (reverse)"
            )
        else:
            assert r["verdict"] == "no separation"


def test_the_app_takes_the_pool_and_a_study_turns_robustness_on(pair, tmp_path):
    (cont,), (ctrl,) = pair
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg", WANDB_MODE="offline")
    common = [
        "num_states=500",
        "bootstrap_resamples=0",
        "logger=none",
        "progress=false",
        "min_source_cycle=1",
    ]
    res = subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"), f"runs=[{cont},{ctrl}]", "state_pool=continual",
         *common, f"hydra.run.dir={tmp_path / 'a'}"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    stats = json.loads((tmp_path / "a" / "stats.json").read_text())
    assert stats["state_pool"]["choice"] == "continual" and "robustness" not in stats
    res = subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"), f"runs=[{ctrl}]", "state_pool=continual", *common,
         f"hydra.run.dir={tmp_path / 'b'}"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert (
        res.stderr.strip()
        .splitlines()[-1]
        .startswith("analysis: state_pool=continual: the analysed runs hold")
    )
    assert not (tmp_path / "b").exists()


def test_runs_for_power_matches_the_textbook_and_the_measured_spread(robust):
    from selfexp.analysis.comparison import runs_for_power

    # Cohen's table for the two-sided two-sample t-test at alpha 0.05 and 80 % power: d = 1 -> 17, d = 0.5 -> 64
    assert runs_for_power(1.0, 1.0, 1.0, 0.05) == 17 and runs_for_power(-2.5, 5.0, 5.0, 0.05) == 64
    assert math.isnan(runs_for_power(0.0, 1.0, 1.0, 0.05)) and math.isnan(
        runs_for_power(1e-6, 1.0, 1.0, 0.05)
    )
    t = robust.stats["comparison"]["scopes"]["hidden_0"]["tests"][TEST]
    assert t["runs_for_power"] == runs_for_power(t["diff"], t["sd_a"], t["sd_b"], 0.05) >= 2
