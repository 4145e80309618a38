# Parameters of the flower_visits node (nodes/flower_visits/README.md).
flower_visits:
  ros__parameters:
    world_frame: world
    radius_m: 0.10            # the paper's visit radius (wind sway and depth error)
    hysteresis_s: 0.1         # a visit ends after this long out of the radius
    sfm_units_per_m: 0.0      # 0: the SimilarityTransform's scale
    ground:
      ransac_iterations: 500
      inlier_distance_m: 0.02
      seed: 1
    detection:                # one entry per species colour; empty lists: no detection
      species: []
      hue_min_deg: []
      hue_max_deg: []
      saturation_min: []
      value_min: []
      link_distance_m: 0.01
      min_points: 20
      max_diameter_m: 0.12
      merge_radius_m: 0.05
