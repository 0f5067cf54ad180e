"""The training app end to end: smoke run, reload and reproduce, resume, retries, sweeps and errors."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from selfexp import rundir
from selfexp.envs import deterministic_rollout, make_env
from selfexp.sweeps import expand_ranges
from selfexp.training.summary import summary_table
from tests.conftest import ROOT, app_env, default_sigint, run_app


def test_smoke_profile_end_to_end_and_checkpoints_reproduce_their_reference_states(smoke_run):
    m = rundir.read_manifest(smoke_run)
    assert m["status"] == "finished"
    assert [p["behavior"] for p in m["phases"]] == ["walk", "wiggle", "bob"] * 2
    assert [p["cycle"] for p in m["phases"]] == [0, 0, 0, 1, 1, 1]
    assert m["robot"]["name"] == "quadruped" and m["robot"]["obs_dim"] == 36
    assert m["network"]["hidden_layers"] == ["hidden_0", "hidden_1"]
    # the run's own copy of its config; Hydra writes no per-invocation copy into the run
    assert rundir.read_train_config(smoke_run)["profile"]["name"] == "smoke"
    assert rundir.train_config_path(smoke_run) == smoke_run / rundir.CONFIG_FILE
    assert not (smoke_run / ".hydra").exists()
    assert set(m["random_returns"]) == {"walk", "wiggle", "bob"}
    ckpts = rundir.checkpoints(smoke_run)
    assert len(ckpts) == 6
    for ck in ckpts:
        meta = ck.meta
        assert meta["behavior"] == ck.behavior and meta["status"] == "success"
        assert meta["env_steps"] > 0 and meta["updates"] > 0
        assert set(meta["return_windows"]) >= {"mu_prev", "mu_recent", "sigma", "plateaued"}
        net = rundir.load_actor(ck.path, m)
        ref = ck.reference()
        env = make_env(
            "quadruped", ck.behavior, num_envs=1, seed=0, max_episode_steps=m["robot"]["max_episode_steps"]
        )
        again = deterministic_rollout(env, net, len(ref["observations"]), int(ref["seed"]))
        np.testing.assert_allclose(again["observations"], ref["observations"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(again["joint_pos"], ref["joint_pos"], rtol=0, atol=1e-6)
        # joint angles are radians inside the robot's ranges, not normalised positions
        lo, hi = np.array(m["robot"]["joint_lower"]), np.array(m["robot"]["joint_upper"])
        assert np.all(ref["joint_pos"] >= lo - 0.05) and np.all(ref["joint_pos"] <= hi + 0.05)
    # phases carried the actor: every phase after the first started from the previous accepted checkpoint
    for prev, ck in zip(ckpts, ckpts[1:], strict=False):
        assert ck.meta["incoming"] == str(prev.path.relative_to(smoke_run))


def test_weights_differ_between_phases_and_reference_files_need_no_pickle(smoke_run):
    ckpts = rundir.checkpoints(smoke_run)
    w0 = rundir.load_actor(ckpts[0].path).hidden_0.linear.weight
    w1 = rundir.load_actor(ckpts[1].path).hidden_0.linear.weight
    assert not torch.equal(w0, w1)
    with np.load(ckpts[0].path / rundir.REFERENCE_FILE, allow_pickle=False) as z:
        assert z["observations"].dtype == np.float32 and z["observations"].shape[1] == 36


def test_checkpoints_and_manifest_are_as_readable_as_any_file_the_user_writes(smoke_run):
    # atomic writes go through temporary files and folders; their modes must follow the umask (a shared
    # cluster's group can read the runs), not tempfile's private 0600 / 0700
    umask = os.umask(0)
    os.umask(umask)
    written = [smoke_run / rundir.MANIFEST, *(smoke_run / rundir.PHASES_DIR).rglob("*")]
    assert any(p.is_dir() for p in written) and any(p.suffix == ".safetensors" for p in written)
    for p in written:
        want = (0o777 if p.is_dir() else 0o666) & ~umask
        assert stat.S_IMODE(p.stat().st_mode) == want, (
            f"{p.relative_to(smoke_run)}: mode {p.stat().st_mode:o}"
        )


def test_run_directory_log_records_what_the_console_showed(smoke_run):
    log = (smoke_run / "train.log").read_text()
    assert "selfexp: training quadruped through walk_wiggle_bob (6 phases, profile smoke, seed 0)" in log
    assert "selfexp: 1 thread for the learner" in log
    assert "selfexp: physics of 4 worlds on 1 thread" in log
    for index, (cycle, behavior) in enumerate([(0, "walk"), (0, "wiggle"), (0, "bob"), (1, "walk")]):
        assert f"selfexp: phase {index} (cycle {cycle}, {behavior}) " in log
    # the closing table, and where the run is
    assert summary_table(rundir.read_manifest(smoke_run)) in log
    assert f"selfexp: finished; checkpoints and manifest in {smoke_run}" in log


def test_finished_run_does_nothing_and_says_so(smoke_run):
    before = {p: p.stat().st_mtime_ns for p in smoke_run.rglob("*.safetensors")}
    proc = run_app(
        "launch/train.py", "profile=smoke", "logger=none", f"hydra.run.dir={smoke_run}", cwd=smoke_run.parent
    )
    assert "run already finished" in proc.stdout
    assert before == {p: p.stat().st_mtime_ns for p in smoke_run.rglob("*.safetensors")}


def test_incompatible_run_directory_is_refused(smoke_run, tmp_path):
    proc = run_app(
        "launch/train.py",
        "profile=smoke",
        "logger=none",
        "network.width=64",
        f"hydra.run.dir={smoke_run}",
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode != 0
    assert "network differs (width: saved 150 vs requested 64)" in proc.stderr + proc.stdout
    proc = run_app("launch/train.py", "profile=smoke", "logger=none", "robot=hexapod", f"hydra.run.dir={smoke_run}",
                   cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode != 0
    assert "was trained on robot 'quadruped', not 'hexapod'" in proc.stderr + proc.stdout
    manifest = json.loads((smoke_run / "manifest.json").read_text())
    manifest["schema_version"] = 99
    other = tmp_path / "future"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(rundir.RunDirError, match="schema version 99 is not supported"):
        rundir.read_manifest(other)


def _start_training(run_dir: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "launch/train.py"),
            "profile=smoke",
            "logger=none",
            f"hydra.run.dir={run_dir}",
            *extra,
        ],
        cwd=run_dir.parent,
        env=app_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )


def _wait_for_phases(run_dir: Path, proc: subprocess.Popen, n: int, timeout: float = 300) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        mpath = run_dir / "manifest.json"
        if mpath.is_file():
            try:
                if json.loads(mpath.read_text())["next_phase"] >= n:
                    return
            except json.JSONDecodeError:
                pytest.fail("manifest.json was read half-written")
        if proc.poll() is not None:
            pytest.fail(f"training exited early: {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail("training did not reach the phase in time")


@pytest.mark.parametrize(
    "sigs",
    [[signal.SIGKILL], [signal.SIGINT], [signal.SIGINT, signal.SIGINT]],
    ids=["kill", "ctrl-c", "ctrl-c-twice"],
)
def test_killed_or_interrupted_run_resumes_without_training_a_phase_twice(tmp_path, sigs):
    run_dir = tmp_path / "run"
    proc = _start_training(run_dir)
    _wait_for_phases(run_dir, proc, 1)
    for sig in sigs:
        proc.send_signal(sig)
        time.sleep(0.02)
    _out, err = proc.communicate(timeout=120)
    if sigs[0] == signal.SIGINT:
        # an interruption, never a crash, whichever library call or exit handler the second Ctrl-C lands in
        assert proc.returncode == 130, err[-3000:]
        assert "stopping at the end of this step" in err
        assert "rerun the same command to resume" in err
        assert "Traceback" not in err
    done = json.loads((run_dir / "manifest.json").read_text())
    finished = [p["attempts"][-1]["checkpoint"] for p in done["phases"]]
    stamps = {c: (run_dir / c / "meta.json").stat().st_mtime_ns for c in finished}
    proc2 = run_app(
        "launch/train.py", "profile=smoke", "logger=none", f"hydra.run.dir={run_dir}", cwd=tmp_path
    )
    if len(finished) < 6:
        assert f"resuming {run_dir} at phase {len(finished)}/6" in proc2.stdout
    m = rundir.read_manifest(run_dir)
    assert m["status"] == "finished"
    assert [p["index"] for p in m["phases"]] == list(range(6))
    # phases finished before the kill were not trained again
    assert stamps == {c: (run_dir / c / "meta.json").stat().st_mtime_ns for c in finished}
    # nothing half-written was left behind
    assert not [p for p in (run_dir / "phases").iterdir() if p.name.startswith(".")]


def test_unreachable_threshold_retries_with_new_seeds_then_reverts(tmp_path):
    run_dir = tmp_path / "run"
    proc = run_app(
        "launch/train.py", "profile=smoke", "logger=none", "profile.cycles=1", "curriculum=walk_only",
        "plateau.pass_return=1e9", f"hydra.run.dir={run_dir}", cwd=tmp_path,
    )  # fmt: skip
    m = rundir.read_manifest(run_dir)
    assert [p["outcome"] for p in m["phases"]] == ["reverted"] * 3
    # every failed attempt is announced, in the terminal and in train.log, with its reason and return
    log = (run_dir / "train.log").read_text()
    for p in m["phases"]:
        for a in p["attempts"]:
            then = "retrying with a new seed" if a["attempt"] < 2 else "no retries left"
            line = (
                f"selfexp: phase {p['index']} (cycle 0, walk) attempt {a['attempt']} failed: {a['reason']}, "
                f"return {a['final_return']:.1f}; {then}"
            )
            assert line in proc.stdout and line in log
    # the closing table: best and final attempt of each phase, and none kept (the phase reverted)
    rows = [ln.split() for ln in summary_table(m).splitlines()[2:]]
    for row, p in zip(rows, m["phases"], strict=True):
        best = max(p["attempts"], key=lambda a: a["final_return"])
        assert row[5] == f"a{best['attempt']}:{best['final_return']:.1f}"
        assert row[6] == f"a2:{p['attempts'][-1]['final_return']:.1f}"
        assert row[7] == "none"
    for p in m["phases"]:
        assert [a["attempt"] for a in p["attempts"]] == [0, 1, 2]
        assert len({a["seed"] for a in p["attempts"]}) == 3
        assert all(
            a["status"] == "failed" and "below the pass threshold" in a["reason"] for a in p["attempts"]
        )
        # every retry started from the same incoming weights: the reverted run's fresh start
        metas = [json.loads((run_dir / a["checkpoint"] / "meta.json").read_text()) for a in p["attempts"]]
        assert {mt["incoming"] for mt in metas} == {None}
    assert m["incoming"] is None
    assert rundir.checkpoints(run_dir) == []


def test_accept_on_fail_carries_the_last_failed_attempt(tmp_path):
    run_dir = tmp_path / "run"
    run_app(
        "launch/train.py", "profile=smoke", "logger=none", "profile.cycles=1", "curriculum=bob_only",
        "plateau.pass_return=1e9", "plateau.max_retries=0", "plateau.on_fail=accept",
        f"hydra.run.dir={run_dir}", cwd=tmp_path,
    )  # fmt: skip
    m = rundir.read_manifest(run_dir)
    assert [p["outcome"] for p in m["phases"]] == ["accepted_failed"] * 3
    metas = [json.loads((run_dir / p["checkpoint"] / "meta.json").read_text()) for p in m["phases"]]
    assert metas[1]["incoming"] == m["phases"][0]["checkpoint"]
    assert metas[2]["incoming"] == m["phases"][1]["checkpoint"]


def test_nan_loss_fails_the_attempt_without_corrupting_the_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    run_app(
        "launch/train.py", "profile=smoke", "logger=none", "profile.cycles=1", "curriculum=walk_only",
        "plateau.max_retries=1", "behaviors.walk.weights.alive=inf", f"hydra.run.dir={run_dir}", cwd=tmp_path,
    )  # fmt: skip
    m = rundir.read_manifest(run_dir)
    first = m["phases"][0]
    assert [a["status"] for a in first["attempts"]] == ["failed", "failed"]
    # the first update already sees the infinite rewards; the check after the batch's updates reports it
    reason = (
        r"nan_loss: non-finite SAC loss \(q=\S+, actor=\S+, alpha=\S+\) at update 1, found after update \d+; "
    )
    assert all(re.match(reason, a["reason"]) for a in first["attempts"]), first["attempts"]
    for a in first["attempts"]:
        net = rundir.load_actor(run_dir / a["checkpoint"], m)
        assert all(torch.isfinite(p).all() for p in net.parameters())


def test_seed_range_sweep_runs_three_jobs_with_seeds_0_1_2(tmp_path):
    run_app("launch/train.py", "-m", "seed=0-2", "profile=smoke", "logger=wandb",
                   "profile.cycles=1", f"runs_root={tmp_path}", cwd=tmp_path)  # fmt: skip
    runs = sorted((tmp_path / "multirun" / "quadruped-walk_wiggle_bob-smoke").glob("*seed=*"))
    assert [r.name for r in runs] == [
        "profile.cycles=1,seed=0",
        "profile.cycles=1,seed=1",
        "profile.cycles=1,seed=2",
    ]
    assert [rundir.read_manifest(r)["seed"] for r in runs] == [0, 1, 2]
    for r in runs:
        assert rundir.read_manifest(r)["status"] == "finished"
        # one offline W&B run per job, next to its run directory
        assert len(list((r / "wandb").glob("offline-run-*/run-*.wandb"))) == 1


def test_two_job_sweep_through_the_joblib_launcher(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    run_app("launch/train.py", "-m", "seed=3,4", "profile=smoke", "logger=none", "profile.cycles=1",
            "profile.threads=0", "profile.keep_cores_awake=true", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
            f"runs_root={tmp_path}", cwd=tmp_path)  # fmt: skip
    runs = sorted((tmp_path / "multirun" / "quadruped-walk_wiggle_bob-smoke").glob("*seed=*"))
    assert [rundir.read_manifest(r)["seed"] for r in runs] == [3, 4]
    # two jobs at once share the cores: neither starts a learner or physics thread per core of its own
    for r in runs:
        log = (r / "train.log").read_text()
        learner = re.search(r"selfexp: (\d+) threads? for the learner", log)
        physics = re.search(r"selfexp: physics of \d+ worlds on (\d+) threads?, cores kept awake", log)
        for threads in (learner, physics):
            assert threads and (int(threads[1]) == 1 or 2 * int(threads[1]) <= os.cpu_count())


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("robot=hexapd", "Could not find 'robot/hexapd'"),
        ("network.width=-3", "network.width=-3: must be >= 1"),
        ("network.widht=64", "Could not override 'network.widht'"),
        ("network.activation=gelu", "network.activation='gelu': choose one of relu, elu, tanh, leaky_relu"),
        ("curriculum=walk_jump", "Could not find 'curriculum/walk_jump'"),
        (
            "sac.compile_backend=tensorrt",
            "sac.compile_backend='tensorrt': choose one of auto, inductor, aot_eager",
        ),
        ("sac.compile=true sac.vmap_qnets=false", "use sac.vmap_qnets=null"),
    ],
)
def test_wrong_overrides_fail_at_start_up_with_a_clear_message(tmp_path, override, message):
    proc = run_app("launch/train.py", "profile=smoke", "logger=none", *override.split(), f"runs_root={tmp_path}",
                   cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode != 0
    err = proc.stderr + proc.stdout
    assert message in err
    assert "Traceback" not in err
    # no work was done: no run manifest anywhere
    assert not list(tmp_path.rglob("manifest.json"))


def test_seed_range_grammar():
    assert expand_ranges(["train.py", "-m", "seed=0-9"]) == ["train.py", "-m", "seed=range(0,10)"]
    assert expand_ranges(["seed=2-4:2"]) == ["seed=range(2,5,2)"]
    assert expand_ranges(["seed=range(0,10)", "seed=0,1,2", "runs_root=a-b"]) == [
        "seed=range(0,10)",
        "seed=0,1,2",
        "runs_root=a-b",
    ]
    assert expand_ranges(["network.width=100-250:50"]) == ["network.width=range(100,251,50)"]
    with pytest.raises(SystemExit, match="below its start"):
        expand_ranges(["seed=9-0"])


def test_no_checkpoint_is_loaded_with_pickle():
    offenders = []
    for path in list((ROOT / "selfexp").rglob("*.py")) + list((ROOT / "launch").rglob("*.py")):
        text = path.read_text()
        if "torch.load(" in text and "weights_only=True" not in text:
            offenders.append(str(path))
        if "import pickle" in text or "allow_pickle=True" in text:
            offenders.append(str(path))
    assert offenders == []


def test_hexapod_trains_through_the_same_app(tmp_path):
    run_dir = tmp_path / "run"
    run_app("launch/train.py", "robot=hexapod", "network=hexapod", "profile=smoke", "profile.cycles=1",
            "logger=none", f"hydra.run.dir={run_dir}", cwd=tmp_path)  # fmt: skip
    m = rundir.read_manifest(run_dir)
    assert m["robot"]["obs_dim"] == 66 and m["robot"]["action_dim"] == 18 and m["network"]["width"] == 250
    ck = rundir.checkpoints(run_dir)[-1]
    assert ck.reference()["observations"].shape[1] == 66
    assert rundir.load_actor(ck.path, m).hidden_1.linear.weight.shape == (250, 250)


def _sac_batch(b: int = 64):
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            "observation": torch.randn(b, 36, generator=g),
            "action": torch.rand(b, 8, generator=g) * 2 - 1,
            ("next", "observation"): torch.randn(b, 36, generator=g),
            ("next", "reward"): torch.randn(b, 1, generator=g),
            ("next", "done"): torch.zeros(b, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(b, 1, dtype=torch.bool),
            ("next", "truncated"): torch.zeros(b, 1, dtype=torch.bool),
        },
        batch_size=[b],
    )


def test_sac_loss_is_the_same_with_vmapped_sequential_and_compiled_q_nets():
    """The speed options (Q-nets through vmap or one after the other, torch.compile) change no number."""
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.sac import make_agent, network_spec

    net = NetworkConfig(width=32)
    spec, action_spec = network_spec(net, 36, 8), Bounded(-1.0, 1.0, shape=(1, 8))
    batch = _sac_batch()
    losses = {}
    for name, sac in {
        "vmap": SACConfig(vmap_qnets=True),
        "sequential": SACConfig(vmap_qnets=False),
        "compiled": SACConfig(compile=True, compile_backend="aot_eager"),
    }.items():
        torch.manual_seed(1)  # the same initial weights in every variant
        agent = make_agent(net, sac, spec, action_spec, torch.device("cpu"))
        torch.manual_seed(2)  # the same reparameterised action samples
        out = agent.update(batch.clone())
        losses[name] = torch.stack([out["loss_qvalue"], out["loss_actor"], out["loss_alpha"]])
    torch.testing.assert_close(losses["sequential"], losses["vmap"], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(losses["compiled"], losses["vmap"], rtol=1e-5, atol=1e-5)
    # the compiled loss is traced once: later updates, and a fresh agent of the next phase, reuse the trace
    with torch._dynamo.config.patch(error_on_recompile=True):
        for _ in range(3):
            agent.update(batch.clone())
        make_agent(net, SACConfig(compile=True, compile_backend="aot_eager"), spec, action_spec,
                   torch.device("cpu")).update(batch.clone())  # fmt: skip


class _EachOptimiserOnItsOwn:
    """The hand-written version of the agent's optimiser: three fused Adams, zeroed and stepped in turn."""

    def __init__(self, *groups):
        self.optimisers = [torch.optim.Adam(list(params), lr=lr, fused=True) for params, lr in groups]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for opt in self.optimisers:
            opt.zero_grad(set_to_none=set_to_none)

    def step(self) -> None:
        for opt in self.optimisers:
            opt.step()


