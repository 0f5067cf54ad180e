"""How a checkpoint's self and task subnetworks are selected, and the one place its settings are checked.

The analysis app (`tau`, `num_states`, `seed`, `min_std`, `layers`), the interventions (`intervention.*`), the
monitor (`monitor.*`) and a study (`study.tau`) keep their own flat command-line keys, so `tau=0.7`,
`intervention.num_states=2000` and `monitor.num_states=...` are typed as before; each config takes its defaults
from SELECTION_DEFAULTS, checks its keys with the functions below and builds its SelectionSettings in one
property (or, for the monitor's nulls, in selfexp.monitor.settings_for).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from selfexp.subnet.errors import AnalysisError

# where the shared reference states come from: the union of every analysed run's reference episodes, each run
# its own, the continual runs' only (the authors' notebooks analysed the controls on the continual pool too), or
# the runs named in `state_pool_runs`
STATE_POOLS = ("all", "own", "continual", "named")
# which checkpoint of a transition defines self/task for Δ: the target (paper §S6) or the source (the notebooks)
SUBNETWORK_SIDES = ("target", "source")
# fewer states give every unit a zero std: nothing to correlate
MIN_STATES = 2


@dataclass(frozen=True)
class SelectionSettings:
    """The settings of one selection: shared states, dead units, the |R| >= tau graph and the layers."""

    # co-activation threshold: units i, j are linked when |R_ij| >= tau (the authors' 0.70)
    tau: float = 0.7
    # shared reference states T sampled from the pooled reference episodes
    num_states: int = 50_000
    # seed of that draw
    states_seed: int = 0
    # a unit is dead when the std of its post-activation output over the T states is <= min_std
    min_std: float = 1e-5
    # hidden layer indices; None = every hidden layer of the network
    layers: tuple[int, ...] | None = None

    def check(self, prefix: str = "") -> None:
        """Raise AnalysisError (a ValueError) naming the key `<prefix><name>` of the first bad setting."""
        check_tau(f"{prefix}tau", self.tau)
        check_num_states(f"{prefix}num_states", self.num_states)
        check_min_std(f"{prefix}min_std", self.min_std)
        check_layers(f"{prefix}layers", self.layers)


SELECTION_DEFAULTS = SelectionSettings()


def check_tau(key: str, value: object) -> None:
    """tau must be a number in (0, 1]: the threshold is on |cosine|."""
    if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 < value <= 1.0):
        raise AnalysisError(
            f"{key}={value!r} is outside (0, 1]: the threshold is on |cosine| and must be in (0, 1]"
        )


def check_num_states(key: str, value: int) -> None:
    if value < MIN_STATES:
        raise AnalysisError(f"{key}={value} is too small: at least {MIN_STATES} states are needed")


def check_min_std(key: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise AnalysisError(f"{key}={value!r} must be a finite number >= 0")


def check_layers(key: str, value: Sequence[int] | None) -> None:
    if value is not None and (not value or min(value) < 0):
        raise AnalysisError(
            f"{key}={list(value)} must be a non-empty list of hidden layer indices (0, 1, ...) or null"
        )


def resolve_layers(requested: Sequence[int] | None, depth: int, key: str = "layers") -> list[int]:
    """The hidden layer indices to select in (None: all), checked against the network depth."""
    layers = list(range(depth)) if requested is None else sorted(set(int(i) for i in requested))
    if any(i >= depth for i in layers):
        raise AnalysisError(
            f"{key}={list(requested or [])}: the network has {depth} hidden layer(s), indices 0..{depth - 1}"
        )
    return layers
