# The registration node (nodes/registration/README.md): marker colour thresholds (HSV)
# and the extraction / triangulation / fit parameters. sfm_model and sfm_images are set
# by the launch file (or `beeline run` from session.yaml).
/**/registration:
  ros__parameters:
    colours:
      names: [RED, BLUE, YELLOW, WHITE]        # the marker table's order
      hue_min_deg: [340.0, 200.0, 40.0, 0.0]   # min > max wraps through 0 (red)
      hue_max_deg: [15.0, 250.0, 70.0, 360.0]
      saturation_min: [0.55, 0.55, 0.6, 0.0]
      saturation_max: [1.0, 1.0, 1.0, 0.12]
      value_min: [0.15, 0.15, 0.2, 0.3]
      value_max: [1.0, 1.0, 1.0, 1.0]
    opening_radius_px: 1
    closing_radius_px: 3
    min_area_px: 60
    max_area_fraction: 0.1
    min_fill: 0.45
    max_aspect: 3.0
    min_symmetry: 0.2
    symmetry_radius_fraction: 0.45
    search_fraction: 0.3
    max_candidates: 3
    centre_method: rings            # or led_centroid, symmetry (gradient product transform)
    max_reprojection_px: 3.0
    min_views: 3
    size_ratio_max: 1.6
    min_view_fraction: 0.5
    outlier_residual_m: 0.03
    publish_point_cloud: true