def test_grouped_optimisers_update_like_three_separate_ones_bit_for_bit():
    """TorchRL's group_optimizers (one Adam, one group per optimiser) changes no parameter of the agent: three
    updates give the same actor, Q-nets, targets and temperature as three fused Adams stepped one by one."""
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.sac import make_agent, network_spec

    net = NetworkConfig(width=16)
    sac = SACConfig(
        actor_lr=1e-3, critic_lr=3e-4, alpha_lr=3e-3
    )  # three different rates: each group keeps its own
    spec, action_spec = network_spec(net, 36, 8), Bounded(-1.0, 1.0, shape=(1, 8))
    agents = []
    for _ in range(2):
        torch.manual_seed(1)
        agents.append(make_agent(net, sac, spec, action_spec, torch.device("cpu")))
    grouped, separate = agents
    groups = grouped.optimizer.param_groups
    assert [g["lr"] for g in groups] == [1e-3, 3e-4, 3e-3] and all(g["fused"] for g in groups)
    separate.optimizer = _EachOptimiserOnItsOwn(
        (separate.loss.actor_network_params.flatten_keys().values(), sac.actor_lr),
        (separate.loss.qvalue_network_params.flatten_keys().values(), sac.critic_lr),
        ([separate.loss.log_alpha], sac.alpha_lr),
    )
    batch = _sac_batch()
    for step in range(3):
        for agent in agents:
            torch.manual_seed(10 + step)  # the same reparameterised action samples
            agent.update(batch.clone())
    a, b = (dict(x.loss.named_parameters()) | dict(x.loss.named_buffers()) for x in agents)
    assert a.keys() == b.keys() and len(a) > 4
    for name in a:
        assert torch.equal(a[name], b[name]), name


