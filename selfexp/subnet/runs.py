"""A training run as the subnetwork analysis reads it: its typed manifest, its condition and its accepted checkpoints."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from selfexp import rundir
from selfexp.records import RunManifest

# a run's condition: a curriculum of several behaviours, or a single-behaviour control
CONTINUAL = "continual"
CONTROL = "control"


@dataclass
class RunInfo:
    """One training run as the analysis sees it: where it is, what it trained, its accepted checkpoints."""

    path: Path
    manifest: RunManifest
    train_config: dict
    condition: str
    checkpoints: list[rundir.Checkpoint] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.path.name if self.path.name not in ("", ".") else str(self.path)

    @property
    def label(self) -> str:
        """A short unique-enough label: parent folder and run folder (sweep job numbers alone say little)."""
        return f"{self.path.parent.name}/{self.path.name}"

    @property
    def robot(self) -> str:
        return str(self.manifest.robot.get("name"))

    @property
    def curriculum(self) -> str:
        return str(self.manifest.curriculum.get("name"))


def condition_of(manifest: RunManifest) -> str:
    """`control` for a single-behaviour curriculum (the manifest's `curriculum.control`), else `continual`."""
    curriculum = manifest.curriculum
    if isinstance(curriculum.get("control"), bool):
        return CONTROL if curriculum["control"] else CONTINUAL
    behaviors = curriculum.get("behaviors") or sorted({p.behavior for p in manifest.phases})
    return CONTINUAL if len(set(behaviors)) > 1 else CONTROL
