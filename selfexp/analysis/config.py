"""Typed configuration of the analysis app, registered in Hydra's ConfigStore.

`conf/analysis.yaml` starts with `defaults: [analysis_schema, ...]` and every `conf/variant/*.yaml` with
`defaults: [variant_schema, _self_]`, so a misspelt key fails at start-up with Hydra's own error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore

from selfexp import dashboard
from selfexp.dashboard import LoggerConfig
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.settings import (
    SELECTION_DEFAULTS,
    STATE_POOLS,
    SUBNETWORK_SIDES,
    SelectionSettings,
    check_tau,
)

CHECKPOINT_MATCHINGS = ("one_sided", "two_neighbour")


@dataclass
class VariantConfig:
    """The choices on which the paper and the authors' notebooks differ (docs/authors_code.md)."""

    # name shown in reports and dashboard tags
    name: str = "paper"
    # which checkpoint of a transition defines self/task for Δ: `target` (paper §S6) or `source` (notebooks)
    subnetwork_side: str = "target"
    # per-checkpoint persistence: `one_sided` (matched with its predecessor) or `two_neighbour` (t-1 and t+1)
    checkpoint_matching: str = "one_sided"


@dataclass
class TransferConfig:
    """Transfer runs (freeze / lesion interventions): the window, the tie rule and the paired tests."""

    # evaluation window as fractions of each transfer's budget (the authors' 1e8-5e8 of a 5e8 budget: [0.2, 1.0])
    window: list[float] = field(default_factory=lambda: [0.2, 1.0])
    # ends within this many return units of each other are a tie, left out of the horizontal advantage (authors: 1.0)
    tie: float = 1.0
    # steps-to-level metric: the level is this fraction of the way from the random-action return to the reference
    fraction: float = 0.8
    # bootstrap resamples of the mean paired difference (the authors' 20,000), seeded with the job's `seed`
    resamples: int = 20_000
    # one-sided significance level of the verdicts; also the CI's confidence (1 - 2 alpha, two-sided)
    alpha: float = 0.05


@dataclass
class RolloutConfig:
    """Reference states of imported checkpoints from a Gymnasium env, rolled out with each one's deterministic policy."""

    # Gymnasium env id (e.g. Pendulum-v1); null = the states come from `states`
    env: str | None = None
    # steps recorded per seed and checkpoint (the env is reset with the seed, and again at each episode end)
    steps: int = 1000
    # one rollout per seed; every checkpoint's rollouts are pooled over all runs, as the run directories' episodes
    seeds: list[int] = field(default_factory=lambda: [0])


@dataclass
class AnalysisConfig:
    """Everything one analysis job needs; `runs` empty means the newest sweep or run under `runs_root`."""

    # folder the training app writes runs under (relative to the working directory)
    runs_root: str = "runs"
    # run directories or sweep folders to analyse together; empty = the newest sweep or run under runs_root
    runs: list[str] = field(default_factory=list)
    # a study preset (conf/experiment/<name>.yaml, `+experiment=NAME` on the command line): analyse every run under
    # <runs_root>/studies/<name>/ at the study's tau and min_source_cycle, unless the command line sets them
    study: str | None = None
    # other people's checkpoints (docs/analysis.md "Your own checkpoints"): the files of one run in training order
    # (SB3 .zip, PyTorch state dict, TorchRL module state dict, safetensors), or folders with an index.yaml, one run each
    checkpoints: list[str] = field(default_factory=list)
    # the behaviour (task) each file of `checkpoints` was trained on, in the same order
    behaviors: list[str] = field(default_factory=list)
    # reference states of imported checkpoints: a .npy (or .npz) array of T x obs_dim observations, the whole pool
    states: str | None = None
    # hidden activation of imported networks whose file does not say it (relu, tanh, elu, leaky_relu)
    activation: str | None = None
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    # co-activation threshold: units i, j are linked when |R_ij| >= tau
    tau: float = SELECTION_DEFAULTS.tau
    # extra tau values analysed in the same job for the sensitivity figures S1/S2 (tau itself is always included)
    tau_sweep: list[float] = field(default_factory=list)
    # hidden layer indices to analyse; null = every hidden layer of the network
    layers: list[int] | None = None
    # number of shared reference states T sampled from the pooled reference episodes
    num_states: int = SELECTION_DEFAULTS.num_states
    # which runs' reference episodes form the pool the T states are drawn from (STATE_POOLS): `all` analysed runs,
    # each run its `own`, the `continual` runs only (the notebooks' choice), or the `named` runs of state_pool_runs
    state_pool: str = "all"
    # with state_pool=named: run directories or sweep folders whose reference episodes form the pool
    state_pool_runs: list[str] = field(default_factory=list)
    # also compute the run-level verdicts under every pool choice, both variants and robustness_taus (a study's
    # analysis turns it on); the report and stats.json gain the table
    robustness: bool = False
    # the tau values of the robustness table
    robustness_taus: list[float] = field(default_factory=lambda: [0.5, 0.6, 0.7, 0.8, 0.9])
    # seed of the state sampling and of the bootstrap
    seed: int = 0
    # a unit is dead when the std of its post-activation output over the T states is <= min_std
    min_std: float = SELECTION_DEFAULTS.min_std
    # a transition enters the statistics when its source cycle (as numbered in the manifest, from 0) is >= this;
    # null = 30 % of the runs' cycles, rounded down (the paper's 15 of 50; 0 for the 2-cycle demo)
    min_source_cycle: int | None = None
    # continual runs: count only neighbouring checkpoints whose behaviours differ (control runs use every pair)
    require_behavior_change: bool = True
    # benchmark of the second one-sided z-test, in percentage points (paper §S6 test B)
    benchmark: float = 15.0
    # confidence of the one-sided lower bound and of the bootstrap interval
    confidence: float = 0.99
    # confidence of the continual - control interval over runs; the verdict calls p < 1 - this a separation
    comparison_level: float = 0.95
    # bootstrap resamples of the mean Δ (0 switches the bootstrap off)
    bootstrap_resamples: int = 10_000
    # torch device for activations and the T-long matrix products (`cpu`, `cuda`)
    device: str = "cpu"
    # rows of each table shown inline in report.html (the CSV files always hold every row)
    report_max_rows: int = 300
    # show a progress bar over checkpoints
    progress: bool = True
    variant: VariantConfig = field(default_factory=VariantConfig)
    # used when runs= holds transfer runs (manifest "transfer" block): paired statistics instead of subnetworks
    transfer: TransferConfig = field(default_factory=TransferConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)

    @property
    def taus(self) -> list[float]:
        """Every tau this job analyses, sorted, the main tau included."""
        return sorted({round(float(t), 6) for t in [self.tau, *self.tau_sweep]})

    @property
    def selection(self) -> SelectionSettings:
        """The selection settings of the flat keys users type (tau, num_states, seed, min_std, layers)."""
        layers = None if self.layers is None else tuple(self.layers)
        return SelectionSettings(self.tau, self.num_states, self.seed, self.min_std, layers)