def test_a_non_finite_loss_stops_the_weights_without_a_host_sync_and_is_raised_at_the_check():
    """An update with an infinite loss raises nothing itself (that would wait for the device): the fused optimiser
    skips its step and every later one, and raise_if_nonfinite names the update and its losses."""
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.sac import NonFiniteLoss, make_agent, network_spec

    net = NetworkConfig(width=16)
    torch.manual_seed(0)
    agent = make_agent(net, SACConfig(), network_spec(net, 36, 8), Bounded(-1.0, 1.0, shape=(1, 8)),
                       torch.device("cpu"))  # fmt: skip
    good, bad = _sac_batch(), _sac_batch()
    bad["next", "reward"][0] = float("inf")
    for _ in range(2):
        agent.update(good.clone())
    agent.raise_if_nonfinite()  # all finite so far: nothing to say
    before = {k: v.clone() for k, v in agent.loss.named_parameters()}
    for batch in (bad, good, good):
        agent.update(batch.clone())
    for name, param in agent.loss.named_parameters():
        assert torch.equal(param, before[name]), name
    with pytest.raises(NonFiniteLoss, match=r"^non-finite SAC loss \(q=(inf|nan), actor=.*, alpha=.*\) at update 3, "
                       r"found after update 5; the optimiser skipped the steps from update 3 on$"):  # fmt: skip
        agent.raise_if_nonfinite()


