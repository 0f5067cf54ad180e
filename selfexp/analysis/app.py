"""The analysis app: runs in, one analysis job, its outputs written and logged to the dashboard.

The job is the subnetwork analysis of training runs (selfexp.analysis.subnetwork_job) or, for transfer runs, the
interventions' paired statistics (selfexp.analysis.transfer_job). Either computes every result and renders every
figure in memory (selfexp.analysis.outputs.JobOutputs) before the first output file is written, so a bad input
stops the job with one clear message and never leaves half a set of outputs; one writer and one dashboard path
serve both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from selfexp import interrupt
from selfexp.analysis import importers, subnetwork_job, transfer, transfer_job
from selfexp.analysis.config import AnalysisConfig, VariantConfig, validate
from selfexp.analysis.discovery import discover, resolve_runs
from selfexp.analysis.outputs import REPORT_FILE, JobOutputs, finish_stats, log_outputs, write_outputs
from selfexp.analysis.subnetwork_job import STATS_FILE
from selfexp.subnet.errors import AnalysisError
from selfexp.timing import StageTimer

__all__ = ["REPORT_FILE", "STATS_FILE", "AnalysisResult", "run_analysis"]


@dataclass
class AnalysisResult:
    """What one analysis job produced: its folder, the statistics and the time per stage."""

    output_dir: Path
    stats: dict
    files: list[Path] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)
    # the verdicts (per condition and layer: self size, persistence, Δ; or the interventions'), for the terminal
    summary: str = ""


def analysis_job(
    cfg: AnalysisConfig, timer: StageTimer, variants: list[VariantConfig] | None = None
) -> JobOutputs:
    """Find what to analyse and run the job that fits it: imported checkpoints or training runs (the subnetwork
    analysis), or transfer runs (the interventions); nothing is written."""
    importers.check_settings(cfg)
    if cfg.states and cfg.state_pool != "all":
        raise AnalysisError(
            f"state_pool={cfg.state_pool} with states={cfg.states}: the file is the one pool; state_pool chooses "
            "among reference episodes (run directories, or imported checkpoints with rollout.env)"
        )
    if cfg.checkpoints:  # other people's checkpoints (selfexp.analysis.importers), read into the same RunInfo
        with timer.stage("discovery"):
            imported = importers.import_runs(cfg)
        return subnetwork_job.analyse(cfg, imported.runs, [], imported, timer, variants)
    with timer.stage("discovery"):
        paths = resolve_runs(list(cfg.runs), cfg.runs_root)
    if transfer.split_transfer_runs(paths):
        return transfer_job.analyse(cfg, paths, timer)
    with timer.stage("discovery"):
        runs = discover(list(cfg.runs), cfg.runs_root)
        pool_runs = discover(list(cfg.state_pool_runs), cfg.runs_root) if cfg.state_pool_runs else []
    return subnetwork_job.analyse(cfg, runs, pool_runs, None, timer, variants)


def run_analysis(
    cfg: AnalysisConfig, output_dir: str | Path, variants: list[VariantConfig] | None = None
) -> AnalysisResult:
    """Analyse the configured runs and write the job's tables, statistics, figures and report.html to
    `output_dir`, then log them to the dashboard.

    `variants` are the variants the robustness table compares (the app passes every conf/variant/ preset);
    without them it compares the job's own variant only.
    """
    validate(cfg)
    out = Path(output_dir)
    timer = StageTimer()
    job = analysis_job(cfg, timer, variants)
    interrupt.check()  # a Ctrl-C that arrived during the figures stops here, before anything is written
    with timer.stage("write"):
        files = write_outputs(out, job)
    with timer.stage("dashboard"):
        log_outputs(cfg.logger, out, job, timer)
    finish_stats(out, job, timer)
    return AnalysisResult(
        output_dir=out,
        stats=job.stats,
        files=files,
        timing=dict(timer.seconds),
        summary="\n".join(job.verdicts),
    )
