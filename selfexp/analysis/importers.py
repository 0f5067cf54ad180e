"""Other people's checkpoints as analysis runs: Stable-Baselines3 zips, PyTorch state dicts, TorchRL modules, safetensors.

`checkpoints=[a.zip,b.zip,c.zip] behaviors=[walk,wiggle,bob]` makes one run of the files in that order;
`checkpoints=[dir_a,dir_b]` makes one run per folder from its `index.yaml` (files, behaviours, condition). Each
file becomes an `ImportedCheckpoint`, a `rundir.Checkpoint` that carries its own network (an MLP rebuilt from the
state dict's chain of Linear layers) and its own reference states, so the analysis downstream (tables, figures,
statistics, report, dashboard, the continual-vs-control comparison) is the run-directory code path unchanged.

Nothing is unpickled: SB3's `policy.pth` and PyTorch files go through `torch.load(weights_only=True)`, SB3's
`data` member is read as JSON, safetensors as safetensors. Every file is read and checked before any work starts.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from pickle import UnpicklingError  # the error type of torch's weights-only unpickler; nothing here unpickles

import numpy as np
import torch
import yaml
from torch import nn

from selfexp import rundir
from selfexp.analysis.discovery import check_comparable
from selfexp.policy import ACTIVATIONS, HiddenLayer
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.runs import CONTINUAL, CONTROL, RunInfo, condition_of

INDEX_FILES = ("index.yaml", "index.yml", "index.json")
INDEX_KEYS = ("files", "behaviors", "cycles", "condition", "curriculum", "seed", "activation", "robot")
# SB3's activation_fn defaults (stable_baselines3 2.x): SAC and TD3 policies ReLU, the on-policy ActorCriticPolicy Tanh
SB3_DEFAULT_ACTIVATION = {"sac": "relu", "td3": "relu", "common": "tanh"}
TORCH_ACTIVATION_NAMES = {"ReLU": "relu", "Tanh": "tanh", "ELU": "elu", "LeakyReLU": "leaky_relu"}
ROBOT_EXTERNAL = "external"
# how a head's output becomes an env action: tanh-squashed to the action bounds (SAC, TD3, TorchRL's TanhNormal /
# TanhDelta) or the Gaussian mean clipped to them (PPO)
SQUASH, CLIP = "squash", "clip"
SB3_FEATURES = ("features_extractor.", "pi_features_extractor.", "actor.features_extractor.")


@dataclass
class ImportedPolicy:
    """The actor read from one file: its MLP, where it came from, and how its head becomes an action."""

    net: ImportedMLP
    file: Path
    format: str  # sb3, torch, safetensors
    layout: str  # which key layout was recognised (sb3_sac, cleanrl, torchrl, ...)
    activation: str
    action: str = SQUASH
    action_scale: torch.Tensor | None = None  # CleanRL's buffers, when the file has them
    action_bias: torch.Tensor | None = None
    sha256: str = ""

    @property
    def hidden_sizes(self) -> list[int]:
        return [layer.linear.out_features for layer in self.net.hidden_layers()]

    def act(self, obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """The deterministic env action for one observation, in float32 as SB3's predict() and CleanRL's actor."""
        with torch.no_grad():
            out = self.net(torch.as_tensor(obs, dtype=torch.float32)[None])[0]
        act_dim = low.shape[0]
        if out.shape[0] not in (act_dim, 2 * act_dim):
            raise AnalysisError(
                f"{self.file}: the network's head gives {out.shape[0]} outputs; the env's action space has "
                f"{act_dim} dimensions (the head must give {act_dim}, or {2 * act_dim} for loc and scale)"
            )
        loc = out[:act_dim]
        low, high = np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)
        if self.action == CLIP:
            return np.clip(loc.numpy(), low, high)
        a = torch.tanh(loc)
        if self.action_scale is not None and self.action_bias is not None:
            return (a * self.action_scale + self.action_bias).numpy()
        return low + 0.5 * (a.numpy() + 1.0) * (high - low)


class ImportedMLP(nn.Module):
    """Hidden layers `hidden_0..` (selfexp.policy.HiddenLayer: Linear then the activation) and a Linear head."""

    def __init__(self, hidden: Sequence[tuple[torch.Tensor, torch.Tensor]], head: tuple[torch.Tensor, torch.Tensor],
                 activation: str):  # fmt: skip
        super().__init__()
        self.depth = len(hidden)
        for i, (w, b) in enumerate(hidden):
            layer = HiddenLayer(w.shape[1], w.shape[0], activation)
            layer.linear.weight.data.copy_(w)
            layer.linear.bias.data.copy_(b)
            self.add_module(f"hidden_{i}", layer)
        self.head = nn.Linear(head[0].shape[1], head[0].shape[0])
        self.head.weight.data.copy_(head[0])
        self.head.bias.data.copy_(head[1])
        self.eval()

    def hidden_layers(self) -> list[HiddenLayer]:
        return [getattr(self, f"hidden_{i}") for i in range(self.depth)]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = obs
        for layer in self.hidden_layers():
            h = layer(h)
        return self.head(h)

    @torch.no_grad()
    def hidden_activations(self, obs: torch.Tensor) -> dict[str, torch.Tensor]:
        out, h = {}, obs
        for i, layer in enumerate(self.hidden_layers()):
            h = layer(h)
            out[f"hidden_{i}"] = h
        return out


@dataclass(frozen=True)
class ImportedCheckpoint(rundir.Checkpoint):
    """A checkpoint from an external file: named like a run directory's phase folder, with its own network and states."""

    policy: ImportedPolicy | None = field(default=None, compare=False, repr=False)
    observations: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def name(self) -> str:
        return rundir.attempt_dirname(self.index, self.cycle, self.behavior, self.attempt)

    def reference(self) -> dict[str, np.ndarray]:
        if self.observations is None:
            raise FileNotFoundError(f"{self.path}: no reference states were given for this checkpoint")
        return {"observations": self.observations}

    def load_policy(self) -> nn.Module:
        assert self.policy is not None
        return self.policy.net


