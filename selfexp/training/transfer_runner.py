"""Transfer runs: each phase trains one (source checkpoint, target behaviour) for a fixed budget, from the
source's weights with the intervention applied (docs/interventions.md).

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
from selfexp.io import load_tensors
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
from selfexp.training.plan import PhaseCallback, PlannedPhase
from selfexp.training.runner import CurriculumRunner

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


class TransferRunner(CurriculumRunner):
    """Trains every (source checkpoint, target) transfer of one intervention condition and seed into `run_dir`."""

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, *, group: str | None = None, echo=print):
        self.source_run, self.source_manifest, ckpts = _source(cfg)
        src_robot = self.source_manifest["robot"]["name"]
        if src_robot != cfg.robot.name:
            raise TransferSourceError(
                f"source={cfg.source}: trained robot {src_robot!r}; add robot={src_robot} to the command"
            )
        behaviors = list(dict.fromkeys(self.source_manifest["curriculum"]["behaviors"]))
        iv, family = cfg.intervention, cfg.transfer.family or cfg.intervention.kind
        self.family = family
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
        self.transfers = transfers
        super().__init__(cfg, run_dir, group=group, echo=echo)
        rundir.check_compatible(
            self.source_manifest, robot=cfg.robot.name, network=self.spec, source=f"source={cfg.source}"
        )
        self.selections: dict[str, Selection] = {}
        self.layers: list[int] = []  # the hidden layers intervened on (none without an intervention)
        if iv.kind != "none":
            if self.spec.layernorm_tanh_first:
                raise InterventionError(
                    f"intervention={iv.name}: the network's LayerNorm first layer mixes every unit, so freezing "
                    "or lesioning a unit's weights does not fix its activation; use a plain MLP (network=mlp)"
                )
            self._select(ckpts)

    def _select(self, ckpts: list[rundir.Checkpoint]) -> None:
        """Every source checkpoint's selection, before anything is written (an empty pool refuses the job)."""
        iv = self.cfg.intervention
        try:
            self.layers = resolve_layers(iv.layers, self.spec.depth, "intervention.layers")
            states = reference_states(self.source_run, iv.selection, self.spec.obs_dim)
            for ck in ckpts:
                pools = layer_pools(ck, self.source_manifest, states, iv.selection, self.layers)
                self.selections[ck.name] = select_units(pools, iv, ck.index, str(ck.path))
        except AnalysisError as exc:
            raise InterventionError(str(exc)) from None

    # ------------------------------------------------------------------- the run's phases are the transfers
    @property
    def total_phases(self) -> int:
        return len(self.transfers)

    def plan(self, index: int, manifest: dict) -> PlannedPhase:
        """The `index`-th transfer: one attempt (a fixed budget is measured once, the authors'
        phase_retry_max 0) of profile.transfer_steps env steps from the source checkpoint, with the intervention."""
        t = self.transfers[index]
        actor, critic = self._source_weights(t)
        meta, files = self._record(t)
        return PlannedPhase(
            index,
            t.source.cycle,
            t.target_position,
            t.target,
            seeds=(transfer_seed(self.cfg.seed, t.source.index, t.target_position, 0),),
            actor_in=actor,
            critic_in=critic,
            callbacks=self._callbacks(t),
            budget=self.cfg.profile.transfer_steps,
            meta=meta,
            files=files,
        )

    def _source_weights(self, t: PlannedTransfer) -> tuple[dict, dict | None]:
        """The source checkpoint's actor, and its critic under sac.carry=actor_critic."""
        path = t.source.path
        actor = load_tensors(path / rundir.ACTOR_FILE)
        critic = None
        if self.cfg.sac.carry == "actor_critic" and (path / rundir.CRITIC_FILE).is_file():
            critic = load_tensors(path / rundir.CRITIC_FILE)
        return actor, critic

    def _callbacks(self, t: PlannedTransfer) -> tuple[PhaseCallback, ...]:
        """The intervention's callback (a freeze, a lesion), none without one."""
        kind = self.cfg.intervention.kind
        if kind == "none":
            return ()
        selected = self.selections[t.source.name].selected
        return (HOOKS[kind](selected, lesion_seed(self.cfg.intervention.pick_seed, t.source.index)),)

    def _record(self, t: PlannedTransfer) -> tuple[dict, dict]:
        """(the meta.json keys, intervention.json) of the transfer's checkpoint."""
        iv = self.cfg.intervention
        meta = {
            "source_checkpoint": t.source_rel,
            "source_cycle": t.source.cycle,
            "source_behavior": t.source.behavior,
            "target": t.target,
            "intervention": iv.name,
        }
        record = {
            "intervention": iv.name,
            "family": self.family,
            "source_run": str(self.source_run),
            "source_checkpoint": t.source_rel,
            "tau": iv.tau,
            "num_states": iv.num_states,
            "states_seed": iv.states_seed,
            "min_std": iv.min_std,
            "pick_seed": iv.pick_seed,
            "layers": self.layers,
            "count_rule": iv.count_rule if iv.kind != "none" else None,
            **(
                self.selections[t.source.name].record()
                if iv.kind != "none"
                else {"pools": {}, "selected": {}}
            ),
        }
        return meta, {INTERVENTION_FILE: record}

    def accept(self, manifest: dict, checkpoint: str) -> None:
        """Transfers never carry weights to the next one: each starts from its own source checkpoint."""

    # ------------------------------------------------------------------- manifest
    def _curriculum_info(self) -> dict:
        return {
            "name": "transfer",
            "behaviors": [t.target for t in self.transfers],
            "cycles": 1,
            "control": False,
            "carry": self.cfg.sac.carry,
        }

    def _manifest_extra(self) -> dict:
        record = rundir.TransferRecord(
            intervention=self.cfg.intervention.name,
            family=self.family,
            seed=self.cfg.seed,
            source_run=str(self.source_run),
            budget_env_steps=self.cfg.profile.transfer_steps,
            transfers=tuple(rundir.TransferEntry(t.source_rel, t.target) for t in self.transfers),
        )
        return {"transfer": record.to_dict()}
