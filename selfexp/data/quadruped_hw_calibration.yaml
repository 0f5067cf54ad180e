# Example calibration of the paper's quadruped (robot_assets/quadruped_hw): eight Hiwonder HTD-45H bus
# servos, ids 1-8 in the tape's joint order. Measure your own robot before a real run (docs/hardware_replay.md):
#   neutral         count at which the servo holds the reference posture (the tape's first frame)
#   sign            +1 if a positive joint angle increases the count, -1 if the servo is mounted mirrored
#   counts_per_rad  1000 counts over 240 degrees = 238.7324 for the HTD-45H and LX-16A
#   min, max        absolute window (counts) the servo is never commanded outside of
# Windows here: hips +-55 degrees around neutral (270..730), ankles +-45 degrees (310..690).
schema_version: 1
robot: quadruped_hw
servos:
  - {joint: front_left_hip, id: 1, neutral: 500, sign: 1, counts_per_rad: 238.7324, min: 270, max: 730}
  - {joint: front_right_hip, id: 2, neutral: 500, sign: -1, counts_per_rad: 238.7324, min: 270, max: 730}
  - {joint: back_left_hip, id: 3, neutral: 500, sign: 1, counts_per_rad: 238.7324, min: 270, max: 730}
  - {joint: back_right_hip, id: 4, neutral: 500, sign: -1, counts_per_rad: 238.7324, min: 270, max: 730}
  - {joint: front_left_ankle, id: 5, neutral: 500, sign: 1, counts_per_rad: 238.7324, min: 310, max: 690}
  - {joint: front_right_ankle, id: 6, neutral: 500, sign: -1, counts_per_rad: 238.7324, min: 310, max: 690}
  - {joint: back_left_ankle, id: 7, neutral: 500, sign: 1, counts_per_rad: 238.7324, min: 310, max: 690}
  - {joint: back_right_ankle, id: 8, neutral: 500, sign: -1, counts_per_rad: 238.7324, min: 310, max: 690}
