"""Continual World's metrics of an arm run (Wołczyk et al. 2021): per-task success after every phase, average
performance and forgetting, each cycle of the curriculum read as one Continual World task sequence.

A task's success rate is the share of deterministic episodes (tanh of the policy's loc, as Continual World tests)
with Meta-World's `success` at any step, on fresh random placements. Forgetting of task i in a cycle is its
success right after its own phase minus its success at the end of the cycle (CW's F_i = p_i(i) - p_i(T)).
Forward transfer needs each task's training curve beside a reference trained from scratch (the study's
single-task controls), so it is not computed from one run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from selfexp import rundir
from selfexp.io import atomic_write_json
from selfexp.policy import PolicyNet

METRICS_FILE = "continual_world.json"


@torch.no_grad()
def success_rate(
    policy: PolicyNet, behavior: str, *, episodes: int, seed: int, max_episode_steps: int = 200
) -> float:
    """Share of `episodes` deterministic episodes of `policy` on `behavior` with a success at any step."""
    from selfexp.envs import make_env

    env = make_env("sawyer", behavior, num_envs=episodes, seed=seed, max_episode_steps=max_episode_steps)
    td = env.reset()
    for _ in range(max_episode_steps):
        td["action"] = policy.act_deterministic(td["observation"])
        td = env.step(td)["next"]
    env.close()
    return float(td["episode_success"].float().mean())


def continual_world_metrics(run: str | Path, *, episodes: int = 10, seed: int = 0) -> dict:
    """Per-task success after every finished phase, and per cycle the average success and forgetting."""
    run = Path(run)
    manifest = rundir.read_manifest(run)
    tasks = list(dict.fromkeys(manifest["curriculum"]["behaviors"]))
    steps = int(manifest["robot"]["max_episode_steps"])
    per_cycle = len(manifest["curriculum"]["behaviors"])
    rows, policy_ckpt = [], None
    for phase in manifest["phases"]:
        # a reverted phase leaves the policy it started from
        policy_ckpt = phase["checkpoint"] or policy_ckpt
        if policy_ckpt is None:
            success = {t: float("nan") for t in tasks}
        else:
            net = rundir.load_actor(run / policy_ckpt, manifest)
            success = {
                t: success_rate(net, t, episodes=episodes, seed=seed + i, max_episode_steps=steps)
                for i, t in enumerate(tasks)
            }
        rows.append(
            {"phase": phase["index"], "cycle": phase["cycle"], "behavior": phase["behavior"], **success}
        )
    cycles = []
    for c in sorted({r["cycle"] for r in rows}):
        mine = [r for r in rows if r["cycle"] == c]
        if len(mine) < per_cycle:
            continue  # an unfinished cycle has no end
        end = mine[-1]
        forgetting = {}
        for t in dict.fromkeys(r["behavior"] for r in mine):
            last_own = [r for r in mine if r["behavior"] == t][-1]
            forgetting[t] = last_own[t] - end[t]
        cycles.append(
            {
                "cycle": c,
                "average_success": float(np.nanmean([end[t] for t in tasks])),
                "forgetting": forgetting,
                "mean_forgetting": float(np.nanmean(list(forgetting.values()))),
            }
        )
    return {"tasks": tasks, "episodes": episodes, "seed": seed, "success_after_phase": rows, "cycles": cycles}


def write_metrics(run: str | Path, **kw) -> dict:
    """Compute the metrics and write them to `<run>/continual_world.json` (atomically); returns them."""
    metrics = continual_world_metrics(run, **kw)
    atomic_write_json(Path(run) / METRICS_FILE, metrics)
    return metrics


def metrics_table(metrics: dict) -> str:
    """Per-task success after each phase, then each cycle's average success and mean forgetting."""
    tasks = metrics["tasks"]
    head = ["phase", "trained", *tasks]
    rows = [head] + [
        [str(r["phase"]), r["behavior"], *(f"{r[t]:.2f}" for t in tasks)]
        for r in metrics["success_after_phase"]
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    for c in metrics["cycles"]:
        lines.append(
            f"cycle {c['cycle']}: average success {c['average_success']:.2f}, "
            f"mean forgetting {c['mean_forgetting']:+.2f}"
        )
    return "\n".join(lines)
