# @package _global_
# The budget axis of the late-cycle study: one continual and one walk_only run at the overnight profile's
# per-phase budget (1000-step episodes, up to 164k env steps a phase) for 20 cycles, to see whether layer 2
# keeps a self and whether the persistence gap separates when each phase trains longer than the demo's.
# `python launch/train.py -m +experiment=quadruped_late_budget_study hydra/launcher=local_cores`; runs resume.
defaults:
  - override /robot: quadruped
  - override /profile: overnight

profile:
  cycles: 20

study:
  name: quadruped_late_budget_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only]
  seeds: [0]
  tau: 0.7
  min_source_cycle: 16

hydra:
  sweeper:
    # the conditions and seeds come from the study block above (selfexp.study's resolver)
    params:
      seed: ${selfexp.sweep:${study.seeds}}
      curriculum: ${selfexp.sweep:${study.continual},${study.controls}}
  run:
    dir: ${runs_root}/studies/${study.name}/${curriculum.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/studies/${study.name}
    subdir: ${curriculum.name}/seed_${seed}
