//! The tracker node: InsectPoints in, Trajectory and MarkerArray out.

use crate::config::TrackerConfig;
use crate::core::curve::CurvePoint;
use crate::core::segment::{DepthSample, Drops};
use crate::core::{FinishedTrajectory, Tracker};
use beeline_msgs::depth::InsectPoints;
use beeline_msgs::ros::{ColorRGBA, Header, Marker, MarkerArray, Point, Time, Vector3};
use beeline_msgs::tracks::{Trajectory, TrajectoryPoint};
use beeline_runtime::node::{Input, Node, NodeConfig, NodeError, Outbox, Port};
use beeline_runtime::RuntimeError;

/// Turns stereo_depth's points into trajectories, published as each one closes (see the
/// README): `trajectories` (beeline_msgs/msg/Trajectory, one message per trajectory, in
/// the points' frame) and `trajectories/markers` (visualization_msgs/msg/MarkerArray,
/// one line strip per trajectory, coloured by time).
#[derive(Debug)]
pub struct TrackerNode {
    config: TrackerConfig,
    tracker: Tracker,
    frame_id: String,
    last_stamp_ns: i64,
}

impl TrackerNode {
    /// The input topic (relative).
    pub const POINTS: &'static str = "insect_points";
    /// The trajectory output topic (relative).
    pub const TRAJECTORIES: &'static str = "trajectories";
    /// The marker output topic (relative).
    pub const MARKERS: &'static str = "trajectories/markers";
    /// `ns` of the line-strip markers.
    pub const MARKER_NS: &'static str = "trajectories";

    /// A node with a validated `config`.
    pub fn new(config: TrackerConfig) -> Result<Self, crate::TrackerError> {
        config.validate()?;
        let tracker = Tracker::new(config.segment.clone(), config.curve.clone())?;
        Ok(TrackerNode {
            config,
            tracker,
            frame_id: String::new(),
            last_stamp_ns: i64::MIN,
        })
    }

    /// Builds the node from a launch-file configuration.
    pub fn from_node_config(config: &NodeConfig) -> Result<Box<dyn Node>, RuntimeError> {
        let (tracker_config, _table) = TrackerConfig::from_node_config(config)?;
        let node = TrackerNode::new(tracker_config).map_err(|e| RuntimeError::NodeStart {
            node: config.full_name(),
            source: Box::new(e),
        })?;
        Ok(Box::new(node))
    }

    fn publish(
        &mut self,
        finished: Vec<FinishedTrajectory>,
        stamp_ns: i64,
        out: &mut Outbox,
    ) -> Result<(), NodeError> {
        report_drops(self.tracker.take_drops(), out);
        if finished.is_empty() {
            return Ok(());
        }
        let header = Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: self.frame_id.clone(),
        };
        let mut markers = MarkerArray::default();
        for trajectory in &finished {
            let message = Trajectory {
                header: header.clone(),
                id: trajectory.id,
                start_ns: trajectory.start_ns,
                end_ns: trajectory.end_ns,
                raw_point_count: u32::try_from(trajectory.raw_point_count).unwrap_or(u32::MAX),
                points: trajectory.points.iter().map(trajectory_point).collect(),
            };
            out.publish(0, stamp_ns, &message)?;
            markers
                .markers
                .push(line_strip(&header, trajectory, self.config.line_width_m));
        }
        out.publish(1, stamp_ns, &markers)
    }
}

fn trajectory_point(p: &CurvePoint) -> TrajectoryPoint {
    TrajectoryPoint {
        t_ns: p.t_ns,
        x: p.position_m[0],
        y: p.position_m[1],
        z: p.position_m[2],
        speed_m_s: p.speed_m_s,
        curvature_per_m: p.curvature_per_m,
    }
}

