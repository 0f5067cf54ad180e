"""The run directory's records as types: the manifest, its phases and attempts, a transfer run's block and a
transfer attempt's meta.json (docs/run_directory.md is the schema).

Each record is a frozen dataclass with `from_dict` (checks every required key and its type, and names the first
missing or wrong one in one RunDirError line) and `to_dict` (the same JSON back: keys a record does not type are
kept verbatim in `extra`, so a manifest read and written again is unchanged). `selfexp.rundir` reads and writes
them; training, the analysis, the monitor and the replay use the same types.
"""

from __future__ import annotations

import functools
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

RUN_KIND = "selfexp-run"
# 2: a transfer run's manifest has a "transfer" block and its phases an intervention.json (docs/interventions.md)
SCHEMA_VERSION = 2
# versions this selfexp reads: version 1 lacks only what version 2 added
READABLE_VERSIONS = (1, 2)


class RunDirError(ValueError):
    """A run directory or checkpoint that cannot be used, with the reason in the message."""


_MISSING = object()


def _variants(hint: Any) -> tuple[Any, ...]:
    """The alternatives of a union annotation (`X | None` gives X and NoneType), or the annotation alone."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return typing.get_args(hint)
    return (hint,)


def _is_record(hint: Any) -> bool:
    return isinstance(hint, type) and issubclass(hint, _Record)


def _types_of(hint: Any) -> tuple[type, ...]:
    """isinstance() types of a field's JSON value: a record is an object, a tuple of records a list."""
    out: list[type] = []
    for h in _variants(hint):
        origin = typing.get_origin(h)
        out.append(dict if _is_record(h) else list if origin is tuple else (origin or h))
    return tuple(out)


