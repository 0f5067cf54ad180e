"""Freezing and lesioning units of a source checkpoint's actor, picked from its self or task pool.

The pools are selfexp.subnet.selection's (the authors' SelfFreeze / Lesion scripts, docs/interventions.md). Per
layer N = min(|self|, |task|) units (capped for lesions), drawn without replacement."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from selfexp.config import InterventionConfig
from selfexp.policy import PolicyNet
from selfexp.seeds import pick_generator
from selfexp.subnet.selection import LayerPools
from selfexp.training.plan import PhaseCallback, PhaseRun


class InterventionError(ValueError):
    """A selection that cannot be made (an empty pool, a layer the network lacks), in one line."""


@dataclass
class Selection:
    """The units one intervention acts on, per hidden layer, with the pools they came from."""

    pools: dict[int, LayerPools]
    selected: dict[int, np.ndarray] = field(default_factory=dict)

    def record(self) -> dict:
        """intervention.json's pools and selected units (original unit indices of each layer)."""
        return {
            "pools": {
                f"hidden_{i}": {
                    "self": int(p.self_units.size),
                    "task": int(p.task_units.size),
                    "alive": int(p.alive.size),
                }
                for i, p in self.pools.items()
            },
            "selected": {f"hidden_{i}": sorted(int(u) for u in s) for i, s in self.selected.items()},
        }


def select_units(
    pools: dict[int, LayerPools], cfg: InterventionConfig, source_index: int, where: str
) -> Selection:
    """Draw N units per layer from the intervention's pool, N = min(|self|, |task|[, max_units]).

    The draw of layer i is a prefix of one permutation of the pool (selfexp.seeds.pick_generator), so a smaller
    N (a lesion's 40) takes the first units of the larger one's."""
    sel = Selection(pools=pools)
    for i, p in pools.items():
        for side, units in (("self", p.self_units), ("task", p.task_units)):
            if units.size == 0:
                raise InterventionError(
                    f"{where}: layer hidden_{i} has no {side} units at intervention.tau={cfg.tau:g} "
                    f"({p.alive.size} alive, {p.self_units.size} in self); choose another tau or leave the layer "
                    "out with intervention.layers=[...]"
                )
        n = min(p.self_units.size, p.task_units.size, cfg.max_units or p.alive.size)
        units = p.self_units if cfg.subnetwork == "self" else p.task_units
        rng = pick_generator(cfg.pick_seed, source_index, i, cfg.subnetwork)
        sel.selected[i] = rng.permutation(units)[:n]
    return sel


# --------------------------------------------------------------------------------------------- freeze
class FreezeUnits(PhaseCallback):
    """The selected units' incoming weight rows and biases get zero gradient and are copied back after every
    optimiser step (fresh Adam without weight decay makes the zero gradients alone exact; the copy is the
    guarantee whatever the optimiser). Outgoing weights, the head and the critic train."""

    def __init__(self, selected: dict[int, np.ndarray]):
        self.selected = selected
        self._frozen: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []

    def on_start(self, run: PhaseRun) -> None:
        self._frozen.clear()
        layers = run.agent.policy.hidden_layers()
        for i, units in self.selected.items():
            lin = layers[i].linear
            for param in (lin.weight, lin.bias):
                idx = torch.as_tensor(units, dtype=torch.long, device=param.device)
                keep = torch.ones(
                    param.shape[0], *([1] * (param.dim() - 1)), dtype=param.dtype, device=param.device
                )
                keep[idx] = 0
                param.register_hook(lambda g, keep=keep: g * keep)
                self._frozen.append((param, idx, param.detach()[idx].clone()))

    @torch.no_grad()
    def on_update(self, run: PhaseRun) -> None:
        for param, idx, values in self._frozen:
            param.index_copy_(0, idx, values)


# --------------------------------------------------------------------------------------------- lesion
def _outgoing(net: PolicyNet, layer: int) -> list[torch.nn.Linear]:
    """The linear maps that read hidden layer `layer`: the next hidden layer's, or the head(s)."""
    if layer + 1 < net.spec.depth:
        return [net.hidden_layers()[layer + 1].linear]
    return [net.head_mu, net.head_log_std] if net.spec.head == "log_std" else [net.head]


def _stats(t: torch.Tensor) -> tuple[float, float]:
    std = float(t.std())
    return float(t.mean()), (std if std >= 1e-12 else 1.0)  # the authors' guard for a constant tensor


@torch.no_grad()
def lesion(net: PolicyNet, selected: dict[int, np.ndarray], generator: torch.Generator) -> None:
    """Redraw each selected unit's incoming row, bias and outgoing column from N(mean, std) of the whole
    original matrix or vector, layer by layer from the first (a later layer's rows overwrite the overlap)."""
    original = {k: v.clone() for k, v in net.state_dict().items()}
    names = {id(p): n for n, p in net.named_parameters()}

    def redraw(param: torch.Tensor, index, shape) -> None:
        mean, std = _stats(original[names[id(param)]])
        param[index] = torch.normal(mean, std, size=shape, generator=generator, dtype=param.dtype)

    for i in sorted(selected):
        units = torch.as_tensor(selected[i], dtype=torch.long)
        lin = net.hidden_layers()[i].linear
        redraw(lin.weight, units, (units.numel(), lin.weight.shape[1]))
        redraw(lin.bias, units, (units.numel(),))
        for out in _outgoing(net, i):
            redraw(out.weight, (slice(None), units), (out.weight.shape[0], units.numel()))


class LesionUnits(PhaseCallback):
    """Lesions the actor once, before the first update (the critic stays as it came)."""

    def __init__(self, selected: dict[int, np.ndarray], seed: int):
        self.selected, self.seed = selected, seed

    def on_start(self, run: PhaseRun) -> None:
        lesion(run.agent.policy, self.selected, torch.Generator().manual_seed(self.seed))


# each family's phase callback (selfexp.families), from the selected units and the lesion's seed
HOOKS: dict[str, Callable[[dict[int, np.ndarray], int], PhaseCallback]] = {
    "freeze": lambda selected, _seed: FreezeUnits(selected),
    "lesion": LesionUnits,
}

__all__ = ["HOOKS", "FreezeUnits", "InterventionError", "LesionUnits", "lesion", "select_units"]
