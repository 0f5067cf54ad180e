"""The intervention, transfer and monitor groups: what a transfer does to its source checkpoint, which transfers a
run makes, and the live analysis of a long run's checkpoints."""

from __future__ import annotations

from dataclasses import dataclass

from selfexp.config.checks import require_choice
from selfexp.families import FAMILIES, INTERVENTIONS
from selfexp.subnet.settings import (
    SELECTION_DEFAULTS,
    SUBNETWORK_SIDES,
    SelectionSettings,
    check_layers,
    check_num_states,
    check_tau,
)

TRANSFER_FAMILIES = tuple(FAMILIES)


@dataclass
class InterventionConfig:
    """What a transfer does to its source checkpoint's actor, and how it selects the units (docs/interventions.md).

    Selection is the analysis app's (selfexp.subnet): the source run's reference states, dead units out,
    co-activation, the |R| >= tau graph; self = its largest block, task = every other alive unit."""

    # none (the source model as it is) | freeze_self | freeze_task | lesion_self | lesion_task
    name: str = "none"
    # co-activation threshold of the selection (the authors' 0.70)
    tau: float = SELECTION_DEFAULTS.tau
    # reference states T drawn from the source run's pooled reference episodes
    num_states: int = SELECTION_DEFAULTS.num_states
    # seed of that draw
    states_seed: int = SELECTION_DEFAULTS.states_seed
    # a unit is dead when its activation std over the T states is <= min_std
    min_std: float = SELECTION_DEFAULTS.min_std
    # hidden layers to intervene on (indices); null = every hidden layer
    layers: list[int] | None = None
    # units per layer: min(|self|, |task|), capped at max_units when set (lesion: 40, the authors' n_pick)
    max_units: int | None = None
    # seed of the draw of units within a pool (without replacement)
    pick_seed: int = 0

    def __post_init__(self) -> None:
        require_choice("intervention.name", self.name, INTERVENTIONS)
        self.selection.check("intervention.")
        if self.max_units is not None and self.max_units < 1:
            raise ValueError(f"intervention.max_units={self.max_units}: must be >= 1 or null")

    @property
    def selection(self) -> SelectionSettings:
        """The selection settings of intervention.* (the flat keys users type)."""
        layers = None if self.layers is None else tuple(self.layers)
        return SelectionSettings(self.tau, self.num_states, self.states_seed, self.min_std, layers)

    @property
    def kind(self) -> str:
        """none, freeze or lesion."""
        return self.name.split("_")[0]

    @property
    def subnetwork(self) -> str | None:
        """self or task (None for none)."""
        return self.name.split("_")[1] if "_" in self.name else None

    @property
    def count_rule(self) -> str:
        cap = f"{self.max_units}, " if self.max_units is not None else ""
        return f"min({cap}|self|, |task|)"


@dataclass
class TransferConfig:
    """Transfer runs: each phase trains one (source checkpoint, target behaviour) for a fixed budget."""

    # the comparison family the run belongs to: freeze or lesion; null = the intervention's own (intervention=none,
    # the unlesioned model, needs lesion or freeze)
    family: str | None = None
    # target behaviours; null = freeze: the source run's other behaviours, lesion: all of them
    targets: list[str] | None = None
    # source checkpoints from this cycle on (as numbered in the manifest, from 0); null = 30 % of the source
    # run's cycles rounded up, at most its last cycle (the authors' c015 of 50; the demo's cycle 1 of 2)
    min_source_cycle: int | None = None
    # source checkpoints up to this cycle (inclusive); null = the source run's last, e.g. 3 with min_source_cycle=0
    # for the early cycles beside the late ones
    max_source_cycle: int | None = None

    def __post_init__(self) -> None:
        if self.family is not None:
            require_choice("transfer.family", self.family, TRANSFER_FAMILIES)
        if self.min_source_cycle is not None and self.min_source_cycle < 0:
            raise ValueError(f"transfer.min_source_cycle={self.min_source_cycle}: must be >= 0 or null")
        if self.max_source_cycle is not None and self.max_source_cycle < (self.min_source_cycle or 0):
            raise ValueError(
                f"transfer.max_source_cycle={self.max_source_cycle}: must be >= transfer.min_source_cycle "
                f"({self.min_source_cycle or 0}) or null"
            )


@dataclass
class MonitorConfig:
    """Watching a long run: each new checkpoint analysed against the previous accepted one (selfexp.monitor)."""

    # true | false; null = on when the run logs to a dashboard (logger not none), off for quick untracked runs
    self: bool | None = None
    # |R| >= tau links two units; null = the study's tau in a study, else the analysis app's default
    tau: float | None = None
    # shared reference states T sampled from the pair's two reference episodes; null = the analysis app's default
    num_states: int | None = None
    # seed of the state sampling
    seed: int = 0
    # which checkpoint of the pair defines self/task for Δ: target (paper §S6) or source (the authors' notebooks)
    subnetwork_side: str = "target"
    # hidden layer indices; null = every hidden layer
    layers: list[int] | None = None

    def __post_init__(self) -> None:
        if self.tau is not None:
            check_tau("monitor.tau", self.tau)
        if self.num_states is not None:
            check_num_states("monitor.num_states", self.num_states)
        require_choice("monitor.subnetwork_side", self.subnetwork_side, SUBNETWORK_SIDES)
        check_layers("monitor.layers", self.layers)
