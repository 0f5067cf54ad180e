"""The plateau rule of the paper's S9: two consecutive episode-return windows, minimum return,
relative change of the means, and a standard-deviation safeguard; and the pass/fail verdict of the attempt it
ends (selfexp.training.callbacks.PlateauStop makes the rule a phase's stop)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from selfexp import rundir

if TYPE_CHECKING:
    from selfexp.config import PlateauConfig


@dataclass(frozen=True)
class PlateauStats:
    """The statistics of the last check (NaN while the windows are not full)."""

    full: bool
    mu_prev: float
    mu_recent: float
    sigma: float
    rel_change: float
    min_return_ok: bool
    rel_change_ok: bool
    std_ok: bool

    @property
    def plateaued(self) -> bool:
        return self.full and self.min_return_ok and self.rel_change_ok and self.std_ok

    def to_dict(self) -> dict:
        d = asdict(self)
        d["plateaued"] = self.plateaued
        return d


class PlateauDetector:
    """Keeps the last 2 x `window` episode returns of a phase and decides whether they plateaued."""

    def __init__(
        self, window: int, min_return: float, rel_change: float, std_coeff: float, eps: float = 1e-8
    ):
        if window < 1:
            raise ValueError(f"plateau window must be >= 1 episode, got {window}")
        self.window = window
        self.min_return = min_return
        self.rel_change = rel_change
        self.std_coeff = std_coeff
        self.eps = eps
        self._returns: deque[float] = deque(maxlen=2 * window)
        self.episodes = 0

    def add(self, returns: Iterable[float]) -> None:
        for r in returns:
            self._returns.append(float(r))
            self.episodes += 1

    def stats(self) -> PlateauStats:
        nan = float("nan")
        if len(self._returns) < 2 * self.window:
            recent = np.asarray(self._returns)[-self.window :]
            mu = float(recent.mean()) if len(recent) else nan
            return PlateauStats(False, nan, mu, nan, nan, False, False, False)
        arr = np.asarray(self._returns)
        prev, recent = arr[: self.window], arr[self.window :]
        mu_prev, mu_recent = float(prev.mean()), float(recent.mean())
        sigma = float(arr.std())  # over both windows, ddof 0
        delta = abs(mu_recent - mu_prev)
        rel = delta / (abs(mu_prev) + self.eps)
        return PlateauStats(
            full=True,
            mu_prev=mu_prev,
            mu_recent=mu_recent,
            sigma=sigma,
            rel_change=rel,
            min_return_ok=mu_recent >= self.min_return,
            rel_change_ok=rel <= self.rel_change,
            std_ok=delta <= self.std_coeff * sigma,
        )

    def recent_mean(self) -> float:
        """Mean of the most recent window (or of what there is): the value pass/fail is judged on."""
        if not self._returns:
            return float("nan")
        return float(np.mean(np.asarray(self._returns)[-self.window :]))


def verdict(
    cfg: PlateauConfig,
    behavior: str,
    budget: int | None,
    reason: str,
    final_return: float,
    success_rate: float | None,
) -> tuple[str, str]:
    """(status, reason) of an attempt that ended for `reason` without a diverged loss: a fixed `budget` passes
    (it is the whole measurement, whatever the return reached); otherwise the success rate passes at
    plateau.pass_success (plateau.pass_metric=success), or the final return at plateau.pass_return."""
    if budget is not None:
        return rundir.SUCCESS, reason
    if cfg.pass_metric == "success":
        if success_rate is not None and success_rate >= cfg.pass_success:
            return rundir.SUCCESS, reason
        rate, need = success_rate or 0.0, cfg.pass_success
        return rundir.FAILED, f"{reason}; success rate {rate:.2f} below the pass threshold {need:g}"
    threshold = cfg.pass_return_for(behavior)
    if math.isfinite(final_return) and final_return >= threshold:
        return rundir.SUCCESS, reason
    return rundir.FAILED, f"{reason}; final return {final_return:.1f} below the pass threshold {threshold:g}"
