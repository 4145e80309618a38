# The tracker's parameters (nodes/tracker/README.md). "mod units": the log-scaled
# coordinates of stereo_depth (x_mod, y_mod, z_mod); for this rig one mod unit is about
# 1.6 px, i.e. ~1.6 mm sideways and ~1 disparity step (~8 mm) in depth at 1 m.
/**/tracker:
  ros__parameters:
    # 4D instance segmentation
    time_scale_mod_per_ms: 1.0
    cube_edge_mod: 3.0
    link_distance_mod: 12.0
    gap_ms: 5000.0
    rejoin_radius_mod: 30.0
    max_trajectory_s: 600.0
    split_min_slices: 5
    split_min_blob_points: 5
    split_gate_mod: 15.0
    split_coast_ms: 100.0
    min_points: 50
    min_duration_ms: 100.0
    # curves
    median_window: 5
    average_window: 7
    savgol_window: 15
    savgol_order: 2
    spacing_m: 0.005
    line_width_m: 0.003
