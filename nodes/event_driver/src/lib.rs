//! The event_driver node: a Prophesee RAW file (EVT 3.0, or EVT 2.0 transcoded) published
//! as `event_camera_msgs/EventPacket` with encoding `evt3`. See README.md.
#![forbid(unsafe_code)]

pub mod config;
pub mod core;
pub mod error;
pub mod node;

pub use config::DriverConfig;
pub use error::DriverError;
pub use node::EventDriver;

/// The package name launch files use for this node.
pub const PKG: &str = "event_driver";
/// The executable name launch files use for this node.
pub const EXEC: &str = "event_driver";

/// The sensor-time span (µs: first, last) of a RAW file, read in chunks without
/// decoding EVT 3.0 events; `None` when the file holds no time. `beeline run` uses it to
/// stamp the measurement after the calibration recording.
pub fn raw_file_time_span_us(path: &std::path::Path) -> Result<Option<(i64, i64)>, DriverError> {
    use std::io::Read;
    let io = |source| DriverError::Io {
        path: path.to_path_buf(),
        source,
    };
    let codec = |source| DriverError::Codec {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut chunk = vec![0u8; 4 << 20];
    let mut filled = 0;
    while filled < chunk.len() {
        match file.read(&mut chunk[filled..]).map_err(io)? {
            0 => break,
            n => filled += n,
        }
    }
    let (header, body_offset) = event_codec::RawHeader::parse(&chunk[..filled]).map_err(codec)?;
    let mut span = core::TimeSpan::new(header.format).map_err(codec)?;
    span.push(&chunk[body_offset.min(filled)..filled]);
    loop {
        let read = file.read(&mut chunk).map_err(io)?;
        if read == 0 {
            break;
        }
        span.push(&chunk[..read]);
    }
    span.finish().map_err(codec)
}

/// Registers the driver in `registry` as `event_driver`/`event_driver`.
pub fn register(registry: &mut beeline_runtime::node::NodeRegistry) {
    registry.register(PKG, EXEC, EventDriver::from_node_config);
}
