"""Hidden activations on the shared states, dead units, per-unit z-scores and cosine co-activation."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from selfexp import rundir
from selfexp.analysis.errors import AnalysisError
from selfexp.policy import PolicyNet

# z-score guard of the authors' notebooks: (x - mean) / (std + 1e-8)
Z_EPS = 1e-8


@dataclass
class LayerState:
    """One layer of one checkpoint: which units are alive, their unit-norm z-scored traces and R."""

    width: int
    alive: np.ndarray  # indices (into the layer's units) of the alive units, ascending
    zhat: torch.Tensor  # T x n_alive, each column z-scored then scaled to unit norm (float32)
    coact: np.ndarray  # n_alive x n_alive signed co-activation R (float64), diagonal 1

    @property
    def n_alive(self) -> int:
        return int(self.alive.size)

    @property
    def n_dead(self) -> int:
        return self.width - self.n_alive


def load_policy(ckpt: rundir.Checkpoint, manifest: Mapping) -> PolicyNet:
    """Rebuild a checkpoint's actor, turning any unreadable or mismatched file into one clear error."""
    try:
        return rundir.load_actor(ckpt.path, manifest)
    except (rundir.RunDirError, ValueError, FileNotFoundError, OSError, KeyError) as exc:
        raise AnalysisError(f"{ckpt.path}: corrupt checkpoint, the actor cannot be loaded ({exc})") from None


def layer_activations(net: PolicyNet, states: torch.Tensor, layers: Sequence[int]) -> dict[int, torch.Tensor]:
    """Post-activation outputs (T x width) of the requested hidden layers."""
    names = net.spec.hidden_layer_names
    out = net.hidden_activations(states)
    return {i: out[names[i]] for i in layers}


def alive_units(acts: torch.Tensor, min_std: float) -> np.ndarray:
    """Indices of units whose activation std over the states (ddof 0) exceeds `min_std`."""
    std = acts.double().std(dim=0, unbiased=False)
    return torch.nonzero(std > min_std).flatten().cpu().numpy()


def zscore_unit_norm(acts: torch.Tensor) -> torch.Tensor:
    """Per-unit z-score (authors' guard), then each column scaled to unit norm so dot products are cosines."""
    x = acts.double()
    mean = x.mean(dim=0)
    std = x.std(dim=0, unbiased=False)
    std = torch.where(std < 1e-12, torch.ones_like(std), std)
    z = (x - mean) / (std + Z_EPS)
    norm = z.norm(dim=0)
    norm = torch.where(norm > 0, norm, torch.ones_like(norm))
    return (z / norm).float()


def cosine_matrix(a: torch.Tensor, b: torch.Tensor) -> np.ndarray:
    """Cosines between the unit-norm columns of `a` and `b` (clipped to [-1, 1], NaN set to 0)."""
    sim = (a.T @ b).double().cpu().numpy()
    return np.clip(np.nan_to_num(sim, nan=0.0), -1.0, 1.0)


def coactivation(zhat: torch.Tensor) -> np.ndarray:
    """Signed co-activation R_ij = cos(z_i, z_j) (the Pearson correlation), diagonal set to 1."""
    r = cosine_matrix(zhat, zhat)
    r = 0.5 * (r + r.T)  # float32 products are symmetric only up to rounding
    np.fill_diagonal(r, 1.0)
    return r


def layer_state(acts: torch.Tensor, min_std: float, where: str) -> LayerState:
    """Dead units out, z-score and co-activation of one layer; refuse a layer whose every unit is dead."""
    alive = alive_units(acts, min_std)
    if alive.size == 0:
        raise AnalysisError(
            f"{where}: every unit is dead (activation std <= min_std={min_std} on all shared states); "
            "this layer cannot be analysed (leave it out with layers=[...])"
        )
    zhat = zscore_unit_norm(acts[:, torch.from_numpy(alive).to(acts.device)])
    return LayerState(width=int(acts.shape[1]), alive=alive, zhat=zhat, coact=coactivation(zhat))
