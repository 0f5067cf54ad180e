"""The run directory: the versioned contract between training, analysis and replay.

Layout (see docs/run_directory.md):

    <run>/config.yaml                 resolved config of the training job, written once with the manifest
    <run>/manifest.json               schema version, robot, network, curriculum, phases with status
    <run>/phases/p003_c01_walk_a0/    one folder per attempt, published atomically:
        actor.safetensors             PolicyNet state dict (selfexp.policy)
        critic.safetensors            Q-nets, target Q-nets and log_alpha (what carrying and resume need)
        meta.json                     phase metadata (cycle, behaviour, attempt, seed, env steps, status, windows)
        reference.npz                 one deterministic episode: observations, joint_pos (rad), actions, rewards

Nothing here is loaded with pickle.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from selfexp.io import (
    DiskFull,
    atomic_publish_dir,
    atomic_write_bytes,
    atomic_write_json,
    load_npz,
    load_tensors,
    read_json,
    save_npz,
    save_tensors,
    temp_dir_beside,
)
from selfexp.policy import NetworkSpec, PolicyNet
from selfexp.records import (  # noqa: F401  (the contract's names, read as rundir.X by every app)
    READABLE_VERSIONS,
    RUN_KIND,
    SCHEMA_VERSION,
    PhaseRecord,
    RunDirError,
    RunManifest,
    TransferEntry,
    TransferMeta,
    TransferRecord,
)

MANIFEST = "manifest.json"
CONFIG_FILE = "config.yaml"
# where runs made before the run kept its own config copy have it (Hydra rewrote it on every invocation)
LEGACY_CONFIG = Path(".hydra") / "config.yaml"
PHASES_DIR = "phases"
ACTOR_FILE = "actor.safetensors"
CRITIC_FILE = "critic.safetensors"
META_FILE = "meta.json"
REFERENCE_FILE = "reference.npz"

# phase / attempt statuses
SUCCESS = "success"
FAILED = "failed"
# checkpoints(status=CARRIED): the phases whose weights the run carried on, passed or accepted below the threshold
# (plateau.on_fail=accept, the arm's fixed-budget phases as in Continual World): the networks the analysis follows
CARRIED = "carried"
ACCEPTED_FAILED = "accepted_failed"


def now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def attempt_dirname(index: int, cycle: int, behavior: str, attempt: int) -> str:
    """Folder name of one phase attempt, e.g. `p003_c01_walk_a0`."""
    return f"p{index:03d}_c{cycle:02d}_{behavior}_a{attempt}"


@dataclass(frozen=True)
class Checkpoint:
    """One saved phase attempt of a run, as the analysis and replay apps see it."""

    run: Path
    path: Path
    index: int
    cycle: int
    behavior: str
    attempt: int
    status: str
    meta: dict

    @property
    def name(self) -> str:
        return self.path.name

    def reference(self) -> dict[str, np.ndarray]:
        return load_npz(self.path / REFERENCE_FILE)


def manifest_path(run: str | os.PathLike) -> Path:
    return Path(run) / MANIFEST


def is_run_dir(path: str | os.PathLike) -> bool:
    return manifest_path(path).is_file()


def read_run(run: str | os.PathLike) -> RunManifest:
    """A run's manifest as its typed record (selfexp.records.RunManifest): kind, schema version, every required
    key and type checked; a missing, truncated or incomplete manifest is one RunDirError line naming the file."""
    return RunManifest.from_dict(_manifest_data(run), str(manifest_path(run)))


def read_manifest(run: str | os.PathLike) -> dict:
    """The same manifest, checked as read_run checks it, as plain data: the training loop's own, which it updates
    and writes back."""
    manifest = _manifest_data(run)
    RunManifest.from_dict(manifest, str(manifest_path(run)))
    return manifest


def _manifest_data(run: str | os.PathLike) -> dict:
    """manifest.json's JSON, unchecked; a missing or unreadable file is one RunDirError line."""
    run = Path(run)
    path = manifest_path(run)
    if not path.is_file():
        raise RunDirError(f"{run}: not a selfexp run directory (no {MANIFEST})")
    try:
        manifest = read_json(path)
    except ValueError as exc:  # read_json names the file and the JSON error
        raise RunDirError(f"{exc} (a truncated or edited manifest)") from None
    except OSError as exc:
        raise RunDirError(f"{path}: unreadable manifest ({exc.strerror})") from None
    return manifest


def train_config_path(run: str | os.PathLike) -> Path:
    """The run's saved training config: its own copy, or Hydra's `.hydra/config.yaml` for older runs."""
    own = Path(run) / CONFIG_FILE
    return own if own.is_file() or not (Path(run) / LEGACY_CONFIG).is_file() else Path(run) / LEGACY_CONFIG


def read_train_config(run: str | os.PathLike) -> dict:
    """The run's saved training config as plain data; {} when the run has none."""
    import yaml

    path = train_config_path(run)
    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RunDirError(f"{path}: unreadable saved config ({str(exc).splitlines()[0]})") from None
    return data if isinstance(data, dict) else {}


def write_train_config(run: str | os.PathLike, text: str) -> None:
    """Save the run's config copy (once, beside a new manifest; later commands never rewrite it)."""
    atomic_write_bytes(Path(run) / CONFIG_FILE, text.encode())


def write_manifest(run: str | os.PathLike, manifest: Mapping[str, Any]) -> None:
    data = dict(manifest)
    data["updated"] = now_iso()
    atomic_write_json(manifest_path(run), data)


