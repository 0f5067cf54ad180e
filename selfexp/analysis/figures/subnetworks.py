"""The figures of the subnetworks themselves: Fig. 2 alluvial flows between successive policies, Fig. 3 reordered
co-activation over per-neuron persistence, and the S5-style overlay of every post-stabilisation checkpoint."""

from __future__ import annotations

import warnings
from collections import defaultdict

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from selfexp.analysis.figures.style import (
    BLOCK_PALETTE,
    OTHER_COLOR,
    SELF_COLOR,
    TASK_COLOR,
    empty_panel,
    present_conditions,
)
from selfexp.subnet.blocks import SELF_LABEL
from selfexp.subnet.matching import PairMatch
from selfexp.subnet.runs import CONTINUAL, CONTROL
from selfexp.subnet.structure import Structure

# policies shown in Fig. 2: two cycles of the three-behaviour curriculum
ALLUVIAL_PLANES = 6


def representative_window(
    structure: Structure, condition: str, min_source_cycle: int, length: int = 3
) -> list[int]:
    """Global checkpoint ids of `length` successive checkpoints of the first run of a condition.

    The window starts at the first post-stabilisation checkpoint (cycle >= min_source_cycle) that begins
    a curriculum cycle, so a continual run shows walk -> wiggle -> bob; it falls back to the run's last window.
    """
    for r_i, run in enumerate(structure.runs):
        if run.condition != condition:
            continue
        ids = [c for c, rec in enumerate(structure.checkpoints) if rec.run == r_i]
        k = min(length, len(ids))
        first_behavior = (run.manifest.curriculum.get("behaviors") or [None])[0]
        starts = [
            j for j in range(len(ids) - k + 1) if structure.checkpoints[ids[j]].ckpt.cycle >= min_source_cycle
        ]
        preferred = [j for j in starts if structure.checkpoints[ids[j]].ckpt.behavior == first_behavior]
        j = (preferred or starts or [len(ids) - k])[0]
        return ids[j : j + k]
    return []


def _display_groups(labels: np.ndarray, max_blocks: int = 5) -> tuple[np.ndarray, list[str]]:
    """Map units to display groups: self, the next largest blocks of >= 2 units, then everything else pooled."""
    sizes = np.bincount(labels)
    group = np.zeros(labels.size, dtype=np.int64)
    names = ["self"]
    next_id = 1
    for lab in range(SELF_LABEL + 1, sizes.size):
        if sizes[lab] >= 2 and next_id <= max_blocks:
            group[labels == lab] = next_id
            names.append(f"block {lab}")
            next_id += 1
        else:
            group[labels == lab] = -1
    if (group == -1).any():
        group[group == -1] = next_id
        names.append("other")
    return group, names


def _group_color(g: int, names: list[str]) -> str:
    if g == 0:
        return SELF_COLOR
    if names[g] == "other":
        return OTHER_COLOR
    return BLOCK_PALETTE[(g - 1) % len(BLOCK_PALETTE)]


def _smoothstep(u: np.ndarray) -> np.ndarray:
    return u * u * (3 - 2 * u)


# the alluvial plot's vertical gap between groups and its bars' width (x units: one per plane)
ALLUVIAL_GAP, ALLUVIAL_BAR = 3.0, 0.12


def _alluvial(ax, structure: Structure, ids: list[int], layer: int, labels: dict) -> None:
    """One Fig. 2 panel: a bar of display groups per checkpoint, then the matched units' flows between them."""
    columns = [_alluvial_plane(ax, structure, ids, k, layer, labels) for k in range(len(ids))]
    for k in range(len(ids) - 1):
        pm = structure.pairs.get((ids[k], ids[k + 1], layer))
        if pm is not None:
            _alluvial_flows(ax, k, pm, columns[k], columns[k + 1])
    ax.set_xlim(-0.9, len(ids) - 0.1)
    ax.autoscale(axis="y")
    ax.set_ylim(top=12)
    ax.axis("off")


