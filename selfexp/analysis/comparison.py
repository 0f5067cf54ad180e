"""Continual against each single-behaviour control, with runs as the independent units.

The paper's question is whether continual learning grows a more persistent self than a constant task. Each
run gives one mean Δ (over its post-stabilisation transitions) and one mean self size and persistence (over
its post-stabilisation checkpoints); the conditions (one per curriculum) are compared on those run means with
Welch's t-test (SciPy), never on pooled transitions, because the transitions of one run share its weights.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from scipy import stats as sps

from selfexp.subnet.rows import ALL_LAYERS
from selfexp.subnet.runs import CONTINUAL, RunInfo

RUN_METRICS = ("delta", "self_size", "task_size", "self_persistence", "task_persistence")
# the power a study should have to detect the observed difference (the usual 80 %), at the verdicts' level
TARGET_POWER = 0.8
# beyond this many runs per condition the estimate is reported as not reachable (NaN)
POWER_CAP = 100_000


def conditions_of(runs: Sequence[RunInfo]) -> dict[str, str]:
    """Each analysed curriculum and whether it is `continual` (>1 behaviour) or a `control`; continual first."""
    return {
        r.curriculum: r.condition
        for r in sorted(runs, key=lambda r: (r.condition != CONTINUAL, r.curriculum))
    }


def _mean(values: list[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


def _pooled_layers(ckpt_rows: Sequence[dict]) -> list[dict]:
    """Checkpoint rows of the across-layer scope: sizes summed, persistence averaged over the scored units."""
    by: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for r in ckpt_rows:
        by[(r["curriculum"], r["run"], r["checkpoint"])].append(r)
    pooled = []
    for rows in by.values():
        row = {**rows[0], "layer": ALL_LAYERS}
        for side in ("self", "task"):
            row[f"{side}_size"] = sum(r[f"{side}_size"] for r in rows)
            scored = [(r[f"{side}_persistence"], r[f"{side}_scored"]) for r in rows if r[f"{side}_scored"]]
            n = sum(k for _, k in scored)
            row[f"{side}_persistence"] = sum(p * k for p, k in scored) / n if n else math.nan
        pooled.append(row)
    return pooled


def run_values(
    ckpt_rows: Sequence[dict], trans_rows: Sequence[dict], scope: str, min_source_cycle: int
) -> dict[str, dict[str, dict]]:
    """Per curriculum and run: mean Δ over included transitions, mean sizes and persistence after stabilisation."""
    trans: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in trans_rows:
        if r["layer"] == scope and r["included"]:
            trans[(r["curriculum"], r["run"])].append(r["delta"])
    ckpts: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in _pooled_layers(ckpt_rows) if scope == ALL_LAYERS else ckpt_rows:
        if r["layer"] == scope and r["cycle"] >= min_source_cycle:
            ckpts[(r["curriculum"], r["run"])].append(r)
    out: dict[str, dict[str, dict]] = defaultdict(dict)
    for key in sorted(set(trans) | set(ckpts)):
        rows = ckpts.get(key, [])
        values = {"delta": _mean(trans.get(key, [])), "transitions": len(trans.get(key, []))}
        for m in RUN_METRICS[1:]:
            values[m] = _mean([float(r[m]) for r in rows])
        out[key[0]][key[1]] = values
    return dict(out)


def condition_summary(values: list[float], level: float) -> dict:
    """Mean of the run means with a t-interval (NaN below two runs)."""
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    out = {
        "n_runs": int(a.size),
        "mean": float(a.mean()) if a.size else math.nan,
        "low": math.nan,
        "high": math.nan,
    }
    if a.size >= 2:
        sem = float(sps.sem(a))
        lo, hi = (
            sps.t.interval(level, a.size - 1, loc=a.mean(), scale=sem) if sem > 0 else (a.mean(), a.mean())
        )
        out.update(low=float(lo), high=float(hi))
    return out


def power_two_sample(d: float, n: int, alpha: float) -> float:
    """Power of the two-sided two-sample t-test with n runs per condition at standardised difference d."""
    df = 2 * n - 2
    nc = d * math.sqrt(n / 2)
    crit = sps.t.ppf(1 - alpha / 2, df)
    power = float(sps.nct.sf(crit, df, nc) + sps.nct.cdf(-crit, df, nc))
    if math.isfinite(power):
        return power
    # SciPy's noncentral t gives NaN far in its tails (large n); the normal limit is exact enough there
    z = sps.norm.ppf(1 - alpha / 2)
    return float(sps.norm.sf(z - nc) + sps.norm.cdf(-z - nc))


def runs_for_power(diff: float, sd_a: float, sd_b: float, alpha: float, power: float = TARGET_POWER) -> float:
    """Runs per condition the difference `diff` needs for `power`, given the measured run-to-run spreads.

    The standardised difference uses the root mean square of the two conditions' sds; the count is the
    smallest n (equal in both conditions) whose two-sided t-test at `alpha` reaches `power`. NaN when the spread
    or the difference is zero or unknown, or when more than POWER_CAP runs would be needed.
    """
    sd = math.sqrt((sd_a**2 + sd_b**2) / 2) if math.isfinite(sd_a) and math.isfinite(sd_b) else math.nan
    if not (math.isfinite(diff) and math.isfinite(sd)) or sd == 0 or diff == 0:
        return math.nan
    d = abs(diff) / sd
    if power_two_sample(d, POWER_CAP, alpha) < power:
        return math.nan
    lo, hi = 2, POWER_CAP
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if power_two_sample(d, mid, alpha) >= power else (mid + 1, hi)
    return float(lo)


def welch_runs(a: Sequence[float], b: Sequence[float], level: float) -> dict:
    """Welch's two-sided t-test of mean(a) - mean(b) on run means, with its `level` confidence interval."""
    x = np.asarray([v for v in a if math.isfinite(v)], dtype=np.float64)
    y = np.asarray([v for v in b if math.isfinite(v)], dtype=np.float64)
    out = {"n_a": int(x.size), "n_b": int(y.size), "level": level}
    nan = {"diff": math.nan, "low": math.nan, "high": math.nan, "t": math.nan, "df": math.nan, "p": math.nan}
    if x.size < 2 or y.size < 2:
        return {**out, **nan, "diff": float(x.mean() - y.mean()) if x.size and y.size else math.nan}
    diff = float(x.mean() - y.mean())
    sd_a, sd_b = float(x.std(ddof=1)), float(y.std(ddof=1))
    out |= {"sd_a": sd_a, "sd_b": sd_b, "runs_for_power": runs_for_power(diff, sd_a, sd_b, 1 - level)}
    if np.ptp(x) == 0 and np.ptp(y) == 0:  # every run of each condition has the same value: no spread to test
        return {**out, **nan, "diff": diff}
    res = sps.ttest_ind(x, y, equal_var=False)
    ci = res.confidence_interval(confidence_level=level)
    return {
        **out,
        "diff": diff,
        "low": float(ci.low),
        "high": float(ci.high),
        "t": float(res.statistic),
        "df": float(res.df),
        "p": float(res.pvalue),
    }


