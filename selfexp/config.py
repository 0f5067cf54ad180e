"""Dataclass schemas of the training app's config groups, registered once in Hydra's ConfigStore.

Each YAML under conf/ starts with `defaults: [<schema>, _self_]`, so an unknown key or a value of the
wrong type fails at start-up with Hydra's own error. The app converts the composed config with
`OmegaConf.to_object`, so library code only ever sees these dataclasses.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from dataclasses import dataclass, field

from selfexp import dashboard
from selfexp.dashboard import LoggerConfig
from selfexp.envs.rewards import BEHAVIORS, BehaviorConfig
from selfexp.families import FAMILIES, INTERVENTIONS
from selfexp.policy import NetworkConfig
from selfexp.robot_kinds import TRAINABLE_ROBOTS, check_backend
from selfexp.robots import CONES
from selfexp.seeds import SEED_LIMIT, SEEDING
from selfexp.study import StudyConfig
from selfexp.subnet.settings import (
    SELECTION_DEFAULTS,
    SUBNETWORK_SIDES,
    SelectionSettings,
    check_layers,
    check_num_states,
    check_tau,
)

CARRY_MODES = ("actor", "actor_critic")
COMPILE_BACKENDS = ("auto", "inductor", "aot_eager")
ON_FAIL = ("revert", "accept")
PASS_METRICS = ("return", "success")


def _require_choice(key: str, value: object, choices) -> None:
    """A one-line error naming the key, the bad value and the valid choices."""
    if value not in choices:
        raise ValueError(f"{key}={value!r}: choose one of {', '.join(choices)}")


def _require_range(
    key: str,
    value: float | None,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
) -> None:
    """A one-line error unless `value` is a finite number in the allowed range (None passes: unset)."""
    if value is None:
        return
    bounds = [f"> {low:g}" if open_low else f">= {low:g}"] if low is not None else []
    bounds += [f"<= {high:g}"] if high is not None else []
    if (
        not math.isfinite(value)
        or (low is not None and (value < low or (open_low and value == low)))
        or (high is not None and value > high)
    ):
        raise ValueError(
            f"{key}={value!r}: must be a finite number{' ' if bounds else ''}{' and '.join(bounds)}"
        )


def _require_not_nan(key: str, value: float) -> None:
    if math.isnan(value):
        raise ValueError(f"{key}=nan: must be a number (inf and -inf are allowed)")


def check_device(key: str, value: str) -> None:
    """Refuse a torch device that does not exist or is not available on this machine, in one line."""
    import torch

    try:
        dev = torch.device(value)
    except (RuntimeError, TypeError):
        raise ValueError(f"{key}={value!r}: not a torch device; use cpu, cuda or cuda:<index>") from None
    if dev.type == "cpu":
        return
    if dev.type == "cuda":
        n = torch.cuda.device_count()
        if n == 0:
            raise ValueError(
                f"{key}={value!r}: no CUDA GPU is visible to torch on this machine; use {key}=cpu"
            )
        if dev.index is not None and dev.index >= n:
            raise ValueError(f"{key}={value!r}: this machine has {n} CUDA GPU(s) (cuda:0 .. cuda:{n - 1})")
        return
    raise ValueError(f"{key}={value!r}: selfexp trains on cpu or cuda[:<index>]")


@dataclass
class RobotConfig:
    """The robot and its environment settings."""

    name: str = "quadruped"
    # another MJCF file for this robot (same joints and actuators); empty = the bundled model
    xml_path: str | None = None
    # end episodes early when the torso falls (off: time limit only, as the paper)
    terminate_on_fall: bool = False
    # reset noise on joint angles (rad, uniform) and velocities (Gaussian std)
    reset_noise_scale: float = 0.1
    # friction cone: null = the model file's (pyramidal, the physics every run so far trained in); elliptic makes
    # MuJoCo C and the GPU engines agree (they pick other contact tangent frames; docs/cluster.md)
    cone: str | None = None
    # physics engine: mujoco (MuJoCo C on CPU threads) or mjx (MuJoCo XLA on jax's device for `device`, the GPU's
    # with device=cuda; needs the `gpu` extra, docs/gpu.md); robot=sawyer: mujoco (Meta-World's own envs, one
    # after the other) or batched (its task code batched in torch, physics on every allowed core; the same
    # results, docs/metaworld.md)
    backend: str = "mujoco"

    def __post_init__(self) -> None:
        _require_choice("robot.name", self.name, TRAINABLE_ROBOTS)
        if self.cone is not None:
            _require_choice("robot.cone", self.cone, tuple(CONES))
        check_backend("robot.backend", self.backend, self.name)
        _require_range("robot.reset_noise_scale", self.reset_noise_scale, low=0)


@dataclass
class CurriculumConfig:
    """The behaviours of one cycle, in order; single-behaviour controls repeat one behaviour."""

    name: str = "walk_wiggle_bob"
    behaviors: list[str] = field(default_factory=lambda: ["walk", "wiggle", "bob"])

    def __post_init__(self) -> None:
        if not self.behaviors:
            raise ValueError(f"curriculum {self.name!r} has no behaviors")

    @property
    def is_control(self) -> bool:
        return len(set(self.behaviors)) == 1


@dataclass
class SACConfig:
    """Soft Actor-Critic hyperparameters (paper Table S8, quadruped column)."""

    gamma: float = 0.99
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-3
    alpha_init: float = 0.2
    # null = -action_dim (the paper's -8 for the quadruped)
    target_entropy: float | None = None
    # Polyak factor of the target Q-nets per update
    target_tau: float = 0.003
    # gradient-norm clip for actor and critic (0 = off; the authors' rl_games ignored its 1.0)
    grad_clip: float = 1.0
    # what a phase inherits from the previous one: `actor` (the paper) or `actor_critic` (the authors' code)
    carry: str = "actor"
    # run the SAC loss and its backward through torch.compile (once per process: ~25 s with inductor, ~10 s with
    # aot_eager; inductor's cache makes later processes' inductor compile ~10 s)
    compile: bool = False
    # `inductor` generates fused C++ kernels (with selfexp's mask-free ReLU backwards: at or below plain
    # PyTorch's time per update on CPU, benchmarks/train_throughput.py) and needs a C++ compiler; `aot_eager`
    # traces away TorchRL's Python overhead and keeps PyTorch's own kernels; `auto`: inductor if g++/$CXX exists
    compile_backend: str = "auto"
    # the two Q-nets through torch.vmap (batched matmuls) or one after the other (eager on CPU ~10 % faster:
    # no expanded input copies, bias fused into the matmul); null = vmap exactly when compiled
    vmap_qnets: bool | None = None

    def __post_init__(self) -> None:
        _require_choice("sac.carry", self.carry, CARRY_MODES)
        _require_range("sac.gamma", self.gamma, low=0, high=1, open_low=True)
        for name in ("actor_lr", "critic_lr", "alpha_lr", "alpha_init"):
            _require_range(f"sac.{name}", getattr(self, name), low=0, open_low=True)
        _require_range("sac.target_entropy", self.target_entropy)
        _require_range("sac.target_tau", self.target_tau, low=0, high=1, open_low=True)
        _require_range("sac.grad_clip", self.grad_clip, low=0)
        if self.compile and self.vmap_qnets is False:
            raise ValueError(
                "sac.vmap_qnets=false with sac.compile=true: TorchRL's one-after-the-other Q-net path changes "
                "global pytree state, so torch.compile would retrace every update; use sac.vmap_qnets=null"
            )
        _require_choice("sac.compile_backend", self.compile_backend, COMPILE_BACKENDS)

    @property
    def qnets_through_vmap(self) -> bool:
        """Whether SACLoss evaluates the two Q-nets through torch.vmap (`vmap_qnets`; null: when compiled)."""
        return self.compile if self.vmap_qnets is None else self.vmap_qnets


@dataclass
class PlateauConfig:
    """The phase-stop rule of the paper's S9 (steps are aggregated over all worlds)."""

    # warm-up guard: no plateau check before this many env steps in the phase
    min_steps: int = 250_000_000
    # hard cap on env steps per phase
    max_steps: int = 1_500_000_000
    # episodes per window; two consecutive windows are compared
    window_episodes: int = 50_000
    # minimum mean return of the recent window for a plateau
    min_return: float = 500.0
    # maximum relative change of the window means
    rel_change: float = 0.05
    # |change of means| must stay within this many standard deviations of both windows' returns
    std_coeff: float = 1.0
    # a phase passes when its final window mean reaches this (the authors' code used 1000 for all)
    pass_return: float = 1000.0
    # per-behaviour overrides of min_return and pass_return (the paper's behaviour-specific thresholds)
    min_return_by_behavior: dict[str, float] = field(default_factory=dict)
    pass_return_by_behavior: dict[str, float] = field(default_factory=dict)
    # retries of a failed phase (new seed, same incoming weights)
    max_retries: int = 2
    # after the last failed retry: `revert` to the incoming weights (the paper) or `accept` the last attempt
    on_fail: str = "revert"
    # what a phase is judged on: `return` (pass_return) or `success`: the share of the last window_episodes
    # episodes with a success (robot=sawyer: Meta-World's info["success"] at any step) must reach pass_success
    pass_metric: str = "return"
    pass_success: float = 0.5

    def __post_init__(self) -> None:
        _require_choice("plateau.on_fail", self.on_fail, ON_FAIL)
        _require_choice("plateau.pass_metric", self.pass_metric, PASS_METRICS)
        if not 0.0 <= self.pass_success <= 1.0:
            raise ValueError(f"plateau.pass_success={self.pass_success}: must lie in [0, 1]")
        if self.window_episodes < 1:
            raise ValueError(f"plateau.window_episodes={self.window_episodes}: must be >= 1")
        if not 0 <= self.min_steps <= self.max_steps:
            raise ValueError(
                f"plateau.min_steps={self.min_steps} must lie in [0, max_steps={self.max_steps}]"
            )
        if self.max_retries < 0:
            raise ValueError(f"plateau.max_retries={self.max_retries}: must be >= 0")
        if self.max_steps < 1:
            raise ValueError(f"plateau.max_steps={self.max_steps}: must be >= 1")
        _require_range("plateau.rel_change", self.rel_change, low=0)
        _require_range("plateau.std_coeff", self.std_coeff, low=0)
        _require_not_nan("plateau.min_return", self.min_return)
        _require_not_nan("plateau.pass_return", self.pass_return)
        for group in ("min_return_by_behavior", "pass_return_by_behavior"):
            for behavior, value in getattr(self, group).items():
                _require_not_nan(f"plateau.{group}.{behavior}", value)

    def min_return_for(self, behavior: str) -> float:
        return float(self.min_return_by_behavior.get(behavior, self.min_return))

    def pass_return_for(self, behavior: str) -> float:
        return float(self.pass_return_by_behavior.get(behavior, self.pass_return))


