"""What a phase attempt leaves in the run directory beside its weights: the reference episode the analysis
compares on, its meta.json, and its and its phase's records in the manifest (docs/run_directory.md)."""

from __future__ import annotations

import math

import numpy as np

from selfexp import rundir
from selfexp.config import TrainConfig
from selfexp.envs import deterministic_rollout
from selfexp.policy import NetworkSpec, PolicyNet
from selfexp.records import AttemptRecord, PhaseRecord
from selfexp.training.env import make_train_env
from selfexp.training.phase import AttemptResult
from selfexp.training.plan import PlannedPhase


def reference_episode(
    cfg: TrainConfig, spec: NetworkSpec, behavior: str, actor_state: dict, seed: int, control_dt: float
) -> dict[str, np.ndarray]:
    """One deterministic episode of the attempt's policy: the states the analysis compares on."""
    net = PolicyNet(spec)
    net.load_state_dict(actor_state)
    net.eval()
    steps = cfg.profile.reference_steps or cfg.profile.max_episode_steps
    env = make_train_env(cfg, behavior, num_envs=1, seed=seed)
    out = deterministic_rollout(env, net, steps, seed)
    env.close()
    return {
        "observations": out["observations"].astype(np.float32),
        "joint_pos": out["joint_pos"].astype(np.float32),
        "actions": out["actions"].astype(np.float32),
        "rewards": out["rewards"].astype(np.float32),
        "seed": np.asarray(seed, dtype=np.int64),
        "control_dt": np.asarray(control_dt, dtype=np.float64),
    }


def attempt_meta(
    cfg: TrainConfig,
    manifest: dict,
    phase: PlannedPhase,
    attempt: int,
    result: AttemptResult,
    reference: dict,
) -> dict:
    """The attempt's meta.json (docs/run_directory.md), with the phase's own keys last."""
    behavior = phase.behavior
    return {
        "phase": phase.index,
        "cycle": phase.cycle,
        "behavior": behavior,
        "attempt": attempt,
        "seed": phase.seeds[attempt],
        "status": result.status,
        "reason": result.reason,
        "env_steps": result.env_steps,
        "updates": result.updates,
        "episodes": result.episodes,
        "final_return": result.final_return,
        "return_windows": result.stats.to_dict(),
        "min_return": cfg.plateau.min_return_for(behavior),
        "pass_return": cfg.plateau.pass_return_for(behavior),
        "pass_metric": cfg.plateau.pass_metric,
        "success_rate": result.success_rate,
        "reference_return": float(reference["rewards"].sum()),
        "random_return": manifest["random_returns"].get(behavior),
        "incoming": manifest["incoming"],
        "wall_time_s": result.wall_time_s,
        # (phase env steps, mean return of the recent window) at every log interval
        "return_history": [[s, r] for s, r in result.history if math.isfinite(r)],
        # (phase env steps, share of the recent window's episodes with a success): Continual World's
        # forward transfer reads it (selfexp.continual_world); empty for robots without success
        "success_history": [[s, r] for s, r in result.success_history],
        "created": rundir.now_iso(),
        **phase.meta,
    }


def attempt_entry(attempt: int, seed: int, result: AttemptResult, checkpoint: str) -> AttemptRecord:
    """The attempt's record in the manifest (the pending phase's `attempts`, then the phase's)."""
    extra = {"reason": result.reason, "env_steps": result.env_steps, "final_return": result.final_return}
    return AttemptRecord(attempt=attempt, status=result.status, checkpoint=checkpoint, seed=seed, extra=extra)


def phase_entry(phase: PlannedPhase, attempts: list[dict], on_fail: str) -> PhaseRecord:
    """The phase's record in the manifest: the attempt it keeps (the last, when it passed or plateau.on_fail is
    accept) or none (reverted to its incoming weights). `attempts`: the pending phase's, as the manifest has them."""
    last = attempts[-1]
    if last["status"] == rundir.SUCCESS:
        status, outcome, checkpoint = rundir.SUCCESS, "success", last["checkpoint"]
    elif on_fail == "accept":
        status, outcome, checkpoint = rundir.FAILED, rundir.ACCEPTED_FAILED, last["checkpoint"]
    else:
        status, outcome, checkpoint = rundir.FAILED, "reverted", None
    where = f"phase {phase.index} attempt"
    return PhaseRecord(
        index=phase.index,
        cycle=phase.cycle,
        behavior=phase.behavior,
        status=status,
        checkpoint=checkpoint,
        attempts=tuple(AttemptRecord.from_dict(a, where) for a in attempts),
        outcome=outcome,
        extra={"final_return": last["final_return"], "env_steps": sum(a["env_steps"] for a in attempts)},
    )
