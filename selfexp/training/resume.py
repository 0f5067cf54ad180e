"""Whether a command may continue the run in its directory, and the manifest it continues: the same robot,
network, plan and seed, and no setting changed that changes what the run trains (RESUMABLE_KEYS may change; each
change is recorded in the manifest's `accepted_changes`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from selfexp import rundir
from selfexp.config import TrainConfig
from selfexp.policy import NetworkSpec
from selfexp.training.plan import RunPlan


class RunConfigMismatch(ValueError):
    """The run directory holds a run of another robot, network, curriculum or seed."""


# settings a resume may change: where and how the job runs, not what it trains (profile.cycles extends the run)
RESUMABLE_KEYS = (
    "logger",
    "runs_root",
    "device",
    "profile.cycles",
    "profile.threads",
    "profile.log_every",
    "profile.keep_cores_awake",
    "profile.compile_env",
    "sac.compile",
    "sac.compile_backend",
    "sac.vmap_qnets",
    "monitor",
)
# what a run whose saved config predates a key did, where that is not the key's default (runs made before
# `seeding` existed used the authors' rule); any other key a run predates had its default's behaviour
_LEGACY_VALUES = {"seeding": "authors"}


def _schema_defaults(cls: type = TrainConfig) -> dict[str, Any]:
    """The schema's default of every key, flattened (groups built from their own defaults)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.default_factory):
            out.update({f"{f.name}.{k}": v for k, v in _schema_defaults(f.default_factory).items()})
        elif f.default is not dataclasses.MISSING:
            out[f.name] = f.default
    return out


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
    return out


def _resumable(key: str) -> bool:
    return any(key == r or key.startswith(r + ".") for r in RESUMABLE_KEYS)


def config_changes(saved: dict, now: dict, accepted: list[dict] = ()) -> tuple[dict, dict]:
    """(refused, accepted) differences {key: [run's value, this command's value]} between a run's saved config
    (with the changes accepted on earlier resumes applied) and this command's."""
    before = _flatten(saved)
    for record in accepted:
        before.update({k: v[1] for k, v in record.get("changes", {}).items()})
    after = _flatten(now)
    defaults = {**_schema_defaults(), **_LEGACY_VALUES}
    refused, ok = {}, {}
    for key in sorted(set(before) | set(after)):
        old = before[key] if key in before else defaults.get(key)
        new = after.get(key)
        if old == new or (key not in before and new is None) or key not in after:
            continue  # equal, a key the run predates left at what it did, or a key this selfexp no longer has
        (ok if _resumable(key) else refused)[key] = [old, new]
    return refused, ok


def check_resume(
    run_dir: Path, cfg: TrainConfig, plan: RunPlan, *, robot: str, spec: NetworkSpec
) -> tuple[dict, dict] | None:
    """Refuse (RunDirError / RunConfigMismatch) a run directory this command may not continue; reads only.

    Returns (manifest, accepted setting changes) of an existing run, None for a new one."""
    if not rundir.is_run_dir(run_dir):
        return None
    m = rundir.read_manifest(run_dir)
    where = f"{run_dir}"
    rundir.check_compatible(m, robot=robot, network=spec, source=where)
    saved, now = m["curriculum"], plan.curriculum
    if saved["behaviors"] != now["behaviors"] or m["seed"] != cfg.seed:
        raise RunConfigMismatch(
            f"{where}: holds curriculum {saved['name']} {saved['behaviors']} seed {m['seed']}, not "
            f"{now['name']} {now['behaviors']} seed {cfg.seed}; use another runs_root or hydra.run.dir"
        )
    if m["status"] != "finished" and m["next_phase"] > plan.total:
        raise RunConfigMismatch(
            f"{where}: the run has trained {m['next_phase']} phases, more than this command's {plan.total} "
            f"(profile.cycles={now['cycles']}); resume with profile.cycles of at least {saved['cycles']}"
        )
    saved_config = rundir.read_train_config(run_dir)  # {} for a run without a saved config
    refused, accepted = config_changes(saved_config, dataclasses.asdict(cfg), m.get("accepted_changes", []))
    if saved_config and refused:
        diffs = "; ".join(f"{k}: run {v[0]!r}, now {v[1]!r}" for k, v in refused.items())
        raise RunConfigMismatch(
            f"{where}: this command's settings differ from the run's ({diffs}); resume with the run's "
            f"settings or use another hydra.run.dir (a resume may change: {', '.join(RESUMABLE_KEYS)})"
        )
    return m, (accepted if saved_config else {})


def continued_manifest(m: dict, accepted: dict, plan: RunPlan) -> dict:
    """The manifest of a run this command continues: a longer curriculum recorded, the accepted changes noted."""
    cycles = plan.curriculum["cycles"]
    if saved_cycles_differ := m["curriculum"]["cycles"] != cycles:
        # more cycles extend a run; the manifest records the new length
        m["curriculum"]["cycles"] = cycles
    unfinished = m["status"] != "finished" or m["next_phase"] < plan.total
    if accepted and unfinished:
        # what this resume changed, so the manifest says which settings each part of the run had
        m.setdefault("accepted_changes", []).append(
            {"at": rundir.now_iso(), "next_phase": m["next_phase"], "changes": accepted}
        )
    if saved_cycles_differ and m["status"] == "finished" and m["next_phase"] < plan.total:
        m["status"] = "running"
    return m