def _alluvial_plane(ax, structure: Structure, ids: list[int], k: int, layer: int, labels: dict) -> tuple:
    """Plane k's stacked bar of display groups and its captions; (groups, names, group tops, counts)."""
    gap, bar_w = ALLUVIAL_GAP, ALLUVIAL_BAR
    c = ids[k]
    group, names = _display_groups(labels[(c, layer)])
    counts = np.bincount(group, minlength=len(names))
    tops, y = {}, 0.0
    for g in range(len(names)):
        tops[g] = y
        ax.add_patch(
            Rectangle((k - bar_w / 2, -y - counts[g]), bar_w, counts[g], color=_group_color(g, names), lw=0)
        )
        # labels outside the first and last planes only, so they never sit on the flows
        if counts[g] >= 4 and k in (0, len(ids) - 1):
            left = k == 0
            ax.text(
                k + (-1 if left else 1) * (bar_w / 2 + 0.02),
                -y - counts[g] / 2,
                f"{names[g]} ({counts[g]})",
                ha="right" if left else "left",
                va="center",
                fontsize=6,
            )
        y += counts[g] + gap
    rec = structure.checkpoints[c]
    # every plane names its policy and its self size, so the middle planes read without the outer labels
    ax.text(
        k,
        4,
        f"{rec.ckpt.behavior}\ncycle {rec.ckpt.cycle}\nself {counts[0]}",
        ha="center",
        va="bottom",
        fontsize=7,
    )
    return group, names, tops, counts


def _alluvial_flows(ax, k: int, pm: PairMatch, source: tuple, target: tuple) -> None:
    """The flows from plane k to plane k + 1: one band per (source group, target group), opacity = persistence."""
    bar_w = ALLUVIAL_BAR
    xs = np.linspace(0, 1, 40)
    (g_src, n_src, top_s, _), (g_tgt, _, top_t, _) = source, target
    p = pm.persistence
    flows: dict[tuple[int, int], list[float]] = defaultdict(list)
    for r, c_, val in zip(pm.rows, pm.cols, p, strict=True):
        flows[(int(g_src[r]), int(g_tgt[c_]))].append(float(val))
    off_s = defaultdict(float)
    off_t = defaultdict(float)
    for gs, gt in sorted(flows, key=lambda f: (f[0], f[1])):
        w = len(flows[(gs, gt)])
        ys0 = -(top_s[gs] + off_s[gs])
        off_s[gs] += w
        yt0 = -(top_t[gt] + off_t.get(gt, 0.0))
        off_t[gt] += w
        x = k + bar_w / 2 + xs * (1 - bar_w)
        upper = ys0 + (yt0 - ys0) * _smoothstep(xs)
        alpha = 0.08 + 0.8 * float(np.clip(np.mean(flows[(gs, gt)]), 0, 1))
        color = SELF_COLOR if gs == 0 and gt == 0 else _group_color(gs, n_src)
        ax.fill_between(x, upper - w, upper, color=color, alpha=alpha, lw=0)


def fig_alluvial(structure: Structure, labels: dict, min_source_cycle: int) -> Figure:
    """Fig. 2: matched families flowing between successive policies' subnetworks, continual vs control."""
    conditions = present_conditions(structure)
    n_l = len(structure.layers)
    windows = [representative_window(structure, c, min_source_cycle, ALLUVIAL_PLANES) for c in conditions]
    planes = max(len(w) for w in windows)
    fig = Figure(figsize=(len(conditions) * (1.25 * planes + 1.6), 3.9 * n_l), layout="constrained")
    axes = fig.subplots(n_l, len(conditions), squeeze=False)
    for j, (cond, ids) in enumerate(zip(conditions, windows, strict=True)):
        run = structure.runs[structure.checkpoints[ids[0]].run]
        for li, (layer, name) in enumerate(zip(structure.layers, structure.layer_names, strict=True)):
            ax = axes[li][j]
            _alluvial(ax, structure, ids, layer, labels)
            ax.set_title(f"{cond}: {run.label}, {name}", fontsize=8, pad=34)
    fig.suptitle(
        "Matched neuron families between successive policies, left to right in training order "
        "(width = families, opacity = persistence, purple = self)",
        fontsize=9,
    )
    return fig