/// Colour of a point at `fraction` (0 = start, 1 = end) of its trajectory's time: blue
/// through cyan, green and yellow to red (a hue ramp from 240° to 0°).
pub fn time_colour(fraction: f64) -> ColorRGBA {
    let hue = 4.0 * (1.0 - fraction.clamp(0.0, 1.0)); // 0..4 sextants: red..blue
    let x = (1.0 - (hue % 2.0 - 1.0).abs()) as f32;
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        _ => (0.0, x, 1.0),
    };
    ColorRGBA { r, g, b, a: 1.0 }
}

fn line_strip(header: &Header, trajectory: &FinishedTrajectory, width_m: f64) -> Marker {
    let span = (trajectory.end_ns - trajectory.start_ns).max(1) as f64;
    Marker {
        header: header.clone(),
        ns: TrackerNode::MARKER_NS.to_string(),
        id: i32::try_from(trajectory.id).unwrap_or(i32::MAX),
        marker_type: Marker::LINE_STRIP,
        action: Marker::ADD,
        scale: Vector3 {
            x: width_m,
            y: 0.0,
            z: 0.0,
        },
        color: ColorRGBA {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        },
        points: trajectory
            .points
            .iter()
            .map(|p| Point {
                x: p.position_m[0],
                y: p.position_m[1],
                z: p.position_m[2],
            })
            .collect(),
        colors: trajectory
            .points
            .iter()
            .map(|p| time_colour((p.t_ns - trajectory.start_ns) as f64 / span))
            .collect(),
        ..Marker::default()
    }
}

fn report_drops(drops: Drops, out: &mut Outbox) {
    out.count_dropped("points older than the linked slices", drops.late_points);
    out.count_dropped(
        "points with a non-finite coordinate",
        drops.non_finite_points,
    );
    out.count_dropped("points of trajectories too small", drops.small_track_points);
    out.count_dropped(
        "points of still, sparse trajectories (clutter)",
        drops.still_track_points,
    );
    out.count_dropped(
        "points of side blobs beside a track",
        drops.side_blob_points,
    );
    out.count_dropped(
        "trajectories cut at max_trajectory_s",
        drops.tracks_cut_at_max_length,
    );
    out.count_dropped(
        "points of trajectories faster than an insect (clutter)",
        drops.fast_track_points,
    );
}

impl Node for TrackerNode {
    fn inputs(&self) -> Vec<Port> {
        vec![Port::data::<InsectPoints>(Self::POINTS)]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![
            Port::data::<Trajectory>(Self::TRAJECTORIES),
            Port::data::<MarkerArray>(Self::MARKERS),
        ]
    }

    fn on_input(&mut self, input: Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        if input.port != 0 {
            return Err(NodeError::new(
                "unexpected input",
                format!("the tracker has one input, got one on port {}", input.port),
            ));
        }
        let message: InsectPoints = input.decode()?;
        if self.frame_id.is_empty() {
            self.frame_id = message.header.frame_id.clone();
        }
        let points: Vec<DepthSample> = message
            .points
            .iter()
            .map(|p| DepthSample {
                t_ns: p.t_ns,
                position_m: [f64::from(p.x_m), f64::from(p.y_m), f64::from(p.z_m)],
                mod_coords: [f64::from(p.x_mod), f64::from(p.y_mod), f64::from(p.z_mod)],
            })
            .collect();
        // Every point of the span has arrived: its end is the watermark.
        let watermark_ns = message.span_end_ns.max(
            points
                .iter()
                .map(|p| p.t_ns.saturating_add(1))
                .max()
                .unwrap_or(i64::MIN),
        );
        let stamp_ns = input.stamp_ns.max(self.last_stamp_ns);
        self.last_stamp_ns = stamp_ns;
        let finished = self.tracker.push(&points, watermark_ns);
        self.publish(finished, stamp_ns, out)
    }

    fn finish(&mut self, out: &mut Outbox) -> Result<(), NodeError> {
        let finished = self.tracker.finish();
        let stamp_ns = self.last_stamp_ns.max(0);
        self.publish(finished, stamp_ns, out)
    }
}
