"""The analysis app's library: the self subnetwork, persistence, statistics, figures and report."""

from selfexp.analysis.app import AnalysisResult, run_analysis
from selfexp.analysis.config import AnalysisConfig, VariantConfig
from selfexp.subnet.errors import AnalysisError

__all__ = ["AnalysisConfig", "AnalysisError", "AnalysisResult", "VariantConfig", "run_analysis"]
