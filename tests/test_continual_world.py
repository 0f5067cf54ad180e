"""Continual World's forward transfer (selfexp.continual_world): the AUC arithmetic on hand-computed curves, the
matching of a continual run's phases with single-task references, and the study analysis that reports it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from selfexp import continual_world as cw
from selfexp import rundir
from selfexp.io import atomic_write_json, read_json
from selfexp.policy import NetworkSpec

# a success step 0 -> 1 at the window's middle (a ramp symmetric about 50): AUC exactly 0.5
STEP = ([0, 49.5, 50.5, 100], [0, 0, 1, 1])
FLAT_QUARTER = ([0, 100], [0.25, 0.25])


# ------------------------------------------------------------------------------------------ the arithmetic
def test_a_step_at_half_the_window_against_a_quarter_is_a_third():
    assert cw.success_auc(*STEP, 0, 100) == pytest.approx(0.5)
    ft = cw.forward_transfer(STEP, FLAT_QUARTER)
    assert ft.auc == pytest.approx(0.5) and ft.reference_auc == pytest.approx(0.25)
    assert ft.value == pytest.approx((0.5 - 0.25) / 0.75) and ft.window == (0, 100) and ft.reason is None
    # no transfer against itself; a reference above the curve is a negative transfer
    assert cw.forward_transfer(STEP, STEP).value == pytest.approx(0.0)
    assert cw.forward_transfer(FLAT_QUARTER, STEP).value == pytest.approx((0.25 - 0.5) / 0.5)


def test_a_reference_that_always_succeeds_leaves_ft_undefined():
    ft = cw.forward_transfer(STEP, ([0, 100], [1, 1]))
    assert ft.value is None and ft.reference_auc == 1.0 and ft.auc == pytest.approx(0.5)
    assert "AUC is 1" in ft.reason and "undefined" in ft.reason


def test_curves_of_different_sampling_and_length_share_the_common_window():
    # p(t) = t / 100 sampled at 2 and at 11 points has the same area
    coarse, fine = ([0, 100], [0, 1]), (np.linspace(0, 100, 11), np.linspace(0, 1, 11))
    assert (
        cw.success_auc(*coarse, 0, 100) == pytest.approx(cw.success_auc(*fine, 0, 100)) == pytest.approx(0.5)
    )
    # the curve from 20 to 100, a flat 0.2 reference from 0 to 200: both over [20, 100]
    curve = (np.arange(20, 101, 20), np.arange(20, 101, 20) / 100)
    ft = cw.forward_transfer(curve, ([0, 70, 200], [0.2, 0.2, 0.2]))
    assert ft.window == (20, 100) and ft.auc == pytest.approx(0.6) and ft.reference_auc == pytest.approx(0.2)
    assert ft.value == pytest.approx((0.6 - 0.2) / 0.8)
    # a window end between two samples is interpolated: p = t/100 over [0, 50] of the 2-point curve
    assert cw.success_auc(*coarse, 0, 50) == pytest.approx(0.25)


def test_several_reference_seeds_average_their_aucs_which_is_the_auc_of_their_mean_curve():
    a, b = ([0, 50, 100], [0.0, 0.4, 0.4]), ([0, 30, 100], [0.2, 0.2, 0.6])
    ft = cw.forward_transfer(STEP, a, b)
    mean_auc = np.mean([cw.success_auc(*r, 0, 100) for r in (a, b)])
    grid = np.union1d(a[0], b[0])
    mean_curve = (grid, (np.interp(grid, *a) + np.interp(grid, *b)) / 2)
    assert ft.references == 2 and ft.reference_auc == pytest.approx(mean_auc)
    assert ft.reference_auc == pytest.approx(cw.success_auc(*mean_curve, 0, 100))


def test_no_reference_no_common_window_or_a_bad_curve_give_no_number():
    assert cw.forward_transfer(STEP).value is None
    assert "no reference run" in cw.forward_transfer(STEP).reason
    ft = cw.forward_transfer(([0, 10], [0, 1]), ([20, 30], [0, 1]))
    assert ft.value is None and "share no step window" in ft.reason
    with pytest.raises(ValueError, match="increase strictly"):
        cw.forward_transfer(([0, 10, 10], [0, 1, 1]), FLAT_QUARTER)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        cw.success_auc([0, 10], [0, 1.5], 0, 10)


# ------------------------------------------------------------------------------------------ run directories
def write_run(
    path: Path, behaviors: list[str], curves: list, *, cycles: int = 1, incoming: str | None = None
):
    """A run directory with only what forward transfer reads: the manifest and each phase's meta.json, whose
    success_history is the phase's curve (None: a run made before success_history was recorded)."""
    manifest = rundir.new_manifest(
        seed=0,
        robot={"name": "sawyer", "obs_dim": 39, "action_dim": 4, "joint_names": ["j"] * 4},
        network=NetworkSpec(obs_dim=39, act_dim=4, depth=1, width=4),
        curriculum={"name": path.parent.name, "behaviors": behaviors, "cycles": cycles},
    )
    for index, curve in enumerate(curves):
        cycle, behavior = index // len(behaviors), behaviors[index % len(behaviors)]
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, cycle, behavior, 0)}"
        meta = {"phase": index, "behavior": behavior, "incoming": incoming if index == 0 else "previous"}
        if curve is not None:
            meta["success_history"] = [[s, p] for s, p in zip(*curve, strict=True)]
        (path / rel).mkdir(parents=True)
        atomic_write_json(path / rel / rundir.META_FILE, meta)
        attempt = {"attempt": 0, "status": "success", "checkpoint": rel}
        manifest["phases"].append(
            {"index": index, "cycle": cycle, "behavior": behavior, "status": "success", "checkpoint": rel,
             "attempts": [attempt]}
        )  # fmt: skip
    rundir.write_manifest(path, manifest)
    return path


