# @package _global_
# The largest quadruped study that one 3-hour working session of a 2-core machine finishes with its analysis:
# the demo profile run for 4 cycles (12 phases a run), 3 continual and 3 walk_only seeds, two jobs side by side
# (`python launch/train.py -m +experiment=quadruped_short_study hydra/launcher=local_cores`). Runs resume and
# profile.cycles extends them, so `profile.cycles=6` on the same command continues the same runs.
defaults:
  - override /robot: quadruped
  - override /profile: demo

profile:
  cycles: 4

study:
  name: quadruped_short_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0, 1, 2]
  tau: 0.7
  # null = 30 % of the cycles (cycle 1 on for 4 cycles)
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