HOST_READS = ("item", "tolist", "__bool__", "__float__", "__int__", "__index__", "numpy")


def _learner_steady_state(device: torch.device, updates: int):
    """A compiled agent, a device replay buffer and a collector-like batch on `device`, with one update done (the
    compile), and the steady state between two log intervals as a function: extend, note the episodes, update."""
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.phase import FinishedEpisodes
    from selfexp.training.sac import make_agent, make_replay_buffer, network_spec

    net = NetworkConfig(width=16)
    torch.manual_seed(0)
    sac = SACConfig(compile=True, compile_backend="aot_eager")
    agent = make_agent(net, sac, network_spec(net, 36, 8), Bounded(-1.0, 1.0, shape=(1, 8)), device)
    rb = make_replay_buffer(1024, 32, device)
    batch = _sac_batch(64).reshape(8, 8)  # 8 worlds x 8 vector steps, as the collector gives them
    batch["next", "done"][:, -1] = True
    batch["next", "episode_reward"] = torch.arange(64.0).reshape(8, 8, 1)
    batch["next", "episode_success"] = torch.arange(64).reshape(8, 8, 1) % 3 == 0
    batch = batch.to(device)
    episodes = FinishedEpisodes()
    rb.extend(batch.reshape(-1))
    agent.update(rb.sample())

    def steady_state():
        episodes.add(batch)
        rb.extend(batch.reshape(-1))
        for _ in range(updates):
            agent.update(rb.sample())

    return agent, episodes, steady_state


