# The training app: python launch/train.py [group=option ...] [key=value ...]
defaults:
  - train_schema
  - behavior@behaviors.walk: walk
  - behavior@behaviors.wiggle: wiggle
  - behavior@behaviors.bob: bob
  - curriculum: walk_wiggle_bob
  - network: mlp
  # after network: a robot's config may override it (Hydra expands later defaults first)
  - robot: quadruped
  - sac: default
  - plateau: default
  - logger: wandb
  - profile: demo
  # none, or what a transfer (source=...) does to its source model: freeze_self, freeze_task, lesion_self, ...
  - intervention: none
  # a robot's thresholds for a profile, e.g. robot_profile/hexapod_demo.yaml (after the profile, so they win)
  - optional robot_profile: ${robot}_${profile}
  - override hydra/job_logging: selfexp
  - override hydra/help: train
  - _self_

seed: 0
runs_root: runs
device: cpu

hydra:
  # no per-invocation .hydra/ in the run: the run keeps its own config.yaml, written once with its manifest,
  # so a refused command leaves every file of the run as it was
  output_subdir: null
  run:
    # deterministic, so rerunning the same command resumes the same run
    dir: ${runs_root}/${robot.name}/${curriculum.name}/${profile.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/multirun/${robot.name}-${curriculum.name}-${profile.name}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [robot, curriculum, profile, logger, hydra/launcher, runs_root]
  callbacks:
    # a refused command removes the folders Hydra made for it (selfexp/leftovers.py)
    new_folders:
      _target_: selfexp.leftovers.NewFolders

# watching a long run (selfexp/monitor.py): each new checkpoint analysed against the previous one in a
# low-priority worker, into <run>/monitor.jsonl and the dashboard; true | false | null (= on unless logger=none)
monitor:
  self: null
