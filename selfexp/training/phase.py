"""One phase attempt's training: env, collector, fresh replay buffer, SAC updates, plateau or fixed budget.

Extensions of a phase (freezing, lesioning) are PhaseHooks, called at fixed points of the attempt, so the loop
here has no branch for any of them.

The loop reads the device only at its host checks: the finite-loss flag (SACAgent.raise_if_nonfinite), the
returns of the episodes that ended (FinishedEpisodes, for the plateau detector) and the plateau decision. On a CPU
every collector batch is a host check, as reading a tensor costs nothing there; on an accelerator only each log
interval and the attempt's last batch are, so collection, replay and updates queue on the device in between."""

from __future__ import annotations

import math
import sys
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torchrl._utils import timeit
from tqdm import tqdm

from selfexp import cores, dashboard, interrupt, rundir
from selfexp.config import TrainConfig
from selfexp.policy import NetworkSpec
from selfexp.training.env import make_train_env
from selfexp.training.plateau import PlateauDetector, PlateauStats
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
# TorchRL timeit sections of an attempt, logged as time/<name>_s (totals over the attempt): the collector's batches
# (policy and env steps), replay (extend, sample), the attempt's first SAC update (the loss's compile, once per
# process), the other updates, and the host checks
_TIMERS = ("collect", "replay", "first_update", "update", "checks")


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


class PhaseHooks:
    """Extension points of one phase attempt; the base class does nothing at each."""

    def before_first_update(self, agent: SACAgent) -> None:
        """After the incoming weights are loaded, before the first collection and update."""

    def after_optimizer_step(self, agent: SACAgent) -> None:
        """After every SAC update's optimiser steps (and its Polyak step)."""


NO_HOOKS = PhaseHooks()


@dataclass
class AttemptSpec:
    """What one phase attempt trains: where it sits in the run, its seed and its incoming weights."""

    index: int
    cycle: int
    behavior: str
    attempt: int
    seed: int
    actor_in: dict | None = None
    critic_in: dict | None = None
    # env steps of the run before this attempt (the dashboard's x axis)
    base_step: int = 0
    # a fixed budget of env steps (transfers): no plateau switching, passes unless the loss diverges
    budget: int | None = None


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


