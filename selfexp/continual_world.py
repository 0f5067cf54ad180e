"""Continual World's metrics of an arm run (Wołczyk et al. 2021): per-task success after every phase, average
performance and forgetting, each cycle of the curriculum read as one Continual World task sequence.

A task's success rate is the share of deterministic episodes (tanh of the policy's loc, as Continual World tests)
with Meta-World's `success` at any step, on fresh random placements. Forgetting of task i in a cycle is its
success right after its own phase minus its success at the end of the cycle (CW's F_i = p_i(i) - p_i(T)).
Forward transfer of task i (CW's FT_i = (AUC_i - AUC_i^b) / (1 - AUC_i^b)) compares the area under task i's
success curve during its own phase with the area under the same task's curve in a reference run that trains it
from scratch (the study's single-task controls). The curve is each phase attempt's `success_history` in
meta.json, the training success rate of its recent episodes at every log interval; one run alone has no
reference, so its own continual_world.json says FT is not available and the study's analysis computes it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.integrate import trapezoid

from selfexp import rundir
from selfexp.io import atomic_write_json, read_json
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


# ------------------------------------------------------------------------------------------ forward transfer
# what a success curve is here, and how several reference seeds of one task combine: an AUC is linear in its
# curve, so over one common step window the mean of the seeds' AUCs is the AUC of their mean curve
SUCCESS_MEASURE = (
    "training success: the share of the recent window's episodes (stochastic policy) with a success, at every "
    "log interval of the phase (meta.json success_history); not CW's deterministic test episodes"
)
REFERENCE_AVERAGE = (
    "mean of the reference seeds' AUCs over the common step window (= the AUC of their mean curve)"
)
NO_REFERENCE = (
    "no reference runs: FT_i needs task i trained alone from scratch (a single-task control such as hammer_only); "
    "the study's analysis (python analysis/run.py +experiment=sawyer_cw_study) computes it against its controls"
)


def success_curve(steps, success) -> tuple[np.ndarray, np.ndarray]:
    """A success curve as float arrays, checked: one dimension, as many rates as steps, at least one point,
    strictly increasing steps and rates in [0, 1] (a ValueError names what is wrong)."""
    t = np.asarray(steps, dtype=np.float64)
    p = np.asarray(success, dtype=np.float64)
    if t.ndim != 1 or p.shape != t.shape or t.size == 0:
        raise ValueError(f"a success curve needs as many rates as steps (got shapes {t.shape} and {p.shape})")
    if np.any(np.diff(t) <= 0):
        raise ValueError("a success curve's steps must increase strictly")
    if not np.all(np.isfinite(p)) or np.any((p < 0) | (p > 1)):
        raise ValueError("a success curve's rates must lie in [0, 1]")
    return t, p


def success_auc(steps, success, lo: float, hi: float) -> float:
    """(1 / (hi - lo)) ∫ p(t) dt over [lo, hi] of the piecewise-linear curve through (steps, success): the
    trapezoid rule over the curve's own points inside the window and its interpolated values at lo and hi."""
    t, p = success_curve(steps, success)
    if not t[0] <= lo < hi <= t[-1]:
        raise ValueError(f"the window [{lo:g}, {hi:g}] is not inside the curve's steps [{t[0]:g}, {t[-1]:g}]")
    grid = np.concatenate([[lo], t[(t > lo) & (t < hi)], [hi]])
    return float(trapezoid(np.interp(grid, t, p), grid) / (hi - lo))


@dataclass(frozen=True)
class ForwardTransfer:
    """One task's FT_i and what it came from; `value` is None where FT is undefined, and `reason` says why."""

    value: float | None
    auc: float | None = None
    reference_auc: float | None = None
    # the common step window (phase env steps) both AUCs cover
    window: tuple[float, float] | None = None
    references: int = 0
    reason: str | None = None

    def to_dict(self) -> dict:
        return {**asdict(self), "window": list(self.window) if self.window else None}


def forward_transfer(curve, *references) -> ForwardTransfer:
    """Continual World's FT_i = (AUC_i - AUC_i^b) / (1 - AUC_i^b) of task i's success curve during its phase
    against the curves of `references`, the same task trained alone from scratch (several seeds: their AUCs
    averaged). Each curve is a (steps, success) pair sampled at its own steps; every AUC is taken over the
    curves' common step window (the latest first step to the earliest last step) and divided by its length, so
    it lies in [0, 1]. FT is undefined (value None) where AUC_i^b = 1: a reference that succeeds all along
    leaves nothing to transfer."""
    if not references:
        return ForwardTransfer(None, reason="no reference run trained this task from scratch")
    curves = [success_curve(*c) for c in (curve, *references)]
    lo, hi = max(t[0] for t, _ in curves), min(t[-1] for t, _ in curves)
    n = len(references)
    if not hi > lo:
        spans = ", ".join(f"[{t[0]:g}, {t[-1]:g}]" for t, _ in curves)
        return ForwardTransfer(None, references=n, reason=f"the curves share no step window ({spans})")
    auc, *ref = (success_auc(t, p, lo, hi) for t, p in curves)
    ref_auc = float(np.mean(ref))
    if math.isclose(ref_auc, 1.0, abs_tol=1e-12):
        why = "the reference's AUC is 1 (success all along): (AUC - AUC^b) / (1 - AUC^b) is undefined"
        return ForwardTransfer(None, auc, ref_auc, (lo, hi), n, reason=why)
    return ForwardTransfer((auc - ref_auc) / (1.0 - ref_auc), auc, ref_auc, (lo, hi), n)


