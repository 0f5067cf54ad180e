"""Hydra callbacks of the analysis app: a writable output folder first; after a `-m tau=...` multirun, S1/S2."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback


def _require_writable(folder: str) -> None:
    # Hydra makes the job's folder itself and reports a failure with a traceback; this says it in one line
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SystemExit(
            f"analysis: cannot create the output folder {folder} ({exc.strerror or exc}); "
            "point hydra.run.dir (or runs_root) to a writable folder"
        ) from None


class OutputFolderCallback(Callback):
    """Before any job starts, check that its output folder can be created (one line if not)."""

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: the single job's folder."""
        _require_writable(str(config.hydra.run.dir))

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: the sweep's folder."""
        _require_writable(str(config.hydra.sweep.dir))


class TauSweepCallback(Callback):
    """On multirun end, write the tau-sensitivity figures and report into the sweep folder."""

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: summarise every finished job of the sweep (needs two or more tau values)."""
        # here, not at the top: Hydra loads the callbacks before the job, which refuses a bad config before the
        # figures' libraries load
        from selfexp.analysis.sweep import write_tau_sweep
        from selfexp.io import DiskFull

        try:
            write_tau_sweep(Path(str(config.hydra.sweep.dir)))
        except DiskFull as exc:  # the jobs' own outputs are whole; only the sweep's summary is missing
            raise SystemExit(
                f"analysis: {exc}; the jobs' outputs are kept: free some space and rerun the same command"
            ) from None
