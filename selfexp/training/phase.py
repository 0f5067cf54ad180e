"""One phase attempt's training: env, collector, fresh replay buffer, SAC updates, plateau or fixed budget.

Everything beside collect, extend, update and the host checks is a callback (selfexp.training.plan): the
progress log, the success rate, the thread sharing, the plateau stop and verdict, freezing and lesioning, so the
loop here has no branch for any of them.

The loop reads the device only at its host checks: the finite-loss flag (SACAgent.raise_if_nonfinite), the
returns of the episodes that ended (FinishedEpisodes, for the plateau detector) and the plateau decision. On a CPU
every collector batch is a host check, as reading a tensor costs nothing there; on an accelerator only each log
interval and the attempt's last batch are, so collection, replay and updates queue on the device in between."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torchrl._utils import timeit

from selfexp import interrupt, rundir
from selfexp.config import TrainConfig
from selfexp.policy import NetworkSpec
from selfexp.training.callbacks import PlateauStop, ProgressLog, ShareCores, SuccessRate, threads_text
from selfexp.training.env import make_train_env
from selfexp.training.plan import PhaseCallback, PhaseRun, PlannedPhase
from selfexp.training.plateau import PlateauStats
from selfexp.training.sac import NonFiniteLoss, SACAgent, make_agent, make_replay_buffer

# what the replay buffer keeps of each transition
_RB_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


def checks_every_batch(device: torch.device) -> bool:
    """Whether every collector batch is a host check (module docstring): on a CPU, where reads cost nothing."""
    return device.type == "cpu"


class FinishedEpisodes:
    """The returns (and task successes) of the episodes that end in the collected batches, kept on the batches'
    device until `drain` moves them to the host at once, in the order of the batches' done masks."""

    def __init__(self) -> None:
        self._done: list[torch.Tensor] = []
        self._returns: list[torch.Tensor] = []
        self._successes: list[torch.Tensor] = []

    def add(self, data) -> None:
        """Keep one collector batch's episode ends (copies: the collector may reuse its batch)."""
        self._done.append(data["next", "done"].reshape(-1).clone())
        self._returns.append(data["next", "episode_reward"].reshape(-1).clone())
        if ("next", "episode_success") in data.keys(True):
            self._successes.append(data["next", "episode_success"].reshape(-1).clone())

    def drain(self) -> tuple[list[float], list[bool]]:
        """The returns and successes of the episodes that ended since the last drain, oldest first."""
        if not self._done:
            return [], []
        done = torch.cat(self._done)
        returns = torch.cat(self._returns)[done].tolist()
        successes = torch.cat(self._successes)[done].tolist() if self._successes else []
        self._done, self._returns, self._successes = [], [], []
        return returns, successes


@dataclass
class AttemptResult:
    """The outcome of training one phase attempt."""

    status: str
    reason: str
    env_steps: int
    updates: int
    final_return: float
    stats: PlateauStats
    wall_time_s: float
    actor: dict[str, torch.Tensor]
    critic: dict[str, torch.Tensor]
    episodes: int = 0
    # share of the last window_episodes episodes with a task success (None: the robot reports none)
    success_rate: float | None = None
    history: list[tuple[int, float]] = field(default_factory=list)
    # (phase env steps, success_rate's window) at every log interval: the success curve (robots that report one)
    success_history: list[tuple[int, float]] = field(default_factory=list)


# an attempt's starting weights: (actor, critic) state dicts, None for fresh ones
Weights = tuple[dict | None, dict | None]