def _p(p: float) -> str:
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def verdict(scope: str, continual: str, control: str, test: dict) -> str:
    """One sentence computed from the run-level test: separation (either direction), none, or untestable."""
    n = f"n={test['n_a']} vs {test['n_b']} runs"
    pct = f"{100 * test['level']:g}%"
    head = f"{scope}: continual ({continual})"
    if test["n_a"] < 2 or test["n_b"] < 2:
        return (
            f"{head} vs {control}: too few runs to test (need >= 2 per condition, {n}); "
            f"Δ differs by {test['diff']:+.1f} pp"
        )
    if not math.isfinite(test["p"]):
        return f"{head} vs {control}: cannot test, every run of both conditions has the same Δ ({n})"
    stats = f"({pct} CI {test['low']:.1f} to {test['high']:.1f}, Welch p={_p(test['p'])}, {n})"
    if test["p"] < 1 - test["level"]:
        if test["diff"] > 0:
            return f"{head} Δ exceeds {control}'s by {test['diff']:.1f} pp {stats}"
        return f"{head} Δ is below {control}'s by {-test['diff']:.1f} pp, the reverse of the paper's direction {stats}"
    return f"{head} vs {control}: no separation, Δ differs by {test['diff']:+.1f} pp {stats}"


def compare_conditions(
    runs: Sequence[RunInfo],
    ckpt_rows: Sequence[dict],
    trans_rows: Sequence[dict],
    *,
    scopes: Sequence[str],
    min_source_cycle: int,
    level: float,
) -> dict:
    """Per scope: each condition's run values and summaries, and every continual-control test with its verdict."""
    conditions = conditions_of(runs)
    continual = [c for c, kind in conditions.items() if kind == CONTINUAL]
    controls = [c for c, kind in conditions.items() if kind != CONTINUAL]
    out: dict = {"conditions": conditions, "level": level, "scopes": {}, "verdicts": []}
    for scope in scopes:
        values = run_values(ckpt_rows, trans_rows, scope, min_source_cycle)
        summary = {
            cond: {
                m: condition_summary([v[m] for v in values.get(cond, {}).values()], level)
                for m in RUN_METRICS
            }
            for cond in conditions
        }
        tests = {}
        for a in continual:
            for b in controls:
                deltas = [[v["delta"] for v in values.get(c, {}).values()] for c in (a, b)]
                test = welch_runs(*deltas, level)
                test["verdict"] = verdict(scope, a, b, test)
                tests[f"{a} - {b}"] = {"continual": a, "control": b, **test}
                out["verdicts"].append(test["verdict"])
        out["scopes"][scope] = {"runs": values, "summary": summary, "tests": tests}
    if not continual or not controls:
        have = ", ".join(f"{c} ({k})" for c, k in conditions.items())
        missing = "control (single-behaviour)" if continual else "continual"
        out["verdicts"].append(
            f"no comparison: the analysed runs hold no {missing} curriculum (they hold {have})"
        )
    return out


