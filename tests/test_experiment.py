"""One experiment object for every kind of run: the plans it runs and the run callbacks it calls."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from selfexp import rundir
from selfexp.seeds import phase_seed, transfer_seed

ROOT = Path(__file__).resolve().parents[1]


def _cfg(*overrides: str):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs

    register_configs()
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        return OmegaConf.to_object(compose("train", overrides=["profile=smoke", "logger=none", *overrides]))


def test_a_curriculum_plan_lists_every_phase_with_its_seeds_and_carries_its_kept_attempts():
    from selfexp.training.plan import INCOMING, curriculum_plan

    cfg = _cfg("seed=3", "profile.cycles=4", "plateau.max_retries=2")
    plan = curriculum_plan(cfg)
    assert plan.total == 12 and plan.behaviors == ["walk", "wiggle", "bob"]
    assert plan.curriculum == {
        "name": "walk_wiggle_bob", "behaviors": ["walk", "wiggle", "bob"], "cycles": 4, "control": False,
        "carry": cfg.sac.carry,
    }  # fmt: skip
    last = plan.phases[-1]
    assert (last.index, last.cycle, last.position, last.behavior) == (11, 3, 2, "bob")
    assert last.seeds == tuple(phase_seed(3, 3, 2, a, cfg.seeding) for a in range(3))
    assert all(p.start == INCOMING and p.carries and p.budget is None for p in plan.phases)
    assert plan.extra == {}


@pytest.mark.slow
def test_a_transfer_plan_starts_each_phase_from_its_source_checkpoint_and_carries_nothing(smoke_run):
    from selfexp.training.env import probe_env
    from selfexp.training.transfer_plan import INTERVENTION_FILE, read_source, transfer_plan

    cfg = _cfg("+experiment=freeze", f"source={smoke_run}", "seed=1", "transfer.min_source_cycle=1")
    source = read_source(cfg)
    plan = transfer_plan(cfg, source, probe_env(cfg, source.transfers[0].target).network_spec(cfg))
    assert plan.total == len(source.transfers) > 0
    assert plan.behaviors == [t.target for t in source.transfers]
    assert rundir.TransferRecord.from_dict(plan.extra["transfer"], "plan").seed == 1
    for phase, t in zip(plan.phases, source.transfers, strict=True):
        assert phase.start == t.source.path and t.source.cycle == 1 and not phase.carries
        assert phase.seeds == (transfer_seed(1, t.source.index, t.target_position, 0),)
        assert phase.budget == cfg.profile.transfer_steps and len(phase.callbacks) == 1
        assert phase.files[INTERVENTION_FILE]["source_checkpoint"] == t.source_rel


class Recorder:
    """A run callback that writes down what the experiment told it, in order."""

    def __init__(self):
        self.calls: list[str] = []

    def on_start(self, experiment, manifest):
        self.calls.append(f"start@{manifest['next_phase']}")

    def after_phase(self, manifest):
        self.calls.append(f"phase{manifest['next_phase'] - 1}")

    def on_phases_done(self, manifest):
        self.calls.append(f"done:{manifest['status']}")

    def on_finished(self, manifest):
        self.calls.append(f"finished:{rundir.read_run(self.run_dir).status}")

    def close(self, wait):
        self.calls.append(f"close(wait={wait})")


def _experiment(cfg, run_dir: Path, recorder: Recorder):
    from selfexp.training.env import probe_env
    from selfexp.training.experiment import Experiment
    from selfexp.training.plan import curriculum_plan

    recorder.run_dir = run_dir
    env = probe_env(cfg, cfg.curriculum.behaviors[0])
    return Experiment(cfg, run_dir, curriculum_plan(cfg), env, callbacks=[recorder], echo=lambda *a: None)


@pytest.mark.slow
def test_run_callbacks_hear_the_start_every_phase_the_end_and_a_close(tmp_path):
    cfg = _cfg("curriculum=walk_only", "profile.cycles=1", "plateau.max_steps=480")  # walk x 3
    rec = Recorder()
    manifest = _experiment(cfg, tmp_path / "run", rec).run()
    assert manifest["status"] == "finished" and len(manifest["phases"]) == 3
    phases = ["phase0", "phase1", "phase2"]
    assert rec.calls == ["start@0", *phases, "done:running", "finished:finished", "close(wait=False)"]


@pytest.mark.slow
def test_a_failed_phase_closes_the_callbacks_without_waiting_and_the_run_resumes(tmp_path, monkeypatch):
    from selfexp.training.experiment import Experiment

    cfg = _cfg("curriculum=walk_only", "profile.cycles=1", "plateau.max_steps=480")  # walk x 3
    train = Experiment.train_attempt
    calls = {"n": 0}

    def second_fails(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("the second phase broke")
        return train(self, *args, **kwargs)

    monkeypatch.setattr(Experiment, "train_attempt", second_fails)
    rec = Recorder()
    with pytest.raises(RuntimeError, match="second phase"):
        _experiment(cfg, tmp_path / "run", rec).run()
    assert rec.calls == ["start@0", "phase0", "close(wait=False)"]
    assert rundir.read_run(tmp_path / "run").next_phase == 1

    monkeypatch.setattr(Experiment, "train_attempt", train)
    again = Recorder()
    manifest = _experiment(cfg, tmp_path / "run", again).run()
    assert again.calls[:3] == ["start@1", "phase1", "phase2"] and manifest["status"] == "finished"
    # the second phase started from the first's kept attempt
    meta = json.loads((tmp_path / "run" / manifest["phases"][1]["checkpoint"] / "meta.json").read_text())
    assert meta["incoming"] == manifest["phases"][0]["checkpoint"]


@pytest.mark.slow
def test_a_resume_with_fewer_cycles_than_the_run_has_trained_is_refused(smoke_run, tmp_path):
    """A killed 3-cycle run with 6 phases done, resumed by a 1-cycle command, is refused: before the
    check, it was marked finished at 6 phases of a 3-cycle curriculum."""
    from selfexp.training.env import probe_env
    from selfexp.training.plan import curriculum_plan
    from selfexp.training.resume import RunConfigMismatch, check_resume

    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    m = rundir.read_manifest(run)
    m["status"], m["curriculum"]["cycles"] = "running", 3
    rundir.write_manifest(run, m)
    cfg = _cfg("profile.cycles=1")
    spec = probe_env(cfg, "walk").network_spec(cfg)
    with pytest.raises(RunConfigMismatch, match=r"trained 6 phases, more than this command's 3 .*at least 3"):
        check_resume(run, cfg, curriculum_plan(cfg), robot="quadruped", spec=spec)
    found = check_resume(
        run, _cfg("profile.cycles=3"), curriculum_plan(_cfg("profile.cycles=3")), robot="quadruped", spec=spec
    )
    assert found is not None and found[0]["next_phase"] == 6
