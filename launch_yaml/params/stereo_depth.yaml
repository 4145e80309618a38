# stereo_depth parameters (see nodes/stereo_depth/README.md for the full table).
/**/stereo_depth:
  ros__parameters:
    window_ms: 1024.0          # yt/xt image length (the paper)
    window_overlap_ms: 32.0    # 16 ms of context on each side of the emitted span
    time_bin_us: 1000
    neighbourhood_px: 19       # the paper's 19 x 19 xt neighbourhood
    min_overlaps: 5            # the paper: accepted above 5 overlapping pixels
    min_depth_m: 0.25
    max_depth_m: 10.0
    candidate_bins: 1          # beyond the paper: right events one bin away are candidates too
    # Beyond the paper: left events without a candidate may look this many bins away (slow,
    # landed insects). On since the segmentation keeps landed insects: on the five
    # default-preset sessions of the README's accuracy section it raised the flight time
    # with depth from 68-90 % to 74-93 % and visits precision/recall from 0.863/0.732 to
    # 0.906/0.768, tracker matches unchanged (8/25); strong wind (small seeds) 2 more
    # spurious visits of 26 (it was off before: on the older stages it cost the tracker 2
    # of 10 matches, commit f444317).
    fallback_candidate_bins: 5
    match_polarity: true       # beyond the paper: ON pairs with ON, OFF with OFF
    accept_unique_pairs: true
    left_right_check: true
    left_right_tolerance_px: 1
    subpixel_disparity: true
