"""Continual against each control: the per-cycle bands of every condition and every run's mean Δ."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from selfexp.analysis.figures.style import condition_colors
from selfexp.subnet.structure import Structure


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
