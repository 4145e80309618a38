//! The event_driver node: reads a RAW file chunk by chunk and publishes its packets.

use crate::config::{DriverConfig, TimeOrigin};
use crate::core::Packetizer;
use crate::error::DriverError;
use beeline_msgs::ros::{EventPacket, Header, Time};
use beeline_runtime::node::{Input, Node, NodeConfig, NodeError, Outbox, Port, Production};
use beeline_runtime::RuntimeError;
use event_codec::{Evt3Packet, Geometry, PacketLimits, RawHeader};
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// The longest RAW header the driver reads before giving up (bytes).
const MAX_HEADER_BYTES: usize = 1 << 20;

/// Publishes a Prophesee RAW file as `event_camera_msgs/EventPacket` (encoding `evt3`)
/// on `events`: packets cut at word boundaries by time and size, each starting with the
/// time, row and vector-base words it needs to decode alone.
#[derive(Debug)]
pub struct EventDriver {
    config: DriverConfig,
    geometry: Geometry,
    file: File,
    packetizer: Packetizer,
    buffer: Vec<u8>,
    packets: Vec<Evt3Packet>,
    /// Bytes of the body already read past the header (the first chunk of the body is
    /// what the header read left over).
    leftover: Vec<u8>,
    seq: u64,
    last_stamp_ns: i64,
    /// Sensor time (µs) that becomes event time 0: 0, or the first packet's time.
    origin_us: Option<i64>,
    done: bool,
}

impl EventDriver {
    /// The topic the driver publishes on (relative: `/left/events` in namespace `/left`).
    pub const EVENTS: &'static str = "events";

    /// Opens the RAW file of `config` and reads its header.
    pub fn open(config: DriverConfig) -> Result<Self, DriverError> {
        let path = config.raw_file.clone();
        let io = |source| DriverError::Io {
            path: path.clone(),
            source,
        };
        let mut file = File::open(&path).map_err(io)?;
        let mut head = Vec::new();
        (&mut file)
            .take(MAX_HEADER_BYTES as u64)
            .read_to_end(&mut head)
            .map_err(io)?;
        let (header, body_offset) =
            RawHeader::parse(&head).map_err(|source| DriverError::Codec {
                path: path.clone(),
                source,
            })?;
        let geometry = match (header.geometry, config.width_px, config.height_px) {
            (_, w, h) if w > 0 && h > 0 => {
                Geometry::new(w, h).map_err(|source| DriverError::Codec {
                    path: path.clone(),
                    source,
                })?
            }
            (Some(geometry), _, _) => geometry,
            (None, _, _) => return Err(DriverError::NoGeometry { path }),
        };
        let codec = |source| DriverError::Codec {
            path: path.clone(),
            source,
        };
        let limits = PacketLimits::new(
            (config.packet_duration_ms * 1000.0).round().max(1.0) as i64,
            config.packet_max_bytes,
        )
        .map_err(codec)?;
        let packetizer = Packetizer::new(header.format, geometry, limits).map_err(codec)?;
        let leftover = head.split_off(body_offset.min(head.len()));
        if leftover.is_empty() && head.len() < MAX_HEADER_BYTES {
            // The file is nothing but a header.
            return Err(DriverError::NoBody {
                path,
                header_bytes: body_offset,
            });
        }
        Ok(EventDriver {
            buffer: vec![0; config.read_chunk_bytes],
            config,
            geometry,
            file,
            packetizer,
            packets: Vec::new(),
            leftover,
            seq: 0,
            last_stamp_ns: i64::MIN,
            origin_us: None,
            done: false,
        })
    }

    /// Builds the node from a launch-file configuration.
    pub fn from_node_config(config: &NodeConfig) -> Result<Box<dyn Node>, RuntimeError> {
        let (driver_config, _table) = DriverConfig::from_node_config(config)?;
        let driver = EventDriver::open(driver_config).map_err(|e| RuntimeError::NodeStart {
            node: config.full_name(),
            source: Box::new(e),
        })?;
        Ok(Box::new(driver))
    }

