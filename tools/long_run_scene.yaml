# Long-run scene (issue 12, BENCHMARKS.md "Long run"): the small preset's meadow, with insects
# arriving throughout the recording. 40 insects for 600 s; for 150 s and 300 s use count 10 and
# 20, so that the insects per minute (and so the work per second) stay the same.
calibration_duration_s: 6.0
events:
  time_step_us: 1000
  steps_per_block: 20
plants:
  flower_count: 3
  distractor_count: 2
  grass_count: 3
insects:
  count: 40
  dwell_s: [0.5, 2.0]
  visits: [2, 3]
  start_fraction_max: 0.95
