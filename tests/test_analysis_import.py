"""Other people's checkpoints (issue 27): real SB3 and CleanRL-style policies, imported, analysed like selfexp runs.

Policies are trained briefly on Pendulum-v1 through three reward variants (a continual run) and on one (the
control), saved in their own formats; the analysis of the imported files must equal the analysis of the same
weights written as selfexp run directories, and every refused file must leave nothing behind.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import re
import subprocess
import sys
import zipfile
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import save_file
from torch import nn
from torch.nn import functional as F

from selfexp import rundir
from selfexp.analysis.app import STATS_FILE, run_analysis
from selfexp.analysis.config import AnalysisConfig, RolloutConfig
from selfexp.analysis.imported_policy import build_policy
from selfexp.analysis.importers import curriculum_name, default_cycles, import_runs, load_states
from selfexp.dashboard import LoggerConfig
from selfexp.policy import NetworkSpec
from selfexp.subnet.errors import AnalysisError
from tests.conftest import app_env

REPO = Path(__file__).resolve().parents[1]
ENV = "Pendulum-v1"
VARIANTS = ("upright", "spin", "hang")
WIDTH = 32
QUICK = dict(num_states=400, bootstrap_resamples=0, progress=False, logger=LoggerConfig(backend="none"))


class RewardVariant(gym.Wrapper):
    """Pendulum with its reward swapped: `upright` (the original), `spin` (angular speed), `hang` (pointing down)."""

    def __init__(self, env: gym.Env, kind: str):
        super().__init__(env)
        self.kind = kind

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        cos, _, speed = obs
        reward = {"upright": reward, "spin": abs(speed) - 4.0, "hang": -((1.0 + cos) ** 2)}[self.kind]
        return obs, float(reward), terminated, truncated, info


def make_env(kind: str) -> gym.Env:
    return RewardVariant(gym.make(ENV), kind)


# ---------------------------------------------------------------------------------------------- CleanRL-style TD3


class Actor(nn.Module):
    """CleanRL's td3_continuous_action.py Actor (narrower): fc1, fc2, fc_mu and the action-scale buffers."""

    def __init__(self, env: gym.Env):
        super().__init__()
        obs, act = env.observation_space.shape[0], env.action_space.shape[0]
        self.fc1 = nn.Linear(obs, WIDTH)
        self.fc2 = nn.Linear(WIDTH, WIDTH)
        self.fc_mu = nn.Linear(WIDTH, act)
        high, low = torch.as_tensor(env.action_space.high), torch.as_tensor(env.action_space.low)
        self.register_buffer("action_scale", (high - low) / 2.0)
        self.register_buffer("action_bias", (high + low) / 2.0)

    def forward(self, x):
        x = F.relu(self.fc2(F.relu(self.fc1(x))))
        return torch.tanh(self.fc_mu(x)) * self.action_scale + self.action_bias


class QNetwork(nn.Module):
    def __init__(self, env: gym.Env):
        super().__init__()
        n = env.observation_space.shape[0] + env.action_space.shape[0]
        self.fc1, self.fc2, self.fc3 = nn.Linear(n, WIDTH), nn.Linear(WIDTH, WIDTH), nn.Linear(WIDTH, 1)

    def forward(self, x, a):
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(torch.cat([x, a], 1))))))


