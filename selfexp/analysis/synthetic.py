"""Synthetic run directories in the training app's schema, for tests and the benchmark.

A network family with a *planted* self: in every hidden layer a fixed set of units shares one input
direction (so they co-activate into one block) and drifts only slightly from phase to phase, while the
other units are re-drawn by `task_drift` at every behaviour switch and read only the previous layer's task
units. With `structure="none"` every unit drifts alike and nothing is planted. Each checkpoint's meta.json
records the planted self and dead units (`meta["synthetic"]`) so tests can check what the analysis recovers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import yaml

from selfexp import rundir
from selfexp.io import atomic_write_bytes
from selfexp.policy import NetworkSpec, PolicyNet

STRUCTURES = ("planted", "none")


@dataclass
class SyntheticSpec:
    """What to generate: robot layout, curriculum, network and the planted structure."""

    robot: str = "quadruped"
    obs_dim: int = 36
    act_dim: int = 8
    depth: int = 2
    width: int = 150
    behaviors: tuple[str, ...] = ("walk", "wiggle", "bob")
    cycles: int = 4
    # `planted` (stable self block + changing task units) or `none` (every unit drifts alike)
    structure: str = "planted"
    # planted self size per hidden layer once grown
    self_sizes: tuple[int, ...] = (60, 30)
    # cycles over which the self grows linearly from self_start_fraction of its size (0 = full from the start)
    self_growth_cycles: int = 0
    self_start_fraction: float = 0.3
    # fraction of a self unit's noise re-drawn per phase (small: the self persists)
    self_drift: float = 0.3
    # size of each self unit's own deviation from the shared direction (relative to it)
    self_noise: float = 0.35
    # fraction of a task unit's weights re-drawn at each behaviour switch (and per phase in single-behaviour runs)
    task_drift: float = 0.6
    # per-phase drift of every unit when structure="none"
    uniform_drift: float = 0.5
    # small task blocks (units sharing a direction), re-formed from other units at every behaviour switch
    task_blocks: int = 6
    task_block_size: int = 4
    # units per hidden layer that never activate (bias far below zero)
    dead_units: tuple[int, ...] = (0, 10)
    states_per_checkpoint: int = 500
    # phase indices whose only attempt fails (no accepted checkpoint; the weights carry on)
    failed_phases: tuple[int, ...] = ()
    # permute every checkpoint's hidden units at random (hidden-unit identity is arbitrary)
    shuffle_units: bool = False
    seed: int = 0
    curriculum: str = ""

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ValueError(f"structure={self.structure!r} is not one of {', '.join(STRUCTURES)}")
        self.behaviors = tuple(self.behaviors)
        self.self_sizes = tuple(self.self_sizes)[: self.depth] + (0,) * max(
            0, self.depth - len(self.self_sizes)
        )
        self.dead_units = tuple(self.dead_units)[: self.depth] + (0,) * max(
            0, self.depth - len(self.dead_units)
        )
        if not self.curriculum:
            self.curriculum = (
                "_".join(self.behaviors) if len(set(self.behaviors)) > 1 else f"{self.behaviors[0]}_only"
            )
        if any(s + d > self.width for s, d in zip(self.self_sizes, self.dead_units, strict=True)):
            raise ValueError("self_sizes + dead_units exceed the layer width")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + 1e-12)


def _mix(old: np.ndarray, drift: float, rng: np.random.Generator) -> np.ndarray:
    """Keep sqrt(1 - drift^2) of the old weights and re-draw the rest (norms stay comparable)."""
    if drift <= 0:
        return old
    new = rng.standard_normal(old.shape) * (
        np.linalg.norm(old, axis=-1, keepdims=True) / np.sqrt(old.shape[-1])
    )
    return np.sqrt(max(0.0, 1 - drift**2)) * old + drift * new


@dataclass
class _LayerPlan:
    n_in: int
    width: int
    candidates: np.ndarray  # the planted self units, in joining order
    dead: np.ndarray
    template: np.ndarray  # shared input direction of the self (over n_in)
    self_noise: np.ndarray  # width x n_in, the self units' own deviations
    task_w: np.ndarray  # width x n_in
    bias: np.ndarray
    gain: np.ndarray
    block_dirs: np.ndarray  # task_blocks x n_in
    block_of: np.ndarray  # width, the task block of each unit (-1: none)
    self_now: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _self_size(spec: SyntheticSpec, layer: int, cycle: int) -> int:
    full = spec.self_sizes[layer]
    if spec.structure == "none" or full == 0:
        return 0
    if spec.self_growth_cycles <= 0 or cycle >= spec.self_growth_cycles:
        return full
    frac = spec.self_start_fraction + (1 - spec.self_start_fraction) * cycle / spec.self_growth_cycles
    return max(1, int(round(full * frac)))


def _plans(spec: SyntheticSpec, rng: np.random.Generator) -> list[_LayerPlan]:
    plans = []
    n_in = spec.obs_dim
    for layer in range(spec.depth):
        perm = rng.permutation(spec.width)
        n_self, n_dead = spec.self_sizes[layer], spec.dead_units[layer]
        plans.append(
            _LayerPlan(
                n_in=n_in,
                width=spec.width,
                candidates=perm[:n_self] if spec.structure == "planted" else np.zeros(0, dtype=np.int64),
                dead=np.sort(perm[n_self : n_self + n_dead]),
                template=np.abs(rng.standard_normal(n_in)) if layer > 0 else rng.standard_normal(n_in),
                self_noise=rng.standard_normal((spec.width, n_in)),
                task_w=rng.standard_normal((spec.width, n_in)),
                bias=rng.uniform(-0.3, 0.3, spec.width),
                gain=rng.uniform(0.8, 1.2, spec.width),
                block_dirs=rng.standard_normal((spec.task_blocks, n_in)),
                block_of=np.full(spec.width, -1, dtype=np.int64),
            )
        )
        _regroup(spec, plans[-1], rng)
        n_in = spec.width
    return plans


def _regroup(spec: SyntheticSpec, plan: _LayerPlan, rng: np.random.Generator) -> None:
    """Re-form the task blocks from units outside the planted self and the dead units."""
    plan.block_of[:] = -1
    if spec.structure != "planted" or spec.task_blocks == 0:
        return
    free = np.setdiff1d(np.arange(plan.width), np.concatenate([plan.candidates, plan.dead]))
    take = rng.permutation(free)[: spec.task_blocks * spec.task_block_size]
    plan.block_of[take] = np.arange(take.size) // spec.task_block_size


def _weights(spec: SyntheticSpec, plans: list[_LayerPlan], cycle: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each hidden layer's (W, b) for the current state of the plans."""
    out = []
    prev_self: np.ndarray | None = None
    prev_task_mask: np.ndarray | None = None
    for layer, plan in enumerate(plans):
        plan.self_now = plan.candidates[: _self_size(spec, layer, cycle)]
        w = _unit(plan.task_w).copy()
        grouped = plan.block_of >= 0
        if grouped.any():
            w[grouped] = _unit(_unit(plan.block_dirs[plan.block_of[grouped]]) + 0.3 * w[grouped])
        if prev_task_mask is not None and spec.structure == "planted":
            # task units read only the previous layer's task units, so the self stays a separate block
            w = _unit(w * prev_task_mask)
        if plan.self_now.size:
            tmpl = plan.template.copy()
            noise = plan.self_noise[plan.self_now].copy()
            if prev_self is not None:
                keep = np.zeros(plan.n_in)
                keep[prev_self] = 1.0
                tmpl, noise = tmpl * keep, noise * keep
            w[plan.self_now] = (
                _unit(_unit(tmpl) + spec.self_noise * _unit(noise)) * plan.gain[plan.self_now, None]
            )
        w = w * (3.0 if layer == 0 else np.sqrt(plan.n_in) * 0.5)
        b = plan.bias.copy()
        w[plan.dead] = 0.0
        b[plan.dead] = -1.0
        out.append((w.astype(np.float32), b.astype(np.float32)))
        prev_self = plan.self_now
        prev_task_mask = np.ones(plan.width)
        prev_task_mask[plan.self_now] = 0.0
        prev_task_mask[plan.dead] = 0.0
    return out


