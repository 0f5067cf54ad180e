"""A refused command leaves nothing behind. Hydra makes the job's folder (with `-m`, the sweep folder and its
multirun.yaml) before the app has checked a value; `NewFolders`, a Hydra callback of the training and replay
apps, notes which of those folders did not exist yet, and `discard` removes what the command made of them again.
Nothing that existed before the command is removed; a multirun.yaml the command rewrote is put back."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

MULTIRUN_FILE = "multirun.yaml"
# what Hydra itself writes into a job's folder (hydra.output_subdir), beside the job's log file
HYDRA_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


@dataclass
class _Noted:
    # folders of the run or sweep path that did not exist when the command started, deepest first
    new: list[Path] = field(default_factory=list)
    sweep: Path | None = None
    # the sweep's multirun.yaml as it was before this command (None: there was none)
    multirun_before: bytes | None = None


_noted = _Noted()


def _missing_chain(folder: str | os.PathLike) -> list[Path]:
    p = Path(folder).absolute()
    out = []
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


class NewFolders(Callback):
    """Before Hydra makes the job's (or the sweep's) folder: note what of its path does not exist yet."""

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: a single job's folder."""
        _noted.new = _missing_chain(str(config.hydra.run.dir))

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: the sweep folder, and the multirun.yaml Hydra is about to (re)write there."""
        sweep = Path(str(config.hydra.sweep.dir)).absolute()
        _noted.new = _missing_chain(sweep)
        _noted.sweep = sweep
        old = sweep / MULTIRUN_FILE
        _noted.multirun_before = old.read_bytes() if old.is_file() else None


def _rmdir(p: Path) -> bool:
    try:
        p.rmdir()  # only ever removes an empty folder
        return True
    except OSError:
        return False


def discard(job_dir: str | os.PathLike, log_file: str, *, first_job: bool = True) -> None:
    """A refused job: remove its folder when this command made it (with Hydra's files and `log_file` in it), or
    when it is empty; in a sweep whose first job was refused (`first_job`), no job of this command ran, so its
    multirun.yaml goes too (or the one it replaced comes back) and the folders the command made for the sweep."""
    job = Path(job_dir).absolute()
    sweep = _noted.sweep
    made = job in _noted.new or (sweep is not None and sweep in _noted.new and sweep in job.parents)
    if made:
        for name in (*HYDRA_FILES, log_file):
            (job / name).unlink(missing_ok=True)
        _rmdir(job / ".hydra")
    _rmdir(job)
    if sweep is not None and sweep in job.parents:  # the job's own folders below the sweep (`a=1/b=2`)
        for parent in job.parents:
            if parent == sweep or not _rmdir(parent):
                break
    if sweep is not None and first_job:
        yaml = sweep / MULTIRUN_FILE
        try:
            if _noted.multirun_before is not None:
                yaml.write_bytes(_noted.multirun_before)
            else:
                yaml.unlink(missing_ok=True)
        except OSError:
            pass
    for folder in _noted.new:  # deepest first
        if folder.exists() and not _rmdir(folder):
            break