def cleanrl_td3(kinds: list[str], steps: int, seed: int) -> list[tuple[Actor, QNetwork]]:
    """A CleanRL-style TD3 loop through the reward variants in order; the actor and critic after each phase."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env = make_env(kinds[0])
    actor, qf = Actor(env), QNetwork(env)
    a_opt, q_opt = torch.optim.Adam(actor.parameters(), 3e-4), torch.optim.Adam(qf.parameters(), 1e-3)
    out = []
    for phase, kind in enumerate(kinds):
        env = make_env(kind)
        buf: list[tuple] = []
        obs, _ = env.reset(seed=seed + phase)
        for t in range(steps):
            if t < 64:
                action = env.action_space.sample()
            else:
                with torch.no_grad():
                    action = actor(torch.as_tensor(obs)[None])[0].numpy()
                action = np.clip(action + 0.2 * rng.standard_normal(action.shape), -2.0, 2.0).astype(
                    np.float32
                )
            nxt, r, term, trunc, _ = env.step(action)
            buf.append((obs, action, r, nxt, float(term)))
            obs = env.reset()[0] if term or trunc else nxt
            if t >= 64:
                batch = [buf[i] for i in rng.integers(0, len(buf), 32)]
                o, a, r_, n, d = (
                    torch.as_tensor(np.array(x), dtype=torch.float32) for x in zip(*batch, strict=True)
                )
                with torch.no_grad():
                    target = r_[:, None] + 0.99 * (1 - d[:, None]) * qf(n, actor(n))
                q_loss = F.mse_loss(qf(o, a), target)
                q_opt.zero_grad(), q_loss.backward(), q_opt.step()
                if t % 2:
                    a_loss = -qf(o, actor(o)).mean()
                    a_opt.zero_grad(), a_loss.backward(), a_opt.step()
        out.append((_copy(actor, Actor(env)), _copy(qf, QNetwork(env))))
    return out


def _copy(src: nn.Module, dst: nn.Module) -> nn.Module:
    dst.load_state_dict(src.state_dict())
    return dst.eval()


# ---------------------------------------------------------------------------------------------- selfexp runs


def write_selfexp_run(path: Path, hidden: list[list[tuple]], behaviors: list[str], refs: list[np.ndarray],
                      *, robot: str, seed: int, activation: str) -> Path:  # fmt: skip
    """The same hidden weights as a selfexp run directory: manifest, one phase folder per checkpoint."""
    obs_dim = hidden[0][0][0].shape[1]
    spec = NetworkSpec(obs_dim=obs_dim, act_dim=1, depth=len(hidden[0]), width=WIDTH, activation=activation)
    cycles = default_cycles(behaviors)
    curriculum = {"name": curriculum_name(behaviors), "behaviors": list(dict.fromkeys(behaviors)),
                  "cycles": cycles[-1] + 1, "control": len(set(behaviors)) == 1}  # fmt: skip
    robot_d = {"name": robot, "obs_dim": obs_dim, "action_dim": 1, "joint_names": ["j"]}
    manifest = rundir.new_manifest(seed=seed, robot=robot_d, network=spec, curriculum=curriculum)
    for i, (layers, behavior, cycle, obs) in enumerate(zip(hidden, behaviors, cycles, refs, strict=True)):
        state = {f"hidden_{k}.linear.{p}": torch.as_tensor(t) for k, wb in enumerate(layers) for p, t in zip(("weight", "bias"), wb, strict=True)}  # fmt: skip
        state |= {"head.weight": torch.zeros(2, WIDTH), "head.bias": torch.zeros(2)}
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(i, cycle, behavior, 0)}"
        meta = {"index": i, "cycle": cycle, "behavior": behavior, "attempt": 0, "status": rundir.SUCCESS}
        rundir.write_checkpoint(
            path, rel, actor=state, critic=None, meta=meta, reference={"observations": obs}
        )
        manifest["phases"].append({"index": i, "cycle": cycle, "behavior": behavior, "status": rundir.SUCCESS,
                                   "checkpoint": rel, "attempts": [{"attempt": 0, "status": rundir.SUCCESS,
                                                                    "checkpoint": rel}]})  # fmt: skip
    manifest["next_phase"], manifest["status"] = len(hidden), "finished"
    rundir.write_manifest(path, manifest)
    return path


def comparable(stats: dict, *, drop_seed: bool = False) -> dict:
    """stats.json without what names files (paths, the import record, which runs' episodes formed the state pool:
    none for a states file) and the stage times."""
    s = {k: v for k, v in stats.items() if k not in ("imported", "timing_s")}
    s["state_pool"] = {k: v for k, v in s["state_pool"].items() if k != "runs"}
    s["runs"] = [
        {k: v for k, v in r.items() if k != "path" and not (drop_seed and k == "seed")} for r in s["runs"]
    ]
    return s


def analyse(tmp: Path, name: str, **cfg) -> dict:
    out = tmp / "out" / name
    run_analysis(AnalysisConfig(**QUICK, **cfg), out)
    return json.loads((out / STATS_FILE).read_text())


# ---------------------------------------------------------------------------------------------- fixtures


@contextmanager
def one_thread():
    """Tiny networks train fastest on one thread (the machine's other cores stay free)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@pytest.fixture(scope="module")
def cleanrl(tmp_path_factory) -> dict:
    """A continual CleanRL-style run saved as .pt state dicts, the same actors as safetensors and TorchRL modules."""
    root = tmp_path_factory.mktemp("cleanrl")
    with one_thread():
        trained = cleanrl_td3(list(VARIANTS), steps=200, seed=0)
    files: dict[str, list[Path]] = {"pt": [], "tuple": [], "safetensors": [], "torchrl": []}
    for d in ("pt", "safetensors", "torchrl", "tuple"):
        (root / d / "seed0").mkdir(parents=True)
    for i, (actor, qf) in enumerate(trained):
        files["pt"].append(root / "pt" / "seed0" / f"task{i}.pt")
        torch.save(actor.state_dict(), files["pt"][-1])
        files["tuple"].append(
            root / "tuple" / "seed0" / f"task{i}.cleanrl_model"
        )  # CleanRL's save_model form
        torch.save((actor.state_dict(), qf.state_dict()), files["tuple"][-1])
        files["safetensors"].append(root / "safetensors" / "seed0" / f"task{i}.safetensors")
        save_file({k: v.contiguous() for k, v in actor.state_dict().items()}, files["safetensors"][-1])
        files["torchrl"].append(root / "torchrl" / "seed0" / f"task{i}.pt")
        torch.save(torchrl_actor(actor).state_dict(), files["torchrl"][-1])
    for kind, paths in files.items():  # the folder form: one index.yaml per run
        index = {
            "files": [p.name for p in paths],
            "behaviors": list(VARIANTS),
            "activation": "relu",
            "seed": 0,
        }
        (root / kind / "seed0" / "index.yaml").write_text(yaml.safe_dump(index))
    states = np.random.default_rng(1).uniform([-1, -1, -8], [1, 1, 8], (600, 3)).astype(np.float32)
    np.save(root / "states.npy", states)
    return {"root": root, "actors": [a for a, _ in trained], "files": files, "states": states}


def torchrl_actor(actor: Actor) -> nn.Module:
    """The same weights in TorchRL's ProbabilisticActor (MLP -> NormalParamExtractor, TanhNormal)."""
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

    mlp = MLP(in_features=3, out_features=2, num_cells=[WIDTH, WIDTH], activation_class=nn.ReLU)
    with torch.no_grad():
        for dst, src in ((mlp[0], actor.fc1), (mlp[2], actor.fc2)):
            dst.weight.copy_(src.weight), dst.bias.copy_(src.bias)
        mlp[4].weight.zero_(), mlp[4].bias.zero_()
        mlp[4].weight[:1].copy_(actor.fc_mu.weight), mlp[4].bias[:1].copy_(actor.fc_mu.bias)
    module = TensorDictModule(nn.Sequential(mlp, NormalParamExtractor()), ["observation"], ["loc", "scale"])
    return ProbabilisticActor(module, in_keys=["loc", "scale"], distribution_class=TanhNormal)


@pytest.fixture(scope="module")
def sb3(tmp_path_factory):
    """Real SB3 policies (skipped where stable-baselines3 is not installed; the dev extra installs it)."""
    sb = pytest.importorskip("stable_baselines3")
    with one_thread():
        yield train_sb3(sb, tmp_path_factory.mktemp("sb3"))


def train_sb3(sb, root: Path) -> dict:
    """SB3 SAC through the three reward variants (continual) and on `upright` alone (control), plus TD3 and PPO."""
    kw = dict(
        learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[WIDTH, WIDTH]), seed=0, device="cpu"
    )
    runs = {}
    for name, kinds in (("continual", list(VARIANTS)), ("control", ["upright"] * 3)):
        folder = root / "imp" / name
        folder.mkdir(parents=True)
        model = sb.SAC("MlpPolicy", make_env(kinds[0]), **kw)
        files = []
        for i, kind in enumerate(kinds):
            model.set_env(make_env(kind))
            model.learn(90, reset_num_timesteps=False)
            files.append(f"{i}_{kind}.zip")
            model.save(folder / files[-1])
        (folder / "index.yaml").write_text(yaml.safe_dump({"files": files, "behaviors": kinds, "seed": 0}))
        runs[name] = folder
    others = {}
    # TD3 names its activation in policy_kwargs (read from the zip's data JSON); PPO keeps SB3's default (tanh)
    for cls, extra, kwargs in (
        (sb.TD3, dict(learning_starts=50, batch_size=32), dict(activation_fn=nn.Tanh)),
        (sb.PPO, dict(n_steps=64, batch_size=32), {}),
    ):
        model = cls(
            "MlpPolicy",
            ENV,
            policy_kwargs=dict(net_arch=[WIDTH, WIDTH], **kwargs),
            seed=0,
            device="cpu",
            **extra,
        )
        model.learn(100)
        model.save(root / f"{cls.__name__}.zip")
        others[cls.__name__] = (root / f"{cls.__name__}.zip", model)
    return {"root": root, "runs": runs, "others": others, "sb": sb}