    /// The RAW file being published.
    pub fn raw_file(&self) -> &Path {
        &self.config.raw_file
    }

    fn publish_packets(&mut self, out: &mut Outbox) -> Result<(), NodeError> {
        for packet in self.packets.drain(..) {
            let Some(time_base_us) = packet.time_base_us else {
                // Words before the first TIME_HIGH carry no time: nothing can use them.
                out.count_dropped("packet before the first time word", 1);
                continue;
            };
            let origin_us = *self.origin_us.get_or_insert(match self.config.time_origin {
                TimeOrigin::Camera => 0,
                TimeOrigin::RecordingStart => time_base_us,
            });
            let stamp_ns = (time_base_us - origin_us)
                .saturating_mul(1000)
                .saturating_add(self.config.stamp_offset_ns)
                .max(self.last_stamp_ns);
            self.last_stamp_ns = stamp_ns;
            let message = EventPacket {
                header: Header {
                    stamp: Time::from_nanos(stamp_ns),
                    frame_id: self.config.frame_id.clone(),
                },
                height: u32::from(self.geometry.height),
                width: u32::from(self.geometry.width),
                seq: self.seq,
                // evt3 leaves time_base undefined; we state the sensor time (ns) of the
                // packet's start, which is what its first TIME_HIGH/TIME_LOW words say.
                time_base: u64::try_from(time_base_us.saturating_mul(1000)).unwrap_or(0),
                encoding: "evt3".to_string(),
                is_bigendian: false,
                events: packet.bytes,
            };
            self.seq += 1;
            out.publish(0, stamp_ns, &message)?;
        }
        Ok(())
    }
}

impl Node for EventDriver {
    fn inputs(&self) -> Vec<Port> {
        Vec::new()
    }

    fn outputs(&self) -> Vec<Port> {
        vec![Port::data::<EventPacket>(Self::EVENTS)]
    }

    fn on_input(&mut self, input: Input<'_>, _out: &mut Outbox) -> Result<(), NodeError> {
        Err(NodeError::new(
            "unexpected input",
            format!("the driver has no inputs, got one on port {}", input.port),
        ))
    }

    fn produce(&mut self, out: &mut Outbox) -> Result<Production, NodeError> {
        if self.done {
            return Ok(Production::Exhausted);
        }
        let raw_file = &self.config.raw_file;
        let codec_error = |e: event_codec::CodecError| {
            NodeError::new(
                "undecodable RAW data",
                format!("{}: {e}", raw_file.display()),
            )
        };
        if !self.leftover.is_empty() {
            let leftover = std::mem::take(&mut self.leftover);
            self.packetizer
                .push(&leftover, &mut self.packets)
                .map_err(codec_error)?;
        } else {
            let read = self.file.read(&mut self.buffer).map_err(|e| {
                NodeError::new(
                    "unreadable RAW file",
                    format!("{}: {e}", self.config.raw_file.display()),
                )
            })?;
            if read == 0 {
                self.done = true;
                if let Some(last) = self.packetizer.finish().map_err(codec_error)? {
                    self.packets.push(last);
                }
                if let Some(stats) = self.packetizer.transcode_stats() {
                    out.count_dropped(
                        "EVT 2.0 events before the first time word",
                        stats.dropped_before_time,
                    );
                    out.count_dropped(
                        "EVT 2.0 events outside the geometry",
                        stats.dropped_outside_geometry,
                    );
                    out.count_dropped("EVT 2.0 words of unknown type", stats.unknown_words);
                }
            } else {
                self.packetizer
                    .push(&self.buffer[..read], &mut self.packets)
                    .map_err(codec_error)?;
            }
        }
        self.publish_packets(out)?;
        Ok(if self.done {
            Production::Exhausted
        } else {
            Production::More
        })
    }
}
