"""The training app: `python launch/train.py [robot=hexapod] [curriculum=walk_only] [-m seed=0-9]`."""

import sys

import hydra
from omegaconf import DictConfig

from selfexp import interrupt
from selfexp.config import register_configs
from selfexp.study import register_resolvers
from selfexp.sweeps import app_argv
from selfexp.training.app import train

register_configs()
register_resolvers()


@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    train(cfg)


if __name__ == "__main__":
    sys.argv = app_argv(sys.argv)
    if {"-m", "--multirun"} & set(sys.argv):
        interrupt.end_jobs_on_sigterm()  # a sweep's jobs end with it, whichever launcher runs them
    main()
