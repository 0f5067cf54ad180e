"""The trainer's own phase callbacks (selfexp.training.plan.PhaseCallback): the progress bar and dashboard
scalars, the success rate, the thread sharing and the plateau stop with its pass/fail verdict (the rule itself
is selfexp.training.plateau). A phase's own ones (freezing, lesioning) are selfexp.training.intervention_hooks'."""

from __future__ import annotations

import math
import sys
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torchrl._utils import timeit
from tqdm import tqdm

from selfexp import cores, dashboard
from selfexp.training.plan import PhaseCallback, PhaseRun
from selfexp.training.plateau import PlateauDetector, verdict

if TYPE_CHECKING:
    from selfexp.config import PlateauConfig, ProfileConfig

# TorchRL timeit sections of an attempt, logged as time/<name>_s (totals over the attempt): the collector's batches
# (policy and env steps), replay (extend, sample), the attempt's first SAC update (the loss's compile, once per
# process), the other updates, and the host checks
TIMERS = ("collect", "replay", "first_update", "update", "checks")


class ProgressLog(PhaseCallback):
    """The attempt's progress bar and, at each log interval, its dashboard scalars: train/, reward_terms/,
    plateau/ (of `detector`, the plateau stop's) and the time/ totals of the loop's timeit sections."""

    def __init__(self, detector: PlateauDetector, logger):
        self.detector, self.logger = detector, logger
        self.bar: tqdm | None = None

    def on_start(self, run: PhaseRun) -> None:
        a = run.phase
        self.bar = tqdm(
            total=run.max_steps,
            desc=f"p{a.index:03d} c{a.cycle} {a.behavior} a{run.attempt}",
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            mininterval=1.0,
            file=sys.stderr,
        )

    def on_batch(self, run: PhaseRun) -> None:
        self.bar.update(run.batch.numel())

    def on_log(self, run: PhaseRun) -> None:
        data, detector, stats = run.batch, self.detector, self.detector.stats()
        elapsed = run.clock.elapsed()
        totals = timeit.todict(percall=False)
        metrics: dict[str, Any] = {
            "train/episode_return": detector.recent_mean(),
            "train/episodes": detector.episodes,
            "train/reward": float(data["next", "reward"].mean()),
            "train/phase_env_steps": run.steps,
            "train/updates": run.updates,
            **{f"time/{k}_s": totals.get(k, 0.0) for k in TIMERS},
            "time/elapsed_s": elapsed,
            "time/env_steps_per_s": run.steps / max(elapsed, 1e-9),
        }
        terms = data["next", "reward_terms"]
        for k in terms.keys():
            metrics[f"reward_terms/{k}"] = float(terms[k].mean())
        for k, v in run.losses.items():
            metrics[f"train/{k}"] = float(v)
        for k in ("mu_prev", "mu_recent", "sigma", "rel_change"):
            metrics[f"plateau/{k}"] = getattr(stats, k)
        metrics["plateau/plateaued"] = float(stats.plateaued)
        self.bar.set_postfix(ret=f"{detector.recent_mean():.1f}", upd=run.updates, refresh=False)
        dashboard.log_metrics(self.logger, {k: v for k, v in metrics.items() if finite(v)}, run.global_step)

    def on_end(self, run: PhaseRun) -> None:
        if self.bar is not None:
            self.bar.close()


class SuccessRate(PhaseCallback):
    """The share of the last `window` episodes with a task success (robots that report one), logged as
    train/success_rate at each log interval; `history` is its curve, (phase env steps, rate) at each."""

    def __init__(self, window: int, logger):
        self.recent: deque[bool] = deque(maxlen=window)
        self.history: list[tuple[int, float]] = []
        self.logger = logger

    @property
    def rate(self) -> float | None:
        """The share now (None: no episode reported a success or its absence)."""
        return float(np.mean(self.recent)) if self.recent else None

    def on_check(self, run: PhaseRun) -> None:
        self.recent.extend(run.successes)

    def on_log(self, run: PhaseRun) -> None:
        if self.recent:
            self.history.append((run.steps, float(np.mean(self.recent))))
            dashboard.log_metrics(self.logger, {"train/success_rate": self.history[-1][1]}, run.global_step)


class ShareCores(PhaseCallback):
    """The threads the phase takes (learner and physics), changed while it runs as other processes' use of the
    cores changes (selfexp.cores.ThreadShare); a fixed count (profile.threads) never changes."""

    def __init__(self, profile: ProfileConfig, width: int, echo):
        self.profile, self.width, self.echo = profile, width, echo
        self.share: cores.ThreadShare | None = None

    def on_start(self, run: PhaseRun) -> None:
        p = self.profile
        self.share = cores.ThreadShare(
            torch.get_num_threads(),
            cores.most_learner_threads(cores.useful_learner_threads(p.batch_size, self.width)),
            adaptive=cores.fixed_threads(p.threads) is None,
        )

    def on_batch(self, run: PhaseRun) -> None:
        if (k := self.share.poll()) is None:
            return
        torch.set_num_threads(k)
        run.env.limit_physics_threads(k)
        # the line lands above the progress bar, and in train.log
        with tqdm.external_write_mode(file=sys.stderr):
            others = self.share.others
            self.echo(
                f"selfexp: other processes keep {others or 0:.1f} cores busy: {threads_text(k)} from now on"
            )


def threads_text(k: int) -> str:
    return f"{k} thread{'s' if k != 1 else ''}"


def finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


class PlateauStop(PhaseCallback):
    """The plateau rule (selfexp.training.plateau) as a callback: ends an attempt at a plateau (from
    plateau.min_steps on) or at its most env steps, and gives its verdict.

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
        """(status, reason) of an attempt that ended for `reason` without a diverged loss (plateau.verdict)."""
        return verdict(self.cfg, self.behavior, self.budget, reason, self.final_return(), success_rate)