# ---------------------------------------------------------------------------------------------- tests


def test_sb3_deterministic_actions_match_sb3s_own_predict(sb3):
    """The rebuilt actor's head and action mapping are SB3's: same deterministic action on the same observations."""
    obs = np.random.default_rng(0).uniform([-1, -1, -8], [1, 1, 8], (20, 3)).astype(np.float32)
    env = gym.make(ENV)
    low, high = env.action_space.low, env.action_space.high
    folder = sb3["runs"]["continual"]
    cases = [
        (folder / "2_hang.zip", sb3["sb"].SAC.load(folder / "2_hang.zip", device="cpu"), "sb3_sac", "relu")
    ]
    cases += [(path, model, f"sb3_{n.lower()}", "tanh") for n, (path, model) in sb3["others"].items()]  # fmt: skip
    for path, model, layout, activation in cases:
        pol = build_policy(path, None)
        assert (pol.layout, pol.activation, pol.hidden_sizes) == (layout, activation, [WIDTH, WIDTH])
        ours = np.stack([pol.act(o, low, high) for o in obs])
        theirs, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(ours, theirs, atol=1e-5, err_msg=layout)


def test_sb3_runs_with_rollout_states_equal_the_same_weights_as_selfexp_runs(sb3, tmp_path):
    """Continual vs control from two index folders, states rolled out in the env, against selfexp run directories whose
    reference episodes are the same rollouts made with SB3's own predict()."""
    ro = RolloutConfig(env=ENV, steps=60, seeds=[0, 1])
    runs = sb3["runs"]
    imported = analyse(
        tmp_path, "imported", checkpoints=[str(runs["continual"]), str(runs["control"])], rollout=ro
    )
    for name, folder in runs.items():
        index = yaml.safe_load((folder / "index.yaml").read_text())
        hidden, refs = [], []
        for f in index["files"]:
            model = sb3["sb"].SAC.load(folder / f, device="cpu")
            sd = model.policy.state_dict()
            hidden.append(
                [(sd[f"actor.latent_pi.{k}.weight"], sd[f"actor.latent_pi.{k}.bias"]) for k in (0, 2)]
            )
            refs.append(np.concatenate([sb3_rollout(model, ro.steps, s) for s in ro.seeds]))
        write_selfexp_run(tmp_path / "sx" / "imp" / name, hidden, index["behaviors"], refs, robot=ENV, seed=0,
                          activation="relu")  # fmt: skip
    native = analyse(tmp_path, "native", runs=[str(tmp_path / "sx" / "imp")])
    assert comparable(imported) == comparable(native)
    assert [r["condition"] for r in imported["runs"]] == ["continual", "control"]
    assert imported["comparison"]["conditions"] == {
        "upright_spin_hang": "continual",
        "upright_only": "control",
    }
    record = imported["imported"]
    assert record["states"] == {"env": ENV, "steps": 60, "seeds": [0, 1], "gymnasium": gym.__version__}
    first = record["runs"][0]["checkpoints"][0]
    assert (
        first["format"] == "sb3" and first["layout"] == "sb3_sac" and first["file"].endswith("0_upright.zip")
    )
    # the record repeats the analysis exactly: importing again rolls out the same states
    cfg = AnalysisConfig(**QUICK, checkpoints=[str(runs["continual"]), str(runs["control"])], rollout=ro)
    a, b = import_runs(cfg), import_runs(cfg)
    for ra, rb in zip(a.runs, b.runs, strict=True):
        for ca, cb in zip(ra.checkpoints, rb.checkpoints, strict=True):
            np.testing.assert_array_equal(ca.reference()["observations"], cb.reference()["observations"])


