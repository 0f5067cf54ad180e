"""Continual against its controls on run means: the verdict follows the data, and a study is one command."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy import stats as sps

from selfexp.analysis import AnalysisConfig, run_analysis
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.dashboard import LoggerConfig

REPO = Path(__file__).resolve().parents[1]
SMALL = dict(
    width=48, self_sizes=(20, 10), dead_units=(0, 3), task_blocks=2, cycles=3, states_per_checkpoint=150
)
TEST = "walk_wiggle_bob - walk_only"


def write_study(root: Path, *, continual: str, control: str, seeds: int) -> Path:
    """A study folder as the training app lays it out: <curriculum>/seed_<n>/, continual and walk_only runs."""
    for s in range(seeds):
        write_synthetic_run(
            root / "walk_wiggle_bob" / f"seed_{s}",
            SyntheticSpec(**SMALL, structure=continual, seed=s, shuffle_units=True),
        )
        write_synthetic_run(
            root / "walk_only" / f"seed_{s}",
            SyntheticSpec(
                **{**SMALL, "cycles": 9},
                behaviors=("walk",),
                structure=control,
                seed=50 + s,
                shuffle_units=True,
            ),
        )
    return root


def analyse(root: Path, out: Path):
    cfg = AnalysisConfig(
        runs=[str(root)],
        num_states=1500,
        min_source_cycle=1,
        bootstrap_resamples=0,
        logger=LoggerConfig(backend="none"),
        progress=False,
    )
    return run_analysis(cfg, out)


@pytest.fixture(scope="module")
def separated(tmp_path_factory):
    root = write_study(tmp_path_factory.mktemp("study") / "s", continual="planted", control="none", seeds=3)
    return analyse(root, tmp_path_factory.mktemp("out") / "a")


def run_means_from_csv(out: Path, layer: str) -> dict[str, list[float]]:
    """Each run's mean Δ over included transitions, read back from transitions.csv, per curriculum."""
    by_run: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in csv.DictReader((out / "transitions.csv").open()):
        if r["layer"] == layer and r["included"] == "True" and float(r["tau"]) == 0.7:
            by_run[(r["curriculum"], r["run"])].append(float(r["delta"]))
    out_: dict[str, list[float]] = defaultdict(list)
    for (cur, _), v in sorted(by_run.items()):
        out_[cur].append(float(np.mean(v)))
    return out_


def test_a_planted_self_against_no_structure_is_a_separation_on_run_means(separated):
    stats = separated.stats
    for layer in ("hidden_0", "hidden_1", "all"):
        means = run_means_from_csv(separated.output_dir, layer)
        assert len(means["walk_wiggle_bob"]) == len(means["walk_only"]) == 3
        ref = sps.ttest_ind(means["walk_wiggle_bob"], means["walk_only"], equal_var=False)
        t = stats["comparison"]["scopes"][layer]["tests"][TEST]
        assert t["n_a"] == t["n_b"] == 3
        assert t["diff"] == pytest.approx(np.mean(means["walk_wiggle_bob"]) - np.mean(means["walk_only"]))
        assert t["p"] == pytest.approx(ref.pvalue) and t["p"] < 0.05
        assert t["low"] < t["diff"] < t["high"] and t["low"] > 0
        assert t["verdict"].startswith(
            f"{layer}: continual (walk_wiggle_bob) Δ exceeds walk_only's by {t['diff']:.1f} pp"
        )
        assert "n=3 vs 3 runs" in t["verdict"]
    # the planted self is far larger than the control's largest block
    s0 = stats["comparison"]["scopes"]["hidden_0"]["summary"]
    assert s0["walk_wiggle_bob"]["self_size"]["mean"] > 3 * s0["walk_only"]["self_size"]["mean"]
    # across layers the self is the union of the layers' selves
    s1, s_all = (stats["comparison"]["scopes"][k]["summary"] for k in ("hidden_1", "all"))
    for cond in ("walk_wiggle_bob", "walk_only"):
        total = s0[cond]["self_size"]["mean"] + s1[cond]["self_size"]["mean"]
        assert s_all[cond]["self_size"]["mean"] == pytest.approx(total)


