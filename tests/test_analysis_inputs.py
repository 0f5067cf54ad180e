"""Which runs the analysis picks up, and the clear errors for inputs it cannot use."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from selfexp.analysis.config import AnalysisConfig, validate
from selfexp.analysis.discovery import ANALYSIS_MARKER, discover, find_run_dirs, newest_runs, resolve_runs
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run, write_synthetic_sweep
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.structure import compute_structure

SMALL = dict(
    width=30, self_sizes=(10, 5), dead_units=(0, 2), task_blocks=2, cycles=1, states_per_checkpoint=100
)


def small_run(path: Path, **kw) -> Path:
    return write_synthetic_run(path, SyntheticSpec(**{**SMALL, **kw}))


def _age(run: Path, seconds_ago: float) -> None:
    t = os.path.getmtime(run / "manifest.json") - seconds_ago
    os.utime(run / "manifest.json", (t, t))


def structure_of(run: Path, **kw):
    runs = discover([str(run)], run.parent)
    args = dict(
        layers=None, num_states=200, seed=0, min_std=1e-5, two_neighbour=False, require_behavior_change=True
    )
    return compute_structure(runs, **{**args, **kw})


def test_newest_sweep_wins_over_an_older_single_run_and_analysis_folders_are_skipped(tmp_path):
    root = tmp_path / "runs"
    old = small_run(root / "quadruped" / "walk_wiggle_bob" / "demo" / "seed_0")
    _age(old, 3600)
    sweep = write_synthetic_sweep(
        root / "multirun" / "quadruped-demo", [SyntheticSpec(**SMALL, seed=s) for s in (1, 2)]
    )
    # an analysis output folder, even one that (wrongly) holds a manifest, is never a candidate
    fake = small_run(root / "analysis" / "2030-01-01_00-00-00")
    marked = small_run(root / "elsewhere" / "out")
    (marked / ANALYSIS_MARKER).write_text("x")
    assert newest_runs(root) == sorted(sweep)
    assert fake not in find_run_dirs(root, root) and marked not in find_run_dirs(root, root)
    _age(sweep[0], 7200)
    _age(sweep[1], 7200)
    assert newest_runs(root) == [old]


def test_runs_entries_resolve_against_the_runs_root_and_expand_sweeps(tmp_path):
    root = tmp_path / "runs"
    sweep = write_synthetic_sweep(root / "sw", [SyntheticSpec(**SMALL, seed=s) for s in (1, 2)])
    assert resolve_runs(["sw"], root) == sorted(p.resolve() for p in sweep)
    assert resolve_runs([str(sweep[0])], root) == [sweep[0].resolve()]
    with pytest.raises(AnalysisError, match="no such run directory"):
        resolve_runs(["nope"], root)
    with pytest.raises(AnalysisError, match="does not exist"):
        resolve_runs([], tmp_path / "missing")


def test_runs_of_different_robots_are_refused(tmp_path):
    a = small_run(tmp_path / "a")
    b = small_run(tmp_path / "b", robot="hexapod")
    with pytest.raises(AnalysisError, match="different robots.*quadruped.*hexapod"):
        discover([str(a), str(b)], tmp_path)


def test_runs_of_different_layer_sizes_are_refused(tmp_path):
    a = small_run(tmp_path / "a")
    b = small_run(tmp_path / "b", width=40)
    with pytest.raises(AnalysisError, match=r"different hidden layer sizes.*\[30, 30\].*\[40, 40\]"):
        discover([str(a), str(b)], tmp_path)


def test_a_run_with_fewer_than_two_successful_checkpoints_is_refused(tmp_path):
    run = small_run(tmp_path / "short", behaviors=("walk", "wiggle"), failed_phases=(1,))
    with pytest.raises(AnalysisError, match="1 carried-on checkpoint.*at least two"):
        discover([str(run)], tmp_path)


def test_phases_accepted_below_their_threshold_are_analysed_as_the_weights_the_run_carried_on(tmp_path):
    """The arm's fixed-budget phases (plateau.on_fail=accept) end accepted_failed and hand their weights on, as in
    Continual World: the analysis and the monitor follow those networks too; reverted phases stay out."""
    from selfexp import rundir

    run = small_run(tmp_path / "arm", behaviors=("walk", "wiggle", "bob"), failed_phases=(2,))
    m = rundir.read_manifest(run)
    m["phases"][1].update(status=rundir.FAILED, outcome=rundir.ACCEPTED_FAILED)
    rundir.write_manifest(run, m)
    (info,) = discover([str(run)], tmp_path)
    assert [c.index for c in info.checkpoints] == [0, 1]
    assert [c.index for c in rundir.checkpoints(run, status=rundir.CARRIED)] == [0, 1]
    # transfers and hardware tapes still take passed phases only
    assert [c.index for c in rundir.checkpoints(run)] == [0]


def test_a_corrupt_actor_is_named_in_the_error(tmp_path):
    run = small_run(tmp_path / "run")
    (run / "phases" / "p001_c00_wiggle_a0" / "actor.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(AnalysisError, match="p001_c00_wiggle_a0: corrupt checkpoint"):
        structure_of(run)


def test_a_corrupt_reference_file_is_named_in_the_error(tmp_path):
    run = small_run(tmp_path / "run")
    (run / "phases" / "p002_c00_bob_a0" / "reference.npz").write_bytes(b"\x00" * 10)
    with pytest.raises(AnalysisError, match="p002_c00_bob_a0: corrupt checkpoint"):
        structure_of(run)


def test_a_layer_where_every_unit_is_dead_is_named(tmp_path):
    run = small_run(tmp_path / "run", self_sizes=(10, 0), dead_units=(0, 30))
    with pytest.raises(AnalysisError, match="layer hidden_1: every unit is dead"):
        structure_of(run)
    assert structure_of(run, layers=[0]).layer_names == ["hidden_0"]


def test_layers_beyond_the_network_are_refused(tmp_path):
    run = small_run(tmp_path / "run")
    with pytest.raises(AnalysisError, match="has 2 hidden layer"):
        structure_of(run, layers=[2])


@pytest.mark.parametrize("tau", [0.0, -0.1, 1.01, float("nan")])
def test_tau_outside_0_1_is_refused(tau):
    with pytest.raises(AnalysisError, match=r"outside \(0, 1\]"):
        validate(AnalysisConfig(tau=tau))
    with pytest.raises(AnalysisError, match=r"outside \(0, 1\]"):
        validate(AnalysisConfig(tau_sweep=[0.5, tau]))


def test_tau_of_one_and_variant_choices_are_accepted_and_typos_refused():
    validate(AnalysisConfig(tau=1.0))
    cfg = AnalysisConfig()
    cfg.variant.subnetwork_side = "middle"
    with pytest.raises(AnalysisError, match="subnetwork_side"):
        validate(cfg)


@pytest.mark.parametrize(
    ("variant", "side", "matching"),
    [("paper", "target", "one_sided"), ("authors_code", "source", "two_neighbour")],
)
def test_every_variant_composes_into_the_typed_config(variant, side, matching):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.analysis.config import register_configs

    register_configs()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("analysis", overrides=[f"variant={variant}", "logger=none"]))
        assert isinstance(cfg, AnalysisConfig)
        assert (cfg.variant.name, cfg.variant.subnetwork_side, cfg.variant.checkpoint_matching) == (
            variant,
            side,
            matching,
        )
        assert cfg.tau == 0.7 and cfg.logger.backend == "none"
        with pytest.raises(Exception, match="subnetwork_sid"):
            compose("analysis", overrides=["variant.subnetwork_sid=source"])
