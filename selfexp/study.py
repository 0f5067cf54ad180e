"""A study: one continual curriculum against its single-behaviour controls, over independent seeds.

A preset under `conf/experiment/` (`+experiment=NAME`) holds a `study:` block of this schema; its sweep line
reads the conditions and seeds from that block through the `selfexp.sweep` resolver, so they are written once.
Its runs live under `<runs_root>/studies/<name>/<curriculum>/seed_<n>/`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import OmegaConf

from selfexp.robot_kinds import TRAINABLE_ROBOTS
from selfexp.subnet.settings import SELECTION_DEFAULTS, check_tau

SWEEP_RESOLVER = "selfexp.sweep"


@dataclass
class StudyConfig:
    """What a study compares and how the analysis reads it."""

    name: str = "study"
    # must name the robot the preset's defaults select (robot.name)
    robot: str = "quadruped"
    # the continual curriculum: more than one distinct behaviour per cycle
    continual: str = "walk_wiggle_bob"
    # single-behaviour curricula with as many phases per cycle as the continual one
    controls: list[str] = field(default_factory=lambda: ["walk_only"])
    # one run per seed and condition
    seeds: list[int] = field(default_factory=lambda: [0])
    # analysis: |R| >= tau links two units
    tau: float = SELECTION_DEFAULTS.tau
    # analysis: transitions from this source cycle on enter the statistics; null = 30 % of the cycles
    min_source_cycle: int | None = None

    def __post_init__(self) -> None:
        if self.robot not in TRAINABLE_ROBOTS:
            raise ValueError(f"study.robot={self.robot!r}: choose one of {', '.join(TRAINABLE_ROBOTS)}")
        if not self.controls or self.continual in self.controls:
            raise ValueError(
                f"study.controls={self.controls}: name one or more controls other than {self.continual!r}"
            )
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"study.seeds={self.seeds}: give one or more distinct seeds")
        check_tau("study.tau", self.tau)

    @property
    def curricula(self) -> list[str]:
        """The continual curriculum first, then the controls: the study's conditions."""
        return [self.continual, *self.controls]


def sweep_values(*values: object) -> str:
    """Hydra's sweep syntax `a,b,c` for scalars and lists, flattened: `${selfexp.sweep:${study.seeds}}`."""
    flat: list[object] = []
    for v in values:
        flat.extend(v if isinstance(v, list | tuple) or OmegaConf.is_list(v) else [v])
    if not flat:
        raise ValueError(f"{SWEEP_RESOLVER}: nothing to sweep over")
    return ",".join(str(v) for v in flat)


def register_resolvers() -> None:
    """Register `selfexp.sweep` with OmegaConf (idempotent), for the presets' hydra.sweeper.params."""
    if not OmegaConf.has_resolver(SWEEP_RESOLVER):
        OmegaConf.register_new_resolver(SWEEP_RESOLVER, sweep_values)