def _attempt_meta(run: Path, phase: dict) -> tuple[Path, dict]:
    """meta.json of a phase's last attempt: the one it kept, where it kept one (its path and contents)."""
    if not phase["attempts"]:
        raise ValueError(f"{run}: phase {phase['index']} has no attempt")
    path = run / phase["attempts"][-1]["checkpoint"] / rundir.META_FILE
    return path, read_json(path)


def _curve_of(path: Path, meta: dict) -> tuple[np.ndarray, np.ndarray]:
    history = meta.get("success_history")
    if not history:
        raise ValueError(
            f"{path}: no success_history (a run made before it was recorded, or no episode ended by a log interval)"
        )
    h = np.asarray(history, dtype=np.float64)
    if h.ndim != 2 or h.shape[1] != 2:
        raise ValueError(f"{path}: success_history should be [[env_steps, success_rate], ...]")
    return success_curve(h[:, 0], h[:, 1])


def reference_curves(references: Mapping[str, Path]) -> tuple[dict[str, dict[str, tuple]], list[str]]:
    """Per task, the from-scratch success curve of every single-task reference run (its first phase) by label,
    and the references left out with the reason."""
    by_task: dict[str, dict[str, tuple]] = {}
    left_out = []
    for label, run in references.items():
        try:
            manifest = rundir.read_manifest(run)
            tasks = sorted(set(manifest["curriculum"]["behaviors"]))
            if len(tasks) != 1:
                raise ValueError(f"not a single-task run (it trains {', '.join(tasks)})")
            if not manifest["phases"]:
                raise ValueError("no finished phase")
            path, meta = _attempt_meta(Path(run), manifest["phases"][0])
            if meta.get("incoming") is not None:
                raise ValueError(f"its first phase started from {meta['incoming']}, not from scratch")
            by_task.setdefault(tasks[0], {})[label] = _curve_of(path, meta)
        except (OSError, ValueError) as exc:  # RunDirError is a ValueError
            left_out.append(f"{label}: {exc}")
    return by_task, left_out


def forward_transfer_metrics(
    run: str | Path, references: Mapping[str, Path] | Sequence[Path] | None = None
) -> dict:
    """FT of each task in each cycle of `run` (the cycle's first phase of the task) against the single-task
    `references` (run folders, or labels to folders) of the same task, matched by task name; per cycle the mean
    over the tasks that have one. Without references, FT is not available, with the reason."""
    out: dict = {"available": False, "reason": NO_REFERENCE, "measure": SUCCESS_MEASURE}
    if not references:
        return out
    refs = dict(references) if isinstance(references, Mapping) else {str(r): r for r in references}
    by_task, left_out = reference_curves({k: Path(v) for k, v in refs.items()})
    run = Path(run)
    per_cycle: dict[int, dict[str, dict]] = {}
    for phase in rundir.read_manifest(run)["phases"]:
        tasks = per_cycle.setdefault(int(phase["cycle"]), {})
        if phase["behavior"] in tasks:
            continue  # a task's first phase in the cycle is the one that learns it
        mine = by_task.get(phase["behavior"], {})
        try:
            ft = forward_transfer(_curve_of(*_attempt_meta(run, phase)), *mine.values())
        except (OSError, ValueError) as exc:
            ft = ForwardTransfer(None, references=len(mine), reason=str(exc))
        tasks[phase["behavior"]] = {"phase": phase["index"], **ft.to_dict()}
    cycles = []
    for c, tasks in sorted(per_cycle.items()):
        values = {t: r["value"] for t, r in tasks.items() if r["value"] is not None}
        mean = float(np.mean(list(values.values()))) if values else None
        cycles.append({"cycle": c, "tasks": tasks, "mean_forward_transfer": mean, "mean_over": list(values)})
    available = any(c["mean_over"] for c in cycles)
    why = sorted({f"{t}: {r['reason']}" for c in cycles for t, r in c["tasks"].items()})
    return {
        **out,
        "available": available,
        "reason": None
        if available
        else f"no task has a forward transfer ({'; '.join(why) or 'the run has no finished phase'})",
        "reference_average": REFERENCE_AVERAGE,
        "reference_runs": {t: sorted(v) for t, v in sorted(by_task.items())},
        "references_left_out": left_out,
        "cycles": cycles,
    }


def forward_transfer_lines(ft: dict) -> list[str]:
    """Per cycle the mean FT and each task's, or why FT is not available (for the terminal)."""
    if not ft["available"]:
        return [f"forward transfer: not available: {ft['reason']}"]
    lines = []
    for c in ft["cycles"]:
        mean = c["mean_forward_transfer"]
        each = ", ".join(
            f"{t} {r['value']:+.2f}" if r["value"] is not None else f"{t} n/a" for t, r in c["tasks"].items()
        )
        lines.append(
            f"cycle {c['cycle']}: forward transfer {'n/a' if mean is None else f'{mean:+.2f}'} ({each})"
        )
    return lines


def write_metrics(
    run: str | Path, *, references: Mapping[str, Path] | Sequence[Path] | None = None, **kw
) -> dict:
    """Compute the metrics and write them to `<run>/continual_world.json` (atomically); returns them. Forward
    transfer is computed against `references` (single-task runs from scratch) and not available without them."""
    metrics = continual_world_metrics(run, **kw)
    metrics["forward_transfer"] = forward_transfer_metrics(run, references)
    atomic_write_json(Path(run) / METRICS_FILE, metrics)
    return metrics


def metrics_table(metrics: dict) -> str:
    """Per-task success after each phase, then each cycle's average success and mean forgetting, then forward
    transfer (or why it is not available)."""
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
    if "forward_transfer" in metrics:  # files written before forward transfer have none
        lines += forward_transfer_lines(metrics["forward_transfer"])
    return "\n".join(lines)
