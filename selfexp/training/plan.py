"""A run as a plan of phases, and the contracts between the loops and their callbacks.

A run is a `RunPlan`: the list of its `PlannedPhase`s and the manifest blocks that say what it is, built by
`curriculum_plan(cfg)` here or `selfexp.training.transfer_plan.transfer_plan(cfg, source, spec)`. One
`selfexp.training.experiment.Experiment` runs any plan (lock, resume, retries, checkpoints, manifest records),
and `selfexp.training.phase` trains each attempt. That loop collects a batch, puts it in the replay buffer, runs
the SAC updates, makes its host checks and asks its callbacks whether to stop; everything else is a
`PhaseCallback` (the pattern of BenchMARL's `Callback`), called in list order at its points with the attempt's
`PhaseRun`: the progress log, the success rate, the thread sharing and the plateau stop
(selfexp.training.callbacks), freezing and lesioning (selfexp.training.intervention_hooks). What happens between
phases (the self monitor, Continual World's metrics) is a `RunCallback` of the experiment."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from selfexp.seeds import phase_seed

if TYPE_CHECKING:
    import torch

    from selfexp.config import TrainConfig
    from selfexp.training.sac import SACAgent

# a phase that starts from the run's incoming checkpoint: the attempt the previous phase kept (fresh weights
# for the first); it is known only when that phase ends, so the plan names it and the experiment resolves it
INCOMING = "incoming"


@dataclass(frozen=True)
class PlannedPhase:
    """One phase of a run's plan: where it sits, its attempts' seeds, the weights they start from, what they run
    with, what ends them, what they record beside the common keys and whether the kept attempt carries on."""

    index: int
    cycle: int
    position: int  # its behaviour's place in the cycle (or a transfer target's among the source's behaviours)
    behavior: str
    # attempt k's seed (its env, collector, torch and reference episode); the phase takes at most len(seeds) attempts
    seeds: tuple[int, ...]
    # where every attempt's weights come from: None fresh, INCOMING the run's incoming checkpoint, or a
    # checkpoint folder (a transfer's source); the critic too under sac.carry=actor_critic
    start: str | Path | None = None
    carries: bool = False  # the attempt the phase keeps becomes the run's incoming checkpoint
    callbacks: tuple[PhaseCallback, ...] = ()  # the phase's own (a freeze, a lesion), after the trainer's
    # a fixed budget of env steps (transfers): no plateau switching, passes unless the loss diverges
    budget: int | None = None
    meta: dict = field(default_factory=dict)  # extra meta.json keys of each attempt's checkpoint
    files: dict = field(default_factory=dict)  # extra JSON files of each attempt's checkpoint, by name


@dataclass(frozen=True)
class RunPlan:
    """A run's phases in order and the manifest blocks that say what the run is."""

    phases: tuple[PlannedPhase, ...]
    curriculum: dict  # the manifest's curriculum block: name, behaviours, cycles, control, carry
    extra: dict = field(default_factory=dict)  # keys a new run's manifest has beside the common ones

    @property
    def total(self) -> int:
        return len(self.phases)

    @property
    def behaviors(self) -> list[str]:
        return list(self.curriculum["behaviors"])


def curriculum_plan(cfg: TrainConfig) -> RunPlan:
    """The curriculum's behaviours cycle after cycle: each phase from the run's incoming checkpoint, plateau
    switching with up to plateau.max_retries retries (one seed per attempt), the kept attempt carried on."""
    c, behaviors = cfg, list(cfg.curriculum.behaviors)
    phases = []
    for index in range(c.profile.cycles * len(behaviors)):
        cycle, position = divmod(index, len(behaviors))
        seeds = tuple(
            phase_seed(c.seed, cycle, position, attempt, c.seeding)
            for attempt in range(c.plateau.max_retries + 1)
        )
        phases.append(
            PlannedPhase(index, cycle, position, behaviors[position], seeds, start=INCOMING, carries=True)
        )
    curriculum = {
        "name": c.curriculum.name,
        "behaviors": behaviors,
        "cycles": c.profile.cycles,
        "control": c.curriculum.is_control,
        "carry": c.sac.carry,
    }
    return RunPlan(tuple(phases), curriculum)


class RunCallback:
    """One concern of a whole run, between its phases (the self monitor, Continual World's metrics); the
    experiment calls each in list order, and the base class does nothing at each point."""

    def on_start(self, experiment: Any, manifest: dict) -> None:
        """Before the first phase this command trains, with the run's logger made: `experiment` is the
        selfexp.training.experiment.Experiment (its cfg, run_dir, logger and echo)."""

    def after_phase(self, manifest: dict) -> None:
        """After each phase's record is written."""

    def on_phases_done(self, manifest: dict) -> None:
        """When the last phase is done, before the run is marked finished (wait here for queued work)."""

    def on_finished(self, manifest: dict) -> None:
        """After the run is marked finished and its summary written."""

    def close(self, wait: bool) -> None:
        """Always, last; wait=False after an error or a Ctrl-C (drop what is queued)."""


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