def validate(cfg: AnalysisConfig) -> None:
    """Check the settings before any work starts; raise AnalysisError naming the bad key."""
    cfg.selection.check()
    for t in cfg.tau_sweep:
        check_tau("tau", t)
    if cfg.seed < 0:
        raise AnalysisError(f"seed={cfg.seed} must be >= 0")
    if cfg.min_source_cycle is not None and cfg.min_source_cycle < 0:
        raise AnalysisError(
            f"min_source_cycle={cfg.min_source_cycle} must be >= 0 (or null for 30 % of the cycles)"
        )
    if not math.isfinite(cfg.benchmark):
        raise AnalysisError(f"benchmark={cfg.benchmark} must be a finite number of percentage points")
    if cfg.report_max_rows < 0:
        raise AnalysisError(f"report_max_rows={cfg.report_max_rows} must be >= 0")
    if cfg.state_pool not in STATE_POOLS:
        raise AnalysisError(f"state_pool={cfg.state_pool!r} is not one of {', '.join(STATE_POOLS)}")
    if (cfg.state_pool == "named") != bool(cfg.state_pool_runs):
        raise AnalysisError(
            f"state_pool={cfg.state_pool} with state_pool_runs={list(cfg.state_pool_runs)}: name runs with "
            "state_pool=named only, and name at least one"
        )
    for t in cfg.robustness_taus:
        check_tau("robustness_taus", t)
    for key in ("confidence", "comparison_level"):
        if not 0.5 < getattr(cfg, key) < 1.0:
            raise AnalysisError(f"{key}={getattr(cfg, key)} must lie in (0.5, 1)")
    if cfg.bootstrap_resamples < 0:
        raise AnalysisError(f"bootstrap_resamples={cfg.bootstrap_resamples} must be >= 0")
    tr = cfg.transfer
    if len(tr.window) != 2 or not 0.0 <= tr.window[0] < tr.window[1] <= 1.0:
        raise AnalysisError(
            f"transfer.window={list(tr.window)} must be [start, end] fractions of the budget with 0 <= start < end <= 1"
        )
    if not (math.isfinite(tr.tie) and tr.tie >= 0):
        raise AnalysisError(f"transfer.tie={tr.tie} must be a finite number of return units >= 0")
    if not 0.0 < tr.fraction <= 1.0:
        raise AnalysisError(f"transfer.fraction={tr.fraction} must lie in (0, 1]")
    if tr.resamples < 0:
        raise AnalysisError(f"transfer.resamples={tr.resamples} must be >= 0")
    if not 0.0 < tr.alpha < 0.5:
        raise AnalysisError(f"transfer.alpha={tr.alpha} must lie in (0, 0.5)")
    if cfg.variant.subnetwork_side not in SUBNETWORK_SIDES:
        raise AnalysisError(
            f"variant.subnetwork_side={cfg.variant.subnetwork_side!r} is not one of {', '.join(SUBNETWORK_SIDES)}"
        )
    if cfg.variant.checkpoint_matching not in CHECKPOINT_MATCHINGS:
        raise AnalysisError(
            f"variant.checkpoint_matching={cfg.variant.checkpoint_matching!r} is not one of "
            f"{', '.join(CHECKPOINT_MATCHINGS)}"
        )


def register_configs() -> None:
    """Register the analysis schemas and the shared logger schema."""
    cs = ConfigStore.instance()
    cs.store(name="analysis_schema", node=AnalysisConfig)
    cs.store(group="variant", name="variant_schema", node=VariantConfig)
    dashboard.register_config()


register_configs()
