"""Transfer metrics, paired statistics and the analysis app on synthetic transfer runs (issue 18).

The synthetic runs follow the transfer-run interface (docs/interventions.md): a manifest with a "transfer"
block, one phase per transfer whose meta.json names the source checkpoint, cycle, behaviour and target,
and an intervention.json beside it; every file goes through selfexp.rundir's writers.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from selfexp import rundir
from selfexp.analysis import interventions as I
from selfexp.analysis import transfer as T
from selfexp.analysis.config import AnalysisConfig
from selfexp.io import atomic_write_json
from selfexp.policy import NetworkSpec, PolicyNet
from selfexp.subnet.errors import AnalysisError
from tests.conftest import run_app
from tests.test_analysis_dashboard import wandb_records

LINEAR = ([1e8, 5e8], [0.0, 100.0])  # rises linearly 0 -> 100 over the authors' window


def flat(v: float) -> tuple[list[float], list[float]]:
    return [0.0, 5e8], [v, v]


# ---------------------------------------------------------------- the authors' horizontal advantage


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        (LINEAR, flat(50), 40.0),
        (flat(60), flat(50), 80.0),
        (flat(50), LINEAR, -40.0),
        (flat(50.5), flat(50), None),
    ],
    ids=["linear_vs_flat", "flat60_vs_flat50", "flat_vs_linear", "tie"],
)
def test_horizontal_advantage_reference_values(a, b, expected):
    got = I.horizontal_advantage(*a, *b, 1e8, 5e8)
    assert got == (None if expected is None else pytest.approx(expected))


def test_horizontal_advantage_uses_the_last_upward_crossing():
    # winner rises through 50 at 1.625e8, dips to 40 at 3e8, rises again: the last crossing is 3e8 + 1e8/6
    winner = ([1e8, 2e8, 3e8, 4e8, 5e8], [0.0, 80.0, 40.0, 100.0, 100.0])
    t = 3e8 + (50 - 40) / (100 - 40) * 1e8
    assert I.horizontal_advantage(*winner, *flat(50), 1e8, 5e8) == pytest.approx(100 * (5e8 - t) / 5e8)
    assert I.horizontal_advantage(*flat(50), *winner, 1e8, 5e8) == pytest.approx(-100 * (5e8 - t) / 5e8)


def test_horizontal_advantage_extends_a_short_curve_flat_and_ignores_points_outside_the_window():
    # ends at 3e8 (a failed run): read at 5e8 as its last value; the 0 at 0.5e8 lies before the window
    short = ([0.5e8, 1e8, 3e8], [0.0, 0.0, 100.0])
    assert I.horizontal_advantage(*short, *flat(50), 1e8, 5e8) == pytest.approx(100 * (5e8 - 2e8) / 5e8)
    # a repeated step keeps its last value (the authors' drop_duplicates(keep="last"))
    assert I.horizontal_advantage([0, 5e8, 5e8], [60, 0, 60], *flat(50), 1e8, 5e8) == pytest.approx(80.0)


@pytest.mark.parametrize(("gap", "tie", "is_tie"), [(1.0, 1.0, True), (1.01, 1.0, False), (0.5, 0.0, False)])
def test_horizontal_advantage_tie_threshold(gap, tie, is_tie):
    got = I.horizontal_advantage(*flat(50 + gap), *flat(50), 1e8, 5e8, tie=tie)
    assert (got is None) == is_tie
    if not is_tie:
        assert got == pytest.approx(80.0)


def test_horizontal_advantage_refuses_a_bad_window():
    with pytest.raises(ValueError, match="x_min < x_max"):
        I.horizontal_advantage(*flat(1), *flat(0), 5e8, 1e8)


# ---------------------------------------------------------------- the two crossing-free metrics


def test_area_between_piecewise_linear_curves():
    # a: 0 -> 100 over [1e8, 3e8], then 100; b: 50. On [1e8, 3e8] the gap runs -50 -> +50 (integral 0),
    # on [3e8, 5e8] it is 50 (integral 1e10); mean gap 1e10 / 4e8 = 25, in % of scale 100 -> 25
    a = ([1e8, 3e8, 5e8], [0.0, 100.0, 100.0])
    assert I.area_between(*a, *flat(50), 1e8, 5e8, scale=100.0) == pytest.approx(25.0)
    assert I.area_between(*flat(50), *a, 1e8, 5e8, scale=100.0) == pytest.approx(-25.0)
    # b starts before the window: 0 -> 100 over [0, 5e8] is 20 -> 100 on [1e8, 5e8] (mean 60); a = 80;
    # mean gap 20 in units of scale 50 -> 40
    assert I.area_between(*flat(80), [0, 5e8], [0, 100], 1e8, 5e8, scale=50.0) == pytest.approx(40.0)
    assert I.area_between(*LINEAR, [1e8, 5e8], [100, 0], 1e8, 5e8) == pytest.approx(0.0, abs=1e-9)


def test_steps_to_level_and_steps_advantage():
    curve = ([0, 1e8, 3e8], [0.0, 0.0, 100.0])
    assert I.steps_to_level(*curve, 50.0, 5e8) == pytest.approx(2e8)
    assert I.steps_to_level(*curve, 0.0, 5e8) == 0.0
    assert I.steps_to_level(*curve, 150.0, 5e8) is None
    assert I.steps_to_level(*curve, 50.0, 1.5e8) is None  # reached only after x_max
    assert I.reach_level(100.0, -20.0, 0.8) == pytest.approx(76.0)
    assert I.steps_advantage(2e8, 3e8, 5e8) == pytest.approx(20.0)
    assert I.steps_advantage(None, 3e8, 5e8) == pytest.approx(-40.0)  # unreached counts as x_max
    assert I.steps_advantage(None, None, 5e8) is None


# ---------------------------------------------------------------- paired statistics


def test_paired_statistics_match_scipy():
    d = np.random.default_rng(3).normal(0.8, 2.0, 30)
    s = I.paired_statistics(d, seed=7, resamples=2000, confidence=0.9)
    w = sps.wilcoxon(d, alternative="greater")
    t = sps.ttest_1samp(d, 0.0, alternative="greater")
    b = sps.binomtest(int((d > 0).sum()), d.size, 0.5, alternative="greater")
    boot = sps.bootstrap(
        (d,),
        np.mean,
        n_resamples=2000,
        confidence_level=0.9,
        method="percentile",
        rng=np.random.default_rng(7),
    )
    assert s["n"] == 30 and s["n_positive"] == int((d > 0).sum())
    assert s["mean"] == pytest.approx(d.mean()) and s["sd"] == pytest.approx(d.std(ddof=1))
    assert s["cohen_dz"] == pytest.approx(d.mean() / d.std(ddof=1))
    assert s["wilcoxon_p"] == pytest.approx(w.pvalue) and s["wilcoxon_stat"] == pytest.approx(w.statistic)
    assert s["t_p"] == pytest.approx(t.pvalue) and s["t"] == pytest.approx(t.statistic)
    assert s["sign_p"] == pytest.approx(b.pvalue)
    assert s["ci_low"] == pytest.approx(boot.confidence_interval.low)
    assert s["ci_high"] == pytest.approx(boot.confidence_interval.high)
    assert s["bootstrap_share_positive"] == pytest.approx((boot.bootstrap_distribution > 0).mean())
    # the seed fixes the bootstrap; another seed draws other resamples
    again = I.paired_statistics(d, seed=7, resamples=2000, confidence=0.9)
    other = I.paired_statistics(d, seed=8, resamples=2000, confidence=0.9)
    assert again["ci_low"] == s["ci_low"] and other["ci_low"] != s["ci_low"]


def test_sign_test_reproduces_the_authors_summary():
    # the freeze notebook: self won 317 of 592 non-tied pairs; the derived one-sided sign test p = 0.046
    d = np.array([1.0] * 317 + [-1.0] * 275)
    assert I.paired_statistics(d, seed=0, resamples=0)["sign_p"] == pytest.approx(0.046, abs=5e-4)


def test_paired_statistics_degenerate_inputs_give_nan_not_errors():
    empty = I.paired_statistics([], seed=0)
    assert empty["n"] == 0 and math.isnan(empty["mean"]) and math.isnan(empty["wilcoxon_p"])
    one = I.paired_statistics([2.0], seed=0)
    assert one["mean"] == 2.0 and math.isnan(one["t_p"])
    same = I.paired_statistics([1.0, 1.0, 1.0], seed=0, resamples=500)
    assert same["ci_low"] == same["ci_high"] == 1.0 and math.isnan(same["t_p"])


def test_verdict_is_computed_from_the_numbers():
    kw = {"primary": "freeze_self", "reference": "freeze_task", "alpha": 0.05}
    few = I.verdict(I.paired_statistics([5.0, 3.0, 1.0], seed=0), ties=1, **kw)
    assert "too few pairs" in few and "3 non-tied" in few and f"at least {I.min_pairs(0.05)}" in few
    assert I.min_pairs(0.05) == 5 and 0.5**5 < 0.05 < 0.5**4
    strong = np.array([9, 8, 7, 6, 5, 4, 3, 2, 1, -1, 10, 11.0])
    v = I.verdict(I.paired_statistics(strong, seed=0, resamples=1000), ties=0, **kw)
    assert "in 11 of 12 pairs" in v and "adapted faster" in v
    null = np.array([-3, -2, -1, 1, 2, 3, -4, 4, -5, 5.0])
    v = I.verdict(I.paired_statistics(null, seed=0, resamples=1000), ties=2, **kw)
    assert "in 5 of 10 pairs, 2 tie(s) left out" in v and "no significant difference" in v
    v = I.verdict(I.paired_statistics(-strong, seed=0, resamples=1000), ties=0, **kw)
    assert "in 1 of 12 pairs" in v and "the reverse: freeze_task adapted faster than freeze_self" in v


# ---------------------------------------------------------------- synthetic transfer runs

SPEC = NetworkSpec(obs_dim=4, act_dim=2, depth=2, width=8)
ROBOT = {"name": "quadruped", "obs_dim": 4, "action_dim": 2, "joint_names": ["j0", "j1"]}
BEHAVIORS = ("walk", "wiggle", "bob")
RANDOM_RETURN = -10.0
BUDGET = 5000


def _actor() -> dict:
    return PolicyNet(SPEC).state_dict()


def source_final_return(index: int) -> float:
    return 100.0 + 10.0 * index


def write_source_run(path: Path, cycles: int = 2) -> Path:
    """A finished training run: walk, wiggle, bob per cycle, each phase with a final and a random return."""
    curriculum = {"name": "walk_wiggle_bob", "behaviors": list(BEHAVIORS), "cycles": cycles, "control": False}
    manifest = rundir.new_manifest(
        seed=0, robot=ROBOT, network=SPEC, curriculum=curriculum,
        extra={"random_returns": dict.fromkeys(BEHAVIORS, RANDOM_RETURN)},
    )  # fmt: skip
    for index in range(cycles * len(BEHAVIORS)):
        cycle, behavior = divmod(index, len(BEHAVIORS))[0], BEHAVIORS[index % len(BEHAVIORS)]
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, cycle, behavior, 0)}"
        meta = {"phase": index, "cycle": cycle, "behavior": behavior, "attempt": 0, "seed": index,
                "status": rundir.SUCCESS, "env_steps": 1000, "final_return": source_final_return(index),
                "random_return": RANDOM_RETURN, "return_history": [[0, RANDOM_RETURN], [1000, 100.0]]}  # fmt: skip
        rundir.write_checkpoint(path, rel, actor=_actor(), critic=None, meta=meta, reference=None)
        manifest["phases"].append({"index": index, "cycle": cycle, "behavior": behavior, "status": rundir.SUCCESS,
                                   "checkpoint": rel, "attempts": [{"attempt": 0, "status": rundir.SUCCESS,
                                                                    "checkpoint": rel}]})  # fmt: skip
    manifest["next_phase"] = len(manifest["phases"])
    manifest["status"] = "finished"
    rundir.write_manifest(path, manifest)
    return path


def learning_curve(shift: float, final: float, rng: np.random.Generator, budget: int = BUDGET) -> list:
    """[[env_steps, return], ...]: a logistic rise from the random return to `final`, `shift` steps earlier."""
    steps = np.linspace(0, budget, 41)
    r = RANDOM_RETURN + (final - RANDOM_RETURN) / (
        1 + np.exp(-(steps - 0.45 * budget + shift) / (0.08 * budget))
    )
    return [[int(s), float(v)] for s, v in zip(steps, r + rng.normal(0, 1.5, steps.size), strict=True)]


def write_transfer_run(
    path: Path,
    *,
    source: Path,
    intervention: str,
    family: str,
    seed: int,
    transfers: list[dict],
    budget=BUDGET,
) -> Path:
    """A transfer run: one phase per (source checkpoint, target), as the interface in docs/interventions.md."""
    targets = list(dict.fromkeys(t["target"] for t in transfers))
    curriculum = {"name": "transfer", "behaviors": targets, "cycles": 1, "control": len(targets) == 1}
    block = {"intervention": intervention, "family": family, "seed": seed, "source_run": str(source),
             "budget_env_steps": budget}  # fmt: skip
    manifest = rundir.new_manifest(seed=seed, robot=ROBOT, network=SPEC, curriculum=curriculum,
                                   extra={"transfer": block})  # fmt: skip
    for index, t in enumerate(transfers):
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, 0, t['target'], 0)}"
        meta = {"phase": index, "cycle": 0, "behavior": t["target"], "attempt": 0, "status": rundir.SUCCESS,
                "seed": 1000 * seed + 10 * t["source_index"] + BEHAVIORS.index(t["target"]),
                "env_steps": budget, "final_return": t["history"][-1][1], "return_history": t["history"],
                "source_checkpoint": t["source_checkpoint"], "source_cycle": t["source_cycle"],
                "source_behavior": t["source_behavior"], "target": t["target"],
                "intervention": intervention}  # fmt: skip
        rundir.write_checkpoint(path, rel, actor=_actor(), critic=None, meta=meta, reference=None)
        atomic_write_json(
            path / rel / "intervention.json",
            {"source_checkpoint": t["source_checkpoint"], "tau": 0.7, "num_states": 500, "states_seed": 0,
             "pick_seed": seed, "layers": [0, 1], "count_rule": family,
             "pools": {"hidden_0": {"self": 3, "task": 5, "alive": 8}}, "selected": {"hidden_0": [0, 1]}},
        )  # fmt: skip
        manifest["phases"].append({"index": index, "cycle": 0, "behavior": t["target"], "status": rundir.SUCCESS,
                                   "checkpoint": rel, "attempts": [{"attempt": 0, "status": rundir.SUCCESS,
                                                                    "checkpoint": rel}]})  # fmt: skip
    manifest["next_phase"] = len(transfers)
    manifest["status"] = "finished"
    rundir.write_manifest(path, manifest)
    return path


# primary conditions learn `SHIFT` steps sooner (a planted effect, so the tests can check its sign)
SHIFT = {"freeze_self": 0.06 * BUDGET, "freeze_task": 0.0, "lesion_task": 0.05 * BUDGET, "lesion_self": 0.0,
         "none": 0.08 * BUDGET}  # fmt: skip


def write_transfer_sweep(root: Path, seeds=(0, 1)) -> tuple[Path, Path]:
    """A source run and freeze (3 checkpoints x 2 other targets x seeds) and lesion (x 3 targets, seed 0) sets;
    seed 1 of freeze_self has one extra transfer with no freeze_task partner."""
    source = write_source_run(root / "source")
    ckpts = rundir.checkpoints(source)[3:]  # cycle 1: walk, wiggle, bob
    sweep = root / "transfers" / "source"
    for family, conds, seed_list, same in (
        ("freeze", ("freeze_self", "freeze_task"), seeds, False),
        ("lesion", ("lesion_self", "lesion_task", "none"), (0,), True),
    ):
        for seed in seed_list:
            for cond in conds:
                rng = np.random.default_rng([seed, conds.index(cond), len(family)])
                ts = []
                for c in ckpts:
                    for target in BEHAVIORS:
                        if target == c.behavior and not same:
                            continue
                        ts.append({"source_checkpoint": str(c.path.relative_to(source)), "source_cycle": c.cycle,
                                   "source_behavior": c.behavior, "source_index": c.index, "target": target,
                                   "history": learning_curve(SHIFT[cond], 120.0, rng)})  # fmt: skip
                if cond == "freeze_self" and seed == 1:
                    extra = dict(ts[0], source_cycle=0, source_checkpoint=str(rundir.checkpoints(source)[0].path
                                                                               .relative_to(source)))  # fmt: skip
                    ts.append(extra)
                write_transfer_run(sweep / cond / f"seed_{seed}", source=source, intervention=cond, family=family,
                                   seed=seed, transfers=ts)  # fmt: skip
    return source, sweep


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> tuple[Path, Path]:
    return write_transfer_sweep(tmp_path_factory.mktemp("transfers"))


def test_synthetic_transfer_runs_are_read_by_rundir(sweep):
    _, root = sweep
    runs = sorted(p.parent for p in root.rglob(rundir.MANIFEST))
    assert len(runs) == 2 * 2 + 3
    for run in runs:
        manifest = rundir.read_manifest(run)  # the schema check every app relies on
        assert manifest["schema_version"] == rundir.SCHEMA_VERSION
        assert T.transfer_block(run)["budget_env_steps"] == BUDGET


def test_pairing_reports_every_transfer_without_a_partner(sweep):
    _, root = sweep
    transfers = [
        t for p in sorted(q.parent for q in root.rglob(rundir.MANIFEST)) for t in T.load_transfers(p)
    ]
    pairs, unpaired = T.pair_up(transfers)
    by_cmp = {}
    for name, a, b in pairs:
        assert a.key == b.key and a.env_seed == b.env_seed and a.intervention != b.intervention
        by_cmp[name] = by_cmp.get(name, 0) + 1
    assert by_cmp == {"freeze_self_vs_freeze_task": 3 * 2 * 2, "lesion_task_vs_lesion_self": 9,
                      "none_vs_lesion_self": 9, "none_vs_lesion_task": 9}  # fmt: skip
    assert len(unpaired) == 1
    row = unpaired[0]
    assert row["intervention"] == "freeze_self" and row["seed"] == 1 and row["source_cycle"] == 0
    assert "no freeze_task transfer" in row["reason"]
    # the same transfer twice in one condition: the second is reported, not paired twice
    dup_pairs, dup_unpaired = T.pair_up(transfers + [transfers[0]])
    assert len(dup_pairs) == len(pairs) and any("duplicate" in r["reason"] for r in dup_unpaired)


def test_budget_mismatch_is_unpaired(tmp_path):
    source = write_source_run(tmp_path / "source")
    c = rundir.checkpoints(source)[3]
    t = {"source_checkpoint": str(c.path.relative_to(source)), "source_cycle": 1, "source_behavior": "walk",
         "source_index": 3, "target": "bob", "history": learning_curve(0, 100, np.random.default_rng(0))}  # fmt: skip
    runs = [
        write_transfer_run(tmp_path / "a", source=source, intervention="freeze_self", family="freeze", seed=0,
                           transfers=[t]),
        write_transfer_run(tmp_path / "b", source=source, intervention="freeze_task", family="freeze", seed=0,
                           transfers=[t], budget=2 * BUDGET),
    ]  # fmt: skip
    pairs, unpaired = T.pair_up([x for r in runs for x in T.load_transfers(r)])
    assert not pairs and len(unpaired) == 2 and all("budgets differ" in r["reason"] for r in unpaired)


def test_reference_return_comes_from_the_source_run(sweep, tmp_path):
    source, root = sweep
    transfers = [
        t for p in sorted(q.parent for q in root.rglob(rundir.MANIFEST)) for t in T.load_transfers(p)
    ]
    pairs, _ = T.pair_up(transfers)
    rows = T.pair_rows(pairs, AnalysisConfig(), T.SourceReference(tmp_path))
    for (_, a, _), r in zip(pairs, rows, strict=True):
        assert r["reference_from"] == "source_run" and r["baseline_return"] == RANDOM_RETURN
        # the source run's last phase on the target behaviour at or before the source checkpoint (cycle 1)
        src_index = int(Path(a.source_checkpoint).name[1:4])
        candidates = [i for i in range(6) if BEHAVIORS[i % 3] == a.target and i <= src_index]
        assert r["reference_return"] == source_final_return(candidates[-1])
        assert r["level"] == pytest.approx(RANDOM_RETURN + 0.8 * (r["reference_return"] - RANDOM_RETURN))
    # a source run that is gone: the pair's own range
    gone = [(n, a, b) for n, a, b in pairs[:1]]
    gone[0][1].source_run = gone[0][2].source_run = str(tmp_path / "nowhere")
    assert (
        T.pair_rows(gone, AnalysisConfig(), T.SourceReference(tmp_path))[0]["reference_from"] == "pair_range"
    )


def test_a_mix_of_transfer_and_training_runs_is_refused(sweep):
    source, root = sweep
    with pytest.raises(AnalysisError, match="mixes transfer runs"):
        T.split_transfer_runs([source, next(q.parent for q in root.rglob(rundir.MANIFEST))])
    assert T.split_transfer_runs([source]) is False


def test_analysis_app_on_a_transfer_sweep(sweep, tmp_path):
    _, root = sweep
    out = tmp_path / "out"
    proc = run_app(
        "analysis/run.py", f"runs=[{root}]", "logger=wandb", "logger.mode=offline", f"hydra.run.dir={out}", "transfer.resamples=2000",
        cwd=tmp_path,
    )  # fmt: skip
    text = proc.stdout + proc.stderr
    assert "freeze_self beat freeze_task in" in text and "report.html" in text
    report = (out / "report.html").read_text()
    assert "Interventions: paired transfer statistics" in report and "Unpaired transfers" in report
    results = json.loads((out / T.RESULTS_FILE).read_text())
    freeze = results["comparisons"]["freeze_self_vs_freeze_task"]
    assert freeze["pairs"] == 12 and len(results["unpaired"]) == 1
    for metric in T.METRICS:
        pooled = freeze["metrics"][metric]["pooled"]
        for key in (
            "mean",
            "sd",
            "ci_low",
            "ci_high",
            "wilcoxon_p",
            "sign_p",
            "t_p",
            "bootstrap_share_positive",
        ):
            assert math.isfinite(pooled[key]), (metric, key)
        assert 0 <= pooled["wilcoxon_p"] <= 1
        assert len(freeze["metrics"][metric]) == 1 + 6  # pooled and the six cross-behaviour transitions
    # the planted effect (self-freeze learns sooner) comes out positive in the crossing-free metrics
    assert freeze["metrics"]["steps_advantage"]["pooled"]["mean"] > 0
    assert freeze["metrics"]["area_between"]["pooled"]["mean"] > 0
    assert all(
        any(v.startswith(c) for v in results["verdicts"]) for c in ("freeze_self", "lesion_task", "none")
    )
    with (out / T.PAIRS_FILE).open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 + 3 * 9
    hadv = [float(r["horizontal_advantage"]) for r in rows if r["tie"] == "False"]
    assert hadv and all(-80.0 <= v <= 80.0 for v in hadv)  # window 0.2-1.0 of the budget: at most ±80
    assert (out / T.UNPAIRED_FILE).read_text().count("\n") == 2
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert pngs == sorted(
        ["transfer_curves_freeze.png", "transfer_curves_lesion.png", "advantage_freeze_self_vs_freeze_task.png",
         "advantage_lesion_task_vs_lesion_self.png", "advantage_none_vs_lesion_self.png",
         "advantage_none_vs_lesion_task.png"]
    )  # fmt: skip
    assert all((out / "figures" / p).stat().st_size > 5000 for p in pngs)
    # the dashboard: every pooled statistic in the offline W&B run's summary, every figure in its history
    (wandb_file,) = out.glob("wandb/offline-run-*/run-*.wandb")
    summary, logged = {}, set()
    for rec in wandb_records(wandb_file):
        kind = rec.WhichOneof("record_type")
        if kind == "summary":
            summary.update(
                {"/".join(i.nested_key) or i.key: json.loads(i.value_json) for i in rec.summary.update}
            )
        elif kind == "history":
            logged |= {i.key or "/".join(i.nested_key) for i in rec.history.item}
    pooled = freeze["metrics"]["area_between"]["pooled"]
    prefix = "interventions/freeze_self_vs_freeze_task/area_between/pooled"
    assert summary[f"{prefix}/mean"] == pytest.approx(pooled["mean"])
    assert summary[f"{prefix}/wilcoxon_p"] == pytest.approx(pooled["wilcoxon_p"])
    images = {
        "/".join(k.split("/")[:2]) for k in logged if k.startswith("figures/")
    }  # figures/<name>/width, ...
    assert {f"figures/{Path(p).stem}" for p in pngs} <= images


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("window", [0.5, 0.2], "transfer.window=[0.5, 0.2] must be"),
        ("tie", -1.0, "transfer.tie=-1.0 must be"),
        ("fraction", 0.0, "transfer.fraction=0.0 must lie in (0, 1]"),
        ("alpha", 0.7, "transfer.alpha=0.7 must lie in (0, 0.5)"),
    ],
)
def test_transfer_settings_are_checked_naming_the_key(key, value, message):
    from selfexp.analysis.config import TransferConfig, validate

    with pytest.raises(AnalysisError, match=re.escape(message)):
        validate(AnalysisConfig(transfer=TransferConfig(**{key: value})))
