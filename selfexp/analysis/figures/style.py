"""The figures' shared look: colours, resolution, PNG rendering, the empty-panel note."""

from __future__ import annotations

import io

from matplotlib.figure import Figure

from selfexp.subnet.runs import CONTINUAL, CONTROL
from selfexp.subnet.structure import Structure

SELF_COLOR = "#3b0f70"  # dark purple, as the paper's self subnetwork
TASK_COLOR = "#8c8c8c"
CONDITION_COLORS = {CONTINUAL: "#5e3c99", CONTROL: "#e66101"}
BLOCK_PALETTE = ["#1b9e77", "#d95f02", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#1f78b4"]
OTHER_COLOR = "#cfcfcf"
DPI = 110
CONTROL_PALETTE = ["#e66101", "#1b9e77", "#2c7bb6", "#d95f02", "#7570b3"]


def to_png(fig: Figure) -> bytes:
    """Render a figure to PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


def empty_panel(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9, color="#555")
    ax.set_xticks([])
    ax.set_yticks([])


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


def present_conditions(structure: Structure, order: tuple[str, ...] = (CONTINUAL, CONTROL)) -> list[str]:
    """The conditions that have at least one analysed run, in `order`."""
    return [c for c in order if any(r.condition == c for r in structure.runs)]
