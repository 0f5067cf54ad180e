"""Every option of every config group composes into the typed schema; typos fail at composition."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from selfexp.config import TrainConfig, register_configs

CONF = Path(__file__).resolve().parents[1] / "conf"
register_configs()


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
        for g in ("robot", "curriculum", "network", "sac", "plateau", "logger", "profile")
        for o in _options(g)
    ],
)
def test_every_group_option_composes(override):
    tc = _compose(override)
    assert isinstance(tc, TrainConfig)


def test_defaults_are_the_demo_on_the_quadruped():
    tc = _compose()
    assert tc.robot.name == "quadruped" and tc.curriculum.behaviors == ["walk", "wiggle", "bob"]
    assert tc.profile.name == "demo" and tc.network.width == 150 and tc.sac.carry == "actor"
    assert tc.behaviors["wiggle"].weights["yaw_rate"] == 2.0


def test_paper_profile_holds_the_paper_settings():
    tc = _compose("profile=paper")
    assert tc.profile.num_envs == 8192 and tc.profile.batch_size == 32768 and tc.profile.cycles == 50
    assert tc.plateau.min_steps == 250_000_000 and tc.plateau.max_steps == 1_500_000_000
    assert tc.plateau.window_episodes == 50_000 and tc.plateau.min_return == 500.0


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
                                                  ("slurm", "hydra_submitit_launcher"),
                                                  ("ray_cluster", "hydra_ray_launcher")])  # fmt: skip
def test_shipped_launcher_configs_compose(launcher, plugin):
    pytest.importorskip(f"hydra_plugins.{plugin}")
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert plugin in cfg.hydra.launcher._target_
