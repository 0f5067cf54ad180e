"""A phase as a run plans it, and the contract between the attempt's loop and its callbacks.

`PlannedPhase` is what selfexp.training.runner (a curriculum's phases) and selfexp.training.transfer_runner (a
transfer run's) plan and what selfexp.training.phase trains. The loop there collects a batch, puts it in the
replay buffer, runs the SAC updates, makes its host checks and asks its callbacks whether to stop; everything
else is a `PhaseCallback` (the pattern of BenchMARL's `Callback`), called in list order at its points with the
attempt's `PhaseRun`: the progress log, the success rate, the thread sharing and the plateau stop
(selfexp.training.callbacks), freezing and lesioning (selfexp.training.intervention_hooks)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch

    from selfexp.training.sac import SACAgent


@dataclass(frozen=True)
class PlannedPhase:
    """One phase of a run's plan (selfexp.training.runner plans a curriculum's, transfer_runner a transfer run's):
    where it sits, its attempts' seeds, the weights they start from, what they run with, what ends them and what
    they record beside the common keys."""

    index: int
    cycle: int
    position: int  # its behaviour's place in the cycle (or a transfer target's among the source's behaviours)
    behavior: str
    # attempt k's seed (its env, collector, torch and reference episode); the phase takes at most len(seeds) attempts
    seeds: tuple[int, ...]
    actor_in: dict | None = None  # the weights every attempt starts from (None: fresh)
    critic_in: dict | None = None
    callbacks: tuple[PhaseCallback, ...] = ()  # the phase's own (a freeze, a lesion), after the trainer's
    # a fixed budget of env steps (transfers): no plateau switching, passes unless the loss diverges
    budget: int | None = None
    meta: dict = field(default_factory=dict)  # extra meta.json keys of each attempt's checkpoint
    files: dict = field(default_factory=dict)  # extra JSON files of each attempt's checkpoint, by name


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