@dataclass
class ProfileConfig:
    """Budgets: how big and how long a run is (demo on a laptop CPU; paper on a GPU machine)."""

    name: str = "demo"
    # curriculum cycles (each runs every behaviour of the curriculum once)
    cycles: int = 2
    # parallel worlds in the batched env
    num_envs: int = 32
    # control steps per episode
    max_episode_steps: int = 1000
    # vector steps collected between update rounds
    steps_per_batch: int = 4
    # SAC updates per vector step (the paper's "updates / env step")
    updates_per_step: float = 1.0
    batch_size: int = 256
    # replay capacity (transitions) of the fresh per-phase buffer
    buffer_size: int = 1_000_000
    # env steps of uniform random actions at the start of every phase
    warmup_steps: int = 10_000
    # length of the deterministic reference episode saved with each checkpoint (0 = episode length)
    reference_steps: int = 0
    # threads for the learner, and the most the physics may use (0 = torch's default: OMP_NUM_THREADS if set,
    # else every core)
    threads: int = 0
    # log training metrics every this many env steps
    log_every: int = 5_000
    # fuse the environment's observation/reward maths with inductor (EnvConfig.compile)
    compile_env: bool = False
    # env steps of one transfer (+experiment=freeze|lesion; fixed, no plateau switching). The demo's 24,576 =
    # 6,144 warm-up + 3 rounds of 32 worlds x 250-step episodes, so both families with 2 seeds fit the 25 min a
    # demo allows (docs/results.md, docs/interventions.md); the paper profile's 5e8 ends the authors' 1e8-5e8 window
    transfer_steps: int = 24_576
    # keep every CPU busy while a phase's env is open (EnvConfig.keep_cores_awake: for machines whose idle CPUs
    # halt and wake up slow; it sped the env, not the demo's update-bound loop, on the 2-vCPU VM of docs/benchmarks.md)
    keep_cores_awake: bool = False

    def __post_init__(self) -> None:
        for name in (
            "cycles",
            "num_envs",
            "max_episode_steps",
            "steps_per_batch",
            "batch_size",
            "buffer_size",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"profile.{name}={getattr(self, name)}: must be >= 1")
        if self.log_every < 1:
            raise ValueError(f"profile.log_every={self.log_every}: must be >= 1")
        if self.transfer_steps < 1:
            raise ValueError(f"profile.transfer_steps={self.transfer_steps}: must be >= 1")
        for name in ("warmup_steps", "reference_steps", "threads"):
            if getattr(self, name) < 0:
                raise ValueError(f"profile.{name}={getattr(self, name)}: must be >= 0")
        _require_range("profile.updates_per_step", self.updates_per_step, low=0)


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
        _require_choice("intervention.name", self.name, INTERVENTIONS)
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
            _require_choice("transfer.family", self.family, TRANSFER_FAMILIES)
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
        _require_choice("monitor.subnetwork_side", self.subnetwork_side, SUBNETWORK_SIDES)
        check_layers("monitor.layers", self.layers)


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
        _require_choice("seeding", self.seeding, SEEDING)
        check_device("device", self.device)
        # BehaviorConfig checks its terms; its numbers are checked here, with the key the user typed
        for key, b in self.behaviors.items():
            _require_range(f"behaviors.{key}.streak_eps", b.streak_eps, low=0)
            _require_range(f"behaviors.{key}.streak_cap_s", b.streak_cap_s, low=0, open_low=True)
            _require_not_nan(f"behaviors.{key}.fall_reward", b.fall_reward)
            for term, w in b.weights.items():
                # NaN is a typo; inf is left to the NaN-loss guard (the attempt fails and is retried)
                _require_not_nan(f"behaviors.{key}.weights.{term}", w)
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


