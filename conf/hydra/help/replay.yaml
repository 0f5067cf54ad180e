# --help of hardware_replay/play.py (no config groups of its own: the training groups are not listed)
app_name: hardware_replay/play.py
header: |
  ${hydra.help.app_name}: stream a joint-angle tape to Hiwonder bus servos, with per-step and absolute
  safety bounds and torque off on exit (mode=play; the simulated servo chain when no port is given),
  or record a tape from a training checkpoint in simulation (mode=record).
footer: |
  python hardware_replay/play.py --cfg job shows every key; docs/hardware_replay.md explains them.
template: |
  ${hydra.help.header}
  Usage: python hardware_replay/play.py [key=value ...]
    python hardware_replay/play.py                                  the demo tape on the simulated bus
    python hardware_replay/play.py mode=record record.source=runs/<run> record.phase=last
    python hardware_replay/play.py tape=T.npz calibration=C.yaml port=/dev/ttyUSB0

  == Keys changed most ==
    mode=play              play or record
    tape=...               the tape to play (record: where to write it)
    calibration=...        servo calibration YAML; empty = the bundled example
    port=...               /dev/ttyUSB0, a pty or a pyserial URL; empty = the simulated servo chain
    rate_hz=null           frames per second; null = the tape's own rate
    safety.on_violation=refuse   or clamp
    record.source=...      run directory or checkpoint folder to record from

  == Flags ==
    --cfg job        print the composed config instead of running
    --hydra-help     all of Hydra's flags

  ${hydra.help.footer}
