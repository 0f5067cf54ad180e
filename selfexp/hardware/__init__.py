"""Hardware replay: joint-angle tapes streamed safely to Hiwonder / LewanSoul bus servos.

protocol (packets, reader) -> bus (serial or simulated) -> calibration (angles to counts) -> safety
(pre-flight, run-time guard) -> replay (ramp, paced frames, feedback, torque off); tape and record
handle the versioned tape file. `app.run(cfg)` is what hardware_replay/play.py calls.
"""
