# A different rig and layout: VGA sensor, shorter focal length and baseline, lower and steeper rig, more flowers
calibration_duration_s: 8.0
measurement_duration_s: 4.0
rig:
  width_px: 640
  height_px: 480
  focal_px: 560.0
  baseline_m: 0.09
  camera_height_m: 0.45
  camera_pitch_down_deg: 28.0
events:
  time_step_us: 1000
  steps_per_block: 20
plants:
  flower_count: 5
  distractor_count: 3
  grass_count: 4
insects:
  count: 3
  dwell_s: [0.5, 1.0]
  visits: [2, 2]
  start_fraction_max: 0.1
markers:
  min_separation_px: 110.0
