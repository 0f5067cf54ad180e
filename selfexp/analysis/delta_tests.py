"""Statistics of the self-task separation Δ: summaries, one-sided z-tests and bootstrap.

p-values are reported as log10 p from the normal (or t) log-survival function, because the paper's
p ~ 10^-5956 underflows a float64 by thousands of orders of magnitude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats as sps

LN10 = math.log(10.0)


def _clean(x: Sequence[float] | np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).ravel()
    return a[np.isfinite(a)]


def summarize(x: Sequence[float] | np.ndarray) -> dict:
    """n, mean, sd (ddof 1), SE, median, quartiles and fraction > 0 of the finite values."""
    a = _clean(x)
    n = int(a.size)
    if n == 0:
        nan = math.nan
        return {
            "n": 0,
            "mean": nan,
            "sd": nan,
            "se": nan,
            "median": nan,
            "q25": nan,
            "q75": nan,
            "frac_positive": nan,
        }
    sd = float(a.std(ddof=1)) if n > 1 else math.nan
    q25, med, q75 = np.percentile(a, [25, 50, 75])
    return {
        "n": n,
        "mean": float(a.mean()),
        "sd": sd,
        "se": sd / math.sqrt(n) if n > 1 else math.nan,
        "median": float(med),
        "q25": float(q25),
        "q75": float(q75),
        "frac_positive": float((a > 0).mean()),
    }


def ztest_from_summary(mean: float, sd: float, n: int, null: float = 0.0) -> tuple[float, float]:
    """One-sided z-test of H1: E[x] > null from a summary; returns (z, log10 p), exact even for huge z."""
    if n < 2 or not math.isfinite(sd) or not math.isfinite(mean):
        return math.nan, math.nan
    se = sd / math.sqrt(n)
    diff = mean - null
    if se == 0.0:
        z = math.copysign(math.inf, diff) if diff != 0 else math.nan
        return z, (-math.inf if diff > 0 else 0.0 if diff < 0 else math.nan)
    z = diff / se
    return z, float(sps.norm.logsf(z)) / LN10


def one_sided_lower_bound(mean: float, se: float, confidence: float = 0.99) -> float:
    """Normal one-sided lower confidence bound mean - z_conf SE (2.326 SE at 99%)."""
    return mean - float(sps.norm.ppf(confidence)) * se


def two_sided_interval(mean: float, se: float, confidence: float = 0.99) -> tuple[float, float]:
    """Normal two-sided interval mean +- z_{(1+conf)/2} SE (2.576 SE at 99%)."""
    h = float(sps.norm.ppf(0.5 + confidence / 2)) * se
    return mean - h, mean + h


def percentile_bootstrap(a: np.ndarray, *, confidence: float, resamples: int, seed: int):
    """SciPy's percentile bootstrap of the mean of `a`, drawn with `numpy.random.default_rng(seed)`."""
    return sps.bootstrap(
        (a,),
        np.mean,
        n_resamples=resamples,
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
        vectorized=True,
    )


def bootstrap_mean(
    x: Sequence[float] | np.ndarray, *, confidence: float = 0.99, resamples: int = 10_000, seed: int = 0
) -> dict:
    """Percentile bootstrap interval of the mean and the fraction of resampled means above 0."""
    a = _clean(x)
    if a.size < 2 or resamples <= 0 or np.all(a == a[0]):
        return {"low": math.nan, "high": math.nan, "frac_above_0": math.nan, "resamples": int(resamples)}
    res = percentile_bootstrap(a, confidence=confidence, resamples=resamples, seed=seed)
    dist = res.bootstrap_distribution
    return {
        "low": float(res.confidence_interval.low),
        "high": float(res.confidence_interval.high),
        "frac_above_0": float((dist > 0).mean()),
        "resamples": int(resamples),
    }


def delta_tests(
    deltas: Sequence[float] | np.ndarray,
    *,
    benchmark: float = 15.0,
    confidence: float = 0.99,
    resamples: int = 10_000,
    seed: int = 0,
) -> dict:
    """The paper's §S6 battery on one set of Δ values: tests A (vs 0) and B (vs benchmark), bounds, bootstrap."""
    s = summarize(deltas)
    z0, lp0 = ztest_from_summary(s["mean"], s["sd"], s["n"], 0.0)
    zb, lpb = ztest_from_summary(s["mean"], s["sd"], s["n"], benchmark)
    lo2, hi2 = two_sided_interval(s["mean"], s["se"], confidence)
    a = _clean(deltas)
    return {
        **s,
        "z": z0,
        "log10_p": lp0,
        "benchmark": benchmark,
        "z_benchmark": zb,
        "log10_p_benchmark": lpb,
        "confidence": confidence,
        "lower_bound_one_sided": one_sided_lower_bound(s["mean"], s["se"], confidence),
        "interval_two_sided": [lo2, hi2],
        "cohen_d": s["mean"] / s["sd"] if s["n"] > 1 and s["sd"] > 0 else math.nan,
        "frac_at_least_benchmark": float((a >= benchmark).mean()) if a.size else math.nan,
        "bootstrap": bootstrap_mean(a, confidence=confidence, resamples=resamples, seed=seed),
    }
