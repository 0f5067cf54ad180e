# @package _global_
# The largest quadruped study a 2-core machine finishes in about 8 hours with two jobs side by side:
# `python launch/train.py -m +experiment=quadruped_study hydra/launcher=local_cores` (runs resume, so it
# may be stopped and rerun). The overnight profile cut to 6 cycles: 6 jobs x 18 phases, sized in
# docs/results.md.
defaults:
  - override /robot: quadruped
  - override /profile: overnight

profile:
  cycles: 6

study:
  name: quadruped_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0, 1, 2]
  tau: 0.7
  # null = 30 % of the cycles, as the paper's 15 of 50
  min_source_cycle: null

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
