"""The one error type the analysis app reports to the user as a single line."""

from __future__ import annotations


class AnalysisError(ValueError):
    """An input the analysis cannot use (runs, checkpoints, layers or settings), with the reason."""