class PhaseTrainer:
    """Trains phase attempts of one run (the experiment owns one; its logger and echo are the run's)."""

    def __init__(self, cfg: TrainConfig, spec: NetworkSpec, device: torch.device, echo=print):
        self.cfg = cfg
        self.spec = spec
        self.device = device
        self.echo = echo
        self.logger = None
        self._physics_threads_said: int | None = None

    def train(
        self, phase: PlannedPhase, attempt: int, base_step: int = 0, weights: Weights = (None, None)
    ) -> AttemptResult:
        """Train the phase's `attempt`-th attempt from `weights` (`base_step`: the run's env steps before it), with the phase's
        callbacks after the trainer's: the progress log, the success rate, the plateau stop (and verdict) and the
        thread sharing."""
        c = self.cfg
        plateau = PlateauStop(c.plateau, phase.behavior, phase.budget)
        success = SuccessRate(c.plateau.window_episodes, self.logger)
        progress = ProgressLog(plateau.detector, self.logger)
        share = ShareCores(c.profile, c.network.width, self.echo)
        run, tenv = self._start(PhaseRun(phase, attempt, base_step, max_steps=plateau.max_steps), weights)
        reason, diverged = self._run(run, tenv, [progress, success, plateau, share, *phase.callbacks])
        status, reason = (rundir.FAILED, reason) if diverged else plateau.verdict(reason, success.rate)
        final = plateau.final_return()
        return AttemptResult(
            status=status,
            reason=reason,
            env_steps=run.steps,
            updates=run.updates,
            final_return=float(final) if math.isfinite(final) else float("nan"),
            stats=plateau.detector.stats(),
            wall_time_s=run.clock.elapsed(),
            actor=run.agent.actor_state(),
            critic=run.agent.critic_state(),
            episodes=plateau.detector.episodes,
            history=plateau.history,
            success_rate=success.rate,
            success_history=success.history,
        )

    def _start(self, run: PhaseRun, weights: Weights) -> tuple[PhaseRun, Any]:
        """Seed torch and numpy, build the env and the agent and load the starting weights into `run`."""
        from torchrl.envs import RewardSum, TransformedEnv

        c, p, a, seed = self.cfg, self.cfg.profile, run.phase, run.seed
        torch.manual_seed(seed)
        np.random.seed(seed % 2**32)
        env = make_train_env(c, a.behavior, num_envs=p.num_envs, seed=seed, keep_awake=p.keep_cores_awake)
        if env.physics_threads != self._physics_threads_said:
            k = self._physics_threads_said = env.physics_threads
            awake = ", cores kept awake" if p.keep_cores_awake else ""
            self.echo(f"selfexp: physics of {p.num_envs} worlds on {threads_text(k)}{awake}")
        tenv = TransformedEnv(env, RewardSum())
        agent: SACAgent = make_agent(c.network, c.sac, self.spec, env.action_spec, self.device)
        actor, critic = weights
        if actor is not None:
            agent.load_actor_state(actor)
        if critic is not None:
            agent.load_critic_state(critic)
        run.agent, run.env = agent, env
        return run, tenv

    def _run(self, run: PhaseRun, tenv, callbacks: list[PhaseCallback]) -> tuple[str, bool]:
        """The callbacks' start, the loop and every callback's end: (why the attempt ended, whether its loss
        diverged)."""
        from torchrl.collectors import Collector

        p = self.cfg.profile
        collector = None
        try:
            for cb in callbacks:
                cb.on_start(run)
            rb = make_replay_buffer(p.buffer_size, p.batch_size, self.device)
            frames = p.num_envs * p.steps_per_batch
            warmup = -(-p.warmup_steps // frames) * frames  # whole collector batches
            collector = Collector(
                tenv,
                run.agent.actor,
                frames_per_batch=frames,
                total_frames=-1,
                init_random_frames=warmup,
                device=self.device,
                auto_register_policy_transforms=False,
            )
            collector.set_seed(run.seed)
            return self._loop(run, collector, rb, warmup, callbacks), False
        except NonFiniteLoss as exc:
            return f"nan_loss: {exc}", True
        finally:
            for cb in callbacks:
                cb.on_end(run)
            if collector is not None:
                collector.shutdown()
            tenv.close(raise_if_closed=False)

    def _loop(self, run: PhaseRun, collector, rb, warmup: int, callbacks: list[PhaseCallback]) -> str:
        """Collect, extend, update, and at each host check ask the callbacks whether to stop: the first reason.

        Its timeit sections are selfexp.training.callbacks.TIMERS (the progress log's time/ scalars)."""
        p = self.cfg.profile
        check_every_batch = checks_every_batch(self.device)
        episodes = FinishedEpisodes()
        update_credit = 0.0
        last_log = 0
        timeit.erase()
        run.clock = timeit("attempt").start()
        batches = iter(collector)
        while True:
            with timeit("collect"):
                run.batch = next(batches)
            run.steps += run.batch.numel()
            with timeit("replay"):
                episodes.add(run.batch)
                rb.extend(run.batch.select(*_RB_KEYS).reshape(-1))
            if run.steps >= warmup and len(rb) >= p.batch_size:
                update_credit += p.updates_per_step * p.steps_per_batch
                while update_credit >= 1.0:
                    self._update(run, rb, callbacks)
                    update_credit -= 1.0
            collector.update_policy_weights_()
            for cb in callbacks:
                cb.on_batch(run)
            interrupt.check()  # a Ctrl-C stops here, between batches (see selfexp.interrupt)
            log_due = run.steps - last_log >= p.log_every
            if not (check_every_batch or log_due or run.steps >= run.max_steps):
                continue  # no host check: the next batch queues behind this one's updates
            with timeit("checks"):
                run.returns, run.successes = episodes.drain()
                for cb in callbacks:
                    cb.on_check(run)
                run.agent.raise_if_nonfinite()
            if log_due:
                last_log = run.steps
                for cb in callbacks:
                    cb.on_log(run)
            for cb in callbacks:
                if (reason := cb.stop(run)) is not None:
                    return reason

    @staticmethod
    def _update(run: PhaseRun, rb, callbacks: list[PhaseCallback]) -> None:
        """One SAC update on a replay sample, and the callbacks after its optimiser steps."""
        with timeit("replay"):
            batch = rb.sample()
        with timeit("update" if run.updates else "first_update"):
            run.losses = run.agent.update(batch)
            for cb in callbacks:
                cb.on_update(run)
        run.updates += 1
