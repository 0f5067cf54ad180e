"""Every option of every config group composes into the typed schema; typos fail at composition."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from selfexp.config import CurriculumConfig, TrainConfig, register_configs
from selfexp.study import register_resolvers

CONF = Path(__file__).resolve().parents[1] / "conf"
register_configs()
register_resolvers()


def _compose(*overrides: str) -> TrainConfig:
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=list(overrides))
    return OmegaConf.to_object(cfg)


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "override",
    [
        f"{g}={o}"
        for g in ("robot", "curriculum", "network", "sac", "plateau", "logger", "profile", "robot_profile")
        for o in _options(g)
    ],
)
def test_every_group_option_composes(override):
    group, option = override.split("=")
    # a robot profile is chosen as ${robot}_${profile}: it composes with its own robot
    robot = [f"robot={option.split('_')[0]}"] if group == "robot_profile" else []
    tc = _compose(*robot, override)
    assert isinstance(tc, TrainConfig)


def test_defaults_are_the_demo_on_the_quadruped():
    tc = _compose()
    assert tc.robot.name == "quadruped" and tc.curriculum.behaviors == ["walk", "wiggle", "bob"]
    assert tc.profile.name == "demo" and tc.network.width == 150 and tc.sac.carry == "actor"
    assert tc.behaviors["wiggle"].weights["yaw_rate"] == 2.0


def test_train_config_built_in_python_takes_the_conf_behaviours_its_curriculum_names():
    """`TrainConfig()` (the Python API) is a quadruped run of walk_wiggle_bob with the same behaviours as the app's
    default composition; a behaviour that is neither configured nor built in is still refused."""
    tc = TrainConfig()
    assert tc.behaviors == {k: v for k, v in _compose().behaviors.items() if k in ("walk", "wiggle", "bob")}
    with pytest.raises(ValueError, match=r"uses behaviour\(s\) \['hop'\] that have no config"):
        TrainConfig(curriculum=CurriculumConfig(name="walk_hop", behaviors=["walk", "hop"]))


def test_paper_profile_holds_the_paper_settings():
    tc = _compose("profile=paper")
    assert tc.profile.num_envs == 8192 and tc.profile.batch_size == 32768 and tc.profile.cycles == 50
    assert tc.plateau.min_steps == 250_000_000 and tc.plateau.max_steps == 1_500_000_000
    assert tc.plateau.window_episodes == 50_000 and tc.plateau.min_return == 500.0


def test_paper_profile_does_one_update_per_vector_step_as_the_authors_code_did():
    """profile.updates_per_step counts updates per vector step (steps_per_batch of them per collector batch):
    `profile=paper` does 1 per step of all 8192 worlds, and profile.updates_per_step=32 gives the paper's text."""
    tc = _compose("profile=paper")
    assert tc.profile.steps_per_batch == 1 and tc.profile.updates_per_step == 1.0
    assert tc.sac.compile  # the update reads nothing on the host only compiled (docs/gpu.md)
    assert _compose("profile=paper", "profile.updates_per_step=32").profile.updates_per_step == 32.0


def test_controls_run_as_many_phases_per_cycle_as_the_continual_curriculum():
    continual = len(_compose().curriculum.behaviors)
    for c in ("walk_only", "wiggle_only", "bob_only"):
        cur = _compose(f"curriculum={c}").curriculum
        assert len(cur.behaviors) == continual and cur.is_control


def test_unknown_keys_fail_at_composition():
    with pytest.raises(ConfigCompositionException):
        _compose("sac.gama=0.9")
    with pytest.raises(ConfigCompositionException):
        _compose("profile.num_env=3")


@pytest.mark.parametrize(("launcher", "plugin"), [("local_cores", "hydra_joblib_launcher"),
                                                  ("slurm", "hydra_submitit_launcher")])  # fmt: skip
def test_shipped_launcher_configs_compose(launcher, plugin):
    pytest.importorskip(f"hydra_plugins.{plugin}")
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert plugin in cfg.hydra.launcher._target_