@pytest.fixture
def study(tmp_path):
    """cw-like continual run (hammer, faucet_close, push_wall) and controls: two hammer seeds, one faucet_close,
    none of push_wall, and a hammer control that started from another run's weights."""
    s = tmp_path / "studies" / "s"
    quarter_then_full = ([0, 50, 100], [0.25, 0.25, 1.0])  # AUC (12.5 + 31.25) / 100
    continual = write_run(s / "tri" / "seed_0", ["hammer", "faucet_close", "push_wall"],
                          [STEP, quarter_then_full, STEP, ([0, 100], [1, 1]), None, STEP], cycles=2)  # fmt: skip
    refs = {
        "hammer_only/seed_0": write_run(s / "hammer_only" / "seed_0", ["hammer"] * 3, [([0, 100], [0.2, 0.2])] * 3),
        "hammer_only/seed_1": write_run(s / "hammer_only" / "seed_1", ["hammer"] * 3, [([0, 100], [0.3, 0.3])] * 3),
        "faucet_close_only/seed_0": write_run(s / "faucet_close_only" / "seed_0", ["faucet_close"], [([0, 100], [1, 1])]),
        "hammer_only/seed_9": write_run(s / "hammer_only" / "seed_9", ["hammer"], [STEP], incoming="elsewhere/p000"),
        "tri/seed_0": continual,
    }  # fmt: skip
    return continual, refs


def test_a_continual_run_against_single_task_controls_matched_by_task(study):
    continual, refs = study
    ft = cw.forward_transfer_metrics(continual, refs)
    assert ft["available"] and ft["reference_runs"] == {
        "faucet_close": ["faucet_close_only/seed_0"],
        "hammer": ["hammer_only/seed_0", "hammer_only/seed_1"],
    }
    left_out = " ".join(ft["references_left_out"])
    assert "hammer_only/seed_9: its first phase started from elsewhere/p000, not from scratch" in left_out
    assert "tri/seed_0: not a single-task run" in left_out
    c0, c1 = ft["cycles"]
    # hammer: AUC 0.5 against the two seeds' mean AUC 0.25
    assert c0["tasks"]["hammer"]["value"] == pytest.approx(1 / 3) and c0["tasks"]["hammer"]["references"] == 2
    # faucet_close's reference succeeds all along: undefined, not a number
    assert (
        c0["tasks"]["faucet_close"]["value"] is None and "undefined" in c0["tasks"]["faucet_close"]["reason"]
    )
    assert c0["tasks"]["push_wall"]["value"] is None
    assert c0["tasks"]["push_wall"]["reason"] == "no reference run trained this task from scratch"
    assert c0["mean_forward_transfer"] == pytest.approx(1 / 3) and c0["mean_over"] == ["hammer"]
    # cycle 1: hammer always succeeds (FT 1), faucet_close's phase has no curve, push_wall has no reference
    assert c1["tasks"]["hammer"]["value"] == pytest.approx(1.0) and c1["tasks"]["hammer"]["phase"] == 3
    assert "no success_history" in c1["tasks"]["faucet_close"]["reason"]
    lines = cw.forward_transfer_lines(ft)
    assert lines[0] == "cycle 0: forward transfer +0.33 (hammer +0.33, faucet_close n/a, push_wall n/a)"


