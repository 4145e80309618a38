# segmentation parameters (nodes/segmentation/README.md); both cameras share them.
/**:
  ros__parameters:
    support_window_ms: 2.0
    min_support: 2
    plane_window_ms: 15.0
    min_plane_points: 16
    min_insect_speed_px_s: 500.0
    insect_memory_ms: 100.0
    hover_max_ms: 6000.0
    rest_after_ms: 30.0
    rest_radius_px: 5.0
    rest_reach_spreads: 2.5
    takeoff_radius_px: 60.0
    slow_drift_max_px: 80.0
    revisit_gap_ms: 30.0
    revisit_window_ms: 2000.0
    track_radius_px: 14.0
    confirm_events: 20
    confirm_travel_px: 6.0
    confirm_window_ms: 100.0
    confirm_tests: 2
    blob_window_ms: 3.0
    max_blob_width_px: 7.0
