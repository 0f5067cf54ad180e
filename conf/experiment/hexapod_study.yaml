# @package _global_
# The design card's robot at demo scale, against its walk-only control:
# `python launch/train.py -m +experiment=hexapod_study hydra/launcher=local_cores`. The hexapod brings its
# own network (2 x 250) and demo thresholds (conf/robot/hexapod.yaml, conf/robot_profile/hexapod_demo.yaml).
defaults:
  - override /robot: hexapod
  - override /profile: demo

study:
  name: hexapod_study
  robot: hexapod
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0, 1, 2]
  # the paper's tau for the hexapod
  tau: 0.55
  # with 2 cycles only the cycle 0 -> 1 transitions exist
  min_source_cycle: 0

hydra:
  sweeper:
    # the conditions and seeds come from the study block above (selfexp.study's resolver)
    params:
      curriculum: ${selfexp.sweep:${study.continual},${study.controls}}
      seed: ${selfexp.sweep:${study.seeds}}
  run:
    # a single job of the study (e.g. one seed rerun without -m) lands in the same tree
    dir: ${runs_root}/studies/${study.name}/${curriculum.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/studies/${study.name}
    subdir: ${curriculum.name}/seed_${seed}
