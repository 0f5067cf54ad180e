"""Fig. 4 (mean persistence and subnetwork size across cycles) and Fig. 5 (percent change heatmaps)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from selfexp.analysis.figures.style import CONDITION_COLORS, empty_panel, present_conditions
from selfexp.subnet.rows import ALL_LAYERS
from selfexp.subnet.structure import Structure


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
    conditions = present_conditions(structure)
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
    conditions = present_conditions(structure)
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
                empty_panel(ax, "no transitions")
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