def test_collect_replay_and_updates_read_nothing_on_the_host_between_checks(monkeypatch):
    """The learner's steady state (a batch's episode ends noted, the batch into the replay buffer, N updates)
    reads no tensor on the host, the reads that wait for a GPU; the phase's host check then reads them at once."""
    agent, episodes, steady_state = _learner_steady_state(torch.device("cpu"), updates=4)
    reads: list[str] = []
    for name in HOST_READS:
        original = getattr(torch.Tensor, name)
        monkeypatch.setattr(torch.Tensor, name,
                            lambda self, *a, _f=original, _n=name, **k: reads.append(_n) or _f(self, *a, **k))  # fmt: skip
    for _ in range(3):
        steady_state()
    assert reads == []
    agent.raise_if_nonfinite()
    returns, successes = episodes.drain()
    # world by world, batch after batch: the order the plateau detector always saw them in
    assert reads and returns == [7.0, 15.0, 23.0, 31.0, 39.0, 47.0, 55.0, 63.0] * 3
    assert successes == [False, True, False, False, True, False, False, True] * 3
    assert episodes.drain() == ([], [])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_collect_replay_and_updates_never_synchronise_with_a_gpu():
    """The same steady state on a GPU under torch's sync debug mode, which raises at any device-host sync."""
    agent, _, steady_state = _learner_steady_state(torch.device("cuda"), updates=8)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(3):
            steady_state()
    finally:
        torch.cuda.set_sync_debug_mode("default")
    agent.raise_if_nonfinite()


