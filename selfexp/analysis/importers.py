"""Other people's checkpoints as analysis runs: Stable-Baselines3 zips, PyTorch state dicts, TorchRL modules, safetensors.

`checkpoints=[a.zip,b.zip,c.zip] behaviors=[walk,wiggle,bob]` makes one run of the files in that order;
`checkpoints=[dir_a,dir_b]` makes one run per folder from its `index.yaml` (files, behaviours, condition). Each
file becomes an `ImportedCheckpoint`, a `rundir.Checkpoint` that carries its own network (an MLP rebuilt from the
state dict's chain of Linear layers) and its own reference states, so the analysis downstream (tables, figures,
statistics, report, dashboard, the continual-vs-control comparison) is the run-directory code path unchanged.

This module owns the runs and their reference states; a file is read by selfexp.analysis.checkpoint_formats (nothing
is unpickled), its actor found by selfexp.analysis.actor_layouts and rebuilt by selfexp.analysis.imported_policy.
Every file is read and checked before any work starts.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from selfexp import rundir
from selfexp.analysis.checkpoint_formats import sha256_of
from selfexp.analysis.discovery import check_comparable
from selfexp.analysis.imported_policy import ImportedCheckpoint, ImportedPolicy, build_policy
from selfexp.records import RUN_KIND, SCHEMA_VERSION, RunManifest
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.runs import CONTINUAL, CONTROL, RunInfo, condition_of

INDEX_FILES = ("index.yaml", "index.yml", "index.json")
INDEX_KEYS = ("files", "behaviors", "cycles", "condition", "curriculum", "seed", "activation", "robot")
ROBOT_EXTERNAL = "external"


@dataclass
class RunSpec:
    """One imported run before its files are read: where it is, its files in order, and what they trained."""

    path: Path
    files: list[Path]
    behaviors: list[str]
    cycles: list[int]
    index: dict


def default_cycles(behaviors: Sequence[str]) -> list[int]:
    """A new cycle each time the first behaviour comes round again (walk, wiggle, walk -> 0, 0, 1; a control 0, 1, 2)."""
    out, c = [], -1
    for b in behaviors:
        c += b == behaviors[0]
        out.append(c)
    return out


def _spec(path: Path, files: Sequence, behaviors: Sequence, index: dict, where: str) -> RunSpec:
    if not files:
        raise AnalysisError(f"{where}: lists no checkpoint files")
    if len(behaviors) != len(files):
        raise AnalysisError(
            f"{where}: {len(files)} checkpoint file(s) but {len(behaviors)} behaviour(s); give one behaviour per "
            "file, in training order (behaviors=[walk,wiggle,...])"
        )
    if len(files) < 2:
        raise AnalysisError(f"{where}: has 1 checkpoint; the analysis needs at least two per run")
    cycles = index.get("cycles")
    cycles = default_cycles([str(b) for b in behaviors]) if cycles is None else [int(c) for c in cycles]
    if (
        len(cycles) != len(files)
        or any(b < a for a, b in zip(cycles, cycles[1:], strict=False))
        or min(cycles) < 0
    ):
        raise AnalysisError(f"{where}: cycles={cycles} must be one non-decreasing cycle >= 0 per file")
    return RunSpec(path, [Path(f) for f in files], [str(b) for b in behaviors], cycles, index)


def read_index(folder: Path) -> RunSpec:
    """A folder's index.yaml: files (relative to the folder), behaviors, and optionally cycles, condition, ..."""
    path = next((folder / n for n in INDEX_FILES if (folder / n).is_file()), None)
    if path is None:
        raise AnalysisError(f"{folder}: a checkpoints folder needs an {INDEX_FILES[0]} (files, behaviors)")
    try:
        index = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{path}: unreadable index ({str(exc).splitlines()[0]})") from None
    if not isinstance(index, dict):
        raise AnalysisError(f"{path}: must be a mapping with files and behaviors")
    unknown = sorted(set(index) - set(INDEX_KEYS))
    if unknown:
        raise AnalysisError(f"{path}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(INDEX_KEYS)})")
    if index.get("condition") not in (None, CONTINUAL, CONTROL):
        raise AnalysisError(f"{path}: condition={index['condition']!r} must be {CONTINUAL} or {CONTROL}")
    files = [folder / f for f in index.get("files") or []]
    return _spec(folder, files, index.get("behaviors") or [], index, str(path))


