# --help of launch/train.py (Hydra's help template: ${selfexp.groups:...} lists a group's options)
app_name: launch/train.py
header: |
  ${hydra.help.app_name}: train one SAC policy through a cyclic curriculum of behaviours (walk -> wiggle -> bob)
  and save a checkpoint per phase in a run directory; rerunning the same command resumes the run.
footer: |
  python launch/train.py --cfg job shows the whole composed config; --hydra-help shows Hydra's own help.
  The run directory's layout: docs/run_directory.md.
template: |
  ${hydra.help.header}
  Usage: python launch/train.py [group=option ...] [key=value ...] [-m key=a,b,...]
    python launch/train.py                                             the demo: quadruped, 2 cycles, minutes
    python launch/train.py robot=hexapod curriculum=walk_wiggle_bob -m seed=0-9     ten seeds
    python launch/train.py -m +experiment=quadruped_demo_study         a study: continual + controls x seeds
    ... hydra/launcher=local_cores                                     the jobs of a sweep side by side

  == Groups (group=option) ==
  ${selfexp.groups:robot,curriculum,network,profile,sac,plateau,logger,hydra/launcher}
  and the study presets, added with +experiment=NAME:
  ${selfexp.groups:experiment}

  == Keys changed most ==
    seed=0                 the run's seed (seed=0-9 sweeps ten with -m)
    runs_root=runs         where run directories go
    device=cpu             cuda for the learner on a GPU
    profile.cycles=2       curriculum cycles; profile.num_envs, profile.max_episode_steps: the budgets
    plateau.pass_return_by_behavior.walk=150   a phase below this return is retried (plateau.max_retries)
    sac.carry=actor        actor (the paper) or actor_critic (the authors' code)
    logger=csv             or wandb (offline without credentials), none

  == Flags ==
    -m, --multirun   run a sweep (key=a,b,c or seed=0-9) as one job per value
    --cfg job        print the composed config instead of running
    --hydra-help     all of Hydra's flags

  ${hydra.help.footer}
