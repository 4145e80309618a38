//! The stereo_depth node: decodes both cameras' insect events, rectifies them with a
//! per-pixel table from the camera_info, feeds the correlator and publishes its spans.

use crate::config::DepthConfig;
use crate::core::{
    triangulate, BufferDrops, Camera, RectificationTable, RectifiedEvent, SpanResult, SpanStats,
    StereoCorrelator,
};
use crate::error::DepthError;
use beeline_calib::{CameraCalibration, StereoRig};
use beeline_msgs::depth::{DepthPoint, InsectPoints};
use beeline_msgs::ros::{CameraInfo, EventPacket, Header, PointCloud2, PointField, Time};
use beeline_runtime::node::{Input, Node, NodeConfig, NodeError, Outbox, Port};
use beeline_runtime::RuntimeError;
use event_codec::{EventColumns, Evt3Decoder, Geometry, TriggerColumns};

/// Bytes per point of the PointCloud2 output: x, y, z, disparity as float32.
const CLOUD_POINT_BYTES: u32 = 16;

/// What the node keeps per camera.
#[derive(Debug, Default)]
struct CameraStream {
    info: Option<CameraInfo>,
    /// One decoder per input topic, kept across packets (metavision_driver's packets
    /// are not self-contained).
    decoder: Option<(Evt3Decoder, Geometry)>,
    /// `header.stamp − time_base` of the first packet (µs): sensor time → stamp clock.
    offset_us: Option<i64>,
    events: EventColumns,
    triggers: TriggerColumns,
    rectified: Vec<RectifiedEvent>,
}

/// The calibrated state, once both camera_info have arrived.
#[derive(Debug)]
struct Calibrated {
    rig: StereoRig,
    tables: [RectificationTable; 2],
    correlator: StereoCorrelator,
    frame_id: String,
}

/// 3D points of insect events from a rectified stereo pair of event cameras (see
/// README.md).
#[derive(Debug)]
pub struct StereoDepthNode {
    config: DepthConfig,
    cameras: [CameraStream; 2],
    calibrated: Option<Calibrated>,
    spans: Vec<SpanResult>,
    last_stamp_ns: i64,
}

const CAMERA_NAMES: [&str; 2] = ["left", "right"];

impl StereoDepthNode {
    /// Left camera insect events (event_camera_msgs/EventPacket, evt3).
    pub const LEFT_EVENTS: &'static str = "left/insect_events";
    /// Right camera insect events.
    pub const RIGHT_EVENTS: &'static str = "right/insect_events";
    /// Left camera_info (latched).
    pub const LEFT_CAMERA_INFO: &'static str = "left/camera_info";
    /// Right camera_info (latched).
    pub const RIGHT_CAMERA_INFO: &'static str = "right/camera_info";
    /// The 3D points (beeline_msgs/InsectPoints).
    pub const POINTS: &'static str = "insect_points";
    /// The same points for viewers (sensor_msgs/PointCloud2).
    pub const CLOUD: &'static str = "insect_points/cloud";

    /// A node with validated parameters.
    pub fn new(config: DepthConfig) -> Self {
        StereoDepthNode {
            config,
            cameras: [CameraStream::default(), CameraStream::default()],
            calibrated: None,
            spans: Vec::new(),
            last_stamp_ns: i64::MIN,
        }
    }

    /// Builds the node from a launch-file configuration.
    pub fn from_node_config(config: &NodeConfig) -> Result<Box<dyn Node>, RuntimeError> {
        let (depth, _table) = DepthConfig::from_node_config(config)?;
        Ok(Box::new(StereoDepthNode::new(depth)))
    }

    /// The rig, once both camera_info have arrived.
    pub fn rig(&self) -> Option<&StereoRig> {
        self.calibrated.as_ref().map(|c| &c.rig)
    }

