"""Run directories an older selfexp wrote (commit b4d0a2f, tests/data/runs_b4d0a2f/README.md) are read by all
three apps: the typed run contract, the analysis, the replay's record mode and the training app's resume."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
from pathlib import Path

import pytest

from selfexp import rundir
from selfexp.records import (
    AttemptRecord,
    PhaseRecord,
    RunManifest,
    TransferEntry,
    TransferMeta,
    TransferRecord,
)

OLD = Path(__file__).resolve().parent / "data" / "runs_b4d0a2f"
CONF = Path(__file__).resolve().parents[1] / "conf"
RUNS = ("smoke", "killed", "freeze_self", "freeze_task")
TRANSFERS = ("freeze_self", "freeze_task")
# the overrides the old runs were trained with (README.md beside them)
TRAINED_WITH = ("profile=smoke", "logger=none", "network.width=32")


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def _digests(run: Path) -> dict[str, str]:
    return {
        str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((run / "phases").rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("name", RUNS)
def test_every_old_manifest_and_meta_reads_as_typed_records(name):
    run = OLD / name
    d = _json(run / rundir.MANIFEST)
    m = rundir.read_run(run)
    assert isinstance(m, RunManifest) and m.to_dict() == d
    assert m.schema_version == 2 and m.robot["name"] == "quadruped" and m.network["width"] == 32
    assert all(isinstance(p, PhaseRecord) for p in m.phases)
    assert all(isinstance(a, AttemptRecord) and a.seed is not None for p in m.phases for a in p.attempts)
    assert [p.index for p in m.phases] == list(range(len(m.phases)))
    # every attempt folder on disk is one the manifest lists, and each reads with its meta.json
    listed = {a.checkpoint for p in m.phases for a in p.attempts}
    on_disk = {str(p.parent.relative_to(run)) for p in (run / "phases").glob("*/meta.json")}
    assert listed == on_disk
    every = rundir.checkpoints(run, status=None)
    assert [str(c.path.relative_to(run)) for c in every] == [
        a.checkpoint for p in m.phases for a in p.attempts
    ]
    for c in every:
        assert (
            c.meta["phase"] == c.index and c.meta["behavior"] == c.behavior and c.meta["status"] == c.status
        )
    if name in TRANSFERS:
        t = m.transfer
        assert isinstance(t, TransferRecord) and m.is_transfer
        assert (t.intervention, t.family, t.source_run, t.budget_env_steps) == (name, "freeze", "smoke", 480)
        assert t.transfers == tuple(
            TransferEntry(f"phases/{p}", "walk")
            for p in ("p003_c01_walk_a0", "p004_c01_wiggle_a0", "p005_c01_bob_a0")
        )
        for c in every:
            meta = TransferMeta.from_dict(c.meta, f"{c.path}/meta.json:")
            assert (meta.target, meta.intervention, meta.source_cycle) == ("walk", name, 1)
            assert meta.to_dict() == c.meta
    else:
        assert m.transfer is None and not m.is_transfer
    expected = {"smoke": (True, 6), "killed": (False, 4)}.get(name, (True, 3))
    assert (m.finished, m.next_phase) == expected


def test_the_analysis_analyses_an_old_training_run(tmp_path):
    from selfexp.analysis import AnalysisConfig, run_analysis
    from selfexp.dashboard import LoggerConfig

    cfg = AnalysisConfig(
        runs=[str(OLD / "smoke")],
        num_states=400,
        bootstrap_resamples=0,
        progress=False,
        logger=LoggerConfig(backend="none"),
    )
    result = run_analysis(cfg, tmp_path / "out")
    stats = _json(tmp_path / "out" / "stats.json")
    (run,) = stats["runs"]
    assert (run["curriculum"], run["checkpoints"], run["transitions"]) == ("walk_wiggle_bob", 6, 5)
    assert stats["layers"] == ["hidden_0", "hidden_1"] and stats["taus"] == [0.7]
    assert "walk_wiggle_bob" in result.summary and (tmp_path / "out" / "report.html").is_file()


def test_the_analysis_pairs_old_transfer_runs(tmp_path):
    from selfexp.analysis import AnalysisConfig, run_analysis
    from selfexp.dashboard import LoggerConfig

    cfg = AnalysisConfig(
        runs=[str(OLD / n) for n in TRANSFERS],
        runs_root=str(OLD),
        progress=False,
        logger=LoggerConfig(backend="none"),
    )
    run_analysis(cfg, tmp_path / "out")
    out = _json(tmp_path / "out" / "interventions.json")
    assert sorted(r["intervention"] for r in out["runs"]) == list(TRANSFERS)
    assert {r["source_run"] for r in out["runs"]} == {"smoke"}
    assert out["pairs"] == 3
    with open(tmp_path / "out" / "pairs.csv", newline="") as f:
        pairs = list(csv.DictReader(f))
    assert sorted(p["transition"] for p in pairs) == ["bob→walk", "walk→walk", "wiggle→walk"]
    assert {(p["comparison"], p["source_run"]) for p in pairs} == {("freeze_self_vs_freeze_task", "smoke")}


def test_record_mode_writes_a_tape_from_an_old_checkpoint(tmp_path):
    from selfexp.hardware.config import RecordConfig
    from selfexp.hardware.record import record
    from selfexp.hardware.tape import load_tape

    lines: list[str] = []
    cfg = RecordConfig(source=str(OLD / "smoke"), phase="last", steps=60)
    path, tape, _, _ = record(cfg, str(tmp_path / "t.npz"), log=lines.append)
    back = load_tape(path)
    assert back.meta["source_checkpoint"] == str((OLD / "smoke" / "phases" / "p005_c01_bob_a0").resolve())
    assert back.num_frames == tape.num_frames and 1 <= back.num_frames <= 60
    assert back.joint_names == tuple(_json(OLD / "smoke" / rundir.MANIFEST)["robot"]["joint_names"])
    # the rollout ran in the env the old run saved, not today's defaults
    assert back.meta["env"]["source"] == str(OLD / "smoke" / "config.yaml")
    assert any(line.startswith(f"wrote {path}") for line in lines)


def _runner(run: Path, lines: list[str], *overrides: str):
    """The training app's experiment for `run`, with the config composed as launch/train.py composes it."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for

    register_configs()
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("train", overrides=[*TRAINED_WITH, *overrides]))
    return experiment_for(cfg, run, echo=lines.append)