def per_cycle_bands(
    rows: Sequence[dict], curriculum: str, layer: str, metric: str, cycle_key: str = "cycle"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cycles and the median, 25th and 75th percentile across runs of each run's per-cycle mean of `metric`
    (checkpoint rows by `cycle`, or transition rows by `source_cycle`)."""
    by_run: dict[tuple[str, int], list[float]] = defaultdict(list)
    for r in rows:
        if r["curriculum"] == curriculum and r["layer"] == layer and math.isfinite(float(r[metric])):
            by_run[(r["run"], int(r[cycle_key]))].append(float(r[metric]))
    by_cycle: dict[int, list[float]] = defaultdict(list)
    for (_, cycle), vals in by_run.items():
        by_cycle[cycle].append(float(np.mean(vals)))
    cycles = np.array(sorted(by_cycle), dtype=np.int64)
    if cycles.size == 0:
        return cycles, *(np.zeros(0),) * 3
    q = np.array([np.percentile(by_cycle[c], [50, 25, 75]) for c in cycles])
    return cycles, q[:, 0], q[:, 1], q[:, 2]


def table_rows(comparison: dict) -> tuple[list[dict], list[dict]]:
    """The report's two tables: one row per condition and scope, one row per continual-control test."""
    cond_rows, test_rows = [], []
    for scope, sc in comparison["scopes"].items():
        for cond, s in sc["summary"].items():
            cond_rows.append(
                {
                    "layer": scope,
                    "condition": cond,
                    "kind": comparison["conditions"][cond],
                    "runs": s["delta"]["n_runs"],
                    "Δ (pp)": s["delta"]["mean"],
                    "Δ CI low": s["delta"]["low"],
                    "Δ CI high": s["delta"]["high"],
                    "self size": s["self_size"]["mean"],
                    "task size": s["task_size"]["mean"],
                    "self persistence": s["self_persistence"]["mean"],
                    "task persistence": s["task_persistence"]["mean"],
                }
            )
        for name, t in sc["tests"].items():
            test_rows.append(
                {
                    "layer": scope,
                    "continual − control": name,
                    "runs": f"{t['n_a']} vs {t['n_b']}",
                    "difference (pp)": t["diff"],
                    "CI low": t["low"],
                    "CI high": t["high"],
                    "Welch t": t["t"],
                    "df": t["df"],
                    "p (two-sided)": t["p"],
                    f"runs for {100 * TARGET_POWER:g}% power": t.get("runs_for_power", math.nan),
                }
            )
    return cond_rows, test_rows


def _cell(v: float, spec: str, width: int) -> str:
    return f"{v:>{width}{spec}}" if math.isfinite(v) else f"{'—':>{width}}"


def terminal_summary(comparison: dict) -> str:
    """A few lines for the terminal: per condition and layer self size, persistence and Δ, then the verdicts."""
    lines = [
        f"{'layer':<9} {'condition':<22} {'runs':>4} {'self size':>9} {'self pers':>9} {'task pers':>9} {'Δ pp':>7}"
    ]
    for scope, sc in comparison["scopes"].items():
        for cond, s in sc["summary"].items():
            lines.append(
                f"{scope:<9} {cond:<22} {s['delta']['n_runs']:>4} {_cell(s['self_size']['mean'], '.1f', 9)} "
                f"{_cell(s['self_persistence']['mean'], '.3f', 9)} {_cell(s['task_persistence']['mean'], '.3f', 9)} "
                f"{_cell(s['delta']['mean'], '.1f', 7)}"
            )
    return "\n".join(lines + comparison["verdicts"])