def test_the_report_opens_with_the_comparison_and_labels_the_transition_test(separated):
    text = (separated.output_dir / "report.html").read_text()
    verdicts = separated.stats["comparison"]["verdicts"]
    start = text.index("Continual versus controls")
    assert start < text.index('id="fig-comparison_cycles"') < text.index("<h2>Figures</h2>")
    assert all(v.replace("'", "&#x27;") in text[start : text.index("<h2>Figures</h2>")] for v in verdicts)
    assert "The paper&#x27;s descriptive test (§S6)" in text and "not evidence" in text
    for name in ("comparison_cycles", "comparison_delta"):
        assert (separated.output_dir / "figures" / f"{name}.png").stat().st_size > 5000
    # the terminal summary: a row per condition and layer, then the verdicts
    lines = separated.summary.splitlines()
    assert lines[0].split()[:2] == ["layer", "condition"] and lines[-len(verdicts) :] == verdicts
    assert sum(line.split()[:2] == ["hidden_1", "walk_only"] for line in lines) == 1


def test_no_structure_in_either_condition_is_no_separation(tmp_path):
    root = write_study(tmp_path / "s", continual="none", control="none", seeds=3)
    res = analyse(root, tmp_path / "out")
    for layer in ("hidden_0", "hidden_1"):
        t = res.stats["comparison"]["scopes"][layer]["tests"][TEST]
        assert t["p"] > 0.05 and "no separation" in t["verdict"], t


def test_one_run_per_condition_is_too_few_to_test(tmp_path):
    root = write_study(tmp_path / "s", continual="planted", control="none", seeds=1)
    res = analyse(root, tmp_path / "out")
    t = res.stats["comparison"]["scopes"]["hidden_0"]["tests"][TEST]
    assert np.isnan(t["p"]) and t["diff"] > 0
    assert "too few runs to test (need >= 2 per condition, n=1 vs 1 runs)" in t["verdict"]


def app(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg", WANDB_MODE="offline")
    return subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def study_name() -> str:
    # study presets have a `study:` block; the freeze/lesion presets sweep transfers instead
    names = sorted(
        p.stem for p in (REPO / "conf" / "experiment").glob("*.yaml") if "\nstudy:" in p.read_text()
    )
    if not names:
        pytest.skip("no study preset in conf/experiment/")
    return names[0]


def test_experiment_analyses_every_run_of_the_study_at_its_settings(tmp_path):
    name = study_name()
    study = OmegaConf.load(REPO / "conf" / "experiment" / f"{name}.yaml").study
    write_study(tmp_path / "runs" / "studies" / name, continual="planted", control="none", seeds=2)
    common = ["num_states=1000", "bootstrap_resamples=0", "logger=none", "progress=false"]
    res = app([f"+experiment={name}", *common, f"hydra.run.dir={tmp_path / 'a'}"], tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    stats = json.loads((tmp_path / "a" / "stats.json").read_text())
    assert len(stats["runs"]) == 4 and stats["tau"] == study.tau
    if study.min_source_cycle is not None:
        assert stats["min_source_cycle"] == study.min_source_cycle
    assert (
        "continual (walk_wiggle_bob)" in res.stdout
        and f"analysis: wrote {tmp_path / 'a' / 'report.html'}" in res.stdout
    )
    # the command line wins over the study's settings
    res = app(
        [f"+experiment={name}", "tau=0.6", "min_source_cycle=1", *common, f"hydra.run.dir={tmp_path / 'b'}"],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    stats = json.loads((tmp_path / "b" / "stats.json").read_text())
    assert stats["tau"] == 0.6 and stats["min_source_cycle"] == 1


def test_an_unknown_or_unlaunched_study_is_one_line(tmp_path):
    name = study_name()
    res = app(["+experiment=no_such_study", "logger=none"], tmp_path)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "+experiment=no_such_study: no such study (available: " in res.stderr and name in res.stderr
    res = app([f"+experiment={name}", "logger=none"], tmp_path)
    assert res.returncode == 1 and f"python launch/train.py -m +experiment={name}" in res.stderr
    assert not (tmp_path / "runs").exists()  # the failed job left no output folder