# ---------------------------------------------------------------------------------------------- reading files


def _refuse(path: Path, why: str) -> AnalysisError:
    return AnalysisError(f"{path}: {why}")


def detect_format(path: Path) -> str:
    """`sb3`, `torch` or `safetensors`, from the file's bytes (never its name)."""
    if not path.is_file():
        raise _refuse(path, "no such checkpoint file")
    with path.open("rb") as f:
        head = f.read(16)
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
        except (zipfile.BadZipFile, OSError) as exc:
            raise _refuse(path, f"a damaged zip archive ({exc})") from None
        if "policy.pth" in names and "data" in names:
            return "sb3"
        if any(n == "data.pkl" or n.endswith("/data.pkl") for n in names):
            return "torch"
        raise _refuse(
            path,
            "a zip archive that is neither a Stable-Baselines3 model (data + policy.pth) nor a PyTorch file "
            f"(.../data.pkl); members: {', '.join(names[:6])}",
        )
    if len(head) >= 9:
        n = int.from_bytes(head[:8], "little")
        if head[8:9] == b"{" and 0 < n <= path.stat().st_size - 8:
            return "safetensors"
    if head[:1] == b"\x80":  # a pickle stream: PyTorch's legacy format, read by the weights-only unpickler
        return "torch"
    raise _refuse(
        path,
        f"not a Stable-Baselines3 .zip, a PyTorch state dict (.pt/.pth) or a safetensors file "
        f"(it starts with {head[:8]!r})",
    )