def run_specs(checkpoints: Sequence[str], behaviors: Sequence[str]) -> list[RunSpec]:
    """`checkpoints=` as runs: all files (one run, `behaviors=` beside them) or all folders with an index."""
    paths = [Path(p).expanduser() for p in checkpoints]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise AnalysisError(f"checkpoints entry {missing[0]!r}: no such file or folder")
    dirs = [p.is_dir() for p in paths]
    if all(dirs):
        if behaviors:
            raise AnalysisError(
                "behaviors=[...] goes with a list of files; a folder's index.yaml lists its own"
            )
        specs = [read_index(p) for p in paths]
        labels = [f"{p.resolve().parent.name}/{p.resolve().name}" for p in paths]
        twice = sorted({x for x in labels if labels.count(x) > 1})
        if twice:
            raise AnalysisError(f"checkpoints=[...]: run {twice[0]} is given twice (each folder is one run)")
        return specs
    if any(dirs):
        raise AnalysisError(
            "checkpoints=[...] mixes files and folders: give the files of one run, or one folder (with an "
            "index.yaml) per run"
        )
    parent = Path(os.path.commonpath([p.resolve().parent for p in paths]))
    index = {"files": [str(p) for p in paths], "behaviors": list(behaviors)}
    return [_spec(parent, paths, behaviors, index, "checkpoints=[...]")]


def curriculum_name(behaviors: Sequence[str]) -> str:
    """selfexp's curriculum names: walk_wiggle_bob, or walk_only for one behaviour."""
    unique = list(dict.fromkeys(behaviors))
    return "_".join(unique) if len(unique) > 1 else f"{unique[0]}_only"


def load_states(path: str | os.PathLike) -> np.ndarray:
    """A (T, obs_dim) float array from a .npy, or an .npz's one array (or its `observations`); never pickled."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise AnalysisError(f"states={path}: no such file (a .npy or .npz array of T x obs_dim states)")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise AnalysisError(f"states={path}: not a .npy/.npz array ({str(exc).splitlines()[0]})") from None
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            keys = list(data.files)
            key = "observations" if "observations" in keys else keys[0] if len(keys) == 1 else None
            if key is None:
                raise AnalysisError(
                    f"states={path}: holds arrays {', '.join(keys)}; name one `observations` or keep one array"
                )
            data = data[key]
    arr = np.asarray(data)
    if arr.ndim != 2 or arr.shape[0] < 1 or not np.issubdtype(arr.dtype, np.number):
        raise AnalysisError(f"states={path}: shape {arr.shape} ({arr.dtype}); expected (T, obs_dim) numbers")
    if not np.isfinite(arr).all():
        raise AnalysisError(f"states={path}: contains NaN or inf")
    return np.ascontiguousarray(arr, dtype=np.float32)


def rollout(policy: ImportedPolicy, env_id: str, steps: int, seeds: Sequence[int]) -> np.ndarray:
    """Observations of `steps` steps per seed under the deterministic policy (reset with the seed, again at episode ends)."""
    import gymnasium as gym

    try:
        env = gym.make(env_id)
    except Exception as exc:  # gymnasium raises its own error types for unknown ids and missing extras
        raise AnalysisError(f"rollout.env={env_id}: cannot make it ({str(exc).splitlines()[0]})") from None
    try:
        obs_space, act_space = env.observation_space, env.action_space
        if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
            raise AnalysisError(f"rollout.env={env_id}: observations {obs_space} are not a flat Box")
        if not isinstance(act_space, gym.spaces.Box) or len(act_space.shape) != 1:
            raise AnalysisError(f"rollout.env={env_id}: actions {act_space} are not a flat Box")
        n_in = policy.net.hidden_0.linear.in_features
        if obs_space.shape[0] != n_in:
            raise AnalysisError(
                f"{policy.file}: the network takes {n_in} inputs, {env_id} observes {obs_space.shape[0]}"
            )
        low, high = act_space.low, act_space.high
        out = []
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            for _ in range(steps):
                out.append(np.asarray(obs, dtype=np.float32))
                action = policy.act(obs, low, high).astype(act_space.dtype)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    obs, _ = env.reset()
        return np.stack(out)
    finally:
        env.close()


def report_line(record: dict) -> str:
    """One sentence for the report: how many files of which formats, and where the reference states came from."""
    ckpts = [c for r in record["runs"] for c in r["checkpoints"]]
    layouts = ", ".join(sorted({f"{c['format']} ({c['layout']})" for c in ckpts}))
    st = record["states"]
    where = (f"the file {st['file']} ({st['shape'][0]} states, sha256 {st['sha256'][:12]})" if "file" in st else
             f"rollouts of {st['env']}: {st['steps']} steps for each of seeds {st['seeds']} per checkpoint, pooled")  # fmt: skip
    return f"Imported checkpoints: {len(ckpts)} files, {layouts}; reference states from {where}."


def check_settings(cfg) -> None:
    """The import keys together: checkpoints with states or a rollout env, never with runs=."""
    ro = cfg.rollout
    if not cfg.checkpoints:
        if cfg.behaviors or cfg.states or ro.env or cfg.activation:
            raise AnalysisError("behaviors, states, activation and rollout.env go with checkpoints=[...]")
        return
    if cfg.runs or cfg.study:
        raise AnalysisError("checkpoints=[...] and runs=[...] (or +experiment) cannot be analysed in one job")
    if bool(cfg.states) == bool(ro.env):
        raise AnalysisError(
            "checkpoints=[...] needs its reference states: states=FILE.npy (T x obs_dim) or rollout.env=ENV_ID "
            "(a Gymnasium env rolled out with each checkpoint's deterministic policy), one of the two"
        )
    if ro.env and (ro.steps < 1 or not ro.seeds):
        raise AnalysisError(
            f"rollout.steps={ro.steps} must be >= 1 and rollout.seeds={list(ro.seeds)} non-empty"
        )


@dataclass
class ImportedRuns:
    """What import_runs gives the app: the runs, the user's state pool (None with rollouts) and the record."""

    runs: list[RunInfo]
    states: np.ndarray | None
    record: dict


