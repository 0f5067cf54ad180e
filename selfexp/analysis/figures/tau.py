"""S1 and S2: the subnetwork sizes and the separation Δ against tau."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from selfexp.analysis.figures.style import CONDITION_COLORS
from selfexp.subnet.rows import ALL_LAYERS
from selfexp.subnet.runs import CONTINUAL, CONTROL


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