def fig_coactivation(structure: Structure, labels: dict, orders: dict, min_source_cycle: int) -> Figure:
    """Fig. 3: reordered |R| with block boundaries, over per-neuron persistence in the same order."""
    conditions = present_conditions(structure, (CONTROL, CONTINUAL))
    n_l = len(structure.layers)
    fig = Figure(figsize=(4.2 * n_l + 0.8, 5.0 * len(conditions)))
    outer = fig.add_gridspec(len(conditions), n_l, hspace=0.35, wspace=0.25, right=0.86)
    image = None
    for j, cond in enumerate(conditions):
        ids = representative_window(structure, cond, min_source_cycle)
        c = ids[len(ids) // 2]
        rec = structure.checkpoints[c]
        for li, (layer, name) in enumerate(zip(structure.layers, structure.layer_names, strict=True)):
            inner = outer[j, li].subgridspec(2, 1, height_ratios=[4, 1], hspace=0.05)
            ax_m, ax_p = fig.add_subplot(inner[0]), fig.add_subplot(inner[1])
            lr = rec.layers[layer]
            order = orders[(c, layer)]
            lab = labels[(c, layer)][order]
            mat = np.abs(lr.coact[np.ix_(order, order)])
            image = ax_m.imshow(mat, vmin=0, vmax=1, cmap="viridis", interpolation="nearest", aspect="auto")
            start = 0
            for lab_id in np.unique(lab):
                size = int((lab == lab_id).sum())
                if size >= 2:
                    ax_m.add_patch(
                        Rectangle(
                            (start - 0.5, start - 0.5),
                            size,
                            size,
                            fill=False,
                            ec="white" if lab_id == SELF_LABEL else "#ff7f0e",
                            lw=1.6 if lab_id == SELF_LABEL else 0.6,
                        )
                    )
                start += size
            ax_m.set_xticks([])
            ax_m.set_yticks([])
            ax_m.set_title(
                f"{cond}: {rec.ckpt.name}\n{name}: {lr.alive.size}/{lr.width} alive, "
                f"self {int((lab == SELF_LABEL).sum())}",
                fontsize=8,
            )
            p = lr.persistence[order] if lr.persistence is not None else np.full(order.size, np.nan)
            colors = [SELF_COLOR if v == SELF_LABEL else TASK_COLOR for v in lab]
            ax_p.bar(np.arange(order.size), np.nan_to_num(p, nan=0.0), width=1.0, color=colors, lw=0)
            ax_p.set_xlim(-0.5, order.size - 0.5)
            ax_p.set_ylim(0, 1)
            ax_p.set_ylabel("persistence", fontsize=7)
            ax_p.tick_params(labelsize=6)
    if image is not None:
        fig.colorbar(image, cax=fig.add_axes((0.89, 0.3, 0.015, 0.4)), label="|co-activation R|")
    return fig


def fig_overlay(structure: Structure, labels: dict, orders: dict, min_source_cycle: int) -> Figure:
    """S5-style overlay: mean of every post-stabilisation checkpoint's own reordered |R| (pixel average)."""
    conditions = present_conditions(structure)
    n_l = len(structure.layers)
    fig = Figure(figsize=(3.6 * n_l, 3.6 * len(conditions)), layout="constrained")
    axes = fig.subplots(len(conditions), n_l, squeeze=False)
    for ci, cond in enumerate(conditions):
        for li, (layer, name) in enumerate(zip(structure.layers, structure.layer_names, strict=True)):
            ax = axes[ci][li]
            stack = []
            for c, rec in enumerate(structure.checkpoints):
                if structure.condition(c) != cond or rec.ckpt.cycle < min_source_cycle:
                    continue
                lr = rec.layers[layer]
                order = orders[(c, layer)]
                img = np.full((lr.width, lr.width), np.nan)
                img[: order.size, : order.size] = np.abs(lr.coact[np.ix_(order, order)])
                stack.append(img)
            if not stack:
                empty_panel(ax, f"no checkpoint with cycle >= {min_source_cycle}")
                ax.set_title(f"{cond} {name}", fontsize=8)
                continue
            with warnings.catch_warnings():
                warnings.simplefilter(
                    "ignore", RuntimeWarning
                )  # padding cells that no checkpoint fills stay NaN
                mean = np.nanmean(np.stack(stack), axis=0)
            ax.imshow(mean, vmin=0, vmax=1, cmap="viridis", interpolation="nearest")
            ax.set_title(f"{cond} {name}: {len(stack)} checkpoints", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    return fig