def _smoke_attempt(tmp_path, behavior: str, *overrides: str, budget: int | None = None):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for
    from selfexp.training.plan import PlannedPhase

    register_configs()
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("train", overrides=["profile=smoke", "logger=none", *overrides]))
    experiment = experiment_for(cfg, tmp_path / "run", echo=lambda *a: None)
    return experiment.train_attempt(PlannedPhase(0, 0, 0, behavior, seeds=(0,), budget=budget), attempt=0)


def test_host_checks_at_log_intervals_see_the_same_episodes_and_stop_at_an_interval(tmp_path, monkeypatch):
    """As on a GPU (host checks at log intervals and the last batch only): a fixed budget trains and records
    exactly what checks at every batch do, and a plateau can only be found at a log interval."""
    from selfexp.training import phase

    def attempts():
        budget = _smoke_attempt(tmp_path, "walk", budget=640)
        plateau = _smoke_attempt(tmp_path, "walk", "profile.log_every=320")
        return budget, plateau

    budget, plateau = attempts()
    monkeypatch.setattr(phase, "checks_every_batch", lambda device: False)
    budget_at_logs, plateau_at_logs = attempts()
    a, b = budget, budget_at_logs
    for r in (a, b):
        assert r.episodes > 0 and r.reason == "budget"
    recorded = ("env_steps", "updates", "episodes", "final_return", "history", "stats")
    assert [getattr(a, k) for k in recorded] == [getattr(b, k) for k in recorded]
    assert all(torch.equal(a.actor[k], b.actor[k]) for k in a.actor)
    # checked every batch, walk plateaus at 480 steps, between the log intervals at 320 and 640
    assert (plateau.reason, plateau.env_steps) == ("plateau", 480)
    steps, max_steps = plateau_at_logs.env_steps, 800
    assert steps > 480 and (steps % 320 == 0 or steps == max_steps)


def test_relu_backward_decompositions_match_pytorch():
    """The mask-free ReLU and leaky-ReLU backwards used under inductor give PyTorch's gradients bit for bit,
    zeros included."""
    from selfexp.training.compile import leaky_relu_backward_without_masks, threshold_backward_without_masks

    g = torch.Generator().manual_seed(0)
    grad = torch.randn(64, 33, generator=g)
    pre = torch.randn(64, 33, generator=g)
    pre[::3] = 0.0  # exact zeros: ReLU passes no gradient there
    out = torch.relu(pre)
    for x, threshold in ((out, 0), (out, 0.0), (pre, 0.5), (pre, -0.25)):
        torch.testing.assert_close(
            threshold_backward_without_masks(grad, x, threshold),
            torch.ops.aten.threshold_backward(grad, x, threshold),
            rtol=0,
            atol=0,
        )
    for slope in (0.01, 0.2, 0.0, 1.0, 1.5, -0.1):
        # PyTorch refuses the output-based form for a negative slope
        out_based = [(torch.nn.functional.leaky_relu(pre, slope), True)] if slope >= 0 else []
        for x, is_result in [(pre, False), *out_based]:
            torch.testing.assert_close(
                leaky_relu_backward_without_masks(grad, x, slope, is_result),
                torch.ops.aten.leaky_relu_backward(grad, x, slope, is_result),
                rtol=0,
                atol=0,
            )


@pytest.mark.parametrize("activation", ["relu", "leaky_relu"])
def test_sac_update_compiled_with_inductor_matches_eager(activation):
    """sac.compile_backend=inductor (with selfexp's mask-free activation backwards) computes the same losses
    and gradients as eager PyTorch, and is traced once."""
    import torch._inductor.config as inductor_config
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.compile import _cxx_compiler
    from selfexp.training.sac import make_agent, network_spec

    if _cxx_compiler() is None:
        pytest.skip("inductor needs a C++ compiler")
    net = NetworkConfig(width=32, activation=activation)
    spec, action_spec = network_spec(net, 36, 8), Bounded(-1.0, 1.0, shape=(1, 8))
    batch = _sac_batch()
    results = {}
    # selfexp's inductor backend draws the actor's noise with PyTorch's own generator (fallback_random), so for
    # the same seed both variants sample the same actions
    assert not inductor_config.fallback_random
    for name, sac in {"eager": SACConfig(vmap_qnets=True), "inductor": SACConfig(compile=True,
                      compile_backend="inductor")}.items():  # fmt: skip
        torch.manual_seed(1)
        agent = make_agent(net, sac, spec, action_spec, torch.device("cpu"))
        torch.manual_seed(2)
        out = agent.update(batch.clone())
        # the gradients the update stepped with (after clipping), of actor, Q-nets and temperature
        grads = torch.cat([p.grad.flatten() for p in agent.loss.parameters() if p.grad is not None])
        results[name] = (torch.stack([out["loss_qvalue"], out["loss_actor"], out["loss_alpha"]]), grads)
    torch.testing.assert_close(results["inductor"][0], results["eager"][0], rtol=1e-4, atol=1e-5)
    assert results["inductor"][1].numel() == results["eager"][1].numel() > 0
    torch.testing.assert_close(results["inductor"][1], results["eager"][1], rtol=1e-3, atol=1e-6)
    with torch._dynamo.config.patch(error_on_recompile=True):
        for _ in range(2):
            agent.update(batch.clone())
        make_agent(net, SACConfig(compile=True, compile_backend="inductor"), spec, action_spec,
                   torch.device("cpu")).update(batch.clone())  # fmt: skip


