"""Statistics over the tables: the §S6 Δ tests per condition and layer, and tau summaries."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from selfexp.analysis.delta_tests import delta_tests, summarize


def _included_deltas(rows: Sequence[dict], condition: str, layer: str) -> list[dict]:
    return [
        r
        for r in rows
        if r["condition"] == condition and r["layer"] == layer and r["included"] and math.isfinite(r["delta"])
    ]


def run_means(rows: Sequence[dict]) -> dict[str, float]:
    """Mean Δ per run over the given transition rows."""
    by: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        by[r["run"]].append(r["delta"])
    return {k: float(np.mean(v)) for k, v in sorted(by.items())}


def delta_statistics(
    trans_rows: Sequence[dict],
    *,
    scopes: Sequence[str],
    benchmark: float,
    confidence: float,
    resamples: int,
    seed: int,
) -> dict:
    """The paper's §S6 tests per condition and scope (descriptive: the transitions of one run are not independent)."""
    conditions = sorted({r["condition"] for r in trans_rows})
    out: dict = {"conditions": {}}
    for cond in conditions:
        out["conditions"][cond] = {}
        for scope in scopes:
            sel = _included_deltas(trans_rows, cond, scope)
            deltas = [r["delta"] for r in sel]
            res = delta_tests(
                deltas, benchmark=benchmark, confidence=confidence, resamples=resamples, seed=seed
            )
            res["excluded_not_finite"] = sum(
                1
                for r in trans_rows
                if r["condition"] == cond
                and r["layer"] == scope
                and r["included"]
                and not math.isfinite(r["delta"])
            )
            res["change_self_mean"] = summarize([r["change_self"] for r in sel])["mean"]
            res["change_task_mean"] = summarize([r["change_task"] for r in sel])["mean"]
            res["run_means"] = run_means(sel)
            out["conditions"][cond][scope] = res
    return out


def _q(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def tau_summary_rows(
    ckpt_rows: Sequence[dict],
    trans_rows: Sequence[dict],
    tau: float,
    *,
    scopes: Sequence[str],
    min_source_cycle: int,
) -> list[dict]:
    """One row per condition and scope at one tau: sizes over post-stabilisation checkpoints and Δ."""
    rows = []
    for cond in sorted({r["condition"] for r in ckpt_rows}):
        for scope in scopes:
            late = [
                r
                for r in ckpt_rows
                if r["condition"] == cond and r["layer"] == scope and r["cycle"] >= min_source_cycle
            ]
            deltas = [r["delta"] for r in _included_deltas(trans_rows, cond, scope)]
            s = summarize(deltas)
            row = {"tau": tau, "condition": cond, "layer": scope, "checkpoints": len(late)}
            for key in ("self_size", "task_size", "self_persistence", "task_persistence"):
                vals = [float(r[key]) for r in late if math.isfinite(r[key])]
                row[f"{key}_mean"] = float(np.mean(vals)) if vals else math.nan
                row[f"{key}_q25"] = _q(vals, 25)
                row[f"{key}_q75"] = _q(vals, 75)
            row.update({"delta_n": s["n"], "delta_mean": s["mean"], "delta_sd": s["sd"], "delta_se": s["se"]})
            rows.append(row)
    return rows