def sb3_rollout(model, steps: int, seed: int) -> np.ndarray:
    env = gym.make(ENV)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        out.append(obs.astype(np.float32))
        action, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            obs, _ = env.reset()
    return np.stack(out)


def test_cleanrl_pt_files_on_the_command_line_equal_the_same_weights_as_a_selfexp_run(cleanrl, tmp_path):
    """The README-style command: checkpoints=[...] behaviors=[...] states=states.npy, through analysis/run.py."""
    files = cleanrl["files"]["pt"]
    out = tmp_path / "cli"
    res = subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"), f"checkpoints=[{','.join(map(str, files))}]",
         f"behaviors=[{','.join(VARIANTS)}]", f"states={cleanrl['root'] / 'states.npy'}", "activation=relu",
         "num_states=400", "bootstrap_resamples=0", "logger=none", "progress=false", f"hydra.run.dir={out}"],
        cwd=tmp_path, env=app_env(MPLBACKEND="Agg"), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    imported = json.loads((out / STATS_FILE).read_text())
    assert (out / "report.html").is_file() and (out / "checkpoints.csv").is_file()
    hidden = [[(a.fc1.weight, a.fc1.bias), (a.fc2.weight, a.fc2.bias)] for a in cleanrl["actors"]]
    refs = np.array_split(
        cleanrl["states"], len(hidden)
    )  # the pool, in the same order, as reference episodes
    run = write_selfexp_run(tmp_path / "sx" / "pt" / "seed0", hidden, list(VARIANTS), refs, robot="external",
                            seed=0, activation="relu")  # fmt: skip
    native = analyse(tmp_path, "native", runs=[str(run)])
    assert comparable(imported, drop_seed=True) == comparable(native, drop_seed=True)
    assert imported["runs"][0]["seed"] is None  # the flat form has no seed to record
    rec = imported["imported"]
    assert rec["states"]["shape"] == [600, 3] and len(rec["states"]["sha256"]) == 64
    assert {c["layout"] for c in rec["runs"][0]["checkpoints"]} == {"cleanrl"}


