# hardware_replay/play.py: stream a joint-angle tape to bus servos (mode=play) or record one (mode=record).
# Schema: selfexp/hardware/config.py (ReplayAppConfig); a misspelt key fails at start-up.
defaults:
  - replay_schema
  - override hydra/help: replay
  - _self_

# play (default) or record
mode: play
# play: tape to stream, empty = the bundled demo tape; record: output path, empty = <run>/tapes/<checkpoint>.npz
tape: ""
# servo calibration YAML; empty = the bundled example for quadruped_hw (selfexp/data/); record checks the tape against it
calibration: ""
# /dev/ttyUSB0, a pseudo-terminal, or a pyserial URL; empty = the simulated servo chain
port: ""
baud: 115200
# frames per second to the servos; null = the tape's own rate (1/dt)
rate_hz: null
# move time sent with each frame; null = one frame period
move_time_ms: null
# one synchronised start per frame (wait-writes + broadcast MOVE_START)
sync: true
# wait for every servo to reach its command (feedback.tolerance_counts) before the next frame
wait_feedback: false
# seconds of the slow ramp from the read positions to the first frame
ramp_s: 1.0
live: true

bus:
  timeout_s: 0.05
  retries: 1

feedback:
  tolerance_counts: 15
  timeout_s: 0.25
  monitor_every: 10

safety:
  # per-servo change bound between consecutive frames (counts; 40 = 9.6 deg)
  max_step_counts: 40
  # refuse | clamp
  on_violation: refuse
  min_voltage_v: 6.0
  max_temperature_c: 70

sim:
  start_offset_counts: 20
  seed: 0

record:
  # run directory or checkpoint folder; the rollout's env settings come from the run's saved config
  source: ""
  # last | phase index | checkpoint folder name
  phase: last
  steps: 1000
  seed: 0
  hardware_robot: quadruped_hw

hydra:
  run:
    dir: outputs/replay/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
  callbacks:
    # a refused command removes the folders Hydra made for it (selfexp/leftovers.py)
    new_folders:
      _target_: selfexp.leftovers.NewFolders
