"""Interventions in the training app: unit selection, freezing, lesioning and transfer runs (issue 18)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from selfexp import rundir
from selfexp.config import InterventionConfig, NetworkConfig, SACConfig
from selfexp.families import FAMILIES, INTERVENTIONS
from selfexp.io import load_tensors
from selfexp.subnet.activations import layer_activations, layer_state, load_policy
from selfexp.subnet.blocks import block_labels, block_sizes
from selfexp.subnet.selection import LayerPools, layer_pools, reference_states
from selfexp.training.intervention_hooks import HOOKS, FreezeUnits, InterventionError, lesion, select_units
from selfexp.training.plan import PhaseRun, PlannedPhase
from tests.conftest import run_app

# a transfer a few collector batches long: 160 random-action warm-up steps, then updates
TINY = ("profile=smoke", "logger=none", "profile.transfer_steps=320", "intervention.num_states=2000")


def _pools(n_self: int, n_task: int) -> dict[int, LayerPools]:
    units = np.arange(n_self + n_task) * 2  # original indices need not be contiguous (dead units in between)
    return {0: LayerPools(alive=units, self_units=units[:n_self], task_units=units[n_self:])}


@pytest.mark.parametrize(
    "name, max_units, n_self, n_task, expected",
    [("freeze_self", None, 30, 12, 12), ("freeze_task", None, 30, 12, 12), ("lesion_self", 40, 90, 60, 40),
     ("lesion_task", 40, 90, 25, 25)],
)  # fmt: skip
def test_selection_counts_pools_and_seeds(name, max_units, n_self, n_task, expected):
    cfg = InterventionConfig(name=name, max_units=max_units)
    pools = _pools(n_self, n_task)
    sel = select_units(pools, cfg, source_index=3, where="ckpt")
    picked = sel.selected[0]
    pool = pools[0].self_units if cfg.subnetwork == "self" else pools[0].task_units
    assert picked.size == expected and len(set(picked)) == expected and set(picked) <= set(pool)
    # recorded seed: the same config draws the same units, another pick seed or source checkpoint others
    assert np.array_equal(select_units(pools, cfg, 3, "ckpt").selected[0], picked)
    other = InterventionConfig(name=name, max_units=max_units, pick_seed=1)
    assert not np.array_equal(select_units(pools, other, 3, "ckpt").selected[0], picked)
    assert not np.array_equal(select_units(pools, cfg, 4, "ckpt").selected[0], picked)
    assert sel.record()["pools"] == {"hidden_0": {"self": n_self, "task": n_task, "alive": n_self + n_task}}


def test_lesion_units_are_the_first_of_the_frozen_units_when_the_pools_agree():
    pools = _pools(90, 60)
    frozen = select_units(pools, InterventionConfig(name="freeze_task"), 0, "c").selected[0]
    lesioned = select_units(pools, InterventionConfig(name="lesion_task", max_units=40), 0, "c").selected[0]
    assert frozen.size == 60 and np.array_equal(lesioned, frozen[:40])


@pytest.mark.parametrize("empty", ["self", "task"])
def test_an_empty_pool_is_refused_in_one_line(empty):
    pools = _pools(0, 5) if empty == "self" else _pools(5, 0)
    with pytest.raises(InterventionError) as err:
        select_units(pools, InterventionConfig(name="freeze_self", tau=0.9), 0, "run/phases/p000")
    msg = str(err.value)
    assert "\n" not in msg and f"layer hidden_0 has no {empty} units at intervention.tau=0.9" in msg


def test_pools_on_a_real_checkpoint_are_the_analysis_blocks(smoke_run):
    manifest = rundir.read_manifest(smoke_run)
    cfg = InterventionConfig(name="freeze_self", num_states=3000)
    states = reference_states(smoke_run, cfg.selection, manifest["robot"]["obs_dim"])
    ckpt = rundir.checkpoints(smoke_run)[-1]
    pools = layer_pools(ckpt, manifest, states, cfg.selection, [0, 1])
    acts = layer_activations(load_policy(ckpt, manifest), states, [0, 1])
    for i, p in pools.items():
        st = layer_state(acts[i], cfg.min_std, "x")
        assert np.array_equal(np.sort(np.concatenate([p.self_units, p.task_units])), st.alive)
        assert not set(p.self_units) & set(p.task_units)
        assert (
            p.self_units.size == block_sizes(block_labels(st.coact, cfg.tau))[0]
        )  # self = the largest block


def _agent(smoke_run):
    from selfexp.envs import make_env
    from selfexp.training.sac import make_agent, network_spec

    env = make_env("quadruped", "walk", num_envs=1)
    spec = network_spec(NetworkConfig(), env.robot.obs_dim, env.robot.action_dim)
    agent = make_agent(NetworkConfig(), SACConfig(), spec, env.action_spec, torch.device("cpu"))
    agent.load_actor_state(load_tensors(rundir.checkpoints(smoke_run)[-1].path / rundir.ACTOR_FILE))
    return agent, spec


def _batch(spec, n=64, seed=0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    obs = lambda: torch.randn(n, spec.obs_dim, generator=g)  # noqa: E731
    flag = torch.zeros(n, 1, dtype=torch.bool)
    nxt = {"observation": obs(), "reward": torch.randn(n, 1, generator=g), "done": flag, "terminated": flag,
           "truncated": flag}  # fmt: skip
    act = torch.rand(n, spec.act_dim, generator=g) * 2 - 1
    return TensorDict({"observation": obs(), "action": act, "next": TensorDict(nxt, [n])}, [n])


def test_frozen_rows_get_zero_gradient_and_never_move_while_the_rest_trains(smoke_run):
    agent, spec = _agent(smoke_run)
    selected = {0: np.array([0, 5, 17]), 1: np.array([3, 4, 140])}
    hooks = FreezeUnits(selected)
    before = {k: v.clone() for k, v in agent.policy.state_dict().items()}
    critic_before = agent.critic_state()
    run = PhaseRun(
        PlannedPhase(0, 0, 0, "walk", seeds=(0,)), attempt=0, base_step=0, max_steps=0, agent=agent
    )
    hooks.on_start(run)
    for step in range(5):
        agent.update(_batch(spec, seed=step))
        for i, units in selected.items():
            lin = agent.policy.hidden_layers()[i].linear
            assert (
                float(lin.weight.grad[units].abs().max()) == 0.0
                and float(lin.bias.grad[units].abs().max()) == 0.0
            )
        hooks.on_update(run)
    after = agent.policy.state_dict()
    for i, units in selected.items():
        w, b = f"hidden_{i}.linear.weight", f"hidden_{i}.linear.bias"
        assert torch.equal(after[w][units], before[w][units]) and torch.equal(
            after[b][units], before[b][units]
        )
        rest = np.setdiff1d(np.arange(after[w].shape[0]), units)
        assert not torch.equal(after[w][rest], before[w][rest])
    # outgoing columns of frozen units, the head and the critic train
    assert not torch.equal(
        after["hidden_1.linear.weight"][:, selected[0]], before["hidden_1.linear.weight"][:, selected[0]]
    )
    assert not torch.equal(after["head.weight"], before["head.weight"])
    assert any(not torch.equal(v, critic_before[k]) for k, v in agent.critic_state().items())


def test_lesion_redraws_rows_biases_and_columns_from_each_whole_matrix(smoke_run):
    net = rundir.load_actor(rundir.checkpoints(smoke_run)[-1].path)
    orig = {k: v.clone() for k, v in net.state_dict().items()}
    selected = {
        0: np.arange(0, 150, 2),
        1: np.arange(1, 150, 2),
    }  # 75 units per layer: enough draws for the moments
    lesion(net, selected, torch.Generator().manual_seed(0))
    new = net.state_dict()
    u0, u1 = (torch.as_tensor(selected[i]) for i in (0, 1))
    redrawn = {
        "hidden_0.linear.weight": new["hidden_0.linear.weight"][u0],
        "hidden_0.linear.bias": new["hidden_0.linear.bias"][u0],
        "hidden_1.linear.weight": new["hidden_1.linear.weight"][u1],  # H2 rows (written after H1's columns)
        "hidden_1.linear.bias": new["hidden_1.linear.bias"][u1],
        "head.weight": new["head.weight"][:, u1],
    }
    for name, values in redrawn.items():
        o = orig[name]
        se = float(o.std()) / values.numel() ** 0.5
        assert abs(float(values.mean()) - float(o.mean())) < 5 * se + 1e-6, name
        assert float(values.std()) == pytest.approx(
            float(o.std()), rel=0.1 if values.numel() > 500 else 0.4
        ), name
        assert not torch.equal(
            values, o[u0 if name.startswith("hidden_0") else u1] if "head" not in name else o[:, u1]
        )
    # H1's outgoing columns outside H2's redrawn rows, and everything not selected, as before
    keep_rows = torch.as_tensor(np.setdiff1d(np.arange(150), selected[1]))
    w1n, w1o = new["hidden_1.linear.weight"][keep_rows], orig["hidden_1.linear.weight"][keep_rows]
    assert not torch.equal(w1n[:, u0], w1o[:, u0])
    others = torch.as_tensor(np.setdiff1d(np.arange(150), selected[0]))
    assert torch.equal(w1n[:, others], w1o[:, others])
    assert torch.equal(new["hidden_0.linear.weight"][others], orig["hidden_0.linear.weight"][others])
    # the same generator seed, the same lesion
    again = rundir.load_actor(rundir.checkpoints(smoke_run)[-1].path)
    lesion(again, selected, torch.Generator().manual_seed(0))
    assert all(torch.equal(v, new[k]) for k, v in again.state_dict().items())


def _phases(run: Path) -> list[dict]:
    m = rundir.read_manifest(run)
    return [json.loads((run / p["checkpoint"] / rundir.META_FILE).read_text()) | {"dir": run / p["checkpoint"]}
            for p in m["phases"]]  # fmt: skip


@pytest.mark.slow
def test_transfer_sets_of_both_families_through_the_training_app(smoke_run, tmp_path):
    runs = tmp_path / "runs"
    ckpt = rundir.checkpoints(smoke_run)[
        -1
    ]  # one source checkpoint (cycle 1, bob): freeze targets walk, wiggle
    run_app("launch/train.py", "-m", "+experiment=freeze", f"source={ckpt.path}", "seed=0", f"runs_root={runs}", *TINY,
            cwd=tmp_path)  # fmt: skip
    sweep = runs / "transfers" / ckpt.run.name / ckpt.name
    sweep = next(p for p in (runs / "transfers").rglob("freeze_self") if p.is_dir()).parent
    jobs = {c: sweep / c / "seed_0" for c in ("freeze_self", "freeze_task")}
    seeds = {}
    for cond, run in jobs.items():
        m = rundir.read_manifest(run)
        assert m["schema_version"] == rundir.SCHEMA_VERSION and m["status"] == "finished"
        assert m["transfer"] | {"transfers": None} == {
            "intervention": cond, "family": "freeze", "seed": 0, "source_run": str(smoke_run),
            "budget_env_steps": 320, "transfers": None}  # fmt: skip
        phases = _phases(run)
        assert [p["target"] for p in phases] == ["walk", "wiggle"]
        for p in phases:
            assert (
                p["source_checkpoint"] == str(ckpt.path.relative_to(smoke_run))
                and p["source_behavior"] == "bob"
            )
            assert p["env_steps"] == 320 and p["return_history"] and p["intervention"] == cond
            seeds[cond, p["target"]] = p["seed"]
            record = json.loads((p["dir"] / "intervention.json").read_text())
            assert record["tau"] == 0.7 and record["num_states"] == 2000 and record["layers"] == [0, 1]
            source = load_tensors(ckpt.path / rundir.ACTOR_FILE)
            trained = load_tensors(p["dir"] / rundir.ACTOR_FILE)
            for i in (0, 1):
                pool = record["pools"][f"hidden_{i}"]
                units = record["selected"][f"hidden_{i}"]
                assert len(units) == min(pool["self"], pool["task"]) > 0
                w, b = f"hidden_{i}.linear.weight", f"hidden_{i}.linear.bias"
                assert torch.equal(trained[w][units], source[w][units]) and torch.equal(
                    trained[b][units], source[b][units]
                )
                rest = np.setdiff1d(np.arange(trained[w].shape[0]), units)
                assert not torch.equal(trained[w][rest], source[w][rest])
    # a matched pair shares its env seed; the condition never enters it
    assert seeds["freeze_self", "walk"] == seeds["freeze_task", "walk"] != seeds["freeze_self", "wiggle"]

    run_app("launch/train.py", "-m", "+experiment=lesion", f"source={smoke_run}", "seed=0", f"runs_root={runs}",
            "transfer.min_source_cycle=1", "transfer.targets=[walk]", *TINY, cwd=tmp_path)  # fmt: skip
    sweep = next(p for p in (runs / "transfers").rglob("lesion_self") if p.is_dir()).parent
    by_cond = {c: _phases(sweep / c / "seed_0") for c in ("lesion_self", "lesion_task", "none")}
    for cond, phases in by_cond.items():
        assert [(p["source_behavior"], p["target"]) for p in phases] == [("walk", "walk"), ("wiggle", "walk"),
                                                                         ("bob", "walk")]  # fmt: skip
        record = json.loads((phases[0]["dir"] / "intervention.json").read_text())
        if cond == "none":
            assert record["selected"] == {}
        else:
            pool = record["pools"]["hidden_0"]
            assert len(record["selected"]["hidden_0"]) == min(40, pool["self"], pool["task"])
    assert len({tuple(p["seed"] for p in phases) for phases in by_cond.values()}) == 1
    # the transfer run's own rerun resumes as any run: nothing left to do
    again = run_app("launch/train.py", "+experiment=lesion", f"source={smoke_run}", "seed=0", f"runs_root={runs}",
                    "intervention=none", "transfer.min_source_cycle=1", "transfer.targets=[walk]", *TINY,
                    cwd=tmp_path)  # fmt: skip
    assert "run already finished (3 phases)" in again.stdout + again.stderr


@pytest.mark.slow
def test_transfer_refusals_are_one_line_and_write_nothing(smoke_run, tmp_path):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(smoke_run, unfinished)
    m = json.loads((unfinished / "manifest.json").read_text())
    m["status"] = "running"
    (unfinished / "manifest.json").write_text(json.dumps(m))
    cases = [
        ([f"source={unfinished}"], "not a finished run (status 'running'"),
        ([f"source={smoke_run}", "intervention.tau=0.0001"], "has no task units at intervention.tau=0.0001"),
        ([f"source={smoke_run}", "transfer.targets=[hammer]"], "robot quadruped has no behaviour 'hammer'"),
        ([f"source={tmp_path}"], "not a run directory (no manifest.json) nor a checkpoint folder"),
        (
            [f"source={smoke_run}", "transfer.min_source_cycle=1", "transfer.max_source_cycle=0"],
            "transfer.max_source_cycle=0: must be >= transfer.min_source_cycle (1)",
        ),
    ]
    for args, message in cases:
        runs = tmp_path / "runs"
        proc = run_app("launch/train.py", "+experiment=freeze", *args, f"runs_root={runs}", *TINY, cwd=tmp_path,
                       check=False)  # fmt: skip
        out = (proc.stdout + proc.stderr).strip()
        assert proc.returncode != 0 and message in out, out
        assert "Traceback" not in out and len([line for line in out.splitlines() if "selfexp:" in line]) == 1
        assert not list(runs.rglob("manifest.json")) if runs.exists() else True


@pytest.mark.slow
def test_the_source_cycles_are_a_window(smoke_run):
    """Early-cycle sources beside late ones: transfer.min_source_cycle and max_source_cycle bound the cycles."""
    from selfexp.training.transfer_plan import _source

    cycles = {c.cycle for c in rundir.checkpoints(smoke_run)}
    assert cycles == {0, 1}
    for lo, hi, want in ((0, 0, {0}), (1, None, {1}), (0, None, {0, 1})):
        overrides = [f"source={smoke_run}", f"transfer.min_source_cycle={lo}"]
        if hi is not None:
            overrides.append(f"transfer.max_source_cycle={hi}")
        _, _, ckpts = _source(_compose("+experiment=freeze", *overrides))
        assert {c.cycle for c in ckpts} == want


def _compose(*overrides: str, hydra: bool = False):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs

    register_configs()
    with initialize_config_dir(str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=list(overrides), return_hydra_config=hydra)
    return cfg if hydra else OmegaConf.to_object(cfg)


@pytest.mark.parametrize("name", ["freeze_self", "freeze_task", "lesion_self", "lesion_task", "none"])
def test_every_intervention_composes_with_its_count_rule(name):
    tc = _compose(
        f"intervention={name}", "source=runs/x", "transfer.family=lesion" if name == "none" else "seed=0"
    )
    assert tc.intervention.name == name and tc.intervention.tau == 0.7
    assert tc.intervention.max_units == (40 if name.startswith("lesion") else None)


def test_every_family_has_its_hooks_and_every_intervention_its_preset():
    assert set(HOOKS) == set(FAMILIES)
    presets = {p.stem for p in (Path(__file__).resolve().parents[1] / "conf" / "intervention").glob("*.yaml")}
    assert presets == set(INTERVENTIONS)
    for family in FAMILIES.values():
        for primary, reference in family.comparisons:
            assert {primary, reference} <= set(family.conditions)


@pytest.mark.parametrize("preset", FAMILIES)
def test_transfer_presets_sweep_their_conditions_into_one_folder_per_source(preset):
    conditions = list(FAMILIES[preset].conditions)
    src = "runs/quadruped/walk_wiggle_bob/demo/seed_0"
    cfg = _compose(f"+experiment={preset}", f"source={src}", "hydra/launcher=local_cores", hydra=True)
    assert cfg.hydra.sweeper.params.intervention.split(",") == conditions
    assert cfg.hydra.sweep.dir == "runs/transfers/quadruped/walk_wiggle_bob/demo/seed_0"
    assert cfg.hydra.sweep.subdir == f"{conditions[0]}/seed_0" and cfg.hydra.launcher.n_jobs == -1
    assert _compose(f"+experiment={preset}", f"source={src}").transfer.family == preset


def test_an_intervention_without_a_source_is_refused_naming_the_key():
    with pytest.raises(Exception, match="intervention=freeze_self: an intervention needs a source"):
        _compose("intervention=freeze_self")
