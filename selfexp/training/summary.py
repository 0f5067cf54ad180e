"""The end-of-run table of a run's phases (the console and the dashboard's `phases` table)."""

from __future__ import annotations

import math

SUMMARY_COLUMNS = (
    "phase", "cycle", "behavior", "status", "attempts", "best", "final", "kept", "env_steps", "random_return",
)  # fmt: skip


def _attempt_cell(a: dict) -> str:
    return f"a{a['attempt']}:{float(a['final_return']):.1f}"


def summary_rows(manifest: dict) -> list[list]:
    """One row per phase: its best and final attempt (attempt:return), the attempt kept (`none` when the phase
    reverted to its incoming weights), and a random policy's return."""
    rows = []
    for ph in manifest["phases"]:
        attempts = ph["attempts"]
        finite = [a for a in attempts if math.isfinite(float(a["final_return"]))]
        best = max(finite or attempts, key=lambda a: float(a["final_return"]))
        kept = [a for a in attempts if ph.get("checkpoint") and a["checkpoint"] == ph["checkpoint"]]
        rows.append(
            [
                ph["index"],
                ph["cycle"],
                ph["behavior"],
                ph["outcome"],
                len(attempts),
                _attempt_cell(best),
                _attempt_cell(attempts[-1]),
                f"a{kept[0]['attempt']}" if kept else "none",
                ph["env_steps"],
                round(float(manifest["random_returns"].get(ph["behavior"], float("nan"))), 1),
            ]
        )
    return rows


def summary_table(manifest: dict) -> str:
    """The end-of-run table: each phase's status, best, final and kept attempt, and a random policy's return."""
    rows = [list(SUMMARY_COLUMNS)] + [[str(x) for x in r] for r in summary_rows(manifest)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(SUMMARY_COLUMNS))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
