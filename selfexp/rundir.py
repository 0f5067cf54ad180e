"""The run directory: the versioned contract between training, analysis and replay.

Layout (see docs/run_directory.md):

    <run>/.hydra/config.yaml          resolved Hydra config of the training job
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
    atomic_publish_dir,
    atomic_write_json,
    load_npz,
    load_tensors,
    read_json,
    save_npz,
    save_tensors,
    temp_dir_beside,
)
from selfexp.policy import NetworkSpec, PolicyNet

SCHEMA_VERSION = 1
RUN_KIND = "selfexp-run"
MANIFEST = "manifest.json"
PHASES_DIR = "phases"
ACTOR_FILE = "actor.safetensors"
CRITIC_FILE = "critic.safetensors"
META_FILE = "meta.json"
REFERENCE_FILE = "reference.npz"

# phase / attempt statuses
SUCCESS = "success"
FAILED = "failed"


class RunDirError(ValueError):
    """A run directory or checkpoint that cannot be used, with the reason in the message."""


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


def read_manifest(run: str | os.PathLike) -> dict:
    """Read and validate a run's manifest (schema version and kind)."""
    run = Path(run)
    path = manifest_path(run)
    if not path.is_file():
        raise RunDirError(f"{run}: not a selfexp run directory (no {MANIFEST})")
    manifest = read_json(path)
    if manifest.get("kind") != RUN_KIND:
        raise RunDirError(f"{path}: not a selfexp run manifest (kind={manifest.get('kind')!r})")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise RunDirError(
            f"{path}: run directory schema version {version} is not supported "
            f"(this selfexp reads version {SCHEMA_VERSION})"
        )
    return manifest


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
) -> Path:
    """Write one attempt's folder into a temporary folder and publish it with a rename."""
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
        atomic_publish_dir(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def clean_partial(run: str | os.PathLike) -> None:
    """Remove temporary folders a killed run left behind (they were never published)."""
    phases = Path(run) / PHASES_DIR
    if phases.is_dir():
        for p in phases.iterdir():
            if p.name.startswith("."):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def checkpoints(run: str | os.PathLike, *, status: str | None = SUCCESS) -> list[Checkpoint]:
    """The run's accepted checkpoints in training order (status=None lists every attempt)."""
    run = Path(run)
    manifest = read_manifest(run)
    out: list[Checkpoint] = []
    for phase in manifest["phases"]:
        if status is None:
            attempts = phase["attempts"]
        elif phase["status"] != status or phase.get("checkpoint") is None:
            continue
        else:
            attempts = [a for a in phase["attempts"] if a["checkpoint"] == phase["checkpoint"]]
        for a in attempts:
            path = run / a["checkpoint"]
            meta_path = path / META_FILE
            meta = read_json(meta_path) if meta_path.is_file() else {}
            out.append(
                Checkpoint(
                    run=run,
                    path=path,
                    index=int(phase["index"]),
                    cycle=int(phase["cycle"]),
                    behavior=str(phase["behavior"]),
                    attempt=int(a["attempt"]),
                    status=str(a["status"]),
                    meta=meta,
                )
            )
    return out


def load_actor(path: str | os.PathLike, manifest: Mapping[str, Any] | None = None) -> PolicyNet:
    """Rebuild the PolicyNet of a checkpoint folder from its run's manifest and weights."""
    path = Path(path)
    if manifest is None:
        manifest = read_manifest(path.parent.parent)
    spec = NetworkSpec.from_dict(manifest["network"])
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
