"""Dashboard logging through TorchRL's logger classes (W&B by default, offline without credentials)."""

from __future__ import annotations

import netrc
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BACKENDS = ("wandb", "csv", "none")
# W&B's writer (its service process) drops every record without a word once the disk is full, so each call that
# hands W&B data first needs this much free where its files go, else the app ends in its one line (io.DiskFull)
WANDB_MIN_FREE = 2**20


@dataclass
class LoggerConfig:
    """Where metrics go: `wandb` (default), `csv` or `none`."""

    backend: str = "wandb"
    # W&B project the runs go to
    project: str = "selfexp"
    # W&B entity (team or user); empty = the account's default
    entity: str = ""
    # online | offline | auto (online only when credentials are set up)
    mode: str = "auto"
    # extra tags added to every run
    tags: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"logger.backend={self.backend!r} is not one of {', '.join(BACKENDS)}")
        if self.mode not in ("auto", "online", "offline"):
            raise ValueError(f"logger.mode={self.mode!r} is not one of auto, online, offline")


def register_config() -> None:
    """Register LoggerConfig as `logger/logger_schema` in Hydra's ConfigStore, once for every app."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    if "logger_schema.yaml" not in cs.repo.get("logger", {}):
        cs.store(group="logger", name="logger_schema", node=LoggerConfig)


def wandb_credentials_present() -> bool:
    """True when an API key is in the environment or in ~/.netrc for the W&B host."""
    if os.environ.get("WANDB_API_KEY"):
        return True
    if os.environ.get("WANDB_MODE", "").lower() in ("offline", "dryrun", "disabled"):
        return False
    try:
        auth = netrc.netrc().authenticators("api.wandb.ai")
    except (FileNotFoundError, netrc.NetrcParseError, OSError):
        return False
    return auth is not None


def make_logger(
    cfg: LoggerConfig,
    *,
    exp_name: str,
    log_dir: str | os.PathLike,
    group: str | None = None,
    tags: Iterable[str] = (),
    config: Mapping[str, Any] | None = None,
    job_type: str = "train",
):
    """A TorchRL logger for one job from TorchRL's `get_logger` (None for backend `none`): CSV files under
    `log_dir/csv/<exp_name>`, W&B's under `log_dir/wandb`.

    `exp_name` stays the caller's (robot, curriculum, seed, ...): TorchRL's `generate_exp_name` would append a
    random id and the time, and that name is how a user finds a job's runs on the dashboard again."""
    if cfg.backend == "none":
        return None
    import wandb
    from torchrl.record.loggers import get_logger

    log_dir = Path(log_dir)
    if cfg.backend == "csv":
        with _writing(log_dir / "csv", wandb=False):
            logger = get_logger("csv", str(log_dir / "csv"), exp_name)
            if config is not None:
                logger.log_hparams(dict(config))
        return logger
    wandb_kwargs: dict[str, Any] = {
        "offline": cfg.mode == "offline" or (cfg.mode == "auto" and not wandb_credentials_present()),
        "project": cfg.project,
        "log_env_packages": False,
        "group": group,
        "tags": sorted(set(list(tags) + list(cfg.tags))),
        "job_type": job_type,
        "config": dict(config) if config is not None else None,
        "reinit": "create_new",
        # W&B prints nothing on the terminal (its header, and ~30 lines of history and summary after the
        # closing table); what it records is unchanged, and the app says where it is (describe)
        "settings": wandb.Settings(silent=True),
    }
    if cfg.entity:
        wandb_kwargs["entity"] = cfg.entity
    with _writing(log_dir, wandb=True):
        return get_logger("wandb", str(log_dir), exp_name, wandb_kwargs=wandb_kwargs)


@contextmanager
def _writing(log_dir: str | os.PathLike, *, wandb: bool, need: int = 0) -> Iterator[None]:
    """A full disk where the dashboard's files go is io.DiskFull: checked before handing W&B anything (it would
    lose the records silently), caught from the CSV logger's own writes."""
    from selfexp.io import disk_full_as_one_line, require_space

    where = Path(log_dir) / "wandb" if wandb else Path(log_dir)
    what = "writing the dashboard's files"
    if wandb:
        require_space(where, need + WANDB_MIN_FREE, what)
    with disk_full_as_one_line(where, need or None, what):
        yield


def _logger_writing(logger, need: int = 0):
    """_writing for an open TorchRL logger (its log_dir: the run or analysis folder for W&B, csv/<name> for CSV)."""
    is_wandb = _is_wandb_run(getattr(logger, "experiment", None))
    log_dir = getattr(logger, "log_dir", None)
    return _writing(log_dir, wandb=is_wandb, need=need) if log_dir else nullcontext()


def describe(logger) -> str | None:
    """One line saying where the dashboard's records go (W&B's own messages are silenced), None without W&B."""
    exp = getattr(logger, "experiment", None)
    if not _is_wandb_run(exp):
        return None
    if exp.offline:
        sync_dir = exp.settings.sync_dir
        return f"dashboard: W&B offline, in {sync_dir} (upload it later with: wandb sync {sync_dir})"
    return f"dashboard: W&B run {exp.url}"


def log_metrics(logger, metrics: Mapping[str, float], step: int) -> None:
    """Log a dict of scalars at `step` (no-op without a logger)."""
    if logger is None:
        return
    with _logger_writing(logger):
        for k, v in metrics.items():
            logger.log_scalar(k, float(v), step=step)


def log_summary(logger, metrics: Mapping[str, float]) -> None:
    """Final values of a job: W&B's run summary (no step, so nothing is dropped); the CSV logger logs them at step 0."""
    if logger is None:
        return
    exp = getattr(logger, "experiment", None)
    if _is_wandb_run(exp):
        with _logger_writing(logger):
            exp.summary.update({k: float(v) for k, v in metrics.items()})
    else:
        log_metrics(logger, metrics, step=0)


def log_images(logger, images: Mapping[str, str | os.PathLike], step: int | None = None) -> None:
    """Log image files (PNG) to W&B at its current step; the CSV logger has no images, so it records their paths.

    W&B drops a row whose explicit step is below one already logged ("Tried to log to step ..."), and every
    scalar logged through TorchRL advances W&B's own step, so images never pass a step of their own to W&B.
    """
    if logger is None:
        return
    exp = getattr(logger, "experiment", None)
    need = sum(Path(v).stat().st_size for v in images.values() if Path(v).is_file())
    with _logger_writing(logger, need):
        if _is_wandb_run(exp):
            import wandb

            exp.log({k: wandb.Image(str(v)) for k, v in images.items()})
        elif hasattr(logger, "log_str"):
            for k, v in images.items():
                logger.log_str(k, str(v), step=step or 0)


def log_table(logger, name: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Log a table to W&B (no-op for the CSV logger, whose tables are the files the app writes)."""
    if logger is None:
        return
    exp = getattr(logger, "experiment", None)
    if _is_wandb_run(exp):
        import wandb

        with _logger_writing(logger):
            exp.log({name: wandb.Table(columns=list(columns), data=[list(r) for r in rows])})


def finish(logger) -> None:
    """Close the job's run so the next job of a multirun starts its own (W&B `run.finish()`)."""
    if logger is None:
        return
    exp = getattr(logger, "experiment", None)
    if _is_wandb_run(exp):
        exp.finish()
    elif hasattr(logger, "flush"):
        logger.flush()


def _is_wandb_run(exp) -> bool:
    return exp is not None and type(exp).__module__.startswith("wandb")
