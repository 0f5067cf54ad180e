"""Hidden activations on the shared states, dead units, per-unit z-scores and cosine co-activation."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from selfexp import rundir
from selfexp.policy import PolicyNet
from selfexp.records import RunManifest
from selfexp.subnet.errors import AnalysisError


@dataclass
class LayerState:
    """One layer of one checkpoint: which units are alive, their unit-norm z-scored traces and R."""

    width: int
    alive: np.ndarray  # indices (into the layer's units) of the alive units, ascending
    zhat: torch.Tensor  # T x width, alive columns z-scored then scaled to unit norm, dead columns 0 (float32)
    coact: np.ndarray  # n_alive x n_alive signed co-activation R (float64), diagonal 1

    @property
    def n_alive(self) -> int:
        return int(self.alive.size)

    @property
    def n_dead(self) -> int:
        return self.width - self.n_alive


def load_policy(ckpt: rundir.Checkpoint, manifest: RunManifest | Mapping) -> PolicyNet:
    """Rebuild a checkpoint's actor, turning any unreadable or mismatched file into one clear error; a checkpoint that
    carries its own network (selfexp.analysis.imported_policy.ImportedCheckpoint) gives that one."""
    try:
        own = getattr(ckpt, "load_policy", None)
        net = own() if own is not None else rundir.load_actor(ckpt.path, manifest)
    except (rundir.RunDirError, ValueError, FileNotFoundError, OSError, KeyError) as exc:
        raise AnalysisError(f"{ckpt.path}: corrupt checkpoint, the actor cannot be loaded ({exc})") from None
    # NaN/Inf weights would otherwise surface later as "every unit is dead"
    for name, tensor in net.state_dict().items():
        bad = int((~torch.isfinite(tensor)).sum())
        if bad:
            raise AnalysisError(
                f"{ckpt.path}: non-finite weights, tensor {name} holds {bad} NaN/Inf value(s) of {tensor.numel()}; "
                "this checkpoint cannot be analysed (a diverged phase; leave its run out of runs=[...])"
            )
    return net


def layer_activations(net: PolicyNet, states: torch.Tensor, layers: Sequence[int]) -> dict[int, torch.Tensor]:
    """Post-activation outputs (T x width) of the requested hidden layers (hidden_activations gives them in order)."""
    out = net.hidden_activations(states)
    names = list(out)
    return {i: out[names[i]] for i in layers}


def cosine_matrix(a: torch.Tensor, b: torch.Tensor) -> np.ndarray:
    """Cosines between the unit-norm columns of `a` and `b` (clipped to [-1, 1], NaN set to 0)."""
    sim = (a.T @ b).double().cpu().numpy()
    return np.clip(np.nan_to_num(sim, nan=0.0), -1.0, 1.0)


def cross_cosine(source: LayerState, target: LayerState) -> np.ndarray:
    """Signed cosine between every alive source unit's trace and every alive target unit's trace."""
    return cosine_matrix(source.zhat, target.zhat)[np.ix_(source.alive, target.alive)]


def layer_state(acts: torch.Tensor, min_std: float, where: str) -> LayerState:
    """Dead units out, z-scored unit-norm traces and co-activation of one layer (`acts` is overwritten).

    One centred Gram matrix gives everything: the per-unit std (dead when <= min_std, ddof 0), the
    co-activation R = cos(z_i, z_j) (the Pearson correlation) and the scale that turns each centred column
    into its unit-norm z-score. The authors' (x - mean) / (std + 1e-8) differs from this only by the 1e-8,
    which the unit normalisation cancels. Dead units keep a zero column so no T-long copy is made.
    """
    x = acts if acts.dtype == torch.float32 else acts.float()
    n_states = x.shape[0]
    x.sub_(x.mean(dim=0))
    gram = (x.T @ x).double()
    sumsq = gram.diagonal().clamp_min(0.0)
    std = (sumsq / n_states).sqrt()
    alive_mask = std > min_std
    alive = torch.nonzero(alive_mask).flatten().cpu().numpy()
    if alive.size == 0:
        raise AnalysisError(
            f"{where}: every unit is dead (activation std <= min_std={min_std} on all shared states); "
            "this layer cannot be analysed (leave it out with layers=[...])"
        )
    norm = sumsq.sqrt()
    scale = torch.where(alive_mask, 1.0 / norm.clamp_min(1e-300), torch.zeros_like(norm))
    x.mul_(scale.to(x.dtype))
    idx = torch.from_numpy(alive).to(gram.device)
    sub = gram[idx][:, idx] * torch.outer(scale[idx], scale[idx])
    coact = np.clip(np.nan_to_num(sub.cpu().numpy(), nan=0.0), -1.0, 1.0)
    coact = 0.5 * (coact + coact.T)
    np.fill_diagonal(coact, 1.0)
    return LayerState(width=int(x.shape[1]), alive=alive, zhat=x, coact=coact)
