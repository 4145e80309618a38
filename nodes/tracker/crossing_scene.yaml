# Crossing scene for the tracker acceptance (nodes/tracker/README.md): the small preset with 5 insects, 2 flowers, 3 visits each, 6 s.
calibration_duration_s: 6.0
measurement_duration_s: 6.0
visit_radius_m: 0.1
trajectory_rate_hz: 1000.0
rig:
  width_px: 1280
  height_px: 720
  focal_px: 1030.0
  right_focal_offset_px: 2.0
  left_principal_offset_px:
  - 3.5
  - -2.0
  right_principal_offset_px:
  - -4.0
  - 2.5
  baseline_m: 0.125
  right_centre_offset_m:
  - 0.0015
  - -0.001
  right_rotation_deg:
  - 0.25
  - -0.4
  - 0.3
  left_radial:
  - -0.06
  - 0.04
  right_radial:
  - -0.05
  - 0.03
  camera_height_m: 0.55
  camera_pitch_down_deg: 20.0
events:
  threshold_on: 0.3
  threshold_off: 0.3
  threshold_sigma: 0.03
  threshold_min: 0.1
  refractory_us: 100.0
  jitter_us: 30.0
  time_step_us: 1000
  steps_per_block: 20
  noise_hz_per_px: 0.1
  log_offset: 0.01
background:
  intensity_min: 0.3
  intensity_max: 0.55
  texture_cell_px: 24.0
markers:
  depth_min_m: 0.7
  depth_max_m: 1.15
  face_size_m: 0.12
  box_depth_m: 0.05
  ring_led_counts:
  - 24
  - 16
  - 12
  - 7
  ring_radii_m:
  - 0.05
  - 0.038
  - 0.026
  - 0.014
  led_radius_m: 0.0015
  led_blur_px: 0.7
  led_intensity: 6.0
  half_period_ms:
  - 268.5
  - 333.5
  - 441.5
  - 551.5
  ring_delay_ms:
  - 55.0
  - 70.0
  - 85.0
  - 100.0
  face_tilt_max_deg: 25.0
  min_separation_px: 220.0
plants:
  flower_count: 2
  distractor_count: 2
  grass_count: 3
  depth_min_m: 0.6
  depth_max_m: 1.3
  head_height_m:
  - 0.15
  - 0.4
  head_radius_m:
  - 0.015
  - 0.03
  stem_radius_m: 0.002
  stem_intensity: 0.2
  petal_intensity:
  - 0.7
  - 0.95
  sway_amplitude_m: 0.012
  sway_frequency_hz:
  - 0.4
  - 1.2
  wind_azimuth_deg: 30.0
insects:
  count: 5
  size_m:
  - 0.003
  - 0.015
  speed_mps:
  - 0.5
  - 3.0
  dwell_s:
  - 0.5
  - 1.0
  visits:
  - 3
  - 3
  landing_probability: 0.5
  hover_height_m: 0.04
  hover_wander_m: 0.008
  intensity: 0.12
  start_fraction_max: 0.1
sfm_frame:
  scale:
  - 0.95
  - 1.05
  yaw_deg:
  - -180.0
  - 180.0
  camera_xy_m:
  - -2.0
  - 2.0
