"""Shared reference states: the observations of every analysed checkpoint's reference episode, pooled."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from selfexp import rundir
from selfexp.subnet.errors import AnalysisError


def reference_observations(ckpt: rundir.Checkpoint, obs_dim: int | None = None) -> np.ndarray:
    """The `observations` (T x obs_dim) of one checkpoint's reference episode, checked for shape and finiteness."""
    try:
        ref = ckpt.reference()
    except (FileNotFoundError, ValueError) as exc:
        raise AnalysisError(
            f"{ckpt.path}: corrupt checkpoint, its reference states cannot be read ({exc})"
        ) from None
    if "observations" not in ref:
        raise AnalysisError(f"{ckpt.path / rundir.REFERENCE_FILE}: has no 'observations' array")
    obs = np.asarray(ref["observations"], dtype=np.float32)
    if obs.ndim != 2 or obs.shape[0] == 0 or (obs_dim is not None and obs.shape[1] != obs_dim):
        raise AnalysisError(
            f"{ckpt.path / rundir.REFERENCE_FILE}: observations have shape {obs.shape}, expected (T, {obs_dim})"
        )
    if not np.isfinite(obs).all():
        raise AnalysisError(f"{ckpt.path / rundir.REFERENCE_FILE}: observations contain NaN or inf")
    return obs


def pool_states(checkpoints: Sequence[rundir.Checkpoint], obs_dim: int | None = None) -> np.ndarray:
    """Concatenate the reference observations of all checkpoints in the order given."""
    if not checkpoints:
        raise AnalysisError("no checkpoints to pool reference states from")
    return np.concatenate([reference_observations(c, obs_dim) for c in checkpoints], axis=0)


def sample_states(pool: np.ndarray, num_states: int, seed: int) -> tuple[np.ndarray, bool]:
    """Draw T states from the pool (without replacement when the pool is large enough); also says if replaced."""
    rng = np.random.default_rng(seed)
    replace = pool.shape[0] < num_states
    idx = rng.choice(pool.shape[0], size=num_states, replace=replace)
    return np.ascontiguousarray(pool[idx]), replace
