"""The plateau rule of the paper's S9: two consecutive episode-return windows, minimum return,
relative change of the means, and a standard-deviation safeguard; and, as a phase callback, the stop it makes
and the pass/fail verdict of the attempt it ends."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from selfexp import rundir
from selfexp.training.callbacks import PhaseCallback, PhaseRun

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


class PlateauStop(PhaseCallback):
    """Ends an attempt at a plateau (from plateau.min_steps on) or at its most env steps, and gives its verdict.

    With a fixed `budget` of env steps (transfers) there is no plateau switching: the attempt runs its budget and
    passes unless its loss diverges. Otherwise it passes on the last window's return (plateau.pass_return) or its
    success rate (plateau.pass_metric=success)."""

    def __init__(self, cfg: PlateauConfig, behavior: str, budget: int | None):
        self.cfg, self.behavior, self.budget = cfg, behavior, budget
        self.max_steps = budget if budget is not None else cfg.max_steps
        self.detector = PlateauDetector(
            cfg.window_episodes, cfg.min_return_for(behavior), cfg.rel_change, cfg.std_coeff
        )
        # (phase env steps, mean return of the recent window) at every log interval
        self.history: list[tuple[int, float]] = []
        self._checked_episodes = -1

    def on_check(self, run: PhaseRun) -> None:
        self.detector.add(run.returns)

    def on_log(self, run: PhaseRun) -> None:
        self.history.append((run.steps, self.detector.recent_mean()))

    def stop(self, run: PhaseRun) -> str | None:
        if (
            self.budget is None
            and run.steps >= self.cfg.min_steps
            and self.detector.episodes != self._checked_episodes
        ):
            self._checked_episodes = self.detector.episodes  # the windows only change when episodes end
            if self.detector.stats().plateaued:
                return "plateau"
        if run.steps >= self.max_steps:
            return "max_steps" if self.budget is None else "budget"
        return None

    def final_return(self) -> float:
        """The recent window's mean return: what the return verdict judges."""
        stats = self.detector.stats()
        return stats.mu_recent if stats.full else self.detector.recent_mean()

    def verdict(self, reason: str, success_rate: float | None) -> tuple[str, str]:
        """(status, reason) of an attempt that ended for `reason` without a diverged loss."""
        c = self.cfg
        if self.budget is not None:
            return (
                rundir.SUCCESS,
                reason,
            )  # a fixed budget is the whole measurement, whatever the return reached
        if c.pass_metric == "success":
            if success_rate is not None and success_rate >= c.pass_success:
                return rundir.SUCCESS, reason
            rate = success_rate or 0.0
            return (
                rundir.FAILED,
                f"{reason}; success rate {rate:.2f} below the pass threshold {c.pass_success:g}",
            )
        final, threshold = self.final_return(), c.pass_return_for(self.behavior)
        if math.isfinite(final) and final >= threshold:
            return rundir.SUCCESS, reason
        return rundir.FAILED, f"{reason}; final return {final:.1f} below the pass threshold {threshold:g}"