_FIRST_UPDATE = """
import json, torch
from torchrl.data import Bounded
import torch._dynamo.utils as dynamo_utils
from selfexp.config import NetworkConfig, SACConfig
from selfexp.training.sac import make_agent, network_spec
from tests.test_training import _sac_batch
net = NetworkConfig(width=32)
torch.manual_seed(1)
agent = make_agent(net, SACConfig(compile=True, compile_backend="inductor"), network_spec(net, 36, 8),
                   Bounded(-1.0, 1.0, shape=(1, 8)), torch.device("cpu"))
torch.manual_seed(2)
out = agent.update(_sac_batch())
weights = torch.cat([p.detach().flatten() for p in agent.loss.parameters()])
print(json.dumps({"losses": [float(out[k]) for k in ("loss_qvalue", "loss_actor", "loss_alpha")],
                  "weights": weights.tolist(), **dynamo_utils.counters["inductor"],
                  **dynamo_utils.counters["aot_autograd"]}))
"""


@pytest.mark.slow
def test_a_second_process_takes_the_compiled_update_from_the_cache(tmp_path):
    """The SAC loss's inductor compile is paid once per machine: a second process finds the loss's joint graph
    in AOTAutograd's cache (TorchRL's safe tanh, an autograd.Function, in it) and both of its compiled graphs
    (forward and backward) in inductor's FX-graph cache, and its first update steps the weights exactly as the
    first process's did."""
    from selfexp.training.compile import _cxx_compiler

    if _cxx_compiler() is None:
        pytest.skip("inductor needs a C++ compiler")
    runs = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", _FIRST_UPDATE], cwd=ROOT, capture_output=True, text=True,
                              env=app_env(TORCHINDUCTOR_CACHE_DIR=str(tmp_path / "cache")), timeout=900)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    cold, warm = runs
    assert cold.get("fxgraph_cache_miss", 0) >= 2 and cold.get("fxgraph_cache_bypass", 0) == 0
    assert cold.get("autograd_cache_saved", 0) == 1 and cold.get("autograd_cache_bypass", 0) == 0
    assert warm.get("fxgraph_cache_hit", 0) >= 2 and warm.get("fxgraph_cache_miss", 0) == 0
    assert warm.get("autograd_cache_hit", 0) == 1 and warm.get("autograd_cache_miss", 0) == 0
    assert warm["losses"] == cold["losses"] and warm["weights"] == cold["weights"]


_CACHE_DIR = """
import selfexp
from torch._inductor.runtime.cache_dir_utils import cache_dir
print(cache_dir())
"""


def test_compile_caches_are_in_the_project_cache_folder_unless_the_user_names_one(tmp_path):
    """Where torch will write its compile caches once selfexp is imported: ~/.cache/selfexp/torchinductor, or the
    TORCHINDUCTOR_CACHE_DIR the user set (the test above checks that a compile is cached and found again)."""
    home, own = tmp_path / "home", tmp_path / "own-cache"
    for user_dir, want in ((None, home / ".cache" / "selfexp" / "torchinductor"), (own, own)):
        env = app_env(HOME=str(home))
        env.pop("TORCHINDUCTOR_CACHE_DIR", None)
        if user_dir is not None:
            env["TORCHINDUCTOR_CACHE_DIR"] = str(user_dir)
        proc = subprocess.run([sys.executable, "-c", _CACHE_DIR], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=300)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert Path(proc.stdout.strip().splitlines()[-1]) == want


def test_inductor_without_a_cxx_compiler_says_so_and_auto_falls_back(tmp_path):
    """No C++ compiler: sac.compile_backend=inductor stops at start-up with a one-line message, and the default
    `auto` compiles with aot_eager instead."""
    missing = str(tmp_path / "no-such-c++")
    proc = run_app("launch/train.py", "profile=smoke", "logger=none", "sac.compile=true",
                   "sac.compile_backend=inductor", f"runs_root={tmp_path}", cwd=tmp_path, check=False,
                   CXX=missing)  # fmt: skip
    err = proc.stderr + proc.stdout
    assert proc.returncode != 0
    assert "sac.compile_backend=inductor needs a C++ compiler" in err and "Traceback" not in err
    assert not list(tmp_path.rglob("manifest.json"))
    proc = run_app("launch/train.py", "profile=smoke", "profile.cycles=1", "logger=none", "sac.compile=true",
                   f"runs_root={tmp_path}", cwd=tmp_path, CXX=missing)  # fmt: skip
    assert "SAC loss compiled with aot_eager" in proc.stdout + proc.stderr


