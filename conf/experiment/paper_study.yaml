# @package _global_
# The paper's quadruped study (Table S8, S9) for a GPU cluster, e.g.
# `python launch/train.py -m +experiment=paper_study device=cuda hydra/launcher=slurm`. The paper ran 10 continual
# seeds and 8 per control; a Cartesian sweep gives every condition the same seeds, so all get 10.
defaults:
  - override /robot: quadruped
  - override /profile: paper

study:
  name: paper_study
  robot: quadruped
  continual: walk_wiggle_bob
  controls: [walk_only, wiggle_only, bob_only]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  tau: 0.7
  # the paper's statistics start at cycle 15 of 50
  min_source_cycle: 15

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
