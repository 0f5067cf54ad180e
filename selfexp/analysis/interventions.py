"""Transfer-curve metrics and paired statistics for the freeze and lesion interventions (pure functions).

A pair is two transfers that differ only in the intervention (same source checkpoint, target and seed);
`a` is the primary condition (self-freeze; task-lesion, as in the authors' notebooks) and `b` the reference.
Every metric is positive when `a` does better. The three metrics:

- `horizontal_advantage`: the authors' rule (FreezePlotsClean&Analyse.ipynb): how long before the window's
  end the winner last rose through the loser's final level, as a percentage of `x_max` (not of the window).
- `area_between`: the mean gap a - b over the window in units of `scale`, times 100 (the signed area between
  the two curves once both axes are normalised to [0, 1]); it does not hinge on one crossing.
- `steps_advantage`: how much sooner `a` first reaches a return level than `b`, as a percentage of `x_max`,
  an unreached level counting as `x_max` (censored at the budget).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats as sps

from selfexp.analysis.delta_tests import percentile_bootstrap

ArrayLike = Sequence[float] | np.ndarray


def _curve(steps: ArrayLike, returns: ArrayLike, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A learning curve as sorted float arrays; a repeated step keeps its last value (the authors' keep='last')."""
    s = np.asarray(steps, dtype=float).ravel()
    r = np.asarray(returns, dtype=float).ravel()
    if s.size != r.size or s.size == 0:
        raise ValueError(
            f"{name}: steps ({s.size}) and returns ({r.size}) must be equally long and not empty"
        )
    if not (np.isfinite(s).all() and np.isfinite(r).all()):
        raise ValueError(f"{name}: steps and returns must be finite")
    order = np.argsort(s, kind="stable")
    s, r = s[order], r[order]
    keep = np.append(s[1:] != s[:-1], True)
    return s[keep], r[keep]


def _check_window(x_min: float, x_max: float) -> None:
    if not (math.isfinite(x_min) and math.isfinite(x_max) and 0 <= x_min < x_max):
        raise ValueError(f"window [{x_min}, {x_max}] must satisfy 0 <= x_min < x_max")


