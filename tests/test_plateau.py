"""The plateau rule of S9 on synthetic return streams: each condition on its own."""

from __future__ import annotations

import numpy as np
import pytest

from selfexp.training.plateau import PlateauDetector


def _detector(**kw):
    args = dict(window=50, min_return=500.0, rel_change=0.05, std_coeff=1.0)
    args.update(kw)
    return PlateauDetector(**args)


def test_needs_two_full_windows():
    d = _detector()
    d.add([1000.0] * 99)
    assert not d.stats().full and not d.stats().plateaued
    d.add([1000.0])
    s = d.stats()
    assert s.full and s.plateaued and s.mu_prev == s.mu_recent == 1000.0


def test_stable_returns_above_the_minimum_plateau():
    rng = np.random.default_rng(0)
    d = _detector()
    d.add(1000 + 20 * rng.standard_normal(100))
    assert d.stats().plateaued


def test_minimum_return_blocks_a_flat_low_stream():
    d = _detector()
    d.add([400.0] * 100)
    s = d.stats()
    assert s.rel_change_ok and s.std_ok and not s.min_return_ok and not s.plateaued


def test_relative_change_blocks_a_rising_stream():
    rng = np.random.default_rng(1)
    d = _detector()
    d.add(np.r_[800 + 200 * rng.standard_normal(50), 1000 + 200 * rng.standard_normal(50)])
    s = d.stats()
    assert s.rel_change > 0.05 and not s.rel_change_ok and not s.plateaued


def test_std_safeguard_blocks_a_shift_that_is_small_relative_but_large_in_sigmas():
    # means 10000 and 10300 (3 % change, within 5 %), but the returns barely vary: the shift is many sigmas
    d = _detector()
    d.add([10000.0, 10001.0] * 25 + [10300.0, 10301.0] * 25)
    s = d.stats()
    assert s.rel_change_ok and s.min_return_ok
    assert not s.std_ok and not s.plateaued
    assert s.sigma == pytest.approx(np.std([10000, 10001] * 25 + [10300, 10301] * 25))


def test_std_safeguard_passes_the_same_shift_in_noisy_returns():
    rng = np.random.default_rng(2)
    d = _detector()
    d.add(np.r_[10000 + 1000 * rng.standard_normal(50), 10300 + 1000 * rng.standard_normal(50)])
    s = d.stats()
    assert s.std_ok


def test_only_the_last_two_windows_count():
    d = _detector(window=3)
    d.add([0, 0, 0, 0, 0, 0] + [1000] * 6)
    s = d.stats()
    assert s.mu_prev == 1000 and s.mu_recent == 1000 and s.plateaued
    assert d.episodes == 12


def test_relative_change_uses_the_previous_mean_with_eps():
    d = _detector(window=2, min_return=-1e9)
    d.add([0.0, 0.0, 1e-9, 1e-9])
    assert d.stats().rel_change > 0.05  # |1e-9 - 0| / (0 + 1e-8) = 0.1


def test_bad_window_is_refused():
    with pytest.raises(ValueError, match="plateau window must be >= 1"):
        PlateauDetector(0, 0, 0.05, 1.0)


def test_the_verdict_passes_a_budget_and_judges_a_plateau_run_on_its_return_or_success_rate():
    """A fixed budget passes whatever it reached; otherwise the final return (per behaviour) or, under
    pass_metric=success, the success rate must reach its threshold, and a failure says which fell short."""
    from selfexp.config import PlateauConfig
    from selfexp.training.plateau import verdict

    cfg = PlateauConfig(pass_return=100.0, pass_return_by_behavior={"bob": 20.0})
    assert verdict(cfg, "walk", 320, "budget", float("nan"), None) == ("success", "budget")
    assert verdict(cfg, "walk", None, "plateau", 150.0, None) == ("success", "plateau")
    assert verdict(cfg, "bob", None, "plateau", 25.0, None) == ("success", "plateau")
    assert verdict(cfg, "walk", None, "max_steps", 25.0, None) == (
        "failed",
        "max_steps; final return 25.0 below the pass threshold 100",
    )
    assert verdict(cfg, "walk", None, "max_steps", float("nan"), None)[0] == "failed"
    arm = PlateauConfig(pass_metric="success", pass_success=0.5)
    assert verdict(arm, "reach", None, "max_steps", 0.0, 0.5) == ("success", "max_steps")
    assert verdict(arm, "reach", None, "max_steps", 5000.0, None) == (
        "failed",
        "max_steps; success rate 0.00 below the pass threshold 0.5",
    )
