"""The paper's analysis figures, drawn with matplotlib's object API (no pyplot state, Agg canvas).

Fig. 2 alluvial flows, Fig. 3 reordered co-activation over per-neuron persistence, Fig. 4 persistence and
size across cycles, Fig. 5 change heatmaps, the S5-style overlay, and S1/S2 tau sensitivity.
"""

from __future__ import annotations

import io
import math
import warnings
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from selfexp.families import INTERVENTIONS, NONE
from selfexp.subnet.blocks import SELF_LABEL
from selfexp.subnet.rows import ALL_LAYERS
from selfexp.subnet.runs import CONTINUAL, CONTROL
from selfexp.subnet.structure import Structure

SELF_COLOR = "#3b0f70"  # dark purple, as the paper's self subnetwork
TASK_COLOR = "#8c8c8c"
CONDITION_COLORS = {CONTINUAL: "#5e3c99", CONTROL: "#e66101"}
BLOCK_PALETTE = ["#1b9e77", "#d95f02", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#1f78b4"]
OTHER_COLOR = "#cfcfcf"
DPI = 110
# policies shown in Fig. 2: two cycles of the three-behaviour curriculum
ALLUVIAL_PLANES = 6


def to_png(fig: Figure) -> bytes:
    """Render a figure to PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9, color="#555")
    ax.set_xticks([])
    ax.set_yticks([])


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
        first_behavior = (run.manifest.get("curriculum", {}).get("behaviors") or [None])[0]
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


def _alluvial(ax, structure: Structure, ids: list[int], layer: int, labels: dict) -> None:
    gap, bar_w = 3.0, 0.12
    columns = []
    for k, c in enumerate(ids):
        lab = labels[(c, layer)]
        group, names = _display_groups(lab)
        counts = np.bincount(group, minlength=len(names))
        tops, y = {}, 0.0
        for g in range(len(names)):
            tops[g] = y
            ax.add_patch(
                Rectangle(
                    (k - bar_w / 2, -y - counts[g]), bar_w, counts[g], color=_group_color(g, names), lw=0
                )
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
        columns.append((group, names, tops, counts))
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
    xs = np.linspace(0, 1, 40)
    for k in range(len(ids) - 1):
        pm = structure.pairs.get((ids[k], ids[k + 1], layer))
        if pm is None:
            continue
        (g_src, n_src, top_s, _), (g_tgt, _, top_t, _) = columns[k], columns[k + 1]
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
    ax.set_xlim(-0.9, len(ids) - 0.1)
    ax.autoscale(axis="y")
    ax.set_ylim(top=12)
    ax.axis("off")


def fig_alluvial(structure: Structure, labels: dict, min_source_cycle: int) -> Figure:
    """Fig. 2: matched families flowing between successive policies' subnetworks, continual vs control."""
    conditions = [c for c in (CONTINUAL, CONTROL) if any(r.condition == c for r in structure.runs)]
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
    conditions = [c for c in (CONTROL, CONTINUAL) if any(r.condition == c for r in structure.runs)]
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


def _per_cycle(rows: Sequence[dict], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    by: dict[int, list[float]] = defaultdict(list)
    for r in rows:
        v = r[key]
        if v is not None and math.isfinite(v):
            by[int(r["cycle"])].append(float(v))
    cyc = np.array(sorted(by))
    if cyc.size == 0:
        return cyc, cyc, cyc, cyc
    q = np.array([np.percentile(by[c], [25, 50, 75]) for c in cyc])
    return cyc, q[:, 1], q[:, 0], q[:, 2]


def fig_cycles(structure: Structure, ckpt_rows: Sequence[dict], min_source_cycle: int) -> Figure:
    """Fig. 4: mean persistence (top) and subnetwork size (bottom) across cycles, medians with IQR bands."""
    n_l = len(structure.layers)
    fig = Figure(figsize=(4.6 * n_l, 6.4), layout="constrained")
    axes = fig.subplots(2, n_l, squeeze=False, sharex=True)
    conditions = [c for c in (CONTINUAL, CONTROL) if any(r.condition == c for r in structure.runs)]
    for li, name in enumerate(structure.layer_names):
        for row, (metrics, ylabel) in enumerate(
            [
                (("self_persistence", "task_persistence"), "mean persistence"),
                (("self_size", "task_size"), "units"),
            ]
        ):
            ax = axes[row][li]
            for cond in conditions:
                sel = [r for r in ckpt_rows if r["layer"] == name and r["condition"] == cond]
                for metric in metrics:
                    cyc, med, lo, hi = _per_cycle(sel, metric)
                    if cyc.size == 0:
                        continue
                    is_self = metric.startswith("self")
                    color = CONDITION_COLORS[cond]
                    ax.plot(
                        cyc,
                        med,
                        color=color,
                        lw=1.6 if is_self else 1.0,
                        alpha=1.0 if is_self else 0.6,
                        marker="o" if is_self else "s",
                        ms=2.5,
                        label=f"{cond} {metric.split('_')[0]}",
                    )
                    ax.fill_between(cyc, lo, hi, color=color, alpha=0.18 if is_self else 0.08, lw=0)
                    late = [
                        r[metric] for r in sel if r["cycle"] >= min_source_cycle and math.isfinite(r[metric])
                    ]
                    if late:
                        ax.axhline(
                            float(np.mean(late)), color=color, ls="--", lw=0.8, alpha=0.8 if is_self else 0.5
                        )
            ax.set_title(f"{name}: {ylabel}", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.xaxis.get_major_locator().set_params(integer=True)
            if row == 1:
                ax.set_xlabel("cycle", fontsize=8)
            if li == 0:
                ax.set_ylabel(ylabel, fontsize=8)
    axes[0][0].legend(fontsize=6, loc="lower right")
    fig.suptitle(f"median and IQR per cycle; dashed: mean over cycles >= {min_source_cycle}", fontsize=8)
    return fig


def fig_change_heatmaps(structure: Structure, trans_rows: Sequence[dict]) -> Figure:
    """Fig. 5: mean percent change per subnetwork (rows) and source cycle (columns), per condition and layer."""
    conditions = [c for c in (CONTINUAL, CONTROL) if any(r.condition == c for r in structure.runs)]
    scopes = list(structure.layer_names) + ([ALL_LAYERS] if len(structure.layers) > 1 else [])
    fig = Figure(figsize=(4.2 * len(scopes), 2.2 * len(conditions) + 0.6), layout="constrained")
    axes = fig.subplots(len(conditions), len(scopes), squeeze=False)
    values = [r[k] for r in trans_rows for k in ("change_self", "change_task") if math.isfinite(r[k])]
    vmax = max(values) if values else 1.0
    image = None
    for ci, cond in enumerate(conditions):
        for si, scope in enumerate(scopes):
            ax = axes[ci][si]
            sel = [r for r in trans_rows if r["condition"] == cond and r["layer"] == scope]
            cycles = sorted({r["source_cycle"] for r in sel})
            if not cycles:
                _empty(ax, "no transitions")
                continue
            grid = np.full((2, len(cycles)), np.nan)
            for k, cyc in enumerate(cycles):
                for row, key in enumerate(("change_self", "change_task")):
                    vals = [r[key] for r in sel if r["source_cycle"] == cyc and math.isfinite(r[key])]
                    grid[row, k] = np.mean(vals) if vals else np.nan
            image = ax.imshow(
                grid,
                aspect="auto",
                cmap="magma",
                vmin=0,
                vmax=vmax,
                interpolation="nearest",
                extent=(cycles[0] - 0.5, cycles[-1] + 0.5, 1.5, -0.5),
            )
            ax.set_yticks([0, 1], ["self", "task"], fontsize=7)
            ax.tick_params(labelsize=7)
            d = [r["delta"] for r in sel if r["included"] and math.isfinite(r["delta"])]
            extra = f", mean Δ {np.mean(d):.1f} pp (n={len(d)})" if d else ""
            ax.set_title(f"{cond} {scope}{extra}", fontsize=8)
            ax.set_xlabel("source cycle", fontsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), label="% change", shrink=0.9)
    return fig


def fig_overlay(structure: Structure, labels: dict, orders: dict, min_source_cycle: int) -> Figure:
    """S5-style overlay: mean of every post-stabilisation checkpoint's own reordered |R| (pixel average)."""
    conditions = [c for c in (CONTINUAL, CONTROL) if any(r.condition == c for r in structure.runs)]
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
                _empty(ax, f"no checkpoint with cycle >= {min_source_cycle}")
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


def fig_tau_sizes(tau_rows: Sequence[dict]) -> Figure:
    """S1: self and task subnetwork sizes against tau (mean over post-stabilisation checkpoints, IQR band)."""
    layers = sorted({r["layer"] for r in tau_rows if r["layer"] != ALL_LAYERS})
    fig = Figure(figsize=(4.4 * max(1, len(layers)), 3.4), layout="constrained")
    axes = fig.subplots(1, max(1, len(layers)), squeeze=False)[0]
    for ax, layer in zip(axes, layers, strict=False):
        for cond in (CONTINUAL, CONTROL):
            sel = sorted(
                (r for r in tau_rows if r["layer"] == layer and r["condition"] == cond),
                key=lambda r: r["tau"],
            )
            if not sel:
                continue
            tau = np.array([r["tau"] for r in sel])
            for key, style in (("self_size", "-o"), ("task_size", "--s")):
                mean = np.array([r[f"{key}_mean"] for r in sel], dtype=float)
                lo = np.array([r[f"{key}_q25"] for r in sel], dtype=float)
                hi = np.array([r[f"{key}_q75"] for r in sel], dtype=float)
                ax.plot(
                    tau, mean, style, color=CONDITION_COLORS[cond], ms=3, lw=1.2, label=f"{cond} {key[:4]}"
                )
                ax.fill_between(tau, lo, hi, color=CONDITION_COLORS[cond], alpha=0.12, lw=0)
        ax.set_xlabel("τ", fontsize=8)
        ax.set_ylabel("units", fontsize=8)
        ax.set_title(f"{layer}: subnetwork size", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    return fig


def fig_tau_delta(tau_rows: Sequence[dict]) -> Figure:
    """S2: mean separation Δ against tau per layer (and across layers), with a 95% normal band."""
    scopes = sorted({r["layer"] for r in tau_rows}, key=lambda s: (s == ALL_LAYERS, s))
    fig = Figure(figsize=(4.0 * max(1, len(scopes)), 3.2), layout="constrained")
    axes = fig.subplots(1, max(1, len(scopes)), squeeze=False)[0]
    for ax, scope in zip(axes, scopes, strict=False):
        for cond in (CONTINUAL, CONTROL):
            sel = sorted(
                (r for r in tau_rows if r["layer"] == scope and r["condition"] == cond),
                key=lambda r: r["tau"],
            )
            if not sel:
                continue
            tau = np.array([r["tau"] for r in sel])
            mean = np.array([r["delta_mean"] for r in sel], dtype=float)
            se = np.array([r["delta_se"] for r in sel], dtype=float)
            ax.plot(tau, mean, "-o", color=CONDITION_COLORS[cond], ms=3, lw=1.2, label=cond)
            ax.fill_between(
                tau, mean - 1.96 * se, mean + 1.96 * se, color=CONDITION_COLORS[cond], alpha=0.15, lw=0
            )
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("τ", fontsize=8)
        ax.set_ylabel("Δ (pp)", fontsize=8)
        ax.set_title(f"{scope}: Δ = C_task − C_self", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    return fig


CONTROL_PALETTE = ["#e66101", "#1b9e77", "#2c7bb6", "#d95f02", "#7570b3"]


def condition_colors(conditions: dict[str, str]) -> dict[str, str]:
    """A colour per curriculum: the continual one(s) purple, each control its own colour."""
    out, k = {}, 0
    for cond, kind in conditions.items():
        if kind == CONTINUAL:
            out[cond] = CONDITION_COLORS[CONTINUAL]
        else:
            out[cond] = CONTROL_PALETTE[k % len(CONTROL_PALETTE)]
            k += 1
    return out


def fig_comparison(
    structure: Structure,
    ckpt_rows: Sequence[dict],
    trans_rows: Sequence[dict],
    conditions: dict,
    min_source_cycle: int,
) -> Figure:
    """Continual and each control together across cycles: self and task persistence, self size (Fig. 4 + S2)
    and Δ by its transition's source cycle."""
    from selfexp.analysis.comparison import per_cycle_bands

    colors = condition_colors(conditions)
    panels = (
        ("self_persistence", "self persistence", ckpt_rows, "cycle"),
        ("task_persistence", "task persistence", ckpt_rows, "cycle"),
        ("self_size", "self size (units)", ckpt_rows, "cycle"),
        ("delta", "Δ (pp) by source cycle", trans_rows, "source_cycle"),
    )
    n_l = len(structure.layers)
    fig = Figure(figsize=(4.6 * n_l, 10.0), layout="constrained")
    axes = fig.subplots(len(panels), n_l, squeeze=False, sharex=True)
    for li, name in enumerate(structure.layer_names):
        for row, (metric, ylabel, rows, cycle_key) in enumerate(panels):
            ax = axes[row][li]
            for cond in conditions:
                cyc, med, lo, hi = per_cycle_bands(rows, cond, name, metric, cycle_key)
                if cyc.size == 0:
                    continue
                n_runs = len({r["run"] for r in rows if r["curriculum"] == cond})
                ax.plot(
                    cyc, med, color=colors[cond], lw=1.5, marker="o", ms=2.5, label=f"{cond} ({n_runs} runs)"
                )
                ax.fill_between(cyc, lo, hi, color=colors[cond], alpha=0.18, lw=0)
            ax.axvline(min_source_cycle - 0.5, color="#999", ls=":", lw=0.8)
            ax.set_title(f"{name}: {ylabel}", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            if row == len(panels) - 1:
                ax.set_xlabel("cycle", fontsize=8)
            if li == 0:
                ax.set_ylabel(ylabel, fontsize=8)
    axes[0][0].legend(fontsize=6, loc="best")
    fig.suptitle(
        f"median and IQR across runs of each run's per-cycle mean; dotted: statistics from cycle {min_source_cycle}",
        fontsize=8,
    )
    return fig


def fig_comparison_delta(comparison: dict) -> Figure:
    """Δ per condition and layer: every run's mean Δ (dots) and the condition's mean with its CI (bar)."""
    scopes = list(comparison["scopes"])
    conditions = comparison["conditions"]
    colors = condition_colors(conditions)
    fig = Figure(figsize=(max(3.2, 1.1 * len(conditions) + 1.4) * len(scopes), 3.4), layout="constrained")
    axes = fig.subplots(1, len(scopes), squeeze=False)[0]
    rng = np.random.default_rng(0)  # jitter only, so dots of equal Δ stay visible
    for ax, scope in zip(axes, scopes, strict=True):
        sc = comparison["scopes"][scope]
        for x, cond in enumerate(conditions):
            vals = [v["delta"] for v in sc["runs"].get(cond, {}).values() if math.isfinite(v["delta"])]
            ax.scatter(x + rng.uniform(-0.12, 0.12, len(vals)), vals, s=14, color=colors[cond], zorder=3)
            s = sc["summary"][cond]["delta"]
            if math.isfinite(s["mean"]):
                err = [[s["mean"] - s["low"]], [s["high"] - s["mean"]]] if math.isfinite(s["low"]) else None
                ax.errorbar(x + 0.28, s["mean"], yerr=err, fmt="s", color="k", ms=4, capsize=3, lw=1)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(range(len(conditions)), list(conditions), fontsize=7, rotation=20)
        ax.set_xlim(-0.6, len(conditions) - 0.3)
        ax.set_ylabel("run mean Δ (pp)", fontsize=8)
        ax.set_title(f"{scope}: Δ = C_task − C_self", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    fig.suptitle(f"dots: runs; squares: mean with {100 * comparison['level']:g}% CI over runs", fontsize=8)
    return fig


# transfer runs: self-side interventions purple, task-side orange, the unlesioned model black
INTERVENTION_COLORS = {
    i: "#222222" if i == NONE else SELF_COLOR if i.endswith("_self") else "#e66101" for i in INTERVENTIONS
}


def fig_transfer_curves(curves: dict, window: Sequence[float]) -> Figure:
    """One panel per transition: every transfer's normalised curve (faint) and each condition's mean (bold)."""
    n = len(curves)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(3.6 * cols, 2.8 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, (transition, data) in zip(axes.flat, curves.items(), strict=False):
        grid = data["grid"]
        for cond, ys in data["curves"].items():
            color = INTERVENTION_COLORS.get(cond, "#1b9e77")
            for y in ys:
                ax.plot(grid, y, color=color, lw=0.6, alpha=0.25)
            ax.plot(grid, ys.mean(axis=0), color=color, lw=2.0, label=f"{cond} ({len(ys)})")
        for x in window:
            ax.axvline(x, color="#999", ls=":", lw=0.8)
        ax.set_title(transition, fontsize=9)
        ax.set_xlabel("env steps of the transfer", fontsize=8)
        ax.set_ylabel("normalised return", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="lower right")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return fig


def fig_advantage(rows: Sequence[dict], stats: dict, labels: dict[str, str]) -> Figure:
    """Per metric: each pair's value per transition and pooled (dots), the mean with its bootstrap CI (square)."""
    fig = Figure(figsize=(4.2 * len(labels), 3.4), layout="constrained")
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    rng = np.random.default_rng(0)  # jitter only
    for ax, (metric, label) in zip(axes, labels.items(), strict=True):
        scopes = list(stats[metric])
        for x, scope in enumerate(scopes):
            vals = [
                r[metric]
                for r in rows
                if (scope == scopes[0] or r["transition"] == scope) and math.isfinite(r[metric])
            ]
            ax.scatter(
                x + rng.uniform(-0.15, 0.15, len(vals)), vals, s=10, color="#5e3c99", alpha=0.6, zorder=3
            )
            s = stats[metric][scope]
            if math.isfinite(s["mean"]):
                err = (
                    [[s["mean"] - s["ci_low"]], [s["ci_high"] - s["mean"]]]
                    if math.isfinite(s["ci_low"])
                    else None
                )
                ax.errorbar(x + 0.3, s["mean"], yerr=err, fmt="s", color="k", ms=4, capsize=3, lw=1, zorder=4)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(range(len(scopes)), scopes, fontsize=7, rotation=25)
        ax.set_xlim(-0.6, len(scopes) - 0.3)
        ax.set_title(f"{label} (%)", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    return fig
