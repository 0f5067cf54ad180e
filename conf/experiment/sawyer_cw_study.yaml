# @package _global_
# The arm through Continual World's triplet A against its single-task controls, at demo scale:
# `python launch/train.py -m +experiment=sawyer_cw_study` (add hydra/launcher=local_cores for jobs side by side).
# Meta-World's own success rates per phase are in each run's manifest and phase metadata.
defaults:
  - override /robot: sawyer
  - override /profile: demo

study:
  name: sawyer_cw_study
  robot: sawyer
  continual: cw_triA
  controls: [hammer_only, faucet_close_only, peg_unplug_side_only]
  seeds: [0]
  # the authors' analysis tau for the arm (paper.tex:399, the notebook's TAU=0.90)
  tau: 0.9
  # one cycle at demo scale: no cycle-to-cycle transitions exist, only those within cycle 0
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
