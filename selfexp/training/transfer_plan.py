"""Transfer runs' plans: each phase trains one (source checkpoint, target behaviour) for a fixed budget, from the
source's weights with the intervention applied (docs/interventions.md); selfexp.training.experiment runs them.

A transfer job is an ordinary run directory (one intervention condition, one seed); its phases do not carry
weights to each other, and its env seeds depend on (seed, source checkpoint, target) only, so the two conditions
of a matched pair differ only in the subnetwork."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from selfexp import rundir
from selfexp.config import TrainConfig
from selfexp.families import FAMILIES
from selfexp.policy import NetworkSpec
from selfexp.seeds import lesion_seed, transfer_seed
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.selection import layer_pools, reference_states
from selfexp.subnet.settings import resolve_layers
from selfexp.training.intervention_hooks import (
    HOOKS,
    InterventionError,
    Selection,
    select_units,
)
from selfexp.training.plan import PhaseCallback, PlannedPhase, RunPlan

INTERVENTION_FILE = "intervention.json"


class TransferSourceError(ValueError):
    """A source that cannot be transferred from (not a finished run, another robot, no such behaviour)."""


@dataclass(frozen=True)
class PlannedTransfer:
    """One planned transfer: a source checkpoint and a target behaviour."""

    source: rundir.Checkpoint
    target: str
    target_position: int  # the target's place among the source run's behaviours (part of the env seed)

    @property
    def source_rel(self) -> str:
        return str(self.source.path.relative_to(self.source.run))


def _source(cfg: TrainConfig) -> tuple[Path, dict, list[rundir.Checkpoint]]:
    """(source run, its manifest, the source checkpoints) of `source=`, refused in one line where unusable."""
    p = Path(str(cfg.source)).expanduser()
    ckpt_dir = None
    if not rundir.is_run_dir(p) and (p / rundir.ACTOR_FILE).is_file() and rundir.is_run_dir(p.parent.parent):
        p, ckpt_dir = p.parent.parent, p
    if not rundir.is_run_dir(p):
        raise TransferSourceError(
            f"source={cfg.source}: not a run directory (no {rundir.MANIFEST}) nor a checkpoint folder of one"
        )
    m = rundir.read_manifest(p)
    if m.get("transfer"):
        raise TransferSourceError(
            f"source={cfg.source}: is a transfer run; give the training run it came from"
        )
    if ckpt_dir is not None:
        found = [c for c in rundir.checkpoints(p, status=None) if c.path == ckpt_dir]
        if not found:
            raise TransferSourceError(
                f"source={cfg.source}: not a checkpoint listed in {p / rundir.MANIFEST}"
            )
        return p, m, found
    if m["status"] != "finished":
        raise TransferSourceError(
            f"source={cfg.source}: not a finished run (status {m['status']!r}, {len(m['phases'])} of "
            f"{m['curriculum']['cycles'] * len(m['curriculum']['behaviors'])} phases); finish it (rerun its training "
            "command) or give one checkpoint folder"
        )
    cycles = int(m["curriculum"]["cycles"])
    first = cfg.transfer.min_source_cycle
    if first is None:  # the paper's cycles 15..50 of 50; the demo's last cycle of 2
        first = min(math.ceil(0.3 * cycles), cycles - 1)
    last = cycles - 1 if cfg.transfer.max_source_cycle is None else cfg.transfer.max_source_cycle
    ckpts = [c for c in rundir.checkpoints(p) if first <= c.cycle <= last]
    if not ckpts:
        raise TransferSourceError(
            f"source={cfg.source}: no successful checkpoint in cycles {first} to {last} (transfer.min_source_cycle, "
            f"transfer.max_source_cycle; the run has cycles 0..{cycles - 1})"
        )
    return p, m, ckpts


@dataclass(frozen=True)
class TransferSource:
    """What `source=` names: the training run, its manifest, and the transfers planned from its checkpoints."""

    run: Path
    manifest: dict
    checkpoints: tuple[rundir.Checkpoint, ...]
    transfers: tuple[PlannedTransfer, ...]
    family: str  # the intervention family (transfer.family, else the intervention's kind)


def read_source(cfg: TrainConfig) -> TransferSource:
    """The source run of `source=` and every (source checkpoint, target) transfer of the job, refused in one line
    where unusable (TransferSourceError), before any env is built."""
    run, manifest, ckpts = _source(cfg)
    src_robot = manifest["robot"]["name"]
    if src_robot != cfg.robot.name:
        raise TransferSourceError(
            f"source={cfg.source}: trained robot {src_robot!r}; add robot={src_robot} to the command"
        )
    behaviors = list(dict.fromkeys(manifest["curriculum"]["behaviors"]))
    family = cfg.transfer.family or cfg.intervention.kind
    transfers = []
    for ck in ckpts:
        targets = cfg.transfer.targets
        if targets is None:
            others = FAMILIES[family].targets == "others"
            targets = [b for b in behaviors if b != ck.behavior] if others else behaviors
        for t in targets:
            if t not in cfg.behaviors:
                raise TransferSourceError(
                    f"transfer.targets: robot {cfg.robot.name} has no behaviour {t!r} "
                    f"(configured: {', '.join(sorted(cfg.behaviors))})"
                )
            position = (
                behaviors.index(t) if t in behaviors else len(behaviors) + sorted(cfg.behaviors).index(t)
            )
            transfers.append(PlannedTransfer(ck, t, position))
    if not transfers:
        raise TransferSourceError(
            f"source={cfg.source}: nothing to transfer to (the run trained only {behaviors}; set transfer.targets)"
        )
    return TransferSource(run, manifest, tuple(ckpts), tuple(transfers), family)


def transfer_plan(cfg: TrainConfig, source: TransferSource, spec: NetworkSpec) -> RunPlan:
    """One phase per planned transfer: one attempt (a fixed budget is measured once, the authors'
    phase_retry_max 0) of profile.transfer_steps env steps from its source checkpoint, with the intervention's
    callback and record; no phase carries weights to the next. Every source checkpoint's selection is made here,
    before anything is written (an empty pool refuses the job)."""
    rundir.check_compatible(
        source.manifest, robot=cfg.robot.name, network=spec, source=f"source={cfg.source}"
    )
    selections, layers = _selections(cfg, source, spec)
    phases = []
    for index, t in enumerate(source.transfers):
        meta, files = _record(cfg, source, t, selections, layers)
        phases.append(
            PlannedPhase(
                index,
                t.source.cycle,
                t.target_position,
                t.target,
                seeds=(transfer_seed(cfg.seed, t.source.index, t.target_position, 0),),
                start=t.source.path,
                callbacks=_callbacks(cfg, t, selections),
                budget=cfg.profile.transfer_steps,
                meta=meta,
                files=files,
            )
        )
    curriculum = {
        "name": "transfer",
        "behaviors": [t.target for t in source.transfers],
        "cycles": 1,
        "control": False,
        "carry": cfg.sac.carry,
    }
    record = rundir.TransferRecord(
        intervention=cfg.intervention.name,
        family=source.family,
        seed=cfg.seed,
        source_run=str(source.run),
        budget_env_steps=cfg.profile.transfer_steps,
        transfers=tuple(rundir.TransferEntry(t.source_rel, t.target) for t in source.transfers),
    )
    return RunPlan(tuple(phases), curriculum, {"transfer": record.to_dict()})


def _selections(
    cfg: TrainConfig, source: TransferSource, spec: NetworkSpec
) -> tuple[dict[str, Selection], list[int]]:
    """(every source checkpoint's selection by name, the hidden layers intervened on): none without an
    intervention."""
    iv = cfg.intervention
    if iv.kind == "none":
        return {}, []
    if spec.layernorm_tanh_first:
        raise InterventionError(
            f"intervention={iv.name}: the network's LayerNorm first layer mixes every unit, so freezing "
            "or lesioning a unit's weights does not fix its activation; use a plain MLP (network=mlp)"
        )
    try:
        layers = resolve_layers(iv.layers, spec.depth, "intervention.layers")
        states = reference_states(source.run, iv.selection, spec.obs_dim)
        selections = {}
        for ck in source.checkpoints:
            pools = layer_pools(ck, source.manifest, states, iv.selection, layers)
            selections[ck.name] = select_units(pools, iv, ck.index, str(ck.path))
    except AnalysisError as exc:
        raise InterventionError(str(exc)) from None
    return selections, layers


def _callbacks(
    cfg: TrainConfig, t: PlannedTransfer, selections: dict[str, Selection]
) -> tuple[PhaseCallback, ...]:
    """The intervention's callback (a freeze, a lesion), none without one."""
    kind = cfg.intervention.kind
    if kind == "none":
        return ()
    selected = selections[t.source.name].selected
    return (HOOKS[kind](selected, lesion_seed(cfg.intervention.pick_seed, t.source.index)),)


def _record(
    cfg: TrainConfig,
    source: TransferSource,
    t: PlannedTransfer,
    selections: dict[str, Selection],
    layers: list[int],
) -> tuple[dict, dict]:
    """(the meta.json keys, intervention.json) of the transfer's checkpoint."""
    iv = cfg.intervention
    meta = {
        "source_checkpoint": t.source_rel,
        "source_cycle": t.source.cycle,
        "source_behavior": t.source.behavior,
        "target": t.target,
        "intervention": iv.name,
    }
    record = {
        "intervention": iv.name,
        "family": source.family,
        "source_run": str(source.run),
        "source_checkpoint": t.source_rel,
        "tau": iv.tau,
        "num_states": iv.num_states,
        "states_seed": iv.states_seed,
        "min_std": iv.min_std,
        "pick_seed": iv.pick_seed,
        "layers": layers,
        "count_rule": iv.count_rule if iv.kind != "none" else None,
        **(selections[t.source.name].record() if iv.kind != "none" else {"pools": {}, "selected": {}}),
    }
    return meta, {INTERVENTION_FILE: record}
