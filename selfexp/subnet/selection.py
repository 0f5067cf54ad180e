"""A checkpoint's self and task pools per hidden layer, as the interventions pick units from them.

Hidden activations on the run's reference states, dead units out, co-activation, |R| >= tau blocks; self = the
largest block, task = every other alive unit (the authors' SelfFreeze / Lesion scripts, docs/interventions.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from selfexp import rundir
from selfexp.subnet.activations import layer_activations, layer_state, load_policy
from selfexp.subnet.blocks import block_labels, self_mask
from selfexp.subnet.settings import SelectionSettings
from selfexp.subnet.states import pool_states, sample_states


@dataclass
class LayerPools:
    """One hidden layer's units of one checkpoint: alive, and split into the self and task pools."""

    alive: np.ndarray
    self_units: np.ndarray
    task_units: np.ndarray


def reference_states(run: Path, settings: SelectionSettings, obs_dim: int) -> torch.Tensor:
    """T states drawn (states_seed) from the pooled reference episodes of the run's accepted checkpoints."""
    pool = pool_states(rundir.checkpoints(run), obs_dim=obs_dim)
    states, _ = sample_states(pool, settings.num_states, settings.states_seed)
    return torch.from_numpy(states)


def layer_pools(ckpt: rundir.Checkpoint, manifest: dict, states: torch.Tensor, settings: SelectionSettings,
                layers: Sequence[int]) -> dict[int, LayerPools]:  # fmt: skip
    """The self and task pools of each layer of one checkpoint (activations, R, blocks at settings.tau)."""
    net = load_policy(ckpt, manifest)
    acts = layer_activations(net, states, layers)
    out = {}
    for i in layers:
        st = layer_state(acts[i], settings.min_std, f"{ckpt.path} layer hidden_{i}")
        is_self = self_mask(block_labels(st.coact, settings.tau))
        out[i] = LayerPools(alive=st.alive, self_units=st.alive[is_self], task_units=st.alive[~is_self])
    return out
