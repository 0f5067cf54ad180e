"""The Sawyer arm (robot=sawyer): Meta-World v3 tasks behind selfexp's EnvBase interface."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torch import nn
from torchrl.envs.utils import check_env_specs

from selfexp import rundir
from selfexp.config.behavior import METAWORLD_TASKS
from selfexp.envs import make_env
from selfexp.envs.metaworld import MetaWorldEnv, task_benchmark, task_world
from selfexp.io import save_tensors
from selfexp.policy import NetworkSpec, PolicyNet, QNet
from selfexp.robots import SAWYER_ARM_JOINTS
from selfexp.seeds import world_seed
from tests.conftest import run_app


@pytest.mark.parametrize("behavior", list(METAWORLD_TASKS))
def test_every_task_builds_steps_and_passes_spec_check(behavior):
    env = make_env("sawyer", behavior, num_envs=2, seed=0, max_episode_steps=5)
    check_env_specs(env)
    td = env.rollout(12, break_when_any_done=False)
    assert td["next", "observation"].shape == (2, 12, 39)
    assert td["next", "observation"].dtype == torch.float32
    assert td["joint_pos"].shape == (2, 12, len(SAWYER_ARM_JOINTS))
    rewards = td["next", "reward"]
    assert torch.isfinite(rewards).all() and (rewards >= 0).all() and (rewards <= 10).all()
    # 5-step episodes: truncated (never terminated) on every 5th step, then reset
    truncated = td["next", "truncated"].squeeze(-1)[0]
    assert truncated.nonzero().flatten().tolist() == [4, 9]
    assert not td["next", "terminated"].any()
    assert td["next", "success"].dtype == torch.bool
    env.close()


def test_rewards_observations_and_success_are_meta_worlds_own():
    """World 0 of our env and a Meta-World env built and seeded by hand agree on every step, reset included."""
    task = METAWORLD_TASKS["window_close"]
    ours = MetaWorldEnv(task, num_envs=2, seed=7, max_episode_steps=10)
    ref = task_world(task_benchmark(task, 0), task, world_seed(7, 0))
    rng = np.random.default_rng(0)
    td = ours.reset()
    obs, _ = ref.reset()
    for t in range(25):
        np.testing.assert_allclose(td["observation"][0].numpy(), obs.astype(np.float32), rtol=0, atol=0)
        a = rng.uniform(-1, 1, size=(2, 4)).astype(np.float32)
        td["action"] = torch.from_numpy(a)
        td, nxt = ours.step_and_maybe_reset(td)
        obs, r, _, _, info = ref.step(a[0])
        assert float(td["next", "reward"][0]) == pytest.approx(r, rel=1e-6)
        assert bool(td["next", "success"][0]) == bool(info["success"])
        np.testing.assert_allclose(td["next", "joint_pos"][0].numpy(), ref.data.qpos[:7], atol=1e-6)
        if (t + 1) % 10 == 0:
            obs, _ = ref.reset()
        td = nxt
    ours.close()


def test_seeded_resets_reproduce_and_place_objects_anew():
    env = make_env("sawyer", "faucet_close", num_envs=3, seed=3)

    def placements():
        env.set_seed(11)
        first = env.reset()["observation"][:, 4:7].clone()  # the faucet's position
        second = env.reset()["observation"][:, 4:7].clone()
        return first, second

    a1, a2 = placements()
    b1, b2 = placements()
    assert torch.equal(a1, b1) and torch.equal(a2, b2)  # the same seed, the same placements
    assert not torch.equal(a1, a2)  # a new placement at every reset (Continual World's random_init_all)
    assert len({tuple(x.tolist()) for x in a1}) == 3  # and each world its own
    env.set_seed(12)
    assert not torch.equal(env.reset()["observation"][:, 4:7], a1)
    env.close()


def test_the_global_numpy_generator_is_left_alone():
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    env = make_env("sawyer", "hammer", num_envs=2, seed=0)
    env.rollout(3)
    env.reset()
    assert np.array_equal(np.random.get_state()[1], before)
    env.close()


def test_behaviours_and_robots_must_match_and_bad_options_are_refused():
    with pytest.raises(ValueError, match="not for robot 'sawyer'"):
        make_env("sawyer", "walk")
    with pytest.raises(ValueError, match="not for robot 'quadruped'"):
        make_env("quadruped", "hammer")
    with pytest.raises(ValueError, match="terminate_on_fall=True"):
        make_env("sawyer", "hammer", terminate_on_fall=True)
    with pytest.raises(ValueError, match="max_episode_steps=501"):
        make_env("sawyer", "hammer", max_episode_steps=501)


# ------------------------------------------------------------------------------------------ the network
def _cw_spec() -> NetworkSpec:
    from omegaconf import OmegaConf

    net = OmegaConf.load("conf/network/continual_world.yaml")
    keys = {k: v for k, v in net.items() if k not in ("defaults", "critic_like_actor")}
    return NetworkSpec(obs_dim=39, act_dim=4, **keys)


def test_continual_world_network_layers_and_activations():
    spec = _cw_spec()
    net = PolicyNet(spec)
    layers = net.hidden_layers()
    assert [lay.linear.out_features for lay in layers] == [256] * 4
    assert layers[0].linear.in_features == 39
    assert layers[0].norm.eps == 1e-3 and isinstance(layers[0].act, nn.Tanh)
    for lay in layers[1:]:
        assert lay.norm is None and lay.act.negative_slope == 0.2
    assert net.head_mu.out_features == 4 and net.head_log_std.out_features == 4
    assert all(
        float(m.bias.detach().abs().max()) == 0 for m in net.modules() if isinstance(m, nn.Linear)
    )  # Keras' init
    obs = torch.randn(32, 39)
    acts = net.hidden_activations(obs)
    assert list(acts) == ["hidden_0", "hidden_1", "hidden_2", "hidden_3"]
    # by hand: LayerNorm (eps 1e-3) -> tanh, then leaky ReLU of slope 0.2
    z = obs @ layers[0].linear.weight.T + layers[0].linear.bias
    z = (z - z.mean(-1, keepdim=True)) / torch.sqrt(z.var(-1, unbiased=False, keepdim=True) + 1e-3)
    h0 = torch.tanh(z * layers[0].norm.weight + layers[0].norm.bias)
    torch.testing.assert_close(acts["hidden_0"], h0)
    z1 = acts["hidden_0"] @ layers[1].linear.weight.T + layers[1].linear.bias
    torch.testing.assert_close(acts["hidden_1"], torch.where(z1 > 0, z1, 0.2 * z1))
    assert (acts["hidden_1"] < 0).any()  # the slope is there, not a ReLU


def test_log_std_is_clipped_to_minus_20_and_2():
    net = PolicyNet(_cw_spec())
    obs = torch.randn(5, 39)
    with torch.no_grad():
        net.head_log_std.bias.fill_(50.0)
        assert torch.allclose(net(obs)[1], torch.full((5, 4), float(np.exp(2.0))))
        net.head_log_std.bias.fill_(-50.0)
        assert torch.allclose(net(obs)[1], torch.full((5, 4), float(np.exp(-20.0))))


def test_weights_saved_and_reloaded_give_the_same_actions(tmp_path):
    spec = _cw_spec()
    torch.manual_seed(0)
    net = PolicyNet(spec)
    with torch.no_grad():  # weights unlike a fresh net's, so a silently skipped load would show
        for p in net.parameters():
            p.add_(0.1 * torch.randn_like(p))
    run = tmp_path / "run"
    ckpt = run / "phases" / "p000"
    ckpt.mkdir(parents=True)
    save_tensors(ckpt / rundir.ACTOR_FILE, net.state_dict())
    manifest = {"network": json.loads(json.dumps(spec.to_dict()))}
    again = rundir.load_actor(ckpt, manifest)
    obs = torch.randn(64, 39)
    assert torch.equal(again.act_deterministic(obs), net.act_deterministic(obs))
    assert not torch.equal(PolicyNet(spec).act_deterministic(obs), net.act_deterministic(obs))


def test_the_legged_networks_are_unchanged():
    """Old manifests (no new keys) rebuild the same parameter names and the softplus head."""
    old = {"obs_dim": 36, "act_dim": 8, "depth": 2, "width": 150, "activation": "relu"}
    net = PolicyNet(NetworkSpec.from_dict(old))
    assert list(net.state_dict()) == [
        "hidden_0.linear.weight", "hidden_0.linear.bias", "hidden_1.linear.weight", "hidden_1.linear.bias",
        "head.weight", "head.bias",
    ]  # fmt: skip
    assert NetworkSpec.from_dict({**old, "activation": "leaky_relu"}).leaky_relu_slope == 0.01


def test_continual_world_critics_share_the_actor_trunk():
    from selfexp.training.sac import make_qvalue
    from tests.test_config import _compose

    cfg = _compose("network=continual_world").network
    q = make_qvalue(cfg, 39, 4, torch.device("cpu")).module
    assert isinstance(q, QNet) and q.hidden_0.linear.in_features == 43
    assert q.hidden_0.norm.eps == 1e-3 and q.hidden_1.act.negative_slope == 0.2
    assert q(torch.randn(3, 39), torch.randn(3, 4)).shape == (3, 1)


# ------------------------------------------------------------------------------------------ the apps
@pytest.mark.slow
def test_sawyer_trains_through_the_app_and_the_analysis_reads_its_four_layers(tmp_path):
    """A one-cycle cw_triA through `launch/train.py robot=sawyer` (success as the pass criterion), then
    `analysis/run.py runs=[that run]`, both as subprocesses."""
    run = tmp_path / "run"
    run_app("launch/train.py", "robot=sawyer", "profile=smoke", "logger=none", "profile.cycles=1",
            "plateau.max_steps=480", "plateau.pass_metric=success", "plateau.pass_success=0", f"hydra.run.dir={run}",
            cwd=tmp_path)  # fmt: skip
    m = rundir.read_manifest(run)
    assert m["status"] == "finished" and m["robot"]["name"] == "sawyer"
    assert [p["behavior"] for p in m["phases"]] == ["hammer", "faucet_close", "peg_unplug_side"]
    assert m["robot"]["obs_dim"] == 39 and m["robot"]["action_dim"] == 4
    assert m["robot"]["joint_names"] == list(SAWYER_ARM_JOINTS) and m["robot"]["control_dt"] == 0.0125
    assert m["network"]["hidden_layers"] == [f"hidden_{i}" for i in range(4)]
    assert m["network"]["head"] == "log_std"
    # a random policy's success beside its return, per task
    assert set(m["random_success"]) == {"hammer", "faucet_close", "peg_unplug_side"}
    assert all(0.0 <= v <= 1.0 for v in m["random_success"].values())
    for ck in rundir.checkpoints(run):
        assert ck.meta["pass_metric"] == "success" and 0.0 <= ck.meta["success_rate"] <= 1.0
        # the success curve forward transfer reads: (phase env steps, recent window's success) per log interval
        steps, rates = zip(*ck.meta["success_history"], strict=True)
        assert list(steps) == [160, 320, 480] and rates[-1] == ck.meta["success_rate"]
        ref = ck.reference()
        assert ref["observations"].shape == (40, 39) and ref["joint_pos"].shape == (40, 7)
        lo, hi = np.array(m["robot"]["joint_lower"]), np.array(m["robot"]["joint_upper"])
        assert np.all(ref["joint_pos"] >= lo - 0.05) and np.all(ref["joint_pos"] <= hi + 0.05)
        # the checkpoint's actor gives the recorded actions again (weights really loaded)
        net = rundir.load_actor(ck.path, m)
        np.testing.assert_allclose(
            net.act_deterministic(torch.from_numpy(ref["observations"])).numpy(), ref["actions"], atol=1e-6
        )
    # Continual World's metrics in the run: every task's success after every phase, forgetting per cycle
    cw = json.loads((run / "continual_world.json").read_text())
    assert [r["behavior"] for r in cw["success_after_phase"]] == ["hammer", "faucet_close", "peg_unplug_side"]
    assert all(0.0 <= r[t] <= 1.0 for r in cw["success_after_phase"] for t in cw["tasks"])
    (cycle,) = cw["cycles"]
    assert set(cycle["forgetting"]) == set(cw["tasks"]) and cycle["forgetting"]["peg_unplug_side"] == 0.0
    # one run has no single-task reference: forward transfer is not available, and says so
    assert not cw["forward_transfer"]["available"] and "no reference runs" in cw["forward_transfer"]["reason"]
    run_app("analysis/run.py", f"runs=[{run}]", "logger=none", cwd=tmp_path)
    (table,) = (tmp_path / "runs" / "analysis").glob("*/checkpoints.csv")
    rows = table.read_text().splitlines()
    assert {r.split(",")[8] for r in rows[1:]} == {"hidden_0", "hidden_1", "hidden_2", "hidden_3"}
    assert len(rows) - 1 == 3 * 4  # every checkpoint, every layer


@pytest.mark.slow
def test_a_phase_below_the_success_threshold_fails(tmp_path):
    run = tmp_path / "run"
    run_app("launch/train.py", "robot=sawyer", "curriculum=hammer_only", "curriculum.behaviors=[hammer]",
            "profile=smoke", "logger=none", "profile.cycles=1", "plateau.max_steps=480", "plateau.max_retries=0",
            "plateau.pass_metric=success", "plateau.pass_success=1", f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    (phase,) = rundir.read_manifest(run)["phases"]
    assert phase["outcome"] == "reverted"
    assert "below the pass threshold 1" in phase["attempts"][0]["reason"]


def test_success_as_pass_metric_is_refused_for_a_robot_without_success(tmp_path):
    proc = run_app("launch/train.py", "profile=smoke", "logger=none", "plateau.pass_metric=success",
                   f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode != 0
    assert (
        "plateau.pass_metric=success: robot 'quadruped' reports no task success" in proc.stderr + proc.stdout
    )
    assert not (tmp_path / "run" / "manifest.json").exists()


def test_forgetting_is_success_after_the_own_phase_minus_at_the_cycle_end(monkeypatch, tmp_path):
    """Continual World's F_i = p_i(end of task i) - p_i(end of the sequence), per cycle, on a scripted run."""
    from selfexp import continual_world as cw
    from selfexp.records import RunManifest

    table = {  # (checkpoint, task) -> success rate
        ("a", "hammer"): 0.8, ("a", "faucet_close"): 0.1,
        ("b", "hammer"): 0.3, ("b", "faucet_close"): 0.9,
    }  # fmt: skip

    def phase(index, cycle, behavior, checkpoint):
        status = "success" if checkpoint else "failed"
        return {"index": index, "cycle": cycle, "behavior": behavior, "status": status, "checkpoint": checkpoint,
                "attempts": [{"attempt": 0, "status": status, "checkpoint": checkpoint or "c"}]}  # fmt: skip

    phases = [
        phase(0, 0, "hammer", "a"),
        phase(1, 0, "faucet_close", "b"),
        # a reverted phase keeps the policy it started from
        phase(2, 1, "hammer", None),
    ]
    manifest = RunManifest.from_dict(
        {"schema_version": 2, "kind": "selfexp-run", "status": "running", "seed": 0, "next_phase": 3,
         "incoming": None, "phases": phases,
         "robot": {"name": "sawyer", "obs_dim": 39, "action_dim": 4, "joint_names": [], "max_episode_steps": 200},
         "network": {"obs_dim": 39, "act_dim": 4, "depth": 2, "width": 8, "activation": "relu"},
         "curriculum": {"name": "cw_pair", "behaviors": ["hammer", "faucet_close"], "cycles": 2}}
    )  # fmt: skip
    monkeypatch.setattr(cw.rundir, "read_run", lambda run: manifest)
    monkeypatch.setattr(cw.rundir, "load_actor", lambda path, m: path.name)
    monkeypatch.setattr(cw, "success_rate", lambda net, task, **kw: table[(net, task)])
    m = cw.continual_world_metrics(tmp_path)
    assert [r["hammer"] for r in m["success_after_phase"]] == [0.8, 0.3, 0.3]
    (cycle,) = m["cycles"]  # cycle 1 is unfinished
    assert cycle["forgetting"] == pytest.approx({"hammer": 0.5, "faucet_close": 0.0})
    assert cycle["average_success"] == pytest.approx(0.6)
    assert "average success 0.60, mean forgetting +0.25" in cw.metrics_table(m)


