"""Hydra callback of the analysis app: after a `-m tau=...` multirun, gather the jobs into S1/S2."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from selfexp.analysis.sweep import write_tau_sweep


class TauSweepCallback(Callback):
    """On multirun end, write the tau-sensitivity figures and report into the sweep folder."""

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        """Hydra hook: summarise every finished job of the sweep (needs two or more tau values)."""
        write_tau_sweep(Path(str(config.hydra.sweep.dir)))
