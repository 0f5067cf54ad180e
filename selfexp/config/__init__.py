"""Dataclass schemas of the training app's config groups, registered once in Hydra's ConfigStore.

Each YAML under conf/ starts with `defaults: [<schema>, _self_]`, so an unknown key or a value of the
wrong type fails at start-up with Hydra's own error. The app converts the composed config with
`OmegaConf.to_object`, so library code only ever sees these dataclasses.

TrainConfig (the whole job) lives here; each group's schema in its own module: `robot` (robot, curriculum),
`profiles`, `learner` (sac), `plateau`, `transfer` (intervention, transfer, monitor), with the shared value
checks in `checks` and the unknown-key refusal in `keys`. Every name is importable from `selfexp.config`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from selfexp import dashboard
from selfexp.architecture import NetworkConfig
from selfexp.config.behavior import BEHAVIORS, BehaviorConfig
from selfexp.config.checks import check_device, require_choice, require_not_nan, require_range
from selfexp.config.keys import refuse_unknown_keys
from selfexp.config.learner import CARRY_MODES, COMPILE_BACKENDS, SACConfig
from selfexp.config.plateau import ON_FAIL, PASS_METRICS, PlateauConfig
from selfexp.config.profiles import ProfileConfig
from selfexp.config.robot import CurriculumConfig, RobotConfig
from selfexp.config.transfer import TRANSFER_FAMILIES, InterventionConfig, MonitorConfig, TransferConfig
from selfexp.dashboard import LoggerConfig
from selfexp.seeds import SEED_LIMIT, SEEDING
from selfexp.study import StudyConfig

__all__ = [
    "CARRY_MODES",
    "COMPILE_BACKENDS",
    "ON_FAIL",
    "PASS_METRICS",
    "SOURCE_NAME_RESOLVER",
    "TRANSFER_FAMILIES",
    "BehaviorConfig",
    "CurriculumConfig",
    "InterventionConfig",
    "LoggerConfig",
    "MonitorConfig",
    "NetworkConfig",
    "PlateauConfig",
    "ProfileConfig",
    "RobotConfig",
    "SACConfig",
    "StudyConfig",
    "TrainConfig",
    "TransferConfig",
    "check_device",
    "refuse_unknown_keys",
    "register_configs",
    "register_resolvers",
    "source_name",
]


@dataclass
class TrainConfig:
    """The whole training job."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    behaviors: dict[str, BehaviorConfig] = field(default_factory=dict)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    sac: SACConfig = field(default_factory=SACConfig)
    plateau: PlateauConfig = field(default_factory=PlateauConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    profile: ProfileConfig = field(default_factory=ProfileConfig)
    seed: int = 0
    # where run directories go (relative to the working directory)
    runs_root: str = "runs"
    # torch device of the learner and the env's observation maths
    device: str = "cpu"
    # the study a preset (+experiment=NAME) ran this job for; null outside a study
    study: StudyConfig | None = None
    # how phase attempts get their seeds: `sequence` (SeedSequence spawn keys) or `authors` (seed + offsets)
    seeding: str = "sequence"
    # a transfer job's source: a finished run directory (its checkpoints from transfer.min_source_cycle on) or one
    # checkpoint folder; null = an ordinary training run
    source: str | None = None
    intervention: InterventionConfig = field(default_factory=InterventionConfig)
    transfer: TransferConfig = field(default_factory=TransferConfig)
    monitor: MonitorConfig = field(default_factory=MonitorConfig)

    def __post_init__(self) -> None:
        if not 0 <= self.seed < SEED_LIMIT:
            raise ValueError(f"seed={self.seed}: must be >= 0 and < 2**32")
        require_choice("seeding", self.seeding, SEEDING)
        check_device("device", self.device)
        # a built-in behaviour the curriculum names and the config leaves out takes its conf/behavior/ file, so
        # TrainConfig() in Python is the app's default quadruped run
        for name in self.curriculum.behaviors:
            if name not in self.behaviors and name in BEHAVIORS:
                self.behaviors[name] = copy.deepcopy(BEHAVIORS[name])  # its weights are its own
        # BehaviorConfig checks its terms; its numbers are checked here, with the key the user typed
        for key, b in self.behaviors.items():
            require_range(f"behaviors.{key}.streak_eps", b.streak_eps, low=0)
            require_range(f"behaviors.{key}.streak_cap_s", b.streak_cap_s, low=0, open_low=True)
            require_not_nan(f"behaviors.{key}.fall_reward", b.fall_reward)
            for term, w in b.weights.items():
                # NaN is a typo; inf is left to the NaN-loss guard (the attempt fails and is retried)
                require_not_nan(f"behaviors.{key}.weights.{term}", w)
        for group in ("min_return_by_behavior", "pass_return_by_behavior"):
            unknown = sorted(set(getattr(self.plateau, group)) - set(self.behaviors))
            if unknown:
                raise ValueError(
                    f"plateau.{group}: no behaviour named {', '.join(unknown)}; "
                    f"configured: {', '.join(sorted(self.behaviors))}"
                )
        if self.source is None and self.intervention.name != "none":
            raise ValueError(
                f"intervention={self.intervention.name}: an intervention needs a source (source=<finished run "
                "directory or checkpoint folder>), e.g. +experiment=freeze source=runs/quadruped/..."
            )
        kind = self.intervention.kind
        if self.source is not None and kind == "none" and self.transfer.family is None:
            raise ValueError(
                "intervention=none with a source: set transfer.family=lesion or freeze (the comparison the "
                "unlesioned model belongs to)"
            )
        if kind != "none" and self.transfer.family not in (None, kind):
            raise ValueError(
                f"transfer.family={self.transfer.family}: intervention={self.intervention.name} is in family {kind}"
            )
        missing = sorted(set(self.curriculum.behaviors) - set(self.behaviors))
        if missing:
            raise ValueError(
                f"curriculum {self.curriculum.name!r} uses behaviour(s) {missing} that have no config; "
                f"configured: {', '.join(sorted(self.behaviors))} (built in: {', '.join(BEHAVIORS)})"
            )


def register_configs() -> None:
    """Register every schema in Hydra's ConfigStore (idempotent)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(group="robot", name="robot_schema", node=RobotConfig)
    cs.store(group="behavior", name="behavior_schema", node=BehaviorConfig)
    cs.store(group="curriculum", name="curriculum_schema", node=CurriculumConfig)
    cs.store(group="network", name="network_schema", node=NetworkConfig)
    cs.store(group="sac", name="sac_schema", node=SACConfig)
    cs.store(group="plateau", name="plateau_schema", node=PlateauConfig)
    dashboard.register_config()
    cs.store(group="profile", name="profile_schema", node=ProfileConfig)
    cs.store(group="intervention", name="intervention_schema", node=InterventionConfig)
    register_resolvers()


SOURCE_NAME_RESOLVER = "selfexp.source_name"


def source_name(source: str, runs_root: str) -> str:
    """A transfer's folder name for its source: the path below runs_root (`quadruped/walk_wiggle_bob/demo/seed_0`),
    a checkpoint as `<run>/<checkpoint>`."""
    from pathlib import Path

    p, root = Path(source), Path(runs_root)
    parts = [
        x for x in (p.relative_to(root) if p.is_relative_to(root) else p).parts if x not in ("/", "..", ".")
    ]
    return "/".join(x for x in parts if x != "phases") or "source"


def register_resolvers() -> None:
    """`${selfexp.source_name:${source},${runs_root}}` for the transfer presets' run folders (idempotent)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver(SOURCE_NAME_RESOLVER):
        OmegaConf.register_new_resolver(SOURCE_NAME_RESOLVER, source_name)
