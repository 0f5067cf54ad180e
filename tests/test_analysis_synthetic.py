"""The pipeline on synthetic network families: a planted self is recovered; no structure gives Δ near 0."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from selfexp import rundir
from selfexp.analysis.discovery import discover
from selfexp.analysis.summary import delta_statistics
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.subnet.blocks import self_mask
from selfexp.subnet.rows import checkpoint_rows, labels_for_tau, transition_rows
from selfexp.subnet.structure import compute_structure

SCOPES = ["hidden_0", "hidden_1", "all"]


def analyse(run, *, side="target", two_neighbour=False, tau=0.7, min_source_cycle=0):
    runs = discover([str(run)], run.parent)
    st = compute_structure(
        runs,
        layers=None,
        num_states=4000,
        seed=0,
        min_std=1e-5,
        two_neighbour=two_neighbour,
        require_behavior_change=True,
    )
    labels = labels_for_tau(st, tau)
    rows = transition_rows(st, labels, tau, side=side, min_source_cycle=min_source_cycle)
    stats = delta_statistics(rows, scopes=SCOPES, benchmark=15.0, confidence=0.99, resamples=0, seed=0)
    return st, labels, rows, stats


@pytest.fixture(scope="module")
def planted_run(tmp_path_factory):
    spec = SyntheticSpec(cycles=3, shuffle_units=True, states_per_checkpoint=300, failed_phases=(4,), seed=11)
    return write_synthetic_run(tmp_path_factory.mktemp("planted") / "run", spec)


@pytest.fixture(scope="module")
def planted(planted_run):
    return analyse(planted_run)


def test_failed_phases_are_left_out(planted):
    st, *_ = planted
    names = [rec.ckpt.name for rec in st.checkpoints]
    assert len(names) == 8 and not any(n.startswith("p004_") for n in names)
    # the gap makes p003 (walk) -> p005 (bob) one transition
    assert ("p003_c01_walk_a0", "p005_c01_bob_a0") in [
        (st.checkpoints[s].ckpt.name, st.checkpoints[t].ckpt.name) for s, t in st.transitions
    ]


def test_pipeline_recovers_the_planted_self_in_every_checkpoint_and_layer(planted):
    st, labels, _, _ = planted
    for c, rec in enumerate(st.checkpoints):
        truth = rec.ckpt.meta["synthetic"]
        for i in st.layers:
            lr = rec.layers[i]
            found = lr.alive[self_mask(labels[(c, i)])]
            assert sorted(found.tolist()) == truth[f"hidden_{i}"]["self_units"], (rec.ckpt.name, i)
            dead = set(range(lr.width)) - set(lr.alive.tolist())
            assert set(truth[f"hidden_{i}"]["dead_units"]) <= dead


def test_dead_units_are_counted_in_the_checkpoint_table(planted):
    st, labels, _, _ = planted
    rows = checkpoint_rows(st, labels, 0.7)
    for r in rows:
        assert r["alive"] + r["dead"] == r["units"] == 150
        assert r["self_size"] + r["task_size"] == r["alive"]
        assert 0.0 <= r["self_persistence"] <= 1.0 and 0.0 <= r["task_persistence"] <= 1.0
    # the ten planted dead units of layer 2 (and any task unit the ReLU switched off) are out of R
    assert min(r["dead"] for r in rows if r["layer"] == "hidden_1") >= 10
    assert all(r["dead"] == 0 for r in rows if r["layer"] == "hidden_0")


def test_planted_self_gives_a_large_positive_delta(planted):
    _, _, rows, stats = planted
    for scope in SCOPES:
        s = stats["conditions"]["continual"][scope]
        assert s["n"] == 7
        assert s["mean"] > 10.0 and s["frac_positive"] == 1.0
        assert s["z"] > 5.0 and s["log10_p"] < -5.0
        assert s["change_self_mean"] < s["change_task_mean"]
    # the across-layer Δ pools units, so it lies between the per-layer values' extremes of C
    r_all = [r for r in rows if r["layer"] == "all"]
    r_l = [r for r in rows if r["layer"] != "all"]
    assert len(r_all) * 2 == len(r_l)
    for r in r_all:
        per = [x for x in r_l if x["source"] == r["source"]]
        assert r["self_scored"] == sum(x["self_scored"] for x in per)
        expected = sum(x["change_self"] * x["self_scored"] for x in per) / r["self_scored"]
        assert r["change_self"] == pytest.approx(expected)


def test_source_defined_subnetworks_and_two_neighbour_matching_also_separate(planted_run):
    st, labels, rows, stats = analyse(planted_run, side="source", two_neighbour=True)
    assert stats["conditions"]["continual"]["all"]["mean"] > 10.0
    assert all(rec.layers[i].persistence is not None for rec in st.checkpoints for i in st.layers)


def test_min_source_cycle_filters_the_statistics(planted_run):
    _, _, rows, stats = analyse(planted_run, min_source_cycle=1)
    assert all(r["included"] == (r["source_cycle"] >= 1) for r in rows)
    assert stats["conditions"]["continual"]["all"]["n"] == sum(
        r["included"] for r in rows if r["layer"] == "all"
    )
    assert stats["conditions"]["continual"]["all"]["n"] < 7


def test_no_planted_structure_gives_delta_near_zero(tmp_path):
    spec = SyntheticSpec(cycles=6, structure="none", shuffle_units=True, states_per_checkpoint=300, seed=0)
    run = write_synthetic_run(tmp_path / "none", spec)
    _, _, _, stats = analyse(run)
    s = stats["conditions"]["continual"]["all"]
    assert s["n"] == 17
    assert abs(s["mean"]) < 4.0 and abs(s["z"]) < 3.0


def test_synthetic_run_is_a_valid_run_directory(planted_run):
    manifest = rundir.read_manifest(planted_run)
    assert manifest["curriculum"]["name"] == "walk_wiggle_bob"
    ckpts = rundir.checkpoints(planted_run)
    net = rundir.load_actor(ckpts[0].path, manifest)
    ref = ckpts[0].reference()
    assert ref["observations"].shape == (300, 36) and ref["observations"].dtype == np.float32
    np.testing.assert_allclose(
        net.act_deterministic(torch.from_numpy(ref["observations"])).numpy(), ref["actions"], atol=1e-6
    )
    assert (planted_run / ".hydra" / "config.yaml").is_file()
