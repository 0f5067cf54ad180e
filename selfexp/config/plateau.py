"""The plateau group (plateau=...): when a phase stops, and whether it passed (the paper's S9)."""

from __future__ import annotations

from dataclasses import dataclass, field

from selfexp.config.checks import require_choice, require_not_nan, require_range

ON_FAIL = ("revert", "accept")
PASS_METRICS = ("return", "success")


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
        require_choice("plateau.on_fail", self.on_fail, ON_FAIL)
        require_choice("plateau.pass_metric", self.pass_metric, PASS_METRICS)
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
        require_range("plateau.rel_change", self.rel_change, low=0)
        require_range("plateau.std_coeff", self.std_coeff, low=0)
        require_not_nan("plateau.min_return", self.min_return)
        require_not_nan("plateau.pass_return", self.pass_return)
        for group in ("min_return_by_behavior", "pass_return_by_behavior"):
            for behavior, value in getattr(self, group).items():
                require_not_nan(f"plateau.{group}.{behavior}", value)

    def min_return_for(self, behavior: str) -> float:
        return float(self.min_return_by_behavior.get(behavior, self.min_return))

    def pass_return_for(self, behavior: str) -> float:
        return float(self.pass_return_by_behavior.get(behavior, self.pass_return))