def import_runs(cfg) -> ImportedRuns:
    """Read every file, check the runs fit together, then gather the reference states (file or rollouts)."""
    specs = run_specs(list(cfg.checkpoints), list(cfg.behaviors))
    policies = [[build_policy(f, s.index.get("activation", cfg.activation)) for f in s.files] for s in specs]
    obs_dim, hidden = network_sizes(policies)
    states, states_record = reference_states(cfg, obs_dim)
    record: dict = {"runs": [], "states": states_record}
    runs = []
    for spec, pols in zip(specs, policies, strict=True):
        run = imported_run(cfg, spec, pols, obs_dim, hidden)
        runs.append(run)
        record["runs"].append({"run": run.label, "activation": pols[0].activation,
                               "checkpoints": [{"name": c.name, **c.meta} for c in run.checkpoints]})  # fmt: skip
    check_comparable(runs)
    return ImportedRuns(runs, states, record)


def network_sizes(policies: Sequence[Sequence[ImportedPolicy]]) -> tuple[int, tuple[int, ...]]:
    """(inputs, hidden sizes) shared by every imported network, or refused when they differ."""
    sizes = {(p.net.hidden_0.linear.in_features, tuple(p.hidden_sizes)) for ps in policies for p in ps}
    if len(sizes) > 1:
        first, other = sorted(sizes)[:2]
        raise AnalysisError(
            f"imported networks differ (inputs, hidden sizes): {first} vs {other}; analyse each kind separately"
        )
    ((obs_dim, hidden),) = sizes
    return obs_dim, hidden


def reference_states(cfg, obs_dim: int) -> tuple[np.ndarray | None, dict]:
    """The user's state pool (None when each checkpoint is rolled out instead) and where the states come from."""
    if cfg.states:
        states = load_states(cfg.states)
        if states.shape[1] != obs_dim:
            raise AnalysisError(
                f"states={cfg.states}: {states.shape[1]} values per state; the networks take {obs_dim}"
            )
        return states, {"file": str(cfg.states), "sha256": sha256_of(Path(cfg.states).expanduser()),
                        "shape": list(states.shape)}  # fmt: skip
    import gymnasium

    ro = cfg.rollout
    return None, {"env": ro.env, "steps": int(ro.steps), "seeds": [int(s) for s in ro.seeds],
                  "gymnasium": gymnasium.__version__}  # fmt: skip


def imported_run(
    cfg, spec: RunSpec, pols: Sequence[ImportedPolicy], obs_dim: int, hidden: tuple[int, ...]
) -> RunInfo:
    """One run of imported checkpoints with a typed manifest like a run directory's (rollouts done here, if asked)."""
    robot = str(spec.index.get("robot") or cfg.rollout.env or ROBOT_EXTERNAL)
    unique = list(dict.fromkeys(spec.behaviors))
    curriculum = {"name": str(spec.index.get("curriculum") or curriculum_name(spec.behaviors)),
                  "behaviors": unique, "cycles": spec.cycles[-1] + 1}  # fmt: skip
    if spec.index.get("condition"):
        curriculum["control"] = spec.index["condition"] == CONTROL
    manifest = RunManifest(
        schema_version=SCHEMA_VERSION,
        kind=RUN_KIND,
        status="finished",
        seed=spec.index.get("seed"),  # None when the index names no seed (stats.json's run row says null)
        robot={"name": robot, "obs_dim": obs_dim},
        network={
            "depth": len(hidden),
            "width": hidden[0],
            "hidden_sizes": list(hidden),
            "activation": pols[0].activation,
        },
        curriculum=curriculum,
        phases=(),  # the checkpoints are the files, in order; there are no phase attempts to record
        next_phase=len(pols),
        incoming=None,
        extra={"imported": True},
    )
    ckpts = []
    for i, (pol, behavior, cycle) in enumerate(zip(pols, spec.behaviors, spec.cycles, strict=True)):
        obs = None if cfg.states else rollout(pol, cfg.rollout.env, int(cfg.rollout.steps), cfg.rollout.seeds)
        meta = {"file": str(pol.file), "format": pol.format, "layout": pol.layout, "sha256": pol.sha256}
        ckpts.append(ImportedCheckpoint(run=spec.path, path=pol.file, index=i, cycle=cycle, behavior=behavior,
                                        attempt=0, status=rundir.SUCCESS, meta=meta, policy=pol,
                                        observations=obs))  # fmt: skip
    return RunInfo(path=spec.path, manifest=manifest, train_config=dict(spec.index),
                   condition=condition_of(manifest), checkpoints=ckpts)  # fmt: skip