def _schema_of(tp: object) -> tuple[str, type] | None:
    """('one', C) for a dataclass-typed field (optional or not), ('each', C) for dict/list of dataclass C."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if dataclasses.is_dataclass(tp):
        return "one", tp  # type: ignore[return-value]
    origin = typing.get_origin(tp)
    if origin in (dict, list) and args and dataclasses.is_dataclass(args[-1]):
        return "each", args[-1]
    if len(args) == 1 and dataclasses.is_dataclass(args[0]):
        return "one", args[0]
    return None


def refuse_unknown_keys(cfg: object, schema_cls: type, prefix: str = "") -> None:
    """Raise a one-line ValueError for any key of the composed config that `schema_cls` does not define.

    Hydra's `+group.key=value` adds keys even to structured configs, and `OmegaConf.to_object` then sets them as
    plain attributes on the dataclass, so a misspelt key (`+profile.cycle=1`) would be accepted silently."""
    from omegaconf import DictConfig, ListConfig

    if not isinstance(cfg, DictConfig):
        return
    hints = typing.get_type_hints(schema_cls)
    names = [f.name for f in dataclasses.fields(schema_cls)]
    for key in cfg.keys():
        path = f"{prefix}{key}"
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"did you mean {prefix}{close[0]}?" if close else f"keys: {', '.join(names)}"
            where = prefix.rstrip(".") or "the config"
            raise ValueError(f"{path}: {where} has no key {key!r} ({hint})")
        schema = _schema_of(hints[str(key)])
        if schema is None:
            continue
        value = cfg._get_node(key)
        if schema[0] == "one":
            refuse_unknown_keys(value, schema[1], f"{path}.")
        elif isinstance(value, DictConfig):
            for k in value.keys():
                refuse_unknown_keys(value._get_node(k), schema[1], f"{path}.{k}.")
        elif isinstance(value, ListConfig):
            for i, item in enumerate(value):
                refuse_unknown_keys(item, schema[1], f"{path}[{i}].")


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