# ------------------------------------------------------------------------------------------ configs
def test_robot_sawyer_brings_the_continual_world_agent_task_set_and_profiles():
    from tests.test_config import _compose

    tc = _compose("robot=sawyer")
    assert tc.curriculum.behaviors == ["hammer", "faucet_close", "peg_unplug_side"]
    assert (
        tc.network.head == "log_std" and tc.network.leaky_relu_slope == 0.2 and tc.network.critic_like_actor
    )
    assert tc.profile.max_episode_steps == 200 and tc.plateau.pass_metric == "success"
    paper = _compose("robot=sawyer", "profile=paper")
    p = paper.profile
    assert (p.num_envs, p.batch_size, p.updates_per_step / p.num_envs) == (8, 256, 0.2)
    assert paper.plateau.max_steps == paper.plateau.min_steps == 1_000_000
    assert _compose("robot=sawyer", "curriculum=cw_quadA").curriculum.behaviors == [
        "faucet_close", "handle_press_side", "window_close", "peg_unplug_side",
    ]  # fmt: skip
    study = _compose("+experiment=sawyer_cw_study")
    assert study.robot.name == "sawyer" and study.study.tau == 0.9
    # the legged robots keep their own
    assert _compose().network.head == "softplus" and _compose().plateau.pass_metric == "return"