@functools.cache
def _spec_of(cls: type) -> tuple[tuple[str, Any, bool], ...]:
    """A record's fields (name, annotation, required), read once per class."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name], f.default is MISSING) for f in fields(cls) if f.name != "extra")  # type: ignore[arg-type]


def _parse(hint: Any, value: Any, where: str) -> Any:
    """A JSON value as its field's type: objects into records, lists into tuples of records."""
    for h in _variants(hint):
        if _is_record(h) and isinstance(value, dict):
            return h.from_dict(value, where)
        if typing.get_origin(h) is tuple and isinstance(value, list):
            item = typing.get_args(h)[0]
            return tuple(_parse(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    return value


def _unparse(value: Any) -> Any:
    if isinstance(value, _Record):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_unparse(v) for v in value]
    return value


def _type_name(types: tuple[type, ...]) -> str:
    return " or ".join("null" if t is type(None) else t.__name__ for t in types)


def check_keys(d: Any, spec: Mapping[str, tuple[type, ...]], where: str) -> None:
    """Every key of `spec` present in `d` with one of its types (bool never passes for int)."""
    if not isinstance(d, dict):
        raise RunDirError(f"{where} should be an object, not {type(d).__name__}")
    for key, types_ in spec.items():
        value = d.get(key, _MISSING)
        if value is _MISSING:
            raise RunDirError(f"{where} is missing key {key!r}")
        ok = isinstance(value, types_) and not (isinstance(value, bool) and bool not in types_)
        if not ok:
            raise RunDirError(
                f"{where} key {key!r} should be {_type_name(types_)}, not {type(value).__name__} ({value!r:.40})"
            )


class _Record:
    """from_dict/to_dict for the dataclasses below. Fields without a default are required; fields with one
    (None) are optional and written back only when set; every other key, and an optional key given as null,
    is kept verbatim in `extra`, so to_dict gives back the dict from_dict read."""

    extra: dict

    @classmethod
    def _spec(cls) -> tuple[tuple[str, Any, bool], ...]:
        return _spec_of(cls)

    @classmethod
    def from_dict(cls, d: Any, where: str) -> typing.Self:
        spec = cls._spec()
        given = {name: _types_of(hint) for name, hint, required in spec if required or name in (d or {})}
        check_keys(d, given, where)
        values = {name: _parse(hint, d[name], f"{where} {name}") for name, hint, required in spec
                  if required or (name in d and d[name] is not None)}  # fmt: skip
        return cls(**values, extra={k: v for k, v in d.items() if k not in values})  # type: ignore[call-arg]

    def to_dict(self) -> dict:
        out = {name: _unparse(getattr(self, name)) for name, _, required in self._spec()
               if required or getattr(self, name) is not None}  # fmt: skip
        return {**out, **self.extra}


@dataclass(frozen=True)
class AttemptRecord(_Record):
    """One attempt of a phase in the manifest."""

    attempt: int
    status: str
    checkpoint: str
    seed: int | None = None
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class PhaseRecord(_Record):
    """One finished phase in the manifest: its kept checkpoint (null when reverted) and every attempt."""

    index: int
    cycle: int
    behavior: str
    status: str
    checkpoint: str | None
    attempts: tuple[AttemptRecord, ...]
    outcome: str | None = None
    extra: dict = field(default_factory=dict)

    @property
    def last_checkpoint(self) -> str | None:
        """The kept attempt's folder, else the last attempt's (a transfer keeps its failed phases)."""
        return self.checkpoint or (self.attempts[-1].checkpoint if self.attempts else None)


@dataclass(frozen=True)
class TransferEntry(_Record):
    """One planned transfer of a transfer run: a source checkpoint (relative to the source run) and a target."""

    source_checkpoint: str
    target: str
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TransferRecord(_Record):
    """The manifest's `transfer` block: what makes a run a transfer run (docs/interventions.md)."""

    intervention: str
    family: str
    seed: int
    source_run: str
    budget_env_steps: int
    transfers: tuple[TransferEntry, ...] | None = None
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TransferMeta(_Record):
    """What a transfer attempt's meta.json adds to a training attempt's (and the learning curve it is scored on)."""

    source_cycle: int
    source_behavior: str
    target: str
    intervention: str
    return_history: list
    source_checkpoint: str | None = None
    seed: int | None = None
    extra: dict = field(default_factory=dict)


_ROBOT_KEYS = {"name": (str,), "obs_dim": (int,), "action_dim": (int,), "joint_names": (list,)}
_NETWORK_KEYS = {"obs_dim": (int,), "act_dim": (int,), "depth": (int,), "width": (int,), "activation": (str,)}
_CURRICULUM_KEYS = {"name": (str,), "behaviors": (list,), "cycles": (int,)}


@dataclass(frozen=True)
class RunManifest(_Record):
    """The typed record of a run's manifest.json: what every app may rely on (other keys are kept in `extra`)."""

    schema_version: int
    kind: str
    status: str
    seed: int
    robot: dict
    network: dict
    curriculum: dict
    phases: tuple[PhaseRecord, ...]
    next_phase: int
    incoming: str | None
    transfer: TransferRecord | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: Any, where: str = "manifest.json") -> RunManifest:
        """Check kind and schema version first, then every required key and type (RunDirError naming the file)."""
        source = where
        where = f"{source}: manifest"
        check_keys(d, {"kind": (str,), "schema_version": (int,)}, where)
        if d["kind"] != RUN_KIND:
            raise RunDirError(f"{source}: not a selfexp run manifest (kind={d['kind']!r})")
        if d["schema_version"] not in READABLE_VERSIONS:
            raise RunDirError(
                f"{source}: run directory schema version {d['schema_version']} is not supported "
                f"(this selfexp reads versions {', '.join(map(str, READABLE_VERSIONS))})"
            )
        manifest = super().from_dict(d, where)
        check_keys(d["robot"], _ROBOT_KEYS, f"{where} robot")
        check_keys(d["network"], _NETWORK_KEYS, f"{where} network")
        check_keys(d["curriculum"], _CURRICULUM_KEYS, f"{where} curriculum")
        return manifest

    @property
    def is_transfer(self) -> bool:
        return self.transfer is not None

    @property
    def finished(self) -> bool:
        return self.status == "finished"