def new_manifest(
    *,
    seed: int,
    robot: Mapping[str, Any],
    network: NetworkSpec,
    curriculum: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> dict:
    """A manifest for a run that has not trained any phase yet."""
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": RUN_KIND,
        "created": now_iso(),
        "status": "running",
        "seed": int(seed),
        "robot": dict(robot),
        "network": network.to_dict(),
        "curriculum": dict(curriculum),
        "phases": [],
        "next_phase": 0,
        "incoming": None,
        **(dict(extra) if extra else {}),
    }


def check_compatible(manifest: Mapping[str, Any], *, robot: str, network: NetworkSpec, source: str) -> None:
    """Refuse a checkpoint or run of another robot or another network, naming the difference."""
    if manifest.get("robot", {}).get("name") != robot:
        raise RunDirError(
            f"{source}: was trained on robot {manifest.get('robot', {}).get('name')!r}, not {robot!r}"
        )
    saved = NetworkSpec.from_dict(manifest["network"])
    if saved != network:
        diffs = [
            f"{k}: saved {getattr(saved, k)!r} vs requested {getattr(network, k)!r}"
            for k in ("obs_dim", "act_dim", "depth", "width", "activation", "layernorm_tanh_first")
            if getattr(saved, k) != getattr(network, k)
        ]
        raise RunDirError(f"{source}: network differs ({'; '.join(diffs)})")


def write_checkpoint(
    run: str | os.PathLike,
    rel: str,
    *,
    actor: Mapping[str, torch.Tensor],
    critic: Mapping[str, torch.Tensor] | None,
    meta: Mapping[str, Any],
    reference: Mapping[str, np.ndarray] | None,
    files: Mapping[str, Any] | None = None,
) -> Path:
    """Write one attempt's folder into a temporary folder and publish it with a rename; `files` are further JSON
    files by name (a transfer's intervention.json)."""
    run = Path(run)
    final = run / rel
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_dir_beside(final)
    try:
        save_tensors(tmp / ACTOR_FILE, actor)
        if critic is not None:
            save_tensors(tmp / CRITIC_FILE, critic)
        if reference is not None:
            save_npz(tmp / REFERENCE_FILE, **reference)
        atomic_write_json(tmp / META_FILE, {"schema_version": SCHEMA_VERSION, **dict(meta)})
        for name, data in (files or {}).items():
            atomic_write_json(tmp / name, data)
        atomic_publish_dir(tmp, final)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, DiskFull):  # named for the whole folder, with what all its files need
            tensors = [*actor.values(), *(critic or {}).values()]
            need = sum(t.numel() * t.element_size() for t in tensors)
            need += sum(np.asarray(a).nbytes for a in (reference or {}).values()) + 64 * 1024
            raise DiskFull(final, need, f"writing the checkpoint's {exc.path.name}") from None
        raise
    return final


def clean_partial(run: str | os.PathLike) -> None:
    """Remove temporary files and folders a killed run left behind (they were never published)."""
    for name in (MANIFEST, CONFIG_FILE):
        for tmp in Path(run).glob(f".{name}.*.tmp"):
            tmp.unlink(missing_ok=True)
    phases = Path(run) / PHASES_DIR
    if phases.is_dir():
        for p in phases.iterdir():
            if p.name.startswith("."):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def checkpoints(run: str | os.PathLike, *, status: str | None = SUCCESS) -> list[Checkpoint]:
    """The run's accepted checkpoints in training order (status=None lists every attempt; status=CARRIED adds the
    phases accepted below their threshold, whose weights carried on).

    Only what the manifest has committed: a writer publishes an attempt's folder whole (actor, critic, reference
    and meta, renamed into place) and only then writes the manifest that names it, so a reader beside a running
    job never sees a phase in the making. A committed folder without its actor or meta is a damaged run
    (RunDirError naming the file)."""
    run = Path(run)
    manifest = read_run(run)
    out: list[Checkpoint] = []
    for phase in manifest.phases:
        if status == CARRIED:
            wanted = phase.status == SUCCESS or phase.outcome == ACCEPTED_FAILED
        else:
            wanted = phase.status == status
        if status is None:
            attempts = phase.attempts
        elif not wanted or phase.checkpoint is None:
            continue
        else:
            attempts = tuple(a for a in phase.attempts if a.checkpoint == phase.checkpoint)
        for a in attempts:
            path = run / a.checkpoint
            for name in (ACTOR_FILE, META_FILE):
                if not (path / name).is_file():
                    raise RunDirError(
                        f"{path / name}: missing, though {MANIFEST} lists the checkpoint (a damaged run)"
                    )
            meta = read_json(path / META_FILE)
            out.append(
                Checkpoint(
                    run=run,
                    path=path,
                    index=phase.index,
                    cycle=phase.cycle,
                    behavior=phase.behavior,
                    attempt=a.attempt,
                    status=a.status,
                    meta=meta,
                )
            )
    return out


def load_actor(path: str | os.PathLike, manifest: RunManifest | Mapping[str, Any] | None = None) -> PolicyNet:
    """Rebuild the PolicyNet of a checkpoint folder from its run's manifest (typed or plain) and weights."""
    path = Path(path)
    if manifest is None:
        manifest = read_run(path.parent.parent)
    network = manifest.network if isinstance(manifest, RunManifest) else manifest["network"]
    spec = NetworkSpec.from_dict(network)
    state = load_tensors(path / ACTOR_FILE)
    net = PolicyNet(spec)
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise RunDirError(
            f"{path / ACTOR_FILE}: weights do not fit the manifest's network ({first})"
        ) from None
    net.eval()
    return net