def test_no_two_runs_of_a_seed_sweep_share_a_stream(smoke_run):
    from selfexp.seeds import baseline_seed, phase_seed

    def streams(rule: str) -> list[int]:
        out = []
        for seed in range(10):
            out += [baseline_seed(seed, position, rule) for position in range(3)]
            out += [
                phase_seed(seed, c, pos, a, rule) for c in range(10) for pos in range(3) for a in range(3)
            ]
        return out

    drawn = streams("sequence")
    assert len(set(drawn)) == len(drawn)
    assert all(0 <= s < 2**32 for s in drawn)
    # the authors' rule, kept as `seeding=authors`: seed 1's attempt 0 is seed 0's attempt 1
    assert phase_seed(1, 0, 0, 0, "authors") == phase_seed(0, 0, 0, 1, "authors") == 1
    # the run records the rule and every seed it drew from it
    m = rundir.read_manifest(smoke_run)
    assert m["seeding"] == "sequence"
    assert m["random_return_seeds"] == {
        b: baseline_seed(0, i, "sequence") for i, b in enumerate(("walk", "wiggle", "bob"))
    }
    for ck in rundir.checkpoints(smoke_run):
        want = phase_seed(0, ck.cycle, ck.index % 3, ck.attempt, "sequence")
        assert ck.meta["seed"] == want == int(ck.reference()["seed"])


def test_a_run_made_before_a_key_existed_resumes_at_what_it_did(smoke_run):
    from selfexp.training.resume import config_changes

    now = rundir.read_train_config(smoke_run)
    old = {
        k: v for k, v in now.items() if k != "seeding"
    }  # saved before `seeding` existed: the authors' rule
    old["sac"] = {k: v for k, v in now["sac"].items() if k != "grad_clip"}  # a key left at its default
    assert config_changes(old, now) == ({"seeding": ["authors", "sequence"]}, {})
    assert config_changes(old, {**now, "seeding": "authors"}) == ({}, {})
    assert config_changes(old, {**now, "seeding": "authors", "sac": {**now["sac"], "grad_clip": 0.5}}) == (
        {"sac.grad_clip": [1.0, 0.5]},
        {},
    )


def test_random_policy_baseline_depends_on_the_run_seed_only(tmp_path):
    """The random-policy returns beside each phase come out the same whatever drew random numbers before."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for

    register_configs()
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("train", overrides=["profile=smoke", "logger=none", "seed=5"]))
    results = []
    for global_seed in (0, 123):
        torch.manual_seed(global_seed)
        manifest = {"random_returns": {}}
        experiment = experiment_for(cfg, tmp_path / f"run{global_seed}", echo=lambda *a: None)
        (tmp_path / f"run{global_seed}").mkdir()
        experiment._random_returns(manifest)
        results.append(manifest["random_returns"])
    assert set(results[0]) == {"walk", "wiggle", "bob"}
    assert results[0] == results[1]


@pytest.mark.parametrize("threads", [0, 1])
def test_a_running_phase_follows_the_cores_other_jobs_leave_free(tmp_path, monkeypatch, threads):
    """While a phase runs, the learner's and the physics' threads follow what other processes use
    (selfexp.cores.ThreadShare; here its third look reports another job on one core); a fixed
    profile.threads never changes."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp import cores
    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for
    from selfexp.training.plan import PlannedPhase

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    made: list[cores.ThreadShare] = []

    class Share(cores.ThreadShare):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.looks = 0
            made.append(self)

        def poll(self):
            self.looks += 1
            if self.adaptive and self.looks == 3:
                self.others, self.current = 1.0, 1
                return 1
            return None

    monkeypatch.setattr(cores, "ThreadShare", Share)
    register_configs()
    overrides = ["profile=smoke", "logger=none", f"profile.threads={threads}"]
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("train", overrides=overrides))
    lines: list[str] = []
    experiment = experiment_for(cfg, tmp_path / "run", echo=lines.append)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        res = experiment.train_attempt(PlannedPhase(0, 0, 0, "walk", seeds=(0,)), attempt=0)
        after = torch.get_num_threads()
    finally:
        torch.set_num_threads(before)
    assert res.env_steps > 0 and made and made[0].looks > 3
    said = [line for line in lines if "other processes keep" in line]
    if threads == 0:
        assert made[0].adaptive and after == 1
        assert said == ["selfexp: other processes keep 1.0 cores busy: 1 thread from now on"]
    else:
        assert not made[0].adaptive and after == 2 and said == []


def test_the_run_logs_where_each_attempts_time_went(smoke_run):
    """The dashboard's time/ scalars: the phase's stages (collect, replay, first update, updates, host checks)
    at every log interval (running totals of the attempt), and the reference episode's
    and the checkpoint's time once per attempt."""
    import csv

    (scalars,) = (smoke_run / "csv").glob("*/scalars")
    manifest = json.loads((smoke_run / "manifest.json").read_text())
    attempts = sum(len(ph["attempts"]) for ph in manifest["phases"])

    def rows(name: str) -> list[tuple[float, float]]:
        with (scalars / "time" / f"{name}.csv").open() as f:
            return [(float(step), float(v)) for step, v in csv.reader(f)]

    stages = {k: rows(f"{k}_s") for k in ("collect", "replay", "first_update", "update", "checks")}
    assert len({len(r) for r in stages.values()}) == 1 and len(stages["update"]) >= attempts
    for r in stages.values():
        assert all(v >= 0 and math.isfinite(v) for _, v in r)
    # the first update (the loss's first call) is timed apart from the rest, and every attempt has one
    assert sum(v > 0 for _, v in stages["first_update"]) >= attempts
    for name in ("reference_s", "checkpoint_s"):
        assert len(rows(name)) == attempts and all(v > 0 for _, v in rows(name))