def test_the_same_actors_in_four_formats_give_the_same_analysis(cleanrl, tmp_path):
    """.pt state dicts, CleanRL's tuple of state dicts, safetensors and TorchRL's ProbabilisticActor hold the same
    hidden weights: analysed together (one index folder each), every run's rows are the same."""
    kinds = list(cleanrl["files"])
    out = tmp_path / "out"
    cfg = AnalysisConfig(**QUICK, checkpoints=[str(cleanrl["root"] / k / "seed0") for k in kinds],
                         states=str(cleanrl["root"] / "states.npy"))  # fmt: skip
    stats = run_analysis(cfg, out).stats
    assert [r["run"] for r in stats["runs"]] == [f"{k}/seed0" for k in kinds]
    for table in ("checkpoints.csv", "transitions.csv"):
        rows = list(csv.DictReader((out / table).open()))
        by_run = {k: [{c: v for c, v in r.items() if c != "run"} for r in rows if r["run"] == f"{k}/seed0"] for k in kinds}  # fmt: skip
        assert by_run["pt"] and all(by_run[k] == by_run["pt"] for k in kinds), table
    layouts = [r["checkpoints"][0]["layout"] for r in stats["imported"]["runs"]]
    assert layouts == ["cleanrl", "cleanrl", "cleanrl", "torchrl"]
    assert [r["checkpoints"][0]["format"] for r in stats["imported"]["runs"]] == [
        "torch",
        "torch",
        "safetensors",
        "torch",
    ]


