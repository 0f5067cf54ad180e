# --help of analysis/run.py (Hydra's help template: ${selfexp.groups:...} lists a group's options)
app_name: analysis/run.py
header: |
  ${hydra.help.app_name}: find the self subnetwork in a run's checkpoints (co-activation graph, largest
  component), match it across phases, measure self and task persistence, and write figures and a report.
footer: |
  python analysis/run.py --cfg job shows the whole config; every key is documented in selfexp/analysis/config.py.
template: |
  ${hydra.help.header}
  Usage: python analysis/run.py [key=value ...] [-m tau=a,b,...]
    python analysis/run.py tau=0.7                            the newest sweep or run under runs_root
    python analysis/run.py +experiment=quadruped_demo_study   every run of a study, conditions compared
    python analysis/run.py runs=[runs/a,runs/b]               these runs or sweep folders
    python analysis/run.py checkpoints=[a.zip,b.zip] behaviors=[walk,wiggle] states=states.npy
                                                              your own checkpoints (docs/analysis.md)

  == Groups (group=option) ==
  ${selfexp.groups:variant,logger}

  == Keys changed most ==
    tau=0.7                |R| >= tau links two units (paper: 0.70 quadruped, 0.55 hexapod)
    runs=[...]             run directories or sweep folders; empty = the newest under runs_root
    runs_root=runs         where the training app wrote its runs; reports go to <runs_root>/analysis/
    layers=null            hidden layer indices; null = all
    min_source_cycle=null  transitions from this cycle on enter the statistics; null = 30 % of the cycles
    num_states=50000       shared reference states

  == Flags ==
    -m, --multirun   one analysis per value (-m tau=0.5,0.7 also gathers S1/S2)
    --cfg job        print the composed config instead of running
    --hydra-help     all of Hydra's flags

  ${hydra.help.footer}