class PhaseTrainer:
    """Trains phase attempts of one run (the runner owns one; its logger and echo are the run's)."""

    def __init__(self, cfg: TrainConfig, spec: NetworkSpec, device: torch.device, echo=print):
        self.cfg = cfg
        self.spec = spec
        self.device = device
        self.echo = echo
        self.logger = None
        self._physics_threads_said: int | None = None

    def train(self, a: AttemptSpec, hooks: PhaseHooks = NO_HOOKS) -> AttemptResult:
        from torchrl.collectors import Collector
        from torchrl.envs import RewardSum, TransformedEnv

        c, p = self.cfg, self.cfg.profile
        torch.manual_seed(a.seed)
        np.random.seed(a.seed % 2**32)
        env = make_train_env(c, a.behavior, num_envs=p.num_envs, seed=a.seed, keep_awake=p.keep_cores_awake)
        if env.physics_threads != self._physics_threads_said:
            k = self._physics_threads_said = env.physics_threads
            awake = ", cores kept awake" if p.keep_cores_awake else ""
            self.echo(f"selfexp: physics of {p.num_envs} worlds on {threads_text(k)}{awake}")
        tenv = TransformedEnv(env, RewardSum())
        agent: SACAgent = make_agent(c.network, c.sac, self.spec, env.action_spec, self.device)
        if a.actor_in is not None:
            agent.load_actor_state(a.actor_in)
        if a.critic_in is not None:
            agent.load_critic_state(a.critic_in)
        hooks.before_first_update(agent)
        rb = make_replay_buffer(p.buffer_size, p.batch_size, self.device)
        frames = p.num_envs * p.steps_per_batch
        warmup = -(-p.warmup_steps // frames) * frames  # whole collector batches
        collector = Collector(
            tenv,
            agent.actor,
            frames_per_batch=frames,
            total_frames=-1,
            init_random_frames=warmup,
            device=self.device,
            auto_register_policy_transforms=False,
        )
        collector.set_seed(a.seed)
        detector = PlateauDetector(
            c.plateau.window_episodes,
            c.plateau.min_return_for(a.behavior),
            c.plateau.rel_change,
            c.plateau.std_coeff,
        )
        max_steps = a.budget if a.budget is not None else c.plateau.max_steps
        check_every_batch = checks_every_batch(self.device)
        episodes = FinishedEpisodes()
        steps = updates = 0
        update_credit = 0.0
        status, reason = None, "max_steps" if a.budget is None else "budget"
        stats = detector.stats()
        history: list[tuple[int, float]] = []
        success_history: list[tuple[int, float]] = []
        timeit.erase()
        clock = timeit("attempt").start()
        last_log = 0
        checked_episodes = -1
        # the last window's episodes: whether each had a task success (robots that report one)
        successes: deque[bool] = deque(maxlen=c.plateau.window_episodes)
        losses: dict[str, torch.Tensor] = {}
        bar = tqdm(
            total=max_steps,
            desc=f"p{a.index:03d} c{a.cycle} {a.behavior} a{a.attempt}",
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            mininterval=1.0,
            file=sys.stderr,
        )
        share = cores.ThreadShare(
            torch.get_num_threads(),
            cores.most_learner_threads(cores.useful_learner_threads(p.batch_size, c.network.width)),
            adaptive=cores.fixed_threads(p.threads) is None,
        )
        try:
            batches = iter(collector)
            while True:
                with timeit("collect"):
                    data = next(batches)
                n = data.numel()
                steps += n
                with timeit("replay"):
                    episodes.add(data)
                    rb.extend(data.select(*_RB_KEYS).reshape(-1))
                if steps >= warmup and len(rb) >= p.batch_size:
                    update_credit += p.updates_per_step * p.steps_per_batch
                    while update_credit >= 1.0:
                        with timeit("replay"):
                            batch = rb.sample()
                        with timeit("update" if updates else "first_update"):
                            losses = agent.update(batch)
                            hooks.after_optimizer_step(agent)
                        updates += 1
                        update_credit -= 1.0
                collector.update_policy_weights_()
                bar.update(n)
                interrupt.check()  # a Ctrl-C stops here, between batches (see selfexp.interrupt)
                if (k := share.poll()) is not None:
                    self._share_cores(k, share.others, env)
                log_due = steps - last_log >= p.log_every
                if not (check_every_batch or log_due or steps >= max_steps):
                    continue  # no host check: the next batch queues behind this one's updates
                with timeit("checks"):
                    returns, ended_successes = episodes.drain()
                    detector.add(returns)
                    successes.extend(ended_successes)
                    agent.raise_if_nonfinite()
                if log_due:
                    last_log = steps
                    stats = detector.stats()
                    history.append((steps, detector.recent_mean()))
                    self._log_progress(
                        data, losses, stats, detector, steps, updates, clock, a.base_step + steps, bar
                    )
                    if successes:
                        success_history.append((steps, float(np.mean(successes))))
                        rate = {"train/success_rate": success_history[-1][1]}
                        dashboard.log_metrics(self.logger, rate, a.base_step + steps)
                if (
                    a.budget is None
                    and steps >= c.plateau.min_steps
                    and detector.episodes != checked_episodes
                ):
                    checked_episodes = detector.episodes  # the windows only change when episodes end
                    stats = detector.stats()
                    if stats.plateaued:
                        reason = "plateau"
                        break
                if steps >= max_steps:
                    break
        except NonFiniteLoss as exc:
            status, reason = rundir.FAILED, f"nan_loss: {exc}"
        finally:
            bar.close()
            collector.shutdown()
            tenv.close(raise_if_closed=False)
        stats = detector.stats()
        final = stats.mu_recent if stats.full else detector.recent_mean()
        success_rate = float(np.mean(successes)) if successes else None
        if status is None and a.budget is not None:
            status = rundir.SUCCESS  # a fixed budget is the whole measurement, whatever the return reached
        if status is None and c.plateau.pass_metric == "success":
            if success_rate is not None and success_rate >= c.plateau.pass_success:
                status = rundir.SUCCESS
            else:
                status = rundir.FAILED
                rate, need = success_rate or 0.0, c.plateau.pass_success
                reason = f"{reason}; success rate {rate:.2f} below the pass threshold {need:g}"
        if status is None:
            threshold = c.plateau.pass_return_for(a.behavior)
            if math.isfinite(final) and final >= threshold:
                status = rundir.SUCCESS
            else:
                status = rundir.FAILED
                reason = f"{reason}; final return {final:.1f} below the pass threshold {threshold:g}"
        return AttemptResult(
            status=status,
            reason=reason,
            env_steps=steps,
            updates=updates,
            final_return=float(final) if math.isfinite(final) else float("nan"),
            stats=stats,
            wall_time_s=clock.elapsed(),
            actor=agent.actor_state(),
            critic=agent.critic_state(),
            episodes=detector.episodes,
            history=history,
            success_rate=success_rate,
            success_history=success_history,
        )

    def _share_cores(self, k: int, others: float | None, env) -> None:
        """Take `k` threads for the rest of the phase (learner and physics): other processes' use changed."""
        torch.set_num_threads(k)
        env.limit_physics_threads(k)
        # the line lands above the progress bar, and in train.log
        with tqdm.external_write_mode(file=sys.stderr):
            self.echo(
                f"selfexp: other processes keep {others or 0:.1f} cores busy: {threads_text(k)} from now on"
            )

    def _log_progress(self, data, losses, stats, detector, steps, updates, clock, global_step, bar) -> None:
        elapsed = clock.elapsed()
        totals = timeit.todict(percall=False)
        metrics: dict[str, Any] = {
            "train/episode_return": detector.recent_mean(),
            "train/episodes": detector.episodes,
            "train/reward": float(data["next", "reward"].mean()),
            "train/phase_env_steps": steps,
            "train/updates": updates,
            **{f"time/{k}_s": totals.get(k, 0.0) for k in _TIMERS},
            "time/elapsed_s": elapsed,
            "time/env_steps_per_s": steps / max(elapsed, 1e-9),
        }
        terms = data["next", "reward_terms"]
        for k in terms.keys():
            metrics[f"reward_terms/{k}"] = float(terms[k].mean())
        for k, v in losses.items():
            metrics[f"train/{k}"] = float(v)
        for k in ("mu_prev", "mu_recent", "sigma", "rel_change"):
            metrics[f"plateau/{k}"] = getattr(stats, k)
        metrics["plateau/plateaued"] = float(stats.plateaued)
        bar.set_postfix(ret=f"{detector.recent_mean():.1f}", upd=updates, refresh=False)
        dashboard.log_metrics(self.logger, {k: v for k, v in metrics.items() if finite(v)}, global_step)


def threads_text(k: int) -> str:
    return f"{k} thread{'s' if k != 1 else ''}"


def finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False