def test_imported_actions_match_the_cleanrl_actor(cleanrl):
    env = gym.make(ENV)
    low, high = env.action_space.low, env.action_space.high
    obs = cleanrl["states"][:20]
    actor = cleanrl["actors"][1]
    for kind in ("pt", "tuple", "safetensors", "torchrl"):
        pol = build_policy(cleanrl["files"][kind][1], "relu")
        ours = np.stack([pol.act(o, low, high) for o in obs])
        with torch.no_grad():
            theirs = actor(torch.as_tensor(obs)).numpy()
        np.testing.assert_allclose(ours, theirs, atol=1e-5, err_msg=kind)


class _Payload:
    """A pickle that would create a file when unpickled: the import must refuse it without running it."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def refused_files(root: Path, cleanrl: dict) -> dict[str, tuple[Path, str]]:
    """Files the import must refuse, each with a phrase its one-line error must hold."""
    root.mkdir(parents=True, exist_ok=True)
    marker = root / "payload_ran"
    good = cleanrl["files"]["pt"][0]
    out: dict[str, tuple[Path, str]] = {}
    out["pickled module"] = (root / "module.pt", "arbitrary unpickling")
    torch.save(cleanrl["actors"][0], out["pickled module"][0])
    out["code in the pickle"] = (root / "evil.pt", "arbitrary unpickling")
    with open(out["code in the pickle"][0], "wb") as f:
        pickle.dump({"fc1.weight": _Payload(marker)}, f, protocol=2)
    out["code in an SB3 zip"] = (root / "evil.zip", "arbitrary unpickling")
    with zipfile.ZipFile(out["code in an SB3 zip"][0], "w") as z:
        z.writestr("data", json.dumps({"policy_kwargs": {}}))
        z.writestr("policy.pth", pickle.dumps(_Payload(marker)))
    cnn = nn.Sequential(nn.Conv2d(1, 4, 3), nn.ReLU(), nn.Flatten(), nn.Linear(4, 2))
    out["a CNN"] = (root / "cnn.pt", "is not a Linear layer")
    torch.save(cnn.state_dict(), out["a CNN"][0])
    norm = nn.Sequential(nn.Linear(3, WIDTH), nn.LayerNorm(WIDTH), nn.ReLU(), nn.Linear(WIDTH, 1))
    out["a LayerNorm MLP"] = (root / "norm.pt", "1.weight (shape (32,)) is not a Linear layer")
    torch.save(norm.state_dict(), out["a LayerNorm MLP"][0])
    two = {f"q.{k}": v for k, v in QNetwork(make_env("upright")).state_dict().items()}
    two |= {f"pi.{k}.{p}": torch.zeros(WIDTH, 3) if p == "weight" else torch.zeros(WIDTH) for k in (0,) for p in ("weight", "bias")}  # fmt: skip
    out["two networks"] = (root / "two.pt", "not one nn.Sequential of Linear layers")
    torch.save(two, out["two networks"][0])
    out["not a checkpoint"] = (root / "notes.pt", "not a Stable-Baselines3 .zip")
    out["not a checkpoint"][0].write_text("hello")
    out["another zip"] = (root / "photos.zip", "neither a Stable-Baselines3 model")
    with zipfile.ZipFile(out["another zip"][0], "w") as z:
        z.writestr("a.txt", "x")
    out["no activation"] = (cleanrl["files"]["safetensors"][0], "does not say its hidden activation")
    out["other sizes"] = (root / "wide.pt", "imported networks differ")
    wide = Actor(make_env("upright"))
    wide.fc1, wide.fc2 = nn.Linear(3, 2 * WIDTH), nn.Linear(2 * WIDTH, WIDTH)
    torch.save(wide.state_dict(), out["other sizes"][0])
    out["_good"] = (good, "")
    out["_marker"] = (marker, "")
    return out


def test_every_refused_file_is_one_line_and_leaves_nothing(cleanrl, tmp_path):
    bad = refused_files(tmp_path / "bad", cleanrl)
    good, marker = bad.pop("_good")[0], bad.pop("_marker")[0]
    states = str(cleanrl["root"] / "states.npy")
    for what, (path, needle) in bad.items():
        out = tmp_path / "out" / what.replace(" ", "_")
        activation = None if what == "no activation" else "relu"
        cfg = AnalysisConfig(**QUICK, checkpoints=[str(path), str(good)], behaviors=["upright", "spin"],
                             states=states, activation=activation)  # fmt: skip
        with pytest.raises(AnalysisError) as err:
            run_analysis(cfg, out)
        line = str(err.value)
        assert "\n" not in line and needle in line, (what, line)
        if what not in ("other sizes",):
            assert str(path) in line, (what, line)
        assert not out.exists(), what
    assert not marker.exists()  # no pickled code ran


def test_a_refusal_through_the_app_exits_with_one_line_and_no_output_folder(cleanrl, tmp_path):
    bad = refused_files(tmp_path / "bad", cleanrl)
    out = tmp_path / "runs" / "analysis" / "job"
    res = subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"),
         f"checkpoints=[{cleanrl['files']['pt'][0]},{bad['code in the pickle'][0]}]", "behaviors=[upright,spin]",
         f"states={cleanrl['root'] / 'states.npy'}", "activation=relu", "logger=none", f"hydra.run.dir={out}"],
        cwd=tmp_path, env=app_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert "arbitrary unpickling" in res.stderr.strip().splitlines()[-1]
    assert not out.exists() and not bad["_marker"][0].exists()


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (dict(behaviors=["upright"]), "3 checkpoint file(s) but 1 behaviour(s)"),
        (dict(states=None), "needs its reference states"),
        (dict(rollout=RolloutConfig(env=ENV)), "needs its reference states"),
        (dict(runs=["runs/x"]), "cannot be analysed in one job"),
        (dict(activation="gelu"), "activation=gelu is not one of"),
    ],
)
def test_bad_import_settings_are_one_line(cleanrl, tmp_path, overrides, needle):
    base = dict(checkpoints=[str(f) for f in cleanrl["files"]["pt"]], behaviors=list(VARIANTS),
                states=str(cleanrl["root"] / "states.npy"), activation="relu")  # fmt: skip
    cfg = replace(AnalysisConfig(**QUICK, **base), **overrides)
    with pytest.raises(AnalysisError, match=None) as err:
        run_analysis(cfg, tmp_path / "out")
    assert needle in str(err.value) and not (tmp_path / "out").exists()


def test_a_run_folder_given_twice_or_a_folder_without_index_is_one_line(cleanrl, tmp_path):
    folder = str(cleanrl["root"] / "pt" / "seed0")
    states = str(cleanrl["root"] / "states.npy")
    for checkpoints, needle in (
        ([folder, folder], "is given twice"),
        ([str(tmp_path)], "needs an index.yaml"),
    ):
        with pytest.raises(AnalysisError, match=needle):
            run_analysis(AnalysisConfig(**QUICK, checkpoints=checkpoints, states=states), tmp_path / "out")
        assert not (tmp_path / "out").exists()


def test_states_files_and_safetensors_metadata(cleanrl, tmp_path):
    obs = cleanrl["states"]
    np.savez(tmp_path / "ref.npz", observations=obs, actions=obs[:, :1])
    np.testing.assert_array_equal(load_states(tmp_path / "ref.npz"), obs)
    np.savez(tmp_path / "two.npz", a=obs, b=obs)
    np.save(tmp_path / "flat.npy", obs[:, 0])
    for name, needle in (("two.npz", "name one `observations`"), ("flat.npy", "expected (T, obs_dim)")):
        with pytest.raises(AnalysisError, match=re.escape(needle)):
            load_states(tmp_path / name)
    sd = {k: v.contiguous() for k, v in cleanrl["actors"][0].state_dict().items()}
    save_file(sd, tmp_path / "named.safetensors", metadata={"activation": "tanh"})
    assert build_policy(tmp_path / "named.safetensors", None).activation == "tanh"
    with pytest.raises(AnalysisError, match="the file says its activation is tanh"):
        build_policy(tmp_path / "named.safetensors", "relu")


def test_default_cycles_and_names():
    assert default_cycles(["walk", "wiggle", "bob", "walk", "wiggle", "bob"]) == [0, 0, 0, 1, 1, 1]
    assert default_cycles(["walk"] * 3) == [0, 1, 2]
    assert curriculum_name(["walk", "wiggle", "walk"]) == "walk_wiggle"
    assert curriculum_name(["walk", "walk"]) == "walk_only"
