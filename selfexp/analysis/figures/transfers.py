"""The transfer analysis's figures: each transition's normalised transfer curves and the paired advantages."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from selfexp.analysis.figures.style import SELF_COLOR
from selfexp.families import INTERVENTIONS, NONE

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