def test_without_reference_runs_forward_transfer_is_not_available_with_the_reason(study, monkeypatch):
    continual, refs = study
    for none in (None, [], {}):
        ft = cw.forward_transfer_metrics(continual, none)
        assert not ft["available"] and ft["reason"] == cw.NO_REFERENCE and "cycles" not in ft
    only_other = cw.forward_transfer_metrics(continual, [refs["hammer_only/seed_9"]])
    assert not only_other["available"] and "no task has a forward transfer" in only_other["reason"]
    # write_metrics (the end of an arm run) writes it beside the other metrics; the table says why it is missing
    stub = {"tasks": ["hammer"], "success_after_phase": [], "cycles": []}
    monkeypatch.setattr(cw, "continual_world_metrics", lambda run, **kw: dict(stub))
    m = cw.write_metrics(continual, seed=0)
    assert read_json(continual / cw.METRICS_FILE)["forward_transfer"]["reason"] == cw.NO_REFERENCE
    assert f"forward transfer: not available: {cw.NO_REFERENCE}" in cw.metrics_table(m)
    m = cw.write_metrics(continual, references=[refs["hammer_only/seed_0"]])
    assert m["forward_transfer"]["cycles"][0]["tasks"]["hammer"]["value"] == pytest.approx((0.5 - 0.2) / 0.8)


def test_the_study_analysis_reports_forward_transfer_against_its_controls(tmp_path):
    from selfexp.analysis import AnalysisConfig, run_analysis
    from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
    from selfexp.dashboard import LoggerConfig

    small = dict(robot="sawyer", width=24, self_sizes=(8, 4), dead_units=(0, 0), task_blocks=1, cycles=2,
                 states_per_checkpoint=60)  # fmt: skip
    root = tmp_path / "study"
    runs = {
        "cw/seed_0": (("hammer", "faucet_close"), STEP),
        "hammer_only/seed_0": (("hammer",), FLAT_QUARTER),
        "faucet_close_only/seed_0": (("faucet_close",), FLAT_QUARTER),
    }
    for name, (behaviors, curve) in runs.items():
        run = write_synthetic_run(root / name, SyntheticSpec(**small, behaviors=behaviors))
        for ck in rundir.checkpoints(run):
            atomic_write_json(ck.path / rundir.META_FILE, {**ck.meta, "success_history": np.transpose(curve)})
    cfg = AnalysisConfig(runs=[str(root)], num_states=100, min_source_cycle=0, bootstrap_resamples=0,
                         logger=LoggerConfig(backend="none"), progress=False)  # fmt: skip
    res = run_analysis(cfg, tmp_path / "out")
    ft = res.stats["forward_transfer"]["cw/seed_0"]
    assert ft["available"] and [c["mean_forward_transfer"] for c in ft["cycles"]] == pytest.approx(
        [1 / 3] * 2
    )
    assert "cw/seed_0: cycle 0: forward transfer +0.33 (hammer +0.33, faucet_close +0.33)" in res.summary
    assert (
        json.loads((tmp_path / "out" / "stats.json").read_text())["forward_transfer"]
        == res.stats["forward_transfer"]
    )
    assert "Continual World forward transfer" in (tmp_path / "out" / "report.html").read_text()
