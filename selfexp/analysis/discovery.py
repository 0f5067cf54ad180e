"""Find the run directories to analyse and read each one back from its manifest and saved config."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import yaml

from selfexp import rundir, runlock
from selfexp.records import RunManifest
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.runs import RunInfo, condition_of

# the analysis app writes its outputs under <runs_root>/analysis and drops this marker in each output folder,
# so discovery never mistakes an analysis for a training run or sweep
ANALYSIS_DIRNAME = "analysis"
ANALYSIS_MARKER = ".selfexp-analysis"
log = logging.getLogger(__name__)


def _is_analysis_dir(path: Path, runs_root: Path | None) -> bool:
    if (path / ANALYSIS_MARKER).exists():
        return True
    return runs_root is not None and path == runs_root / ANALYSIS_DIRNAME


def find_run_dirs(folder: Path, runs_root: Path | None = None) -> list[Path]:
    """Every run directory at or below `folder`, skipping analysis outputs and hidden folders, sorted."""
    found: list[Path] = []
    for dirpath, dirnames, _ in os.walk(folder):
        here = Path(dirpath)
        if _is_analysis_dir(here, runs_root):
            dirnames[:] = []
            continue
        if rundir.is_run_dir(here):
            found.append(here)
            dirnames[:] = []  # a run's own folders (phases/, .hydra/) hold no further runs
            continue
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
    return sorted(found)


def _sweep_root(run: Path, runs_root: Path) -> Path:
    """The Hydra sweep folder a run belongs to (the nearest ancestor with multirun.yaml), else the run."""
    for parent in run.parents:
        if parent == runs_root or runs_root not in parent.parents:
            break
        if (parent / "multirun.yaml").is_file():
            return parent
    return run


def _created(run: Path) -> float:
    return (run / rundir.MANIFEST).stat().st_mtime if (run / rundir.MANIFEST).exists() else 0.0


def newest_runs(runs_root: Path) -> list[Path]:
    """The runs of the newest sweep, or the newest single run, under `runs_root`."""
    hint = "train first (python launch/train.py), or pass runs=[...] or runs_root=..."
    if not runs_root.is_dir():
        raise AnalysisError(f"runs root {runs_root} does not exist: {hint}")
    # the app's own output folder (Hydra makes it under runs_root) holds no run, so it reads as no runs
    runs = find_run_dirs(runs_root, runs_root)
    if not runs:
        raise AnalysisError(f"no runs under {runs_root} (no {rundir.MANIFEST} found): {hint}")
    groups: dict[Path, list[Path]] = {}
    for r in runs:
        groups.setdefault(_sweep_root(r, runs_root), []).append(r)
    # the group whose most recently written manifest is newest; ties go to the later path (stable)
    newest = max(groups, key=lambda g: (max(_created(r) for r in groups[g]), str(g)))
    return sorted(groups[newest])


def resolve_runs(specs: list[str], runs_root: str | os.PathLike) -> list[Path]:
    """Turn `runs=` entries (run dirs or sweep folders, relative to cwd or runs_root) into run directories."""
    root = Path(runs_root)
    if not specs:
        return newest_runs(root)
    out: list[Path] = []
    for spec in specs:
        p = Path(spec).expanduser()
        if not p.exists() and not p.is_absolute() and (root / p).exists():
            p = root / p
        if not p.exists():
            raise AnalysisError(
                f"runs entry {spec!r}: no such run directory or sweep folder (also looked in {root})"
            )
        found = [p] if rundir.is_run_dir(p) else find_run_dirs(p, root)
        if not found:
            raise AnalysisError(
                f"runs entry {spec!r}: {p} holds no run directory (no {rundir.MANIFEST} found)"
            )
        out.extend(found)
    unique = sorted({q.resolve() for q in out})
    return unique


def read_train_config(run: Path) -> dict:
    """The training job's saved config (rundir.train_config_path) as plain data; {} when absent."""
    path = rundir.train_config_path(run)
    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{path}: unreadable saved config ({str(exc).splitlines()[0]})") from None
    return data if isinstance(data, dict) else {}


def load_run(path: Path) -> RunInfo:
    """Read one run's manifest, saved config and accepted checkpoints; refuse runs that cannot be analysed."""
    writer = runlock.active_writer(path)
    if writer:
        log.warning(f"{path} is still being written ({writer}); analysing what is finished so far")
    try:
        manifest = rundir.read_run(path)
        ckpts = rundir.checkpoints(path, status=rundir.CARRIED)
    except (rundir.RunDirError, ValueError, FileNotFoundError, KeyError) as exc:
        raise AnalysisError(f"{path}: unreadable run directory ({exc})") from None
    if len(ckpts) < 2:
        raise AnalysisError(
            f"{path}: has {len(ckpts)} carried-on checkpoint(s); the analysis needs at least two "
            "(train longer, or leave this run out of runs=[...])"
        )
    return RunInfo(
        path=path,
        manifest=manifest,
        train_config=read_train_config(path),
        condition=condition_of(manifest),
        checkpoints=ckpts,
    )


def hidden_sizes(manifest: RunManifest) -> list[int]:
    """Width of every hidden layer from the manifest's network spec."""
    net = manifest.network
    return [int(net.get("width", 0))] * int(net.get("depth", 0))


def check_comparable(runs: list[RunInfo]) -> None:
    """Refuse a comparison of runs of different robots, observation sizes or hidden layer sizes."""
    first = runs[0]
    for r in runs[1:]:
        if r.robot != first.robot:
            raise AnalysisError(
                f"cannot compare runs of different robots in one analysis: {first.path} ({first.robot}) vs "
                f"{r.path} ({r.robot}); analyse each robot separately"
            )
        a, b = first.manifest.robot, r.manifest.robot
        if a.get("obs_dim") != b.get("obs_dim"):
            raise AnalysisError(
                f"cannot compare runs with different observations: {first.path} (obs_dim {a.get('obs_dim')}) vs "
                f"{r.path} (obs_dim {b.get('obs_dim')})"
            )
        if hidden_sizes(r.manifest) != hidden_sizes(first.manifest):
            raise AnalysisError(
                f"cannot compare runs with different hidden layer sizes in one analysis: {first.path} "
                f"{hidden_sizes(first.manifest)} vs {r.path} {hidden_sizes(r.manifest)}; analyse them separately"
            )


def discover(specs: list[str], runs_root: str | os.PathLike) -> list[RunInfo]:
    """Resolve, load and cross-check every run of one comparison."""
    runs = [load_run(p) for p in resolve_runs(specs, runs_root)]
    check_comparable(runs)
    return runs