def _on_window(s: np.ndarray, r: np.ndarray, x_min: float, x_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The curve's points inside the window plus its linear interpolation at both ends (flat beyond the data)."""
    xs = np.concatenate([[x_min], s[(s > x_min) & (s < x_max)], [x_max]])
    return xs, np.interp(xs, s, r)


def _last_upward_crossing(xs: np.ndarray, ys: np.ndarray, level: float) -> float:
    """Step of the last rise through `level` (linear interpolation); xs[0] when the curve is above it throughout."""
    below = np.flatnonzero(ys <= level)
    if below.size == 0:
        return float(xs[0])
    i = int(below[-1])
    if i == xs.size - 1:  # the curve ends at or below the level: it never stays above
        return float(xs[-1])
    return float(xs[i] + (level - ys[i]) / (ys[i + 1] - ys[i]) * (xs[i + 1] - xs[i]))


def horizontal_advantage(
    steps_a: ArrayLike,
    returns_a: ArrayLike,
    steps_b: ArrayLike,
    returns_b: ArrayLike,
    x_min: float,
    x_max: float,
    tie: float = 1.0,
) -> float | None:
    """The authors' horizontal advantage of `a` over `b` in % of `x_max` (+ when `a` wins); None for a tie.

    Both curves are read at `x_max`; ends within `tie` of each other are a tie. The winner's curve on
    [x_min, x_max] is scanned backwards for its last upward crossing of the loser's end value t (x_min when it
    is above throughout); the advantage is ±100·(x_max - t)/x_max, so at most ±80 for a 1e8-5e8 window.
    """
    _check_window(x_min, x_max)
    if not (math.isfinite(tie) and tie >= 0):
        raise ValueError(f"tie={tie} must be a finite number >= 0")
    sa, ra = _curve(steps_a, returns_a, "curve a")
    sb, rb = _curve(steps_b, returns_b, "curve b")
    end_a, end_b = float(np.interp(x_max, sa, ra)), float(np.interp(x_max, sb, rb))
    if abs(end_a - end_b) <= tie:
        return None
    a_wins = end_a > end_b
    s_w, r_w = (sa, ra) if a_wins else (sb, rb)
    t = _last_upward_crossing(*_on_window(s_w, r_w, x_min, x_max), min(end_a, end_b))
    adv = 100.0 * (x_max - t) / x_max
    return adv if a_wins else -adv


def area_between(
    steps_a: ArrayLike,
    returns_a: ArrayLike,
    steps_b: ArrayLike,
    returns_b: ArrayLike,
    x_min: float,
    x_max: float,
    scale: float = 1.0,
) -> float:
    """100 × the mean of (a - b)/scale over [x_min, x_max], both curves linear between their points.

    The difference of two piecewise-linear curves is linear between the union of their points, so the
    trapezoid rule on that union is exact.
    """
    _check_window(x_min, x_max)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale={scale} must be a finite number > 0")
    sa, ra = _curve(steps_a, returns_a, "curve a")
    sb, rb = _curve(steps_b, returns_b, "curve b")
    grid = np.union1d(_on_window(sa, ra, x_min, x_max)[0], _on_window(sb, rb, x_min, x_max)[0])
    gap = np.interp(grid, sa, ra) - np.interp(grid, sb, rb)
    return float(100.0 * np.trapezoid(gap, grid) / (x_max - x_min) / scale)


def steps_to_level(steps: ArrayLike, returns: ArrayLike, level: float, x_max: float) -> float | None:
    """The first step (linear interpolation, from the first logged point) at which the curve reaches `level`,
    or None when it does not by `x_max`."""
    s, r = _curve(steps, returns, "curve")
    s, r = s[s <= x_max], r[s <= x_max]
    if s.size == 0:
        return None
    hit = np.flatnonzero(r >= level)
    if hit.size == 0:
        return None
    i = int(hit[0])
    if i == 0:
        return float(s[0])
    return float(s[i - 1] + (level - r[i - 1]) / (r[i] - r[i - 1]) * (s[i] - s[i - 1]))


def reach_level(reference: float, baseline: float, fraction: float) -> float:
    """The return `fraction` of the way from `baseline` (e.g. random actions) to `reference`."""
    return baseline + fraction * (reference - baseline)


def steps_advantage(t_a: float | None, t_b: float | None, x_max: float) -> float | None:
    """100·(t_b - t_a)/x_max, an unreached level (None) counting as x_max; None when neither curve reaches it."""
    if t_a is None and t_b is None:
        return None
    ta = x_max if t_a is None else t_a
    tb = x_max if t_b is None else t_b
    return 100.0 * (tb - ta) / x_max


def min_pairs(alpha: float) -> int:
    """The fewest pairs for which a one-sided sign or exact Wilcoxon test can reach p < alpha (p_min = 2^-n)."""
    return max(1, math.ceil(math.log2(1.0 / alpha) + 1e-12))


_NAN = float("nan")


def paired_statistics(
    d: ArrayLike, *, seed: int, resamples: int = 20_000, confidence: float = 0.95
) -> dict[str, float]:
    """One-sided tests that the paired differences `d` are > 0, and the effect size with its bootstrap CI.

    Bootstrap: SciPy's percentile bootstrap of the mean (`resamples`, `numpy.random.default_rng(seed)`), with the
    share of resampled means > 0; Wilcoxon signed-rank and paired t (`alternative="greater"`), sign test
    (`binomtest` on the non-zero differences); Cohen's dz = mean/sd.
    """
    x = np.asarray(d, dtype=float).ravel()
    x = x[np.isfinite(x)]
    out = _paired_summary(x, confidence)
    n = out["n"]
    if n < 2:
        return out
    out["se"] = out["sd"] / math.sqrt(n)
    spread = out["sd"] > 0
    if spread:
        out["cohen_dz"] = out["mean"] / out["sd"]
        t = sps.ttest_1samp(x, 0.0, alternative="greater")
        out["t"], out["t_p"] = float(t.statistic), float(t.pvalue)
    if resamples:
        out |= _bootstrap_mean(x, out["mean"], spread, seed=seed, resamples=resamples, confidence=confidence)
    if out["n_positive"] + out["n_negative"]:
        out |= _wilcoxon(x)
    return out


def _paired_summary(x: np.ndarray, confidence: float) -> dict[str, float]:
    """Every key of paired_statistics' record: the counts, mean, median, sd and sign test; NaN for the rest."""
    n = int(x.size)
    n_pos, n_neg = int((x > 0).sum()), int((x < 0).sum())
    return {
        "n": n,
        "n_positive": n_pos,
        "n_negative": n_neg,
        "n_zero": n - n_pos - n_neg,
        "mean": float(x.mean()) if n else _NAN,
        "median": float(np.median(x)) if n else _NAN,
        "sd": float(x.std(ddof=1)) if n > 1 else _NAN,
        "se": _NAN,
        "cohen_dz": _NAN,
        "ci_low": _NAN,
        "ci_high": _NAN,
        "confidence": confidence,
        "bootstrap_share_positive": _NAN,
        "wilcoxon_stat": _NAN,
        "wilcoxon_p": _NAN,
        # the same test the other way round, so a verdict can say when the reference did better
        "wilcoxon_p_less": _NAN,
        "sign_p": float(sps.binomtest(n_pos, n_pos + n_neg, 0.5, alternative="greater").pvalue)
        if n_pos + n_neg
        else _NAN,
        "t": _NAN,
        "t_p": _NAN,
    }


def _bootstrap_mean(
    x: np.ndarray, mean: float, spread: bool, *, seed: int, resamples: int, confidence: float
) -> dict[str, float]:
    """The percentile bootstrap of the mean: the share of resampled means > 0 and the CI."""
    boot = percentile_bootstrap(x, confidence=confidence, resamples=resamples, seed=seed)
    out = {"bootstrap_share_positive": float((boot.bootstrap_distribution > 0).mean())}
    if spread:
        out["ci_low"], out["ci_high"] = (
            float(boot.confidence_interval.low),
            float(boot.confidence_interval.high),
        )
    else:  # every resample has the same mean; SciPy reports NaN for a degenerate distribution
        out["ci_low"] = out["ci_high"] = mean
    return out


def _wilcoxon(x: np.ndarray) -> dict[str, float]:
    """The one-sided Wilcoxon signed-rank tests, greater (its statistic and p) and less."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SciPy warns that exact p-values are unavailable with ties or zeros
        w = sps.wilcoxon(x, alternative="greater")
        p_less = float(sps.wilcoxon(x, alternative="less").pvalue)
    return {"wilcoxon_stat": float(w.statistic), "wilcoxon_p": float(w.pvalue), "wilcoxon_p_less": p_less}


def _p(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.3g}"


def verdict(
    stats: dict,
    *,
    primary: str,
    reference: str,
    ties: int,
    alpha: float,
    metric: str = "horizontal advantage",
) -> str:
    """One sentence computed from the numbers: who won how many pairs, the effect with its CI, the tests."""
    n = stats["n"]
    tie_note = f", {ties} tie(s) left out" if ties else ""
    if n < min_pairs(alpha):
        return (
            f"{primary} vs {reference}: too few pairs to test ({n} non-tied pair(s){tie_note}; a one-sided test at "
            f"α = {alpha:g} needs at least {min_pairs(alpha)})."
        )
    ci = (
        f" ({100 * stats['confidence']:g}% CI {stats['ci_low']:+.2f} to {stats['ci_high']:+.2f})"
        if math.isfinite(stats["ci_low"])
        else ""
    )
    share = stats["bootstrap_share_positive"]
    boot = f", bootstrap {100 * share:.1f}% of means > 0" if math.isfinite(share) else ""
    wp = stats["wilcoxon_p"]
    if math.isfinite(wp) and wp < alpha:
        outcome = f"{primary} adapted faster than {reference} (one-sided Wilcoxon p < {alpha:g})"
    elif stats["wilcoxon_p_less"] < alpha:
        outcome = (
            f"the reverse: {reference} adapted faster than {primary} (one-sided Wilcoxon the other way, "
            f"p = {_p(stats['wilcoxon_p_less'])})"
        )
    else:
        outcome = f"no significant difference at α = {alpha:g} (one-sided Wilcoxon)"
    return (
        f"{primary} beat {reference} in {stats['n_positive']} of {n} pairs{tie_note}; mean {metric} "
        f"{stats['mean']:+.2f}%{ci}{boot}; Wilcoxon p = {_p(wp)}, sign test p = {_p(stats['sign_p'])}, "
        f"paired t p = {_p(stats['t_p'])}: {outcome}."
    )