    fn on_camera_info(&mut self, camera: usize, input: &Input<'_>) -> Result<(), NodeError> {
        let info: CameraInfo = input.decode()?;
        let name = CAMERA_NAMES[camera];
        if let Some(old) = &self.cameras[camera].info {
            let same = old.width == info.width
                && old.height == info.height
                && old.distortion_model == info.distortion_model
                && old.d == info.d
                && old.k == info.k
                && old.r == info.r
                && old.p == info.p;
            if same {
                return Ok(());
            }
            if self.calibrated.is_some() {
                return Err(node_error(
                    "changed camera_info ignored",
                    DepthError::CalibrationChanged {
                        camera: name,
                        stamp_ns: input.stamp_ns,
                    },
                ));
            }
        }
        let calibration = |info: &CameraInfo, camera: &'static str| {
            CameraCalibration::from_message(info).map_err(|source| DepthError::Calibration {
                camera,
                frame_id: info.header.frame_id.clone(),
                source: Box::new(source),
            })
        };
        calibration(&info, name).map_err(|e| node_error("unusable camera_info", e))?;
        self.cameras[camera].info = Some(info);
        if let (Some(left), Some(right)) = (&self.cameras[0].info, &self.cameras[1].info) {
            let left_cal =
                calibration(left, "left").map_err(|e| node_error("unusable camera_info", e))?;
            let right_cal =
                calibration(right, "right").map_err(|e| node_error("unusable camera_info", e))?;
            let rig = StereoRig::new(left_cal, right_cal).map_err(|source| {
                node_error(
                    "camera_info not a stereo pair",
                    DepthError::NotAPair {
                        source: Box::new(source),
                    },
                )
            })?;
            let tables = [
                RectificationTable::new(&rig.left, |p| rig.rectify_left(p)),
                RectificationTable::new(&rig.right, |p| rig.rectify_right(p)),
            ];
            let correlator = StereoCorrelator::new(self.config.correlator_config(
                rig.focal_px,
                rig.baseline_m,
                tables[0].width_px(),
                tables[0].height_px(),
            ));
            let frame_id = if self.config.frame_id.is_empty() {
                left.header.frame_id.clone()
            } else {
                self.config.frame_id.clone()
            };
            self.calibrated = Some(Calibrated {
                rig,
                tables,
                correlator,
                frame_id,
            });
        }
        Ok(())
    }

    fn on_events(
        &mut self,
        camera: usize,
        input: &Input<'_>,
        out: &mut Outbox,
    ) -> Result<(), NodeError> {
        let packet: EventPacket = input.decode()?;
        let name = CAMERA_NAMES[camera];
        if packet.encoding != "evt3" {
            return Err(node_error(
                "unsupported event encoding",
                DepthError::Encoding {
                    camera: name,
                    seq: packet.seq,
                    encoding: packet.encoding.clone(),
                },
            ));
        }
        let stream = &mut self.cameras[camera];
        let (decoder, geometry) = match &mut stream.decoder {
            Some((decoder, geometry)) => (decoder, *geometry),
            slot @ None => {
                let geometry = Geometry::new(packet.width, packet.height).map_err(|source| {
                    node_error(
                        "bad event packet geometry",
                        DepthError::Codec {
                            camera: name,
                            seq: packet.seq,
                            source,
                        },
                    )
                })?;
                let (decoder, _) = slot.insert((Evt3Decoder::new(Some(geometry)), geometry));
                (decoder, geometry)
            }
        };
        if u32::from(geometry.width) != packet.width || u32::from(geometry.height) != packet.height
        {
            return Err(node_error(
                "event packet geometry changed",
                DepthError::Geometry {
                    camera: name,
                    seq: packet.seq,
                    width: packet.width,
                    height: packet.height,
                    expected_width: u32::from(geometry.width),
                    expected_height: u32::from(geometry.height),
                },
            ));
        }
        stream.events.clear();
        stream.triggers.clear();
        let before = decoder.stats().dropped();
        decoder.decode(&packet.events, &mut stream.events, &mut stream.triggers);
        out.count_dropped(
            "undecodable events (evt3 decoder drops)",
            decoder.stats().dropped() - before,
        );
        let offset_us = *stream.offset_us.get_or_insert_with(|| {
            let offset_ns = input.stamp_ns.saturating_sub(packet.time_base as i64);
            (offset_ns + 500).div_euclid(1000)
        });
        let Some(calibrated) = &mut self.calibrated else {
            out.count_dropped("events before both camera_info", stream.events.len() as u64);
            return Ok(());
        };
        let table = &calibrated.tables[camera];
        if u32::from(table.width_px()) != packet.width
            || u32::from(table.height_px()) != packet.height
        {
            return Err(node_error(
                "event packet geometry differs from camera_info",
                DepthError::Geometry {
                    camera: name,
                    seq: packet.seq,
                    width: packet.width,
                    height: packet.height,
                    expected_width: u32::from(table.width_px()),
                    expected_height: u32::from(table.height_px()),
                },
            ));
        }
        stream.rectified.clear();
        let mut outside = 0u64;
        let e = &stream.events;
        for i in 0..e.len() {
            match table.lookup(e.x[i], e.y[i]) {
                Some((u_px, v_px)) => stream.rectified.push(RectifiedEvent {
                    t_us: e.t_us[i] + offset_us,
                    u_px,
                    v_px,
                    polarity: e.p[i],
                }),
                None => outside += 1,
            }
        }
        out.count_dropped("events outside the rectified image", outside);
        let side = if camera == 0 {
            Camera::Left
        } else {
            Camera::Right
        };
        calibrated.correlator.push(side, &stream.rectified);
        let last_us = e.t_us.last().map_or(i64::MIN, |t| t + offset_us);
        calibrated
            .correlator
            .mark_reached(side, last_us.max(input.stamp_ns.div_euclid(1000)));
        calibrated.correlator.process_ready(&mut self.spans);
        self.publish_spans(input.stamp_ns, out)
    }

    fn publish_spans(&mut self, stamp_ns: i64, out: &mut Outbox) -> Result<(), NodeError> {
        let Some(calibrated) = &mut self.calibrated else {
            return Ok(());
        };
        count_buffer_drops(out, calibrated.correlator.take_drops());
        let rig = &calibrated.rig;
        for span in self.spans.drain(..) {
            count_span_stats(out, &span.stats);
            let span_end_ns = span.end_us.saturating_mul(1000);
            let stamp = stamp_ns.max(span_end_ns).max(self.last_stamp_ns);
            self.last_stamp_ns = stamp;
            let points: Vec<DepthPoint> = span
                .points
                .iter()
                .map(|p| {
                    let t = triangulate(rig, f64::from(p.u_px), f64::from(p.v_px), p.disparity_px);
                    DepthPoint {
                        t_ns: p.t_us.saturating_mul(1000),
                        x_m: t.x_m as f32,
                        y_m: t.y_m as f32,
                        z_m: t.z_m as f32,
                        disparity_px: p.disparity_px as f32,
                        x_mod: t.x_mod as f32,
                        y_mod: t.y_mod as f32,
                        z_mod: t.z_mod as f32,
                        overlaps: p.overlaps.min(u32::from(u16::MAX)) as u16,
                    }
                })
                .collect();
            let header = Header {
                stamp: Time::from_nanos(stamp),
                frame_id: calibrated.frame_id.clone(),
            };
            let cloud = point_cloud(header.clone(), &points);
            let message = InsectPoints {
                header,
                span_start_ns: span.start_us.saturating_mul(1000),
                span_end_ns,
                focal_px: rig.focal_px,
                baseline_m: rig.baseline_m,
                cx_px: rig.cx_px,
                cy_px: rig.cy_px,
                points,
            };
            out.publish(0, stamp, &message)?;
            out.publish(1, stamp, &cloud)?;
        }
        Ok(())
    }
}

