# @package _global_
# The demo beside its control, in minutes: `python launch/train.py -m +experiment=quadruped_demo_study`
# (add hydra/launcher=local_cores to run the two jobs side by side); analysed as one study.
defaults:
  - override /robot: quadruped
  - override /profile: demo

study:
  name: quadruped_demo_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0]
  tau: 0.7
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
