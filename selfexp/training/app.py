"""Glue between the Hydra app (launch/train.py) and the library: config conversion and run placement."""

from __future__ import annotations

import logging

from omegaconf import DictConfig, OmegaConf

from selfexp.config import TrainConfig

log = logging.getLogger("selfexp.train")


def to_train_config(cfg: DictConfig) -> TrainConfig:
    """Convert the composed config to dataclasses, turning a bad value into a one-line error."""
    try:
        out = OmegaConf.to_object(cfg)
    except Exception as exc:  # omegaconf wraps the dataclass' ValueError in its own error type
        msg = str(exc).strip().splitlines()[0]
        raise SystemExit(f"selfexp: invalid config: {msg}") from None
    assert isinstance(out, TrainConfig)
    return out


def train(cfg: DictConfig) -> dict:
    """Run the training job in Hydra's output directory (the run directory)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from selfexp import interrupt
    from selfexp.rundir import RunDirError
    from selfexp.training.compile import CompilerMissing
    from selfexp.training.runner import CurriculumRunner, RunConfigMismatch

    logging.getLogger("torchrl").setLevel(logging.WARNING)
    tc = to_train_config(cfg)
    hc = HydraConfig.get()
    run_dir = hc.runtime.output_dir
    group = None
    if hc.mode == RunMode.MULTIRUN:
        from pathlib import Path

        group = Path(hc.sweep.dir).name
    try:
        # the first Ctrl-C stops at the end of the current collector batch, the second at once; once stopped,
        # the app only exits, and ignores further Ctrl-C
        with interrupt.stop_at_safe_points(then_exit=True):
            return CurriculumRunner(tc, run_dir, group=group, echo=log.info).run()
    except (RunDirError, RunConfigMismatch, CompilerMissing) as exc:
        # problems the user can fix (a run directory of another run, no C++ compiler): one line, no traceback
        raise SystemExit(f"selfexp: {exc}") from None
    except BaseException as exc:
        # a KeyboardInterrupt, or what a library made of one (see selfexp.interrupt)
        if not interrupt.was_interrupted(exc):
            raise
        log.warning(
            f"selfexp: interrupted; completed phases are saved, rerun the same command to resume ({run_dir})"
        )
        raise SystemExit(130) from None