def test_an_old_killed_run_resumes_and_finishes(tmp_path):
    run = shutil.copytree(OLD / "killed", tmp_path / "killed")
    before = _json(run / rundir.MANIFEST)
    kept = _digests(run)
    lines: list[str] = []
    _runner(run, lines).run()
    assert f"selfexp: resuming {run} at phase 4/6" in lines
    after = rundir.read_run(run)
    assert after.finished and after.next_phase == 6
    assert [p.to_dict() for p in after.phases[:4]] == before["phases"], "the old phases are kept as they were"
    assert [(p.cycle, p.behavior) for p in after.phases[4:]] == [(1, "wiggle"), (1, "bob")]
    # the old checkpoints are untouched, and the new ones are whole
    now = _digests(run)
    assert {k: now[k] for k in kept} == kept
    new = [c for c in rundir.checkpoints(run) if c.index >= 4]
    assert [c.name for c in new] == ["p004_c01_wiggle_a0", "p005_c01_bob_a0"]
    for c in new:
        rundir.load_actor(c.path, after)


def test_an_old_finished_run_says_it_is_finished(tmp_path):
    run = shutil.copytree(OLD / "smoke", tmp_path / "smoke")
    manifest = (run / rundir.MANIFEST).read_bytes()
    lines: list[str] = []
    _runner(run, lines).run()
    assert f"selfexp: run already finished (6 phases): {run}" in lines
    assert (run / rundir.MANIFEST).read_bytes() == manifest and _digests(run) == _digests(OLD / "smoke")


def test_an_old_finished_transfer_run_says_it_is_finished(tmp_path, monkeypatch):
    for name in ("smoke", "freeze_self"):
        shutil.copytree(OLD / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)  # the transfer names its source relatively, as it was launched
    run = tmp_path / "freeze_self"
    manifest = (run / rundir.MANIFEST).read_bytes()
    lines: list[str] = []
    transfer = ("+experiment=freeze", "intervention=freeze_self", "source=smoke", "transfer.targets=[walk]")
    _runner(run, lines, *transfer, "transfer.min_source_cycle=1").run()
    assert f"selfexp: run already finished (3 phases): {run}" in lines
    assert (run / rundir.MANIFEST).read_bytes() == manifest and _digests(run) == _digests(OLD / "freeze_self")
