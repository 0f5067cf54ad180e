# @package _global_
# The paper's regime on a CPU: the demo profile run for 20 cycles (60 phases a run), 4 continual and 4 walk_only
# seeds, the statistics from source cycle 16 on as the paper's (its notebooks' rule "source cycle > 15").
# `python launch/train.py -m +experiment=quadruped_late_study hydra/launcher=local_cores`; runs resume, so the
# same command continues a stopped study. The demo budget because it reaches the late cycles in about an hour
# of one core per run (docs/results.md gives the measured times); seeds vary slowest in the sweep below, so a
# study stopped early holds whole continual/control pairs.
defaults:
  - override /robot: quadruped
  - override /profile: demo

profile:
  cycles: 20

study:
  name: quadruped_late_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0, 1, 2, 3]
  tau: 0.7
  min_source_cycle: 16

hydra:
  sweeper:
    # the conditions and seeds come from the study block above (selfexp.study's resolver); seed first, so the
    # jobs come as pairs of one seed's continual run and its control
    params:
      seed: ${selfexp.sweep:${study.seeds}}
      curriculum: ${selfexp.sweep:${study.continual},${study.controls}}
  run:
    # a single job of the study (e.g. one seed rerun without -m) lands in the same tree
    dir: ${runs_root}/studies/${study.name}/${curriculum.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/studies/${study.name}
    subdir: ${curriculum.name}/seed_${seed}
