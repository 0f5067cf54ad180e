"""Statistics of Δ against answers derived by hand (and against the paper's §S6 numbers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from selfexp.analysis.comparison import welch_runs
from selfexp.analysis.delta_tests import (
    bootstrap_mean,
    delta_tests,
    one_sided_lower_bound,
    summarize,
    two_sided_interval,
    ztest_from_summary,
)


def log10_normal_tail(z: float) -> float:
    """Asymptotic log10 P(Z >= z) = log10(phi(z)/z (1 - 1/z^2 + 3/z^4 - 15/z^6)), accurate for z > 20."""
    log_phi = -0.5 * z * z - 0.5 * math.log(2 * math.pi)
    series = 1 - 1 / z**2 + 3 / z**4 - 15 / z**6
    return (log_phi - math.log(z) + math.log(series)) / math.log(10)


def test_ztest_on_a_round_case():
    # SE = 10 / sqrt(100) = 1, z = 2, P(Z >= 2) = 0.0227501319...
    z, lp = ztest_from_summary(2.0, 10.0, 100)
    assert z == pytest.approx(2.0)
    assert lp == pytest.approx(math.log10(0.5 * math.erfc(2 / math.sqrt(2))), rel=1e-12)


def test_ztest_against_a_benchmark_and_a_negative_mean():
    z, lp = ztest_from_summary(14.0, 4.0, 64, null=15.0)  # SE 0.5, z = -2
    assert z == pytest.approx(-2.0)
    assert 10**lp == pytest.approx(1 - 0.0227501319481792, rel=1e-9)


@pytest.mark.parametrize("z_target", [40.0, 165.574, 1000.0])
def test_log10_p_stays_finite_and_exact_for_huge_z(z_target):
    z, lp = ztest_from_summary(z_target, 1.0, 1)  # n < 2 has no sd: nan
    assert math.isnan(z) and math.isnan(lp)
    z, lp = ztest_from_summary(z_target, 10.0, 100)  # SE 1: z = the mean
    assert z == pytest.approx(z_target)
    assert math.isfinite(lp)
    assert lp == pytest.approx(log10_normal_tail(z_target), abs=1e-6)


def test_ztest_reproduces_the_papers_section_s6():
    z, lp = ztest_from_summary(16.921, 3.093, 916)
    assert 3.093 / math.sqrt(916) == pytest.approx(0.1022, abs=5e-5)
    assert z == pytest.approx(165.57, abs=0.01)
    # the rounded summary gives z = 165.577; the notebook's unrounded z = 165.574 printed log10 p = -5955.636
    assert lp == pytest.approx(log10_normal_tail(z), abs=1e-6)
    # (z is printed to 3 decimals and log10 p moves by z/ln 10 = 0.072 per 0.001 of z)
    assert ztest_from_summary(165.574, 10.0, 100)[1] == pytest.approx(-5955.636, abs=0.04)
    z15, lp15 = ztest_from_summary(16.921, 3.093, 916, null=15.0)
    assert z15 == pytest.approx(18.80, abs=0.01)
    assert lp15 == pytest.approx(-78.4, abs=0.05)
    assert one_sided_lower_bound(16.921, 3.093 / math.sqrt(916), 0.99) == pytest.approx(16.683, abs=1e-3)
    lo, hi = two_sided_interval(16.921, 3.093 / math.sqrt(916), 0.99)
    assert lo == pytest.approx(16.658, abs=1e-3) and hi == pytest.approx(17.184, abs=1e-3)


def test_zero_spread_gives_an_infinite_z_and_exact_log_p():
    z, lp = ztest_from_summary(3.0, 0.0, 10)
    assert z == math.inf and lp == -math.inf


def test_summary_of_known_values():
    s = summarize([1.0, 2.0, 3.0, 4.0, float("nan")])
    assert s["n"] == 4 and s["mean"] == 2.5
    assert s["sd"] == pytest.approx(math.sqrt(5 / 3))
    assert s["se"] == pytest.approx(math.sqrt(5 / 3) / 2)
    assert s["median"] == 2.5 and s["frac_positive"] == 1.0
    assert summarize([])["n"] == 0


def test_welch_on_run_means_matches_the_hand_formula():
    a, b = [5.0, 6.0, 7.0, 8.0], [1.0, 3.0, 2.0]
    va, vb = np.var(a, ddof=1) / 4, np.var(b, ddof=1) / 3
    t = (6.5 - 2.0) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / 3 + vb**2 / 2)
    w = welch_runs(a, b, 0.95)
    assert w["diff"] == pytest.approx(4.5)
    assert w["t"] == pytest.approx(t) and w["df"] == pytest.approx(df)
    from scipy import stats

    assert w["p"] == pytest.approx(2 * stats.t.sf(t, df), rel=1e-9)
    half = stats.t.ppf(0.975, df) * math.sqrt(va + vb)
    assert (w["low"], w["high"]) == (pytest.approx(4.5 - half), pytest.approx(4.5 + half))
    assert math.isnan(welch_runs([1.0], [2.0, 3.0], 0.95)["p"])
    assert math.isnan(welch_runs([1.0, 1.0], [2.0, 2.0], 0.95)["p"])  # no spread: nothing to test


def test_bootstrap_interval_is_seeded_and_brackets_the_mean():
    x = np.random.default_rng(0).normal(5.0, 1.0, 300)
    a = bootstrap_mean(x, confidence=0.95, resamples=2000, seed=1)
    b = bootstrap_mean(x, confidence=0.95, resamples=2000, seed=1)
    assert a == b
    se = x.std(ddof=1) / math.sqrt(x.size)
    assert a["low"] < x.mean() < a["high"]
    assert a["high"] - a["low"] == pytest.approx(2 * 1.96 * se, rel=0.15)
    assert a["frac_above_0"] == 1.0


def test_delta_tests_bundle():
    x = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    res = delta_tests(x, benchmark=15.0, confidence=0.99, resamples=500, seed=0)
    se = np.std(x, ddof=1) / math.sqrt(5)
    assert res["z"] == pytest.approx(14.0 / se)
    assert res["z_benchmark"] == pytest.approx(-1.0 / se)
    assert res["frac_at_least_benchmark"] == pytest.approx(0.4)
    assert res["cohen_d"] == pytest.approx(14.0 / np.std(x, ddof=1))
