"""Analysis app: `python analysis/run.py [runs=[...]] [tau=0.7] [variant=authors_code] [-m tau=0.5,0.55,...]`."""

import logging
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from selfexp.analysis import AnalysisError, run_analysis
from selfexp.analysis.config import register_configs
from selfexp.rundir import RunDirError
from selfexp.sweeps import app_argv

register_configs()
log = logging.getLogger("selfexp.analysis")


@hydra.main(config_path="../conf", config_name="analysis", version_base="1.3")
def main(cfg: DictConfig) -> None:
    """Convert the composed config to its dataclass and analyse into this job's output folder."""
    try:
        result = run_analysis(OmegaConf.to_object(cfg), HydraConfig.get().runtime.output_dir)
    except (AnalysisError, RunDirError) as exc:
        sys.exit(f"analysis: {exc}")
    log.info(f"analysis: wrote {result.output_dir / 'report.html'}")


if __name__ == "__main__":
    sys.argv = app_argv(sys.argv)
    main()
