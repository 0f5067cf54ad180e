"""An actor read from another program's checkpoint file, rebuilt as an MLP the analysis runs like its own.

`build_policy` reads one file (selfexp.analysis.checkpoint_formats), finds its actor (selfexp.analysis.actor_layouts)
and checks it is a plain chain of Linear layers with one activation; an `ImportedCheckpoint` is a
`rundir.Checkpoint` that carries that network and its own reference states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from selfexp import rundir
from selfexp.analysis.actor_layouts import CLIP, SQUASH, find_layout
from selfexp.analysis.checkpoint_formats import read_state_dict, refused, sha256_of
from selfexp.policy import ACTIVATIONS, HiddenLayer
from selfexp.subnet.errors import AnalysisError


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


def build_policy(path: Path, activation: str | None) -> ImportedPolicy:
    """Read one file into an ImportedPolicy; one line naming the problem otherwise."""
    fmt, sd, said = read_state_dict(path)
    try:
        layout = find_layout(sd, fmt)
    except AnalysisError as exc:
        raise refused(path, str(exc)) from None
    modules = [*layout.hidden, layout.head]
    used = {f"{m}.{p}" for m in modules for p in ("weight", "bias")} | set(layout.extras)
    stray = [k for k in sd if any(k.startswith(s) for s in layout.scope) and k not in used]
    if stray:
        k = stray[0]
        raise refused(
            path,
            f"{k} (shape {tuple(sd[k].shape)}) is not a Linear layer of the actor's chain ({layout.name}: "
            f"{', '.join(modules)}); the analysis reads MLPs of Linear layers and one activation",
        )
    if not layout.hidden:
        raise refused(path, f"the actor ({layout.name}) has no hidden layer, only the head {layout.head}")
    for a, b in zip(modules, modules[1:], strict=False):
        if sd[f"{b}.weight"].shape[1] != sd[f"{a}.weight"].shape[0]:
            raise refused(
                path,
                f"the Linear layers do not chain: {b} takes {sd[f'{b}.weight'].shape[1]} inputs, {a} gives "
                f"{sd[f'{a}.weight'].shape[0]}",
            )
    if said is not None and said not in ACTIVATIONS:
        raise refused(
            path,
            f"its metadata names activation {said!r}, which the analysis does not rebuild ({', '.join(ACTIVATIONS)})",
        )
    if activation is not None and said is not None and activation != said:
        raise refused(path, f"activation={activation} was given, but the file says its activation is {said}")
    act = said or activation
    if act is None:
        raise refused(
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
