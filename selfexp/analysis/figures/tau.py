"""S1 and S2: the subnetwork sizes and the separation Δ against tau."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
from matplotlib.figure import Figure

from selfexp.analysis.figures.style import CONDITION_COLORS
from selfexp.subnet.rows import ALL_LAYERS
from selfexp.subnet.runs import CONTINUAL, CONTROL


def fig_tau_sizes(tau_rows: Sequence[dict]) -> Figure:
    """S1: self and task subnetwork sizes against tau (mean over post-stabilisation checkpoints, IQR band)."""
    layers = sorted({r["layer"] for r in tau_rows if r["layer"] != ALL_LAYERS})
    fig, panels = _panels(layers, 4.4, 3.4)
    for ax, layer in panels:
        for cond, sel, tau in _conditions_by_tau(tau_rows, layer):
            for key, style in (("self_size", "-o"), ("task_size", "--s")):
                mean = np.array([r[f"{key}_mean"] for r in sel], dtype=float)
                lo = np.array([r[f"{key}_q25"] for r in sel], dtype=float)
                hi = np.array([r[f"{key}_q75"] for r in sel], dtype=float)
                ax.plot(
                    tau, mean, style, color=CONDITION_COLORS[cond], ms=3, lw=1.2, label=f"{cond} {key[:4]}"
                )
                ax.fill_between(tau, lo, hi, color=CONDITION_COLORS[cond], alpha=0.12, lw=0)
        _finish(ax, "units", f"{layer}: subnetwork size")
    return fig


def fig_tau_delta(tau_rows: Sequence[dict]) -> Figure:
    """S2: mean separation Δ against tau per layer (and across layers), with a 95% normal band."""
    scopes = sorted({r["layer"] for r in tau_rows}, key=lambda s: (s == ALL_LAYERS, s))
    fig, panels = _panels(scopes, 4.0, 3.2)
    for ax, scope in panels:
        for cond, sel, tau in _conditions_by_tau(tau_rows, scope):
            mean = np.array([r["delta_mean"] for r in sel], dtype=float)
            se = np.array([r["delta_se"] for r in sel], dtype=float)
            ax.plot(tau, mean, "-o", color=CONDITION_COLORS[cond], ms=3, lw=1.2, label=cond)
            ax.fill_between(
                tau, mean - 1.96 * se, mean + 1.96 * se, color=CONDITION_COLORS[cond], alpha=0.15, lw=0
            )
        ax.axhline(0, color="k", lw=0.6)
        _finish(ax, "Δ (pp)", f"{scope}: Δ = C_task − C_self")
    return fig


def _panels(scopes: Sequence[str], width: float, height: float) -> tuple[Figure, Iterator]:
    """A figure of one panel per scope in a row, and the (axes, scope) pairs."""
    fig = Figure(figsize=(width * max(1, len(scopes)), height), layout="constrained")
    axes = fig.subplots(1, max(1, len(scopes)), squeeze=False)[0]
    return fig, zip(axes, scopes, strict=False)


def _conditions_by_tau(tau_rows: Sequence[dict], scope: str) -> Iterator[tuple[str, list[dict], np.ndarray]]:
    """(condition, its rows of `scope` in tau order, their taus) for each condition that has rows there."""
    for cond in (CONTINUAL, CONTROL):
        sel = sorted(
            (r for r in tau_rows if r["layer"] == scope and r["condition"] == cond),
            key=lambda r: r["tau"],
        )
        if sel:
            yield cond, sel, np.array([r["tau"] for r in sel])


def _finish(ax, ylabel: str, title: str) -> None:
    """A tau panel's axis labels, title, ticks and legend."""
    ax.set_xlabel("τ", fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6)
