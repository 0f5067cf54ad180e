"""Glue between the Hydra app (analysis/run.py) and the library: config checks, the study, Ctrl-C, one-line errors.

Hydra creates the job's output folder before the job starts; a job that fails or is interrupted writes
nothing of its own (outputs are written last), so that folder, and parents Hydra made for it, are removed.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from selfexp import interrupt
from selfexp.analysis.config import AnalysisConfig, validate
from selfexp.analysis.study import apply_study, load_variants
from selfexp.subnet.errors import AnalysisError

log = logging.getLogger("selfexp.analysis")


def to_analysis_config(cfg: DictConfig) -> AnalysisConfig:
    """The composed config as its dataclass; a key the schema does not define (even added with `+`) is refused."""
    from selfexp.config import refuse_unknown_keys

    try:
        refuse_unknown_keys(cfg, AnalysisConfig)
        out = OmegaConf.to_object(cfg)
    except Exception as exc:  # omegaconf wraps the dataclass' ValueError in its own error type
        raise AnalysisError(f"invalid config: {str(exc).strip().splitlines()[0]}") from None
    assert isinstance(out, AnalysisConfig)
    return out


def overridden_keys(overrides: list[str]) -> set[str]:
    """The config keys a command line set (`tau=0.5`, `+x=1`, `~y` give tau, x, y)."""
    return {o.split("=", 1)[0].lstrip("+~") for o in overrides}


def remove_unwritten_output(out: Path, runs_root: Path, log_name: str) -> None:
    """Remove a failed job's output folder when it holds only Hydra's own files, then empty parents below cwd."""
    if not out.is_dir() or {p.name for p in out.iterdir()} - {".hydra", log_name}:
        return
    try:
        shutil.rmtree(out)
        stop = Path.cwd().resolve()
        for parent in out.resolve().parents:
            if parent == stop or stop not in parent.parents or any(parent.iterdir()):
                break
            parent.rmdir()
            if parent == runs_root.resolve():
                break
    except OSError:
        pass  # a folder we cannot remove is left as it is; the job's own message matters more


def run_job(cfg: DictConfig, output_dir: str, conf_dir: str, overrides: list[str], job_name: str) -> None:
    """Analyse into `output_dir`, log the summary and the report's path; exit with one line or 130 on Ctrl-C."""
    out = Path(output_dir)
    runs_root = Path(str(cfg.get("runs_root", "runs")))
    try:
        acfg = apply_study(to_analysis_config(cfg), conf_dir, overridden_keys(overrides))
        validate(acfg)
    except AnalysisError as exc:
        # a bad config is refused before PyTorch, SciPy and matplotlib load, so the error comes in a second or two
        remove_unwritten_output(out, runs_root, f"{job_name}.log")
        raise SystemExit(f"analysis: {exc}") from None
    from selfexp.analysis.app import REPORT_FILE, run_analysis
    from selfexp.io import DiskFull, existing_entries, remove_new_entries
    from selfexp.rundir import RunDirError

    before = existing_entries(out)
    try:
        # the first Ctrl-C stops at the next checkpoint, the second at once (selfexp.interrupt)
        with interrupt.stop_at_safe_points(then_exit=True):
            result = run_analysis(acfg, out, load_variants(conf_dir) if acfg.robustness else None)
    except (AnalysisError, RunDirError) as exc:
        remove_unwritten_output(out, runs_root, f"{job_name}.log")
        raise SystemExit(f"analysis: {exc}") from None
    except DiskFull as exc:
        # a job's outputs are whole or absent: what it wrote before the disk filled goes
        remove_new_entries(out, before)
        remove_unwritten_output(out, runs_root, f"{job_name}.log")
        raise SystemExit(
            f"analysis: {exc}; no output was kept: free some space and rerun the same command"
        ) from None
    except BaseException as exc:
        if not interrupt.was_interrupted(exc):
            raise
        remove_unwritten_output(out, runs_root, f"{job_name}.log")
        log.warning("analysis: interrupted; no output was written")
        raise SystemExit(130) from None
    for line in result.summary.splitlines():
        log.info(line)
    log.info(f"analysis: wrote {result.output_dir / REPORT_FILE}")