def test_every_robot_profile_specialisation_names_a_robot_and_a_profile():
    # train.yaml selects robot_profile/<robot>_<profile>.yaml: a misnamed file would silently never apply
    pairs = {f"{r}_{p}" for r in _options("robot") for p in _options("profile")}
    assert set(_options("robot_profile")) <= pairs


def test_the_hexapod_brings_its_own_network_and_demo_thresholds():
    tc = _compose("robot=hexapod", "curriculum=walk_wiggle_bob")
    assert (tc.network.depth, tc.network.width) == (2, 250)
    quadruped = _compose().plateau
    for b in ("walk", "wiggle", "bob"):
        assert tc.plateau.pass_return_for(b) != quadruped.pass_return_for(b)
    # the command line still wins over the robot's choices
    assert _compose("robot=hexapod", "network=mlp").network.width == 150
    assert (
        _compose("robot=hexapod", "plateau.pass_return_by_behavior.walk=50").plateau.pass_return_for("walk")
        == 50
    )


def _compose_hydra(*overrides: str):
    with initialize_config_dir(str(CONF), version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=True)


# the study presets (the transfer presets, freeze and lesion, have no study block)
_STUDIES = [
    n for n in _options("experiment") if "\nstudy:" in (CONF / "experiment" / f"{n}.yaml").read_text()
]


@pytest.mark.parametrize("name", _STUDIES)
def test_every_study_preset_composes_and_sweeps_its_own_conditions_and_seeds(name):
    tc = _compose(f"+experiment={name}")
    study = tc.study
    assert study.name == name and study.robot == tc.robot.name, (
        "the study's robot restates the preset's default"
    )
    continual = _compose(f"curriculum={study.continual}").curriculum
    assert not continual.is_control
    for c in study.controls:
        cur = _compose(f"curriculum={c}").curriculum
        assert cur.is_control and len(cur.behaviors) == len(continual.behaviors), c
    cfg = _compose_hydra(f"+experiment={name}")
    params = cfg.hydra.sweeper.params
    assert params.curriculum.split(",") == study.curricula
    assert [int(s) for s in params.seed.split(",")] == study.seeds
    assert cfg.hydra.sweep.dir == f"runs/studies/{name}"


def test_study_presets_size_and_settings():
    demo = _compose("+experiment=quadruped_demo_study")
    assert demo.profile.name == "demo" and demo.study.seeds == [0] and demo.study.controls == ["walk_only"]
    overnight = _compose("+experiment=quadruped_study")
    assert overnight.profile.name == "overnight" and overnight.profile.cycles == 6
    assert len(overnight.study.seeds) >= 3
    hexapod = _compose("+experiment=hexapod_study")
    assert hexapod.network.width == 250 and hexapod.study.tau == 0.55
    paper = _compose("+experiment=paper_study")
    assert paper.profile.name == "paper" and len(paper.study.seeds) == 10
    # the command line still wins over a preset
    assert _compose("+experiment=quadruped_study", "profile=smoke").profile.name == "smoke"


def test_a_bad_study_block_fails_with_one_line_naming_the_key():
    with pytest.raises(ValueError, match=r"study.controls=\['walk_wiggle_bob'\]"):
        _compose("+experiment=quadruped_demo_study", "study.controls=[walk_wiggle_bob]")
    with pytest.raises(ConfigCompositionException):
        _compose("+experiment=quadruped_demo_study", "study.seed=[1]")


@pytest.mark.parametrize(("launcher", "plugin"), [("local_cores", "hydra_joblib_launcher"),
                                                  ("slurm", "hydra_submitit_launcher")])  # fmt: skip
def test_study_preset_composes_with_the_shipped_launchers(launcher, plugin):
    pytest.importorskip(f"hydra_plugins.{plugin}")
    cfg = _compose_hydra("+experiment=quadruped_study", f"hydra/launcher={launcher}")
    assert plugin in cfg.hydra.launcher._target_ and cfg.study.name == "quadruped_study"
    assert cfg.hydra.sweep.dir == "runs/studies/quadruped_study"