def _drift(spec: SyntheticSpec, plans: list[_LayerPlan], switch: bool, rng: np.random.Generator) -> None:
    for plan in plans:
        if spec.structure == "none":
            plan.task_w = _mix(plan.task_w, spec.uniform_drift, rng)
            continue
        plan.self_noise = _mix(plan.self_noise, spec.self_drift, rng)
        if switch:
            plan.task_w = _mix(plan.task_w, spec.task_drift, rng)
            plan.block_dirs = _mix(plan.block_dirs, spec.task_drift, rng)
            _regroup(spec, plan, rng)


def _state_dict(
    spec: SyntheticSpec,
    layers: list[tuple[np.ndarray, np.ndarray]],
    head: np.ndarray,
    perms: list[np.ndarray],
) -> dict[str, torch.Tensor]:
    state: dict[str, torch.Tensor] = {}
    prev = None
    for i, ((w, b), perm) in enumerate(zip(layers, perms, strict=True)):
        w = w[perm]
        if prev is not None:
            w = w[:, prev]
        state[f"hidden_{i}.linear.weight"] = torch.from_numpy(np.ascontiguousarray(w))
        state[f"hidden_{i}.linear.bias"] = torch.from_numpy(np.ascontiguousarray(b[perm]))
        prev = perm
    state["head.weight"] = torch.from_numpy(np.ascontiguousarray(head[:, prev]))
    state["head.bias"] = torch.zeros(head.shape[0])
    return state


