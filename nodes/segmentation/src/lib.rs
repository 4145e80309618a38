//! The segmentation node: insect events apart from plant motion and sensor noise, per
//! camera. The classical classifier is in [`core`]; see README.md.
#![forbid(unsafe_code)]

pub mod config;
pub mod core;
pub mod error;
pub mod learned;
pub mod node;

pub use node::Segmentation;

/// The package name launch files use.
pub const PKG: &str = "segmentation";
/// The executable name launch files use.
pub const EXEC: &str = "segmentation";

/// Registers the node as `segmentation`/`segmentation`.
pub fn register(registry: &mut beeline_runtime::node::NodeRegistry) {
    registry.register(PKG, EXEC, Segmentation::from_node_config);
}
