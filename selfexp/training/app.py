"""Glue between the Hydra app (launch/train.py) and the library: config conversion and run placement."""

from __future__ import annotations

import errno
import logging
import multiprocessing
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from selfexp.config import TrainConfig, refuse_unknown_keys

log = logging.getLogger("selfexp.train")


def to_train_config(cfg: DictConfig) -> TrainConfig:
    """Convert the composed config to dataclasses, turning a bad value or an unknown key into a one-line error."""
    try:
        refuse_unknown_keys(cfg, TrainConfig)
        out = OmegaConf.to_object(cfg)
    except Exception as exc:  # omegaconf wraps the dataclass' ValueError in its own error type
        msg = str(exc).strip().splitlines()[0]
        raise SystemExit(f"selfexp: invalid config: {msg}") from None
    assert isinstance(out, TrainConfig)
    return out


def train(cfg: DictConfig) -> dict:
    """Run the training job in Hydra's output directory (the run directory)."""
    run_dir, group = _placement()
    try:
        # a bad config is refused before PyTorch and the training code load, so the error comes in a second or two
        tc = to_train_config(cfg)
    except SystemExit:
        discard(run_dir)
        raise
    from selfexp import interrupt
    from selfexp.io import is_disk_full
    from selfexp.memory import SizeTooBig
    from selfexp.rundir import RunDirError
    from selfexp.training.compile import CompilerMissing
    from selfexp.training.experiment import experiment_for
    from selfexp.training.intervention_hooks import InterventionError
    from selfexp.training.resume import RunConfigMismatch
    from selfexp.training.transfer_plan import TransferSourceError

    logging.getLogger("torchrl").setLevel(logging.WARNING)
    try:
        # the first Ctrl-C stops at the end of the current collector batch, the second at once; once stopped,
        # the app only exits, and ignores further Ctrl-C
        with interrupt.stop_at_safe_points(then_exit=True):
            return experiment_for(tc, run_dir, group=group, echo=log.info).run()
    except SystemExit:
        discard(run_dir)
        raise
    except (
        RunDirError,
        RunConfigMismatch,
        CompilerMissing,
        TransferSourceError,
        InterventionError,
        SizeTooBig,
    ) as exc:
        # problems the user can fix (a run directory of another run, no C++ compiler): one line, no traceback
        discard(run_dir)
        raise SystemExit(f"selfexp: {exc}") from None
    except OSError as exc:
        if is_disk_full(exc):
            raise _disk_full_exit(exc, run_dir) from None
        if exc.errno not in _USER_FIXABLE_ERRNOS:
            raise
        # a read-only or full file system: the file and the reason; the manifest is only ever replaced whole
        where = f"{exc.filename}: " if exc.filename else ""
        raise SystemExit(
            f"selfexp: {where}{exc.strerror}; fix it and rerun the same command to resume"
        ) from None
    except BaseException as exc:
        if is_disk_full(exc):  # a library's own error type for a full disk
            raise _disk_full_exit(exc, run_dir) from None
        # a KeyboardInterrupt, or what a library made of one (see selfexp.interrupt)
        if not interrupt.was_interrupted(exc):
            raise
        log.warning(
            f"selfexp: interrupted; completed phases are saved, rerun the same command to resume ({run_dir})"
        )
        if interrupt.orphaned():
            interrupt.exit_orphan(130)
        raise SystemExit(130) from None


def _placement() -> tuple[Path, str | None]:
    """(the run directory, the dashboard group of a sweep's jobs); a launcher's worker watches its parent."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from selfexp import interrupt

    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN:
        return Path(hc.runtime.output_dir), None
    if multiprocessing.parent_process() is not None:
        # a launcher's worker process (hydra/launcher=local_cores: joblib's loky): the job ends with its
        # launcher and never trains on as an orphan
        interrupt.watch_parent()
        # loky makes "loky" its worker's default start method, and a process this job spawns (the monitor's
        # worker, Meta-World's env workers) takes the default over in its own start-up, finds no such method
        # there and dies at once ("terminated abruptly"): the job's own processes start with spawn
        method = multiprocessing.get_start_method(allow_none=True)
        if method is not None and method not in multiprocessing.get_all_start_methods():
            multiprocessing.set_start_method("spawn", force=True)
    return Path(hc.runtime.output_dir), Path(hc.sweep.dir).name


_USER_FIXABLE_ERRNOS = (errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT)


def _disk_full_exit(exc: BaseException, run_dir: Path) -> SystemExit:
    """The one line for a full disk at any of the run's writers (selfexp.io.DiskFull names the file)."""
    from selfexp.io import DiskFull

    if not isinstance(exc, DiskFull):
        exc = DiskFull(getattr(exc, "filename", None) or run_dir)
    # the manifest and every checkpoint are only ever replaced whole, so the run resumes from its last phase
    return SystemExit(
        f"selfexp: {exc}; the manifest is intact: free some space and rerun the same command to resume"
    )


def discard(run_dir: Path) -> None:
    """Remove what Hydra made for a command that was refused before it wrote anything (selfexp.leftovers)."""
    from hydra.core.hydra_config import HydraConfig

    from selfexp import leftovers

    hc = HydraConfig.get()
    leftovers.discard(run_dir, f"{hc.job.name}.log", first_job=int(hc.job.get("num", 0) or 0) == 0)