def write_synthetic_run(path: str | Path, spec: SyntheticSpec | None = None, **overrides) -> Path:
    """Write a complete run directory (manifest, .hydra/config.yaml, every phase attempt) and return it."""
    if spec is None:
        spec = SyntheticSpec(**overrides)
    elif overrides:
        spec = replace(spec, **overrides)
    run = Path(path)
    run.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(spec.seed)
    net_spec = NetworkSpec(obs_dim=spec.obs_dim, act_dim=spec.act_dim, depth=spec.depth, width=spec.width)
    plans = _plans(spec, rng)
    head = (rng.standard_normal((2 * spec.act_dim, spec.width)) / np.sqrt(spec.width)).astype(np.float32)
    means = {b: 0.3 * rng.standard_normal(spec.obs_dim) for b in dict.fromkeys(spec.behaviors)}
    manifest = _start_run(run, spec, net_spec)
    index = 0
    prev_behavior = None
    for cycle in range(spec.cycles):
        for behavior in spec.behaviors:
            switch = prev_behavior is None or behavior != prev_behavior or len(set(spec.behaviors)) == 1
            if index > 0:
                _drift(spec, plans, switch, rng)
            prev_behavior = behavior
            phase = _write_phase(
                run, spec, net_spec, plans, head, means[behavior], rng, (index, cycle, behavior)
            )
            manifest["phases"].append(phase)
            index += 1
    manifest["next_phase"] = index
    manifest["status"] = "finished"
    rundir.write_manifest(run, manifest)
    return run


def _start_run(run: Path, spec: SyntheticSpec, net_spec: NetworkSpec) -> dict:
    """Write the run's .hydra/config.yaml and return its new manifest (no phases yet)."""
    robot = {
        "name": spec.robot,
        "obs_dim": spec.obs_dim,
        "action_dim": spec.act_dim,
        "joint_names": [f"joint_{j}" for j in range(spec.act_dim)],
    }
    curriculum = {
        "name": spec.curriculum,
        "behaviors": list(spec.behaviors),
        "cycles": spec.cycles,
        "control": len(set(spec.behaviors)) == 1,
    }
    manifest = rundir.new_manifest(
        seed=spec.seed,
        robot=robot,
        network=net_spec,
        curriculum=curriculum,
        extra={"synthetic": asdict(spec)},
    )
    hydra_cfg = {
        "seed": spec.seed,
        "robot": {"name": spec.robot},
        "curriculum": curriculum,
        "synthetic": True,
    }
    atomic_write_bytes(run / ".hydra" / "config.yaml", yaml.safe_dump(hydra_cfg, sort_keys=False).encode())
    return manifest


def _write_phase(
    run: Path,
    spec: SyntheticSpec,
    net_spec: NetworkSpec,
    plans: list[_LayerPlan],
    head: np.ndarray,
    obs_mean: np.ndarray,
    rng: np.random.Generator,
    where: tuple[int, int, str],
) -> dict:
    """Write phase `where` (index, cycle, behaviour): its one attempt's checkpoint with the planted truth in its
    meta.json; return the manifest's phase record."""
    index, cycle, behavior = where
    layers = _weights(spec, plans, cycle)
    perms = [rng.permutation(spec.width) if spec.shuffle_units else np.arange(spec.width) for _ in layers]
    inverse = [np.argsort(p) for p in perms]
    state = _state_dict(spec, layers, head, perms)
    obs = (rng.standard_normal((spec.states_per_checkpoint, spec.obs_dim)) + obs_mean).astype(np.float32)
    net = PolicyNet(net_spec)
    net.load_state_dict(state)
    actions = net.act_deterministic(torch.from_numpy(obs)).numpy()
    status = rundir.FAILED if index in spec.failed_phases else rundir.SUCCESS
    rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, cycle, behavior, 0)}"
    truth = {
        f"hidden_{i}": {
            "self_units": sorted(int(inverse[i][u]) for u in plan.self_now),
            "dead_units": sorted(int(inverse[i][u]) for u in plan.dead),
        }
        for i, plan in enumerate(plans)
    }
    meta = {
        "index": index,
        "cycle": cycle,
        "behavior": behavior,
        "attempt": 0,
        "seed": spec.seed + index,
        "env_steps": 1000 * (index + 1),
        "status": status,
        "synthetic": truth,
    }
    reference = {
        "observations": obs,
        "joint_pos": np.clip(obs[:, : spec.act_dim] * 0.3, -1.0, 1.0).astype(np.float32),
        "actions": actions.astype(np.float32),
        "rewards": rng.standard_normal(spec.states_per_checkpoint).astype(np.float32),
    }
    rundir.write_checkpoint(run, rel, actor=state, critic=None, meta=meta, reference=reference)
    return {
        "index": index,
        "cycle": cycle,
        "behavior": behavior,
        "status": status,
        "checkpoint": rel if status == rundir.SUCCESS else None,
        "attempts": [{"attempt": 0, "status": status, "checkpoint": rel}],
    }


def write_synthetic_sweep(root: str | Path, specs: Sequence[SyntheticSpec]) -> list[Path]:
    """Several runs as one Hydra-like sweep folder (numbered jobs and a multirun.yaml)."""
    root = Path(root)
    runs = [write_synthetic_run(root / str(i), s) for i, s in enumerate(specs)]
    atomic_write_bytes(root / "multirun.yaml", b"# synthetic sweep\n")
    return runs
