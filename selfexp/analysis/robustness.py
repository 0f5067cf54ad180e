"""Does a verdict hang on one analysis choice? The run-level comparison under every state pool, variant and tau.

The analysis makes three choices the paper's text leaves open or its notebooks made differently: which runs'
reference episodes form the state pool, which checkpoint of a transition defines self and task (the variant),
and the co-activation threshold tau. For each combination this module recomputes the continual-control tests
of `selfexp.analysis.comparison` (runs are the units) and reports one row per layer and test, so a reader sees
whether the verdict of the main analysis survives the others.

The pool changes the states every activation is computed on, so each pool needs its own structure; the variant's
subnetwork side changes only which checkpoint's blocks split a transition's units, and its checkpoint matching
only the per-checkpoint persistence (not Δ), so one structure per pool serves both variants and every tau.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from selfexp.analysis.comparison import compare_conditions
from selfexp.analysis.config import VariantConfig
from selfexp.subnet.rows import checkpoint_rows, labels_for_tau, transition_rows
from selfexp.subnet.runs import RunInfo
from selfexp.subnet.structure import Structure

SEPARATION = "continual above control"
REVERSE = "continual below control (reverse)"
NONE = "no separation"
UNTESTABLE = "too few runs"
ROBUSTNESS_TABLE = "robustness.csv"


def outcome(test: dict) -> str:
    """The verdict of one run-level test in a few words (the comparison module's rule: p < 1 - level)."""
    if test["n_a"] < 2 or test["n_b"] < 2 or not math.isfinite(test["p"]):
        return UNTESTABLE
    if test["p"] < 1 - test["level"]:
        return SEPARATION if test["diff"] > 0 else REVERSE
    return NONE


def robustness_rows(
    runs: Sequence[RunInfo],
    structures: Callable[[str], Structure],
    *,
    pools: Sequence[str],
    variants: Sequence[VariantConfig],
    taus: Sequence[float],
    scopes: Sequence[str],
    min_source_cycle: int,
    level: float,
) -> list[dict]:
    """One row per pool, variant, tau, layer and continual-control test; `structures(pool)` gives each pool's."""
    rows = []
    for pool in pools:
        structure = structures(pool)
        for tau in taus:
            labels = labels_for_tau(structure, tau)
            c_rows = checkpoint_rows(structure, labels, tau)
            for variant in variants:
                t_rows = transition_rows(
                    structure, labels, tau, side=variant.subnetwork_side, min_source_cycle=min_source_cycle
                )
                comp = compare_conditions(
                    runs, c_rows, t_rows, scopes=scopes, min_source_cycle=min_source_cycle, level=level
                )
                for scope, sc in comp["scopes"].items():
                    for name, t in sc["tests"].items():
                        cont, ctrl = sc["summary"][t["continual"]], sc["summary"][t["control"]]
                        rows.append(
                            {
                                "state_pool": pool,
                                "variant": variant.name,
                                "tau": tau,
                                "layer": scope,
                                "test": name,
                                "runs": f"{t['n_a']} vs {t['n_b']}",
                                "continual Δ": cont["delta"]["mean"],
                                "control Δ": ctrl["delta"]["mean"],
                                "difference (pp)": t["diff"],
                                "CI low": t["low"],
                                "CI high": t["high"],
                                "p (two-sided)": t["p"],
                                "continual self size": cont["self_size"]["mean"],
                                "control self size": ctrl["self_size"]["mean"],
                                "verdict": outcome(t),
                            }
                        )
    return rows


def verdict_counts(rows: Sequence[dict]) -> dict[str, dict[str, int]]:
    """Per layer, how many of the table's combinations give each verdict."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        by = out.setdefault(r["layer"], {})
        by[r["verdict"]] = by.get(r["verdict"], 0) + 1
    return out


def summary_lines(rows: Sequence[dict]) -> list[str]:
    """One line per layer: the verdicts across every pool, variant and tau."""
    return [
        f"robustness {layer}: "
        + ", ".join(f"{n} × {v}" for v, n in sorted(counts.items()))
        + f" (of {sum(counts.values())} pool × variant × tau combinations)"
        for layer, counts in verdict_counts(rows).items()
    ]
