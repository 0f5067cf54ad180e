"""Each tau's tables over a Structure: block labels, the per-checkpoint and per-transition rows, display orders."""

from __future__ import annotations

import math

import numpy as np

from selfexp.subnet.blocks import block_labels, block_sizes, display_order, self_mask
from selfexp.subnet.matching import percent_change
from selfexp.subnet.structure import Structure

# the layer name of the rows pooled over every analysed hidden layer
ALL_LAYERS = "all"


def labels_for_tau(structure: Structure, tau: float) -> dict[tuple[int, int], np.ndarray]:
    """Block labels of every (checkpoint, layer) at one tau."""
    return {
        (c, i): block_labels(rec.layers[i].coact, tau)
        for c, rec in enumerate(structure.checkpoints)
        for i in structure.layers
    }


def _nanmean(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(x.mean()) if x.size else math.nan


def checkpoint_rows(
    structure: Structure, labels: dict[tuple[int, int], np.ndarray], tau: float
) -> list[dict]:
    """The per-checkpoint table at one tau: alive units, blocks, self/task sizes and mean persistence per layer."""
    rows = []
    for c, rec in enumerate(structure.checkpoints):
        run = structure.runs[rec.run]
        for i, name in zip(structure.layers, structure.layer_names, strict=True):
            lr = rec.layers[i]
            lab = labels[(c, i)]
            is_self = self_mask(lab)
            p = lr.persistence if lr.persistence is not None else np.full(lab.size, np.nan)
            rows.append(
                {
                    "tau": tau,
                    "run": run.label,
                    "condition": run.condition,
                    "curriculum": run.curriculum,
                    "checkpoint": rec.ckpt.name,
                    "index": rec.ckpt.index,
                    "cycle": rec.ckpt.cycle,
                    "behavior": rec.ckpt.behavior,
                    "layer": name,
                    "units": lr.width,
                    "alive": int(lr.alive.size),
                    "dead": int(lr.width - lr.alive.size),
                    "blocks": int(block_sizes(lab).size),
                    "self_size": int(is_self.sum()),
                    "task_size": int((~is_self).sum()),
                    "self_scored": int((~np.isnan(p[is_self])).sum()),
                    "task_scored": int((~np.isnan(p[~is_self])).sum()),
                    "self_persistence": _nanmean(p[is_self]),
                    "task_persistence": _nanmean(p[~is_self]),
                }
            )
    return rows


def transition_rows(
    structure: Structure,
    labels: dict[tuple[int, int], np.ndarray],
    tau: float,
    *,
    side: str,
    min_source_cycle: int,
) -> list[dict]:
    """The per-transition table at one tau: C_self, C_task and Δ per layer and across layers (pooled units)."""
    rows = []
    for s, t in structure.transitions:
        base = _transition_base(structure, s, t, tau, min_source_cycle)
        pooled = {"self_sum": 0.0, "task_sum": 0.0, "self_n": 0, "task_n": 0, "self_size": 0, "task_size": 0}
        for i, name in zip(structure.layers, structure.layer_names, strict=True):
            n_self, n_task, c_self, c_task = _layer_changes(structure, labels, s, t, i, side)
            pooled["self_sum"] += float(c_self.sum())
            pooled["task_sum"] += float(c_task.sum())
            pooled["self_n"] += int(c_self.size)
            pooled["task_n"] += int(c_task.size)
            pooled["self_size"] += n_self
            pooled["task_size"] += n_task
            rows.append(
                _delta_row(
                    base,
                    name,
                    n_self,
                    n_task,
                    c_self.size,
                    c_task.size,
                    float(c_self.mean()) if c_self.size else math.nan,
                    float(c_task.mean()) if c_task.size else math.nan,
                )
            )
        if len(structure.layers) > 1:
            ms = pooled["self_sum"] / pooled["self_n"] if pooled["self_n"] else math.nan
            mt = pooled["task_sum"] / pooled["task_n"] if pooled["task_n"] else math.nan
            rows.append(
                _delta_row(
                    base,
                    ALL_LAYERS,
                    pooled["self_size"],
                    pooled["task_size"],
                    pooled["self_n"],
                    pooled["task_n"],
                    ms,
                    mt,
                )
            )
    return rows


def _transition_base(structure: Structure, s: int, t: int, tau: float, min_source_cycle: int) -> dict:
    """The columns a transition's rows share: its run, its two checkpoints and whether it enters the statistics."""
    src, tgt = structure.checkpoints[s], structure.checkpoints[t]
    run = structure.runs[src.run]
    return {
        "tau": tau,
        "run": run.label,
        "condition": run.condition,
        "curriculum": run.curriculum,
        "source": src.ckpt.name,
        "target": tgt.ckpt.name,
        "source_cycle": src.ckpt.cycle,
        "target_cycle": tgt.ckpt.cycle,
        "source_behavior": src.ckpt.behavior,
        "target_behavior": tgt.ckpt.behavior,
        "kind": f"{src.ckpt.behavior}->{tgt.ckpt.behavior}",
        "included": src.ckpt.cycle >= min_source_cycle,
    }


def _layer_changes(
    structure: Structure, labels: dict[tuple[int, int], np.ndarray], s: int, t: int, i: int, side: str
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """One layer of transition s -> t: the self and task sizes of the `side` checkpoint and the percent change
    of its matched self and task units."""
    pm = structure.pairs[(s, t, i)]
    change = percent_change(pm.persistence)
    owner = t if side == "target" else s
    lab = labels[(owner, i)]
    member = self_mask(lab)[pm.cols if side == "target" else pm.rows]
    n_self = int(self_mask(lab).sum())
    return n_self, int(lab.size - n_self), change[member], change[~member]


def _delta_row(
    base: dict,
    layer: str,
    self_size: int,
    task_size: int,
    self_scored: int,
    task_scored: int,
    cs: float,
    ct: float,
) -> dict:
    return {
        **base,
        "layer": layer,
        "self_size": self_size,
        "task_size": task_size,
        "self_scored": int(self_scored),
        "task_scored": int(task_scored),
        "change_self": cs,
        "change_task": ct,
        "delta": ct - cs,
    }


def display_orders(structure: Structure, labels: dict[tuple[int, int], np.ndarray], tau: float) -> dict:
    """Reverse Cuthill-McKee display order of every (checkpoint, layer) at one tau."""
    return {
        key: display_order(structure.checkpoints[key[0]].layers[key[1]].coact, lab, tau)
        for key, lab in labels.items()
    }