fn node_error(reason: &'static str, error: DepthError) -> NodeError {
    NodeError::new(reason, error)
}

fn count_buffer_drops(out: &mut Outbox, drops: BufferDrops) {
    out.count_dropped("events late for their window", drops.late);
    out.count_dropped("events over max_buffered_events", drops.over_budget);
}

fn count_span_stats(out: &mut Outbox, stats: &SpanStats) {
    out.count_dropped("left events without a candidate", stats.no_candidate);
    out.count_dropped("left events with too few overlaps", stats.too_few_overlaps);
    out.count_dropped("left events with an ambiguous disparity", stats.ambiguous);
    out.count_dropped(
        "left events failing the left-right check",
        stats.left_right_inconsistent,
    );
}

/// The points as a PointCloud2 of float32 x, y, z (event frame, m) and disparity (px).
fn point_cloud(header: Header, points: &[DepthPoint]) -> PointCloud2 {
    let field = |name: &str, offset: u32| PointField {
        name: name.to_string(),
        offset,
        datatype: PointField::FLOAT32,
        count: 1,
    };
    let mut data = Vec::with_capacity(points.len() * CLOUD_POINT_BYTES as usize);
    for p in points {
        for v in [p.x_m, p.y_m, p.z_m, p.disparity_px] {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let width = points.len() as u32;
    PointCloud2 {
        header,
        height: 1,
        width,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("disparity", 12),
        ],
        is_bigendian: false,
        point_step: CLOUD_POINT_BYTES,
        row_step: CLOUD_POINT_BYTES * width,
        data,
        is_dense: true,
    }
}

impl Node for StereoDepthNode {
    fn inputs(&self) -> Vec<Port> {
        vec![
            Port::data::<EventPacket>(Self::LEFT_EVENTS),
            Port::data::<EventPacket>(Self::RIGHT_EVENTS),
            Port::latched::<CameraInfo>(Self::LEFT_CAMERA_INFO),
            Port::latched::<CameraInfo>(Self::RIGHT_CAMERA_INFO),
        ]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![
            Port::data::<InsectPoints>(Self::POINTS),
            Port::data::<PointCloud2>(Self::CLOUD),
        ]
    }

    fn on_input(&mut self, input: Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        // Outputs are never stamped before an input already taken (the runtime's stamp
        // contract), also the last spans flushed by `finish` after a later packet of the
        // other camera that completed no span.
        self.last_stamp_ns = self.last_stamp_ns.max(input.stamp_ns);
        match input.port {
            0 | 1 => self.on_events(input.port, &input, out),
            2 | 3 => self.on_camera_info(input.port - 2, &input),
            other => Err(NodeError::new(
                "unexpected input",
                format!("stereo_depth has inputs 0..=3, got one on port {other}"),
            )),
        }
    }

    fn finish(&mut self, out: &mut Outbox) -> Result<(), NodeError> {
        if let Some(calibrated) = &mut self.calibrated {
            calibrated.correlator.finish(&mut self.spans);
        }
        self.publish_spans(self.last_stamp_ns.max(0), out)
    }
}
