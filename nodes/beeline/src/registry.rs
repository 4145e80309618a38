//! Every node executable the launch files of beeline may name.

use beeline_runtime::node::NodeRegistry;

/// The registry of all beeline stages (pkg/exec → node factory).
pub fn registry() -> NodeRegistry {
    let mut registry = NodeRegistry::new();
    event_driver::register(&mut registry);
    segmentation::register(&mut registry);
    stereo_depth::register(&mut registry);
    registration::register(&mut registry);
    camera_info_publisher::register(&mut registry);
    flower_visits::register(&mut registry);
    marker_detector::register(&mut registry);
    tracker::register(&mut registry);
    beeline_runtime::probe::register(&mut registry);
    beeline_runtime::live::recorder::register(&mut registry);
    registry
}
