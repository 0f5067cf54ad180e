"""Record a joint-angle tape from a checkpoint in simulation, or stream one safely to Hiwonder bus servos.

python hardware_replay/play.py                                   # demo tape on the simulated bus
python hardware_replay/play.py tape=T.npz calibration=C.yaml port=/dev/ttyUSB0
python hardware_replay/play.py mode=record record.source=runs/<run> record.phase=last
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from selfexp.hardware import app
from selfexp.hardware.config import ReplayAppConfig  # registers `replay_schema`


@hydra.main(config_path="../conf", config_name="replay", version_base="1.3")
def main(cfg: DictConfig) -> None:
    config: ReplayAppConfig = OmegaConf.to_object(cfg)
    code = app.run(config)
    if code:
        sys.exit(code)


if __name__ == "__main__":
    main()
