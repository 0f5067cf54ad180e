"""What an analysis job produced, and the one writer and one dashboard path for every kind of job.

A job (the subnetwork analysis of training runs, selfexp.analysis.subnetwork_job, or the paired statistics of
transfer runs, selfexp.analysis.transfer) computes a JobOutputs in memory: its files, figures, report, statistics,
dashboard values and verdicts. Only then does `write_outputs` put the files in the output folder, and
`log_outputs` send the same values to the dashboard, so a bad input never leaves half a set of outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from selfexp import dashboard
from selfexp.analysis.discovery import ANALYSIS_MARKER
from selfexp.analysis.report import FigureEntry
from selfexp.analysis.tables import jsonable
from selfexp.io import DiskFull, atomic_write_bytes, atomic_write_json
from selfexp.subnet.errors import AnalysisError
from selfexp.timing import StageTimer

REPORT_FILE = "report.html"
FIGURES_DIR = "figures"


@dataclass
class JobOutputs:
    """One job's results before anything is written.

    `name` and `tags` name the dashboard run, `config` is the job's effective settings; `files` are the tables and other byte files by path relative to the output folder; `stats` is the job's
    statistics record, written as `stats_file` (again at the end, with the time of every stage); `series` are
    dashboard scalars by step, `summary` the final values of the dashboard's run summary and `tables` its tables
    as (columns, rows); `verdicts` are the lines the terminal prints."""

    name: str
    tags: list[str]
    config: dict
    stats: dict
    stats_file: str
    report_html: str
    files: dict[str, bytes] = field(default_factory=dict)
    figures: list[FigureEntry] = field(default_factory=list)
    series: list[dict[str, float]] = field(default_factory=list)
    summary: dict[str, float] = field(default_factory=dict)
    tables: dict[str, tuple[list, list[list]]] = field(default_factory=dict)
    verdicts: list[str] = field(default_factory=list)


def mark_output_dir(output_dir: str | Path) -> None:
    """Tag a folder as analysis output so run discovery never treats it as a training run or sweep."""
    path = Path(output_dir)
    path.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path / ANALYSIS_MARKER, b"selfexp analysis output\n")


def write_outputs(out: Path, job: JobOutputs) -> list[Path]:
    """Every file of the job into `out` (each written atomically), the statistics and the report last; an
    unwritable folder is one AnalysisError line, a full disk one DiskFull."""
    try:
        mark_output_dir(out)
        files = []
        for name, data in [
            *job.files.items(),
            *[(f"{FIGURES_DIR}/{f.name}.png", f.png) for f in job.figures],
        ]:
            atomic_write_bytes(out / name, data)
            files.append(out / name)
        atomic_write_json(out / job.stats_file, jsonable(job.stats))
        atomic_write_bytes(out / REPORT_FILE, job.report_html.encode())
        return [*files, out / job.stats_file, out / REPORT_FILE]
    except DiskFull:
        raise  # one line of its own (analysis.cli)
    except OSError as exc:
        raise AnalysisError(
            f"cannot write the analysis outputs to {out} ({exc.strerror or exc}); "
            "point hydra.run.dir (or runs_root) to a writable folder"
        ) from None


def log_outputs(logger_cfg, out: Path, job: JobOutputs, timer: StageTimer) -> None:
    """The job's series, run summary (with the time per stage), figures and tables to the dashboard."""
    logger = dashboard.make_logger(
        logger_cfg,
        exp_name=f"{job.name}__{out.name}",
        log_dir=out,
        group="analysis",
        tags=job.tags,
        config=job.config,
        job_type="analysis",
    )
    try:
        for step, metrics in enumerate(job.series):
            dashboard.log_metrics(logger, metrics, step=step)
        # the job's results are final values, not a series: W&B's run summary holds every one of them
        dashboard.log_summary(logger, {f"time/{k}": v for k, v in timer.seconds.items()} | job.summary)
        dashboard.log_images(
            logger, {f"{FIGURES_DIR}/{f.name}": out / FIGURES_DIR / f"{f.name}.png" for f in job.figures}
        )
        for name, (columns, rows) in job.tables.items():
            dashboard.log_table(logger, name, columns, rows)
    finally:
        dashboard.finish(logger)


def finish_stats(out: Path, job: JobOutputs, timer: StageTimer) -> None:
    """Rewrite the statistics record with the time of every stage, the write and the dashboard included."""
    job.stats["timing_s"] = dict(timer.seconds)
    atomic_write_json(out / job.stats_file, jsonable(job.stats))
