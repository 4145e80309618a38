//! The error type of the segmentation stage.

use std::path::PathBuf;

/// Problems with one input packet (the node skips it and counts it), and with the
/// learned backend's model file (a start-up error).
#[derive(Debug, thiserror::Error)]
pub enum SegmentationError {
    /// The model file could not be read.
    #[error("segmentation model {path}: cannot read it: {reason}")]
    ModelMissing { path: PathBuf, reason: String },
    /// The model file is not a valid ONNX model.
    #[error("segmentation model {path}: not a valid ONNX model: {reason}")]
    ModelCorrupt { path: PathBuf, reason: String },
    /// The model's input is not the shape the backend feeds it.
    #[error("segmentation model {path}: input is {found}, expected {expected} (set unet_tile_px to the model's tile side)")]
    ModelShape {
        path: PathBuf,
        expected: String,
        found: String,
    },
    /// The model's output is not one logit per class and pixel.
    #[error("segmentation model {path}: output shape is {found}, expected {expected}")]
    ModelOutput {
        path: PathBuf,
        expected: String,
        found: String,
    },
    /// The model failed on a tile.
    #[error("segmentation model {path}: inference failed: {reason}")]
    Inference { path: PathBuf, reason: String },
    /// The packet is not in an encoding we decode.
    #[error("packet {seq}: encoding {encoding:?} is not supported (expected \"evt3\")")]
    Encoding { seq: u64, encoding: String },
    /// The packet's geometry is impossible.
    #[error("packet {seq}: geometry {width}x{height} is outside 1..=2048")]
    Geometry { seq: u64, width: u32, height: u32 },
    /// The packet's geometry differs from the first packet's.
    #[error("packet {seq}: geometry {width}x{height} differs from the stream's {expected_width}x{expected_height}")]
    GeometryChanged {
        seq: u64,
        width: u32,
        height: u32,
        expected_width: u16,
        expected_height: u16,
    },
}
