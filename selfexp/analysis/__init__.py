"""The analysis app's library: the self subnetwork, persistence, statistics, figures and report."""

from typing import Any

from selfexp.analysis.config import AnalysisConfig, VariantConfig
from selfexp.subnet.errors import AnalysisError

__all__ = ["AnalysisConfig", "AnalysisError", "AnalysisResult", "VariantConfig", "run_analysis"]


def __getattr__(name: str) -> Any:
    # the app (PyTorch, SciPy, matplotlib) loads on first use, so the analysis app checks its config without them
    if name in ("AnalysisResult", "run_analysis"):
        from selfexp.analysis import app

        return getattr(app, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
