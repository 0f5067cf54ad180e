"""Analysis app: `python analysis/run.py [runs=[...]] [tau=0.7] [+experiment=NAME] [-m tau=0.5,0.55,...]`."""

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from selfexp.analysis.cli import run_job
from selfexp.analysis.config import register_configs
from selfexp.analysis.study import experiment_argv
from selfexp.sweeps import app_argv

register_configs()


@hydra.main(config_path="../conf", config_name="analysis", version_base="1.3")
def main(cfg: DictConfig) -> None:
    """Analyse the configured runs (or a study's) into this job's output folder."""
    hc = HydraConfig.get()
    conf_dir = next(s.path for s in hc.runtime.config_sources if s.provider == "main")
    run_job(cfg, hc.runtime.output_dir, conf_dir, list(hc.overrides.task), hc.job.name)


if __name__ == "__main__":
    sys.argv = experiment_argv(app_argv(sys.argv))
    main()
