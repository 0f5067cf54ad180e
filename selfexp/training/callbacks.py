"""What a phase attempt does beside its loop, as callbacks (the pattern of BenchMARL's `Callback`).

The loop (selfexp.training.phase) collects a batch, puts it in the replay buffer, runs the SAC updates, makes its
host checks and asks its callbacks whether to stop. Everything else is a callback, called in list order at the
points of `PhaseCallback`: the progress bar and dashboard scalars, the success rate and the thread sharing here,
the plateau stop and the pass/fail verdict in selfexp.training.plateau, freezing and lesioning in
selfexp.training.intervention_hooks."""

from __future__ import annotations

import math
import sys
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torchrl._utils import timeit
from tqdm import tqdm

from selfexp import cores, dashboard

if TYPE_CHECKING:
    from selfexp.config import ProfileConfig
    from selfexp.training.phase import PlannedPhase
    from selfexp.training.plateau import PlateauDetector
    from selfexp.training.sac import SACAgent

# TorchRL timeit sections of an attempt, logged as time/<name>_s (totals over the attempt): the collector's batches
# (policy and env steps), replay (extend, sample), the attempt's first SAC update (the loss's compile, once per
# process), the other updates, and the host checks
TIMERS = ("collect", "replay", "first_update", "update", "checks")


@dataclass
class PhaseRun:
    """What the loop shares with its callbacks: the attempt, its agent and env, and how far it got."""

    phase: PlannedPhase
    attempt: int
    base_step: int  # the run's env steps before this attempt
    max_steps: int  # the attempt's most env steps: its fixed budget or plateau.max_steps
    agent: SACAgent | None = None
    env: Any = None  # the training env (its physics threads)
    steps: int = 0
    updates: int = 0
    batch: Any = None  # the last collector batch
    losses: dict[str, torch.Tensor] = field(default_factory=dict)  # the last update's
    # the returns and task successes of the episodes that ended since the last host check (at a host check)
    returns: list[float] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    clock: Any = None  # the attempt's timeit clock

    @property
    def seed(self) -> int:
        """The attempt's seed."""
        return self.phase.seeds[self.attempt]

    @property
    def global_step(self) -> int:
        """The run's env steps so far (the dashboard's x axis)."""
        return self.base_step + self.steps


class PhaseCallback:
    """One concern of a phase attempt, called by the loop at fixed points; the base class does nothing at each."""

    def on_start(self, run: PhaseRun) -> None:
        """After the incoming weights are loaded, before the first collection and update."""

    def on_update(self, run: PhaseRun) -> None:
        """After every SAC update's optimiser steps (and its Polyak step), inside the update's timer."""

    def on_batch(self, run: PhaseRun) -> None:
        """After every collector batch, its updates and the collector's weight sync."""

    def on_check(self, run: PhaseRun) -> None:
        """At a host check, inside its timer, with the episodes that ended since the last (before the finite-loss
        check, so a diverged attempt still records them)."""

    def on_log(self, run: PhaseRun) -> None:
        """At a log interval (profile.log_every), after its host check."""

    def stop(self, run: PhaseRun) -> str | None:
        """After each host check: why the attempt ends now, or None to go on."""
        return None

    def on_end(self, run: PhaseRun) -> None:
        """When the loop ends, however it ends (a stop, a diverged loss, an interrupt, an error)."""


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