def _weights_only_load(data: bytes | Path, path: Path):
    try:
        src = io.BytesIO(data) if isinstance(data, bytes) else str(data)
        with (
            warnings.catch_warnings()
        ):  # torch warns about pickle protocols; the file is refused or read either way
            warnings.simplefilter("ignore", UserWarning)
            return torch.load(src, weights_only=True, map_location="cpu")
    except (UnpicklingError, RuntimeError, AttributeError, ValueError, EOFError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        why = next(
            (ln for ln in lines if "Unsupported global" in ln), lines[0] if lines else type(exc).__name__
        )
        raise _refuse(
            path,
            f"refused: reading it would need arbitrary unpickling ({why[:160]}); save the actor's "
            "state_dict() (torch.save(actor.state_dict(), path)) or safetensors instead",
        ) from None


def flatten_tensors(obj, prefix: str = "") -> dict[str, torch.Tensor]:
    """Tensors of a state dict, or of nested dicts / tuples of state dicts (CleanRL saves tuples), by dotted key."""
    out: dict[str, torch.Tensor] = {}
    if isinstance(obj, torch.Tensor):
        out[prefix.rstrip(".")] = obj
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            out |= flatten_tensors(v, f"{prefix}{k}.")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            out |= flatten_tensors(v, f"{prefix}{i}.")
    return out


def _sb3_hints(data: dict) -> tuple[str | None, str | None]:
    """(algorithm family, activation) from an SB3 zip's `data` JSON: policy_class's module and policy_kwargs."""
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    family = next((f for f in SB3_DEFAULT_ACTIVATION if f".{f}." in f"{module}."), None)
    kwargs = data.get("policy_kwargs") or {}
    act = kwargs.get("activation_fn") if isinstance(kwargs, dict) else None
    if act is None:
        return family, SB3_DEFAULT_ACTIVATION.get(family) if family else None
    name = re.search(r"\.(\w+)'?>?$", str(act))
    cls = name.group(1) if name else str(act)
    if cls not in TORCH_ACTIVATION_NAMES:
        raise AnalysisError(
            f"activation_fn {act} is not one the analysis rebuilds ({', '.join(TORCH_ACTIVATION_NAMES)})"
        )
    return family, TORCH_ACTIVATION_NAMES[cls]


def read_state_dict(path: Path) -> tuple[str, dict[str, torch.Tensor], str | None]:
    """(format, flat tensors, activation the file states or None), without executing pickled code."""
    fmt = detect_format(path)
    said = None
    if fmt == "sb3":
        try:
            with zipfile.ZipFile(path) as z:
                raw, data_text = z.read("policy.pth"), z.read("data")
        except (zipfile.BadZipFile, OSError) as exc:
            raise _refuse(path, f"a damaged Stable-Baselines3 zip ({exc})") from None
        try:
            data = json.loads(data_text)
        except ValueError as exc:
            raise _refuse(path, f"its `data` member is not JSON ({exc})") from None
        try:
            _, said = _sb3_hints(data if isinstance(data, dict) else {})
        except AnalysisError as exc:
            raise _refuse(path, str(exc)) from None
        tensors = flatten_tensors(_weights_only_load(raw, path))
    elif fmt == "torch":
        tensors = flatten_tensors(_weights_only_load(path, path))
    else:
        from safetensors import SafetensorError, safe_open

        try:
            with safe_open(str(path), framework="pt") as f:
                tensors = {k: f.get_tensor(k) for k in f.keys()}
                said = (f.metadata() or {}).get("activation")
        except (SafetensorError, OSError, ValueError) as exc:
            raise _refuse(path, f"corrupt safetensors file ({exc})") from None
    if not tensors:
        raise _refuse(path, f"holds no tensors (read as {fmt}); a state dict of the actor is needed")
    return fmt, tensors, said


# ---------------------------------------------------------------------------------------------- finding the MLP


@dataclass
class Layout:
    """Which modules of a state dict are the actor: the hidden Linear chain, the head, and what else belongs to it."""

    name: str
    hidden: list[str]
    head: str
    scope: list[str]  # key prefixes owned by the actor: every tensor under them must be accounted for
    extras: list[str] = field(default_factory=list)  # keys under the scope that are not part of the MLP
    action: str = SQUASH


def _is_linear(sd: Mapping[str, torch.Tensor], name: str) -> bool:
    w, b = sd.get(f"{name}.weight"), sd.get(f"{name}.bias")
    return w is not None and w.ndim == 2 and b is not None and b.ndim == 1 and b.shape[0] == w.shape[0]


def _numbered(sd: Mapping[str, torch.Tensor], prefix: str) -> list[str]:
    """The Linear modules `prefix0`, `prefix2`, ... of an nn.Sequential, by index."""
    idx = {int(m.group(1)) for k in sd if (m := re.fullmatch(re.escape(prefix) + r"(\d+)\.weight", k))}
    return [f"{prefix}{i}" for i in sorted(idx) if _is_linear(sd, f"{prefix}{i}")]


def _chain(sd: Mapping[str, torch.Tensor], prefix: str) -> list[str]:
    """A Sequential's Linear modules, refused when there are none."""
    chain = _numbered(sd, prefix)
    if not chain:
        raise AnalysisError(f"no Linear layers under {prefix or '(top level)'}")
    return chain


def _prefixes(sd: Mapping[str, torch.Tensor], suffix: str) -> list[str]:
    """Every key prefix P with P + suffix in the state dict (P empty or ending with a dot), sorted."""
    return sorted(
        k[: -len(suffix)] for k in sd if k.endswith(suffix) and (k == suffix or k[-len(suffix) - 1] == ".")
    )


def _prefix_of(sd: Mapping[str, torch.Tensor], suffix: str) -> str | None:
    hits = _prefixes(sd, suffix)
    return hits[0] if hits else None


def find_layout(sd: Mapping[str, torch.Tensor], fmt: str) -> Layout:
    """Recognise the actor in a flat state dict, or refuse with what was found."""
    if fmt == "sb3":
        extractor = sorted({k.split(".")[0] for k in sd if k.startswith(SB3_FEATURES)})
        if extractor:
            raise AnalysisError(
                f"the policy has a features extractor with weights ({', '.join(extractor)}: a CNN or custom "
                "network), not an MLP on the observations"
            )
        if "actor.latent_pi.0.weight" in sd and _is_linear(sd, "actor.mu"):
            return Layout("sb3_sac", _numbered(sd, "actor.latent_pi."), "actor.mu", ["actor."],
                          ["actor.log_std.weight", "actor.log_std.bias", "actor.log_std"])  # fmt: skip
        if "actor.mu.0.weight" in sd:
            chain = _chain(sd, "actor.mu.")
            return Layout("sb3_td3", chain[:-1], chain[-1], ["actor."])
        if "mlp_extractor.policy_net.0.weight" in sd and _is_linear(sd, "action_net"):
            return Layout("sb3_ppo", _numbered(sd, "mlp_extractor.policy_net."), "action_net",
                          ["mlp_extractor.policy_net.", "action_net.", "log_std"], ["log_std"], CLIP)  # fmt: skip
        raise AnalysisError(
            "a Stable-Baselines3 policy whose actor is none of SAC (actor.latent_pi + actor.mu), TD3 (actor.mu) or "
            f"PPO (mlp_extractor.policy_net + action_net); keys: {', '.join(list(sd)[:6])}"
        )
    p = _prefix_of(sd, "hidden_0.linear.weight")
    if p is not None:  # selfexp's own PolicyNet
        norms = [k for k in sd if k.startswith(p) and ".norm." in k]
        if norms:
            raise AnalysisError(f"{norms[0]}: a LayerNorm inside the hidden layers; only plain MLPs are read")
        hidden, i = [], 0
        while _is_linear(sd, f"{p}hidden_{i}.linear"):
            hidden.append(f"{p}hidden_{i}.linear")
            i += 1
        head = f"{p}head" if _is_linear(sd, f"{p}head") else f"{p}head_mu"
        return Layout(
            "selfexp", hidden, head, [p] if p else [""], [f"{p}head_log_std.weight", f"{p}head_log_std.bias"]
        )
    heads = [
        q for q in _prefixes(sd, "fc1.weight") if any(_is_linear(sd, f"{q}{h}") for h in ("fc_mean", "fc_mu"))
    ]
    if heads:  # CleanRL's Actor (alone, or first of the tuple of state dicts CleanRL saves)
        p = heads[0]
        hidden, i = [], 1
        while _is_linear(sd, f"{p}fc{i}"):
            hidden.append(f"{p}fc{i}")
            i += 1
        head = f"{p}fc_mean" if _is_linear(sd, f"{p}fc_mean") else f"{p}fc_mu"
        extras = [f"{p}fc_logstd.weight", f"{p}fc_logstd.bias", f"{p}action_scale", f"{p}action_bias"]
        return Layout("cleanrl", hidden, head, [p] if p else [""], extras)
    p = _prefix_of(sd, "actor_mean.0.weight")
    if p is not None:  # CleanRL's PPO agent
        chain = _chain(sd, f"{p}actor_mean.")
        return Layout("cleanrl_ppo", chain[:-1], chain[-1], [f"{p}actor_mean.", f"{p}actor_logstd"],
                      [f"{p}actor_logstd"], CLIP)  # fmt: skip
    # anything else (TorchRL's TensorDictModule / ProbabilisticActor, a bare nn.Sequential): one Sequential of Linears
    linears = sorted({k[: -len(".weight")] for k in sd if k.endswith(".weight") and _is_linear(sd, k[:-7])})
    groups = sorted({m.rsplit(".", 1)[0] if "." in m else "" for m in linears})
    if len(groups) != 1 or not linears:
        found = ", ".join(f"{g or '(top level)'}" for g in groups) or "no Linear layers"
        raise AnalysisError(
            f"no known actor layout (SB3, CleanRL fc1..fc_mean, TorchRL module.0..., selfexp hidden_i) and not one "
            f"nn.Sequential of Linear layers (found Linear layers under: {found}); save the actor's state dict alone"
        )
    chain = _chain(sd, f"{groups[0]}." if groups[0] else "")
    if len(chain) != len(linears):
        raise AnalysisError(
            f"Linear layers {', '.join(linears)} are not numbered like an nn.Sequential, so their order is unknown"
        )
    name = "torchrl" if next(iter(sd)).startswith("module.") else "sequential"
    return Layout(name, chain[:-1], chain[-1], [""])


def build_policy(path: Path, activation: str | None) -> ImportedPolicy:
    """Read one file into an ImportedPolicy; one line naming the problem otherwise."""
    fmt, sd, said = read_state_dict(path)
    try:
        layout = find_layout(sd, fmt)
    except AnalysisError as exc:
        raise _refuse(path, str(exc)) from None
    modules = [*layout.hidden, layout.head]
    used = {f"{m}.{p}" for m in modules for p in ("weight", "bias")} | set(layout.extras)
    stray = [k for k in sd if any(k.startswith(s) for s in layout.scope) and k not in used]
    if stray:
        k = stray[0]
        raise _refuse(
            path,
            f"{k} (shape {tuple(sd[k].shape)}) is not a Linear layer of the actor's chain ({layout.name}: "
            f"{', '.join(modules)}); the analysis reads MLPs of Linear layers and one activation",
        )
    if not layout.hidden:
        raise _refuse(path, f"the actor ({layout.name}) has no hidden layer, only the head {layout.head}")
    for a, b in zip(modules, modules[1:], strict=False):
        if sd[f"{b}.weight"].shape[1] != sd[f"{a}.weight"].shape[0]:
            raise _refuse(
                path,
                f"the Linear layers do not chain: {b} takes {sd[f'{b}.weight'].shape[1]} inputs, {a} gives "
                f"{sd[f'{a}.weight'].shape[0]}",
            )
    if said is not None and said not in ACTIVATIONS:
        raise _refuse(
            path,
            f"its metadata names activation {said!r}, which the analysis does not rebuild ({', '.join(ACTIVATIONS)})",
        )
    if activation is not None and said is not None and activation != said:
        raise _refuse(path, f"activation={activation} was given, but the file says its activation is {said}")
    act = said or activation
    if act is None:
        raise _refuse(
            path,
            f"the file does not say its hidden activation ({layout.name}); name it with activation=... "
            f"(one of {', '.join(ACTIVATIONS)})",
        )
    if act not in ACTIVATIONS:
        raise AnalysisError(f"activation={act} is not one of {', '.join(ACTIVATIONS)}")
    tensor = {k: v.detach().to(torch.float32) for k, v in sd.items()}
    net = ImportedMLP([(tensor[f"{m}.weight"], tensor[f"{m}.bias"]) for m in layout.hidden],
                      (tensor[f"{layout.head}.weight"], tensor[f"{layout.head}.bias"]), act)  # fmt: skip
    scale = next((tensor[k] for k in layout.extras if k.endswith("action_scale") and k in tensor), None)
    bias = next((tensor[k] for k in layout.extras if k.endswith("action_bias") and k in tensor), None)
    return ImportedPolicy(net, path, fmt, layout.name, act, layout.action, scale, bias, sha256_of(path))


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------- runs and states


@dataclass
class RunSpec:
    """One imported run before its files are read: where it is, its files in order, and what they trained."""

    path: Path
    files: list[Path]
    behaviors: list[str]
    cycles: list[int]
    index: dict


def default_cycles(behaviors: Sequence[str]) -> list[int]:
    """A new cycle each time the first behaviour comes round again (walk, wiggle, walk -> 0, 0, 1; a control 0, 1, 2)."""
    out, c = [], -1
    for b in behaviors:
        c += b == behaviors[0]
        out.append(c)
    return out


def _spec(path: Path, files: Sequence, behaviors: Sequence, index: dict, where: str) -> RunSpec:
    if not files:
        raise AnalysisError(f"{where}: lists no checkpoint files")
    if len(behaviors) != len(files):
        raise AnalysisError(
            f"{where}: {len(files)} checkpoint file(s) but {len(behaviors)} behaviour(s); give one behaviour per "
            "file, in training order (behaviors=[walk,wiggle,...])"
        )
    if len(files) < 2:
        raise AnalysisError(f"{where}: has 1 checkpoint; the analysis needs at least two per run")
    cycles = index.get("cycles")
    cycles = default_cycles([str(b) for b in behaviors]) if cycles is None else [int(c) for c in cycles]
    if (
        len(cycles) != len(files)
        or any(b < a for a, b in zip(cycles, cycles[1:], strict=False))
        or min(cycles) < 0
    ):
        raise AnalysisError(f"{where}: cycles={cycles} must be one non-decreasing cycle >= 0 per file")
    return RunSpec(path, [Path(f) for f in files], [str(b) for b in behaviors], cycles, index)


def read_index(folder: Path) -> RunSpec:
    """A folder's index.yaml: files (relative to the folder), behaviors, and optionally cycles, condition, ..."""
    path = next((folder / n for n in INDEX_FILES if (folder / n).is_file()), None)
    if path is None:
        raise AnalysisError(f"{folder}: a checkpoints folder needs an {INDEX_FILES[0]} (files, behaviors)")
    try:
        index = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{path}: unreadable index ({str(exc).splitlines()[0]})") from None
    if not isinstance(index, dict):
        raise AnalysisError(f"{path}: must be a mapping with files and behaviors")
    unknown = sorted(set(index) - set(INDEX_KEYS))
    if unknown:
        raise AnalysisError(f"{path}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(INDEX_KEYS)})")
    if index.get("condition") not in (None, CONTINUAL, CONTROL):
        raise AnalysisError(f"{path}: condition={index['condition']!r} must be {CONTINUAL} or {CONTROL}")
    files = [folder / f for f in index.get("files") or []]
    return _spec(folder, files, index.get("behaviors") or [], index, str(path))


def run_specs(checkpoints: Sequence[str], behaviors: Sequence[str]) -> list[RunSpec]:
    """`checkpoints=` as runs: all files (one run, `behaviors=` beside them) or all folders with an index."""
    paths = [Path(p).expanduser() for p in checkpoints]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise AnalysisError(f"checkpoints entry {missing[0]!r}: no such file or folder")
    dirs = [p.is_dir() for p in paths]
    if all(dirs):
        if behaviors:
            raise AnalysisError(
                "behaviors=[...] goes with a list of files; a folder's index.yaml lists its own"
            )
        specs = [read_index(p) for p in paths]
        labels = [f"{p.resolve().parent.name}/{p.resolve().name}" for p in paths]
        twice = sorted({x for x in labels if labels.count(x) > 1})
        if twice:
            raise AnalysisError(f"checkpoints=[...]: run {twice[0]} is given twice (each folder is one run)")
        return specs
    if any(dirs):
        raise AnalysisError(
            "checkpoints=[...] mixes files and folders: give the files of one run, or one folder (with an "
            "index.yaml) per run"
        )
    parent = Path(os.path.commonpath([p.resolve().parent for p in paths]))
    index = {"files": [str(p) for p in paths], "behaviors": list(behaviors)}
    return [_spec(parent, paths, behaviors, index, "checkpoints=[...]")]


def curriculum_name(behaviors: Sequence[str]) -> str:
    """selfexp's curriculum names: walk_wiggle_bob, or walk_only for one behaviour."""
    unique = list(dict.fromkeys(behaviors))
    return "_".join(unique) if len(unique) > 1 else f"{unique[0]}_only"


def load_states(path: str | os.PathLike) -> np.ndarray:
    """A (T, obs_dim) float array from a .npy, or an .npz's one array (or its `observations`); never pickled."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise AnalysisError(f"states={path}: no such file (a .npy or .npz array of T x obs_dim states)")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise AnalysisError(f"states={path}: not a .npy/.npz array ({str(exc).splitlines()[0]})") from None
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            keys = list(data.files)
            key = "observations" if "observations" in keys else keys[0] if len(keys) == 1 else None
            if key is None:
                raise AnalysisError(
                    f"states={path}: holds arrays {', '.join(keys)}; name one `observations` or keep one array"
                )
            data = data[key]
    arr = np.asarray(data)
    if arr.ndim != 2 or arr.shape[0] < 1 or not np.issubdtype(arr.dtype, np.number):
        raise AnalysisError(f"states={path}: shape {arr.shape} ({arr.dtype}); expected (T, obs_dim) numbers")
    if not np.isfinite(arr).all():
        raise AnalysisError(f"states={path}: contains NaN or inf")
    return np.ascontiguousarray(arr, dtype=np.float32)


def rollout(policy: ImportedPolicy, env_id: str, steps: int, seeds: Sequence[int]) -> np.ndarray:
    """Observations of `steps` steps per seed under the deterministic policy (reset with the seed, again at episode ends)."""
    import gymnasium as gym

    try:
        env = gym.make(env_id)
    except Exception as exc:  # gymnasium raises its own error types for unknown ids and missing extras
        raise AnalysisError(f"rollout.env={env_id}: cannot make it ({str(exc).splitlines()[0]})") from None
    try:
        obs_space, act_space = env.observation_space, env.action_space
        if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
            raise AnalysisError(f"rollout.env={env_id}: observations {obs_space} are not a flat Box")
        if not isinstance(act_space, gym.spaces.Box) or len(act_space.shape) != 1:
            raise AnalysisError(f"rollout.env={env_id}: actions {act_space} are not a flat Box")
        n_in = policy.net.hidden_0.linear.in_features
        if obs_space.shape[0] != n_in:
            raise AnalysisError(
                f"{policy.file}: the network takes {n_in} inputs, {env_id} observes {obs_space.shape[0]}"
            )
        low, high = act_space.low, act_space.high
        out = []
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            for _ in range(steps):
                out.append(np.asarray(obs, dtype=np.float32))
                action = policy.act(obs, low, high).astype(act_space.dtype)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    obs, _ = env.reset()
        return np.stack(out)
    finally:
        env.close()


def report_line(record: dict) -> str:
    """One sentence for the report: how many files of which formats, and where the reference states came from."""
    ckpts = [c for r in record["runs"] for c in r["checkpoints"]]
    layouts = ", ".join(sorted({f"{c['format']} ({c['layout']})" for c in ckpts}))
    st = record["states"]
    where = (f"the file {st['file']} ({st['shape'][0]} states, sha256 {st['sha256'][:12]})" if "file" in st else
             f"rollouts of {st['env']}: {st['steps']} steps for each of seeds {st['seeds']} per checkpoint, pooled")  # fmt: skip
    return f"Imported checkpoints: {len(ckpts)} files, {layouts}; reference states from {where}."


def check_settings(cfg) -> None:
    """The import keys together: checkpoints with states or a rollout env, never with runs=."""
    ro = cfg.rollout
    if not cfg.checkpoints:
        if cfg.behaviors or cfg.states or ro.env or cfg.activation:
            raise AnalysisError("behaviors, states, activation and rollout.env go with checkpoints=[...]")
        return
    if cfg.runs or cfg.study:
        raise AnalysisError("checkpoints=[...] and runs=[...] (or +experiment) cannot be analysed in one job")
    if bool(cfg.states) == bool(ro.env):
        raise AnalysisError(
            "checkpoints=[...] needs its reference states: states=FILE.npy (T x obs_dim) or rollout.env=ENV_ID "
            "(a Gymnasium env rolled out with each checkpoint's deterministic policy), one of the two"
        )
    if ro.env and (ro.steps < 1 or not ro.seeds):
        raise AnalysisError(
            f"rollout.steps={ro.steps} must be >= 1 and rollout.seeds={list(ro.seeds)} non-empty"
        )


@dataclass
class ImportedRuns:
    """What import_runs gives the app: the runs, the user's state pool (None with rollouts) and the record."""

    runs: list[RunInfo]
    states: np.ndarray | None
    record: dict


def import_runs(cfg) -> ImportedRuns:
    """Read every file, check the runs fit together, then gather the reference states (file or rollouts)."""
    specs = run_specs(list(cfg.checkpoints), list(cfg.behaviors))
    policies = [[build_policy(f, s.index.get("activation", cfg.activation)) for f in s.files] for s in specs]
    sizes = {(p.net.hidden_0.linear.in_features, tuple(p.hidden_sizes)) for ps in policies for p in ps}
    if len(sizes) > 1:
        first, other = sorted(sizes)[:2]
        raise AnalysisError(
            f"imported networks differ (inputs, hidden sizes): {first} vs {other}; analyse each kind separately"
        )
    ((obs_dim, hidden),) = sizes
    states = None
    record: dict = {"runs": []}
    if cfg.states:
        states = load_states(cfg.states)
        if states.shape[1] != obs_dim:
            raise AnalysisError(
                f"states={cfg.states}: {states.shape[1]} values per state; the networks take {obs_dim}"
            )
        record["states"] = {"file": str(cfg.states), "sha256": sha256_of(Path(cfg.states).expanduser()),
                            "shape": list(states.shape)}  # fmt: skip
    else:
        import gymnasium

        ro = cfg.rollout
        record["states"] = {"env": ro.env, "steps": int(ro.steps), "seeds": [int(s) for s in ro.seeds],
                            "gymnasium": gymnasium.__version__}  # fmt: skip
    runs = []
    for spec, pols in zip(specs, policies, strict=True):
        robot = str(spec.index.get("robot") or cfg.rollout.env or ROBOT_EXTERNAL)
        unique = list(dict.fromkeys(spec.behaviors))
        curriculum = {"name": str(spec.index.get("curriculum") or curriculum_name(spec.behaviors)),
                      "behaviors": unique, "cycles": spec.cycles[-1] + 1}  # fmt: skip
        if spec.index.get("condition"):
            curriculum["control"] = spec.index["condition"] == CONTROL
        manifest = {
            "seed": spec.index.get("seed"),
            "robot": {"name": robot, "obs_dim": obs_dim},
            "network": {
                "depth": len(hidden),
                "width": hidden[0],
                "hidden_sizes": list(hidden),
                "activation": pols[0].activation,
            },  # fmt: skip
            "curriculum": curriculum,
            "imported": True,
        }
        ckpts = []
        for i, (pol, behavior, cycle) in enumerate(zip(pols, spec.behaviors, spec.cycles, strict=True)):
            obs = (
                None
                if cfg.states
                else rollout(pol, cfg.rollout.env, int(cfg.rollout.steps), cfg.rollout.seeds)
            )
            meta = {"file": str(pol.file), "format": pol.format, "layout": pol.layout, "sha256": pol.sha256}
            ckpts.append(ImportedCheckpoint(run=spec.path, path=pol.file, index=i, cycle=cycle, behavior=behavior,
                                            attempt=0, status=rundir.SUCCESS, meta=meta, policy=pol,
                                            observations=obs))  # fmt: skip
        run = RunInfo(path=spec.path, manifest=manifest, train_config=dict(spec.index),
                      condition=condition_of(manifest), checkpoints=ckpts)  # fmt: skip
        runs.append(run)
        record["runs"].append({"run": run.label, "activation": pols[0].activation,
                               "checkpoints": [{"name": c.name, **c.meta} for c in ckpts]})  # fmt: skip
    check_comparable(runs)
    return ImportedRuns(runs, states, record)
