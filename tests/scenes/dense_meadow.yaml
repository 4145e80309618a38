# Another layout on the users' sensor: higher, steeper rig, a denser meadow, more insects, markers further away
calibration_duration_s: 8.0
measurement_duration_s: 5.0
rig:
  camera_height_m: 0.8
  camera_pitch_down_deg: 35.0
  baseline_m: 0.15
events:
  time_step_us: 1000
  steps_per_block: 20
  noise_hz_per_px: 0.3
markers:
  depth_min_m: 0.9
  depth_max_m: 1.4
plants:
  flower_count: 12
  distractor_count: 6
  grass_count: 8
  depth_min_m: 0.7
  depth_max_m: 1.5
insects:
  count: 4
  dwell_s: [0.5, 1.5]
  visits: [2, 3]
  start_fraction_max: 0.1
