//! The viewer topics `beeline run` adds to the output bag once the replay is over: the
//! whole scene in the world frame with standard ROS 2 types only, so that Foxglove Studio
//! or RViz2 shows it with the fixed frame `world` and no other configuration.
//!
//! They summarise the whole run, so they are stamped at the start of the run's clock
//! ([`VIEWER_STAMP_NS`]): a viewer shows the scene from the bag's first instant, whatever
//! the playback position. Pure: the messages are a function of the run's messages, the
//! SfM cloud and the trajectories.

use super::figures::{time_colour, TrackSeries};
use super::ply::ColouredPoint;
use super::{RunMessages, WorldFromEvent};
use beeline_msgs::ros::{
    CameraInfo, ColorRGBA, Header, Marker, MarkerArray, Point, PointCloud2, PointField, Pose,
    Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3,
};
use beeline_msgs::{schema_text, to_cdr, MsgError, RosMessage};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3 as V3};

/// The stamp (and bag log time) of every viewer message: the run's clock starts at 0 with
/// the calibration recording.
pub const VIEWER_STAMP_NS: i64 = 0;

/// The viewer topics, as the layout file and the README name them.
pub mod topic {
    /// The SfM cloud in the world frame (m), packed rgb.
    pub const CLOUD: &str = "/world/cloud";
    /// One time-coloured line strip per trajectory, and its id as a label.
    pub const TRAJECTORIES: &str = "/world/trajectories/markers";
    /// A sphere per flower and a label with its id, species and visit count.
    pub const FLOWERS: &str = "/world/flowers";
    /// The four marker boxes as cubes in their colour, with labels.
    pub const MARKERS: &str = "/world/markers";
    /// world → event frame (left camera) → right camera.
    pub const TF_STATIC: &str = "/tf_static";
}

/// Marker namespaces (`ns`), one per kind of shape.
pub mod ns {
    pub const TRAJECTORIES: &str = "trajectories";
    pub const TRAJECTORY_LABELS: &str = "trajectory_labels";
    pub const FLOWERS: &str = "flowers";
    pub const FLOWER_LABELS: &str = "flower_labels";
    pub const MARKERS: &str = "markers";
    pub const MARKER_LABELS: &str = "marker_labels";
}

/// Width of the trajectory line strips (m): thin against a 12 cm marker box, thick enough
/// to see at the 2-5 m of a whole scene.
const LINE_WIDTH_M: f64 = 0.006;
/// Height of the label text (m).
const LABEL_HEIGHT_M: f64 = 0.04;
/// Flower sphere diameter when the visit service published no radius (m).
const DEFAULT_FLOWER_DIAMETER_M: f64 = 0.04;
/// The flower sphere is drawn at this fraction of the visit sphere's diameter, so the
/// flower stays visible inside it yet shows the scale of a visit.
const FLOWER_SPHERE_FRACTION: f64 = 0.4;
/// Marker boxes: 12 × 12 × 5 cm (DESIGN.md §5); their orientation is not estimated, so
/// the cube is axis-aligned with its 5 cm side along world z.
const MARKER_BOX_M: [f64; 3] = [0.12, 0.12, 0.05];
/// Labels float this far above the shape they name (m).
const LABEL_LIFT_M: f64 = 0.06;

/// One message for the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerMessage {
    pub topic: &'static str,
    pub type_name: &'static str,
    pub schema_text: String,
    pub stamp_ns: i64,
    pub cdr: Vec<u8>,
}

fn message<M: RosMessage>(topic: &'static str, m: &M) -> Result<ViewerMessage, MsgError> {
    Ok(ViewerMessage {
        topic,
        type_name: M::DEFINITION.type_name,
        schema_text: schema_text(M::DEFINITION),
        stamp_ns: VIEWER_STAMP_NS,
        cdr: to_cdr(m)?,
    })
}

fn header(frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(VIEWER_STAMP_NS),
        frame_id: frame_id.to_string(),
    }
}

fn identity() -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    }
}

fn rgba(rgb: [u8; 3], a: f32) -> ColorRGBA {
    ColorRGBA {
        r: f32::from(rgb[0]) / 255.0,
        g: f32::from(rgb[1]) / 255.0,
        b: f32::from(rgb[2]) / 255.0,
        a,
    }
}

fn point(p: [f64; 3]) -> Point {
    Point {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// A shape marker (sphere, cube, text) at `position`.
fn shape(
    frame: &str,
    ns: &str,
    id: i32,
    marker_type: i32,
    position: [f64; 3],
    scale: [f64; 3],
    colour: ColorRGBA,
) -> Marker {
    Marker {
        header: header(frame),
        ns: ns.to_string(),
        id,
        marker_type,
        action: Marker::ADD,
        pose: Pose {
            position: point(position),
            orientation: identity(),
        },
        scale: Vector3 {
            x: scale[0],
            y: scale[1],
            z: scale[2],
        },
        color: colour,
        ..Marker::default()
    }
}

fn label(frame: &str, ns: &str, id: i32, position: [f64; 3], text: String) -> Marker {
    Marker {
        text,
        ..shape(
            frame,
            ns,
            id,
            Marker::TEXT_VIEW_FACING,
            [position[0], position[1], position[2] + LABEL_LIFT_M],
            [0.0, 0.0, LABEL_HEIGHT_M],
            rgba([255, 255, 255], 1.0),
        )
    }
}

/// The cloud as sensor_msgs/PointCloud2: x, y, z float32 and `rgb` as the float32 whose
/// bytes are 0x00RRGGBB (the PCL/RViz/Foxglove convention).
pub fn cloud_message(cloud: &[ColouredPoint], frame: &str) -> PointCloud2 {
    let field = |name: &str, offset: u32| PointField {
        name: name.to_string(),
        offset,
        datatype: PointField::FLOAT32,
        count: 1,
    };
    const POINT_STEP: u32 = 16;
    let mut data = Vec::with_capacity(cloud.len() * POINT_STEP as usize);
    for p in cloud {
        for c in p.xyz_m {
            data.extend_from_slice(&(c as f32).to_le_bytes());
        }
        let packed = u32::from(p.rgb[0]) << 16 | u32::from(p.rgb[1]) << 8 | u32::from(p.rgb[2]);
        data.extend_from_slice(&packed.to_le_bytes());
    }
    let width = u32::try_from(cloud.len()).unwrap_or(u32::MAX);
    PointCloud2 {
        header: header(frame),
        height: 1,
        width,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("rgb", 12),
        ],
        is_bigendian: false,
        point_step: POINT_STEP,
        row_step: POINT_STEP * width,
        data,
        is_dense: true,
    }
}

/// One LINE_STRIP per trajectory coloured by its points' time over the whole measurement
/// (the figures' colour map and range), and a label with its id at its start.
pub fn trajectory_markers(tracks: &[TrackSeries], frame: &str) -> MarkerArray {
    let times = || tracks.iter().flat_map(|t| t.samples.iter().map(|s| s.0));
    let first = times().fold(f64::INFINITY, f64::min);
    let last = times().fold(f64::NEG_INFINITY, f64::max);
    let span = (last - first).max(f64::MIN_POSITIVE);
    let mut markers = Vec::new();
    for t in tracks.iter().filter(|t| t.samples.len() >= 2) {
        let id = i32::try_from(t.id).unwrap_or(i32::MAX);
        markers.push(Marker {
            header: header(frame),
            ns: ns::TRAJECTORIES.to_string(),
            id,
            marker_type: Marker::LINE_STRIP,
            action: Marker::ADD,
            pose: Pose {
                position: Point::default(),
                orientation: identity(),
            },
            scale: Vector3 {
                x: LINE_WIDTH_M,
                y: 0.0,
                z: 0.0,
            },
            color: rgba([255, 255, 255], 1.0),
            points: t.samples.iter().map(|(_, p)| point(*p)).collect(),
            colors: t
                .samples
                .iter()
                .map(|(t_s, _)| rgba(time_colour((t_s - first) / span), 1.0))
                .collect(),
            ..Marker::default()
        });
        if let Some((t0, p0)) = t.samples.first() {
            markers.push(label(
                frame,
                ns::TRAJECTORY_LABELS,
                id,
                *p0,
                format!("track {} ({t0:.1} s)", t.id),
            ));
        }
    }
    MarkerArray { markers }
}

/// A sphere per flower (a fraction of the visit sphere) and its label.
pub fn flower_markers(messages: &RunMessages, frame: &str) -> MarkerArray {
    let Some(summary) = &messages.visits else {
        return MarkerArray::default();
    };
    let diameter_m = if summary.radius_m.is_finite() && summary.radius_m > 0.0 {
        2.0 * summary.radius_m * FLOWER_SPHERE_FRACTION
    } else {
        DEFAULT_FLOWER_DIAMETER_M
    };
    let mut markers = Vec::new();
    for f in &summary.flowers {
        let id = i32::try_from(f.id).unwrap_or(i32::MAX);
        let p = [f.position.x, f.position.y, f.position.z];
        markers.push(shape(
            frame,
            ns::FLOWERS,
            id,
            Marker::SPHERE,
            p,
            [diameter_m; 3],
            rgba([230, 60, 200], 0.9),
        ));
        let visits = match f.visit_count {
            1 => "1 visit".to_string(),
            n => format!("{n} visits"),
        };
        markers.push(label(
            frame,
            ns::FLOWER_LABELS,
            id,
            p,
            format!("flower {}: {} ({visits})", f.id, f.species),
        ));
    }
    MarkerArray { markers }
}

/// The display colour of a marker box.
fn box_colour(colour: &str) -> [u8; 3] {
    match colour {
        "RED" => [220, 30, 30],
        "BLUE" => [30, 80, 230],
        "YELLOW" => [240, 210, 20],
        "WHITE" => [245, 245, 245],
        _ => [150, 150, 150],
    }
}

/// The marker boxes the calibration found, as cubes at their event-frame centres carried
/// into the world frame (where the registration put them), with their colour and residual.
pub fn box_markers(messages: &RunMessages, frame: &str) -> MarkerArray {
    let (Some(similarity), Some(three_d)) = (&messages.similarity, &messages.markers_3d) else {
        return MarkerArray::default();
    };
    let world = WorldFromEvent::from_similarity(similarity);
    let mut markers = Vec::new();
    for (index, m) in three_d.markers.iter().filter(|m| m.found).enumerate() {
        let p = world.apply(m.position_m.x, m.position_m.y, m.position_m.z);
        let p = [p.x, p.y, p.z];
        let id = i32::try_from(index).unwrap_or(i32::MAX);
        markers.push(shape(
            frame,
            ns::MARKERS,
            id,
            Marker::CUBE,
            p,
            MARKER_BOX_M,
            rgba(box_colour(&m.colour), 0.95),
        ));
        let residual = messages
            .registered_markers
            .as_ref()
            .and_then(|a| a.markers.iter().find(|r| r.colour == m.colour))
            .filter(|r| r.found && r.has_event && r.residual_m.is_finite())
            .map(|r| format!(" ({:.1} mm)", r.residual_m * 1000.0))
            .unwrap_or_default();
        markers.push(label(
            frame,
            ns::MARKER_LABELS,
            id,
            p,
            format!("{}{residual}", m.colour),
        ));
    }
    MarkerArray { markers }
}

/// A 3×3 matrix of a row-major camera_info array.
fn matrix3(r: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(r)
}

fn ros_quaternion(q: UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// The right camera's pose in the left camera's optical frame, from a rectified pair's
/// camera_info: with R_l, R_r the rectifying rotations and the right projection's
/// `P[3] = -f·b`, `X_left = R_lᵀ·R_r·X_right + R_lᵀ·(b, 0, 0)`. None when the pair
/// does not describe a usable rig (no focal length, a non-rotation R).
pub fn right_in_left(left: &CameraInfo, right: &CameraInfo) -> Option<(Rotation3<f64>, V3<f64>)> {
    let focal_px = right.p[0];
    if !(focal_px.is_finite() && focal_px > 0.0) {
        return None;
    }
    let baseline_m = -right.p[3] / focal_px;
    // Orthonormal within float noise of YAML decimals.
    const ROTATION_TOLERANCE: f64 = 1e-6;
    let rotation = |m: Matrix3<f64>| {
        let orthonormal = (m.transpose() * m - Matrix3::identity()).abs().max()
            < ROTATION_TOLERANCE
            && (m.determinant() - 1.0).abs() < ROTATION_TOLERANCE;
        orthonormal.then(|| Rotation3::from_matrix_unchecked(m))
    };
    let r_left = rotation(matrix3(&left.r))?;
    let r_right = rotation(matrix3(&right.r))?;
    let rotation = r_left.inverse() * r_right;
    let translation = r_left.inverse() * V3::new(baseline_m, 0.0, 0.0);
    translation
        .iter()
        .all(|v| v.is_finite())
        .then_some((rotation, translation))
}

/// /tf_static: world → the event frame (the registration's transform, rotation and
/// metric translation) and event frame → right camera (from the camera_info pair).
pub fn tf_static(messages: &RunMessages) -> TFMessage {
    let mut transforms = Vec::new();
    if let Some(s) = &messages.similarity {
        let world = WorldFromEvent::from_similarity(s);
        let t = world.translation_m;
        transforms.push(TransformStamped {
            header: header(&s.parent_frame),
            child_frame_id: s.child_frame.clone(),
            transform: Transform {
                translation: Vector3 {
                    x: t.x,
                    y: t.y,
                    z: t.z,
                },
                rotation: ros_quaternion(world.rotation),
            },
        });
    }
    if let (Some(left), Some(right)) = (&messages.left_camera_info, &messages.right_camera_info) {
        if let Some((r, t)) = right_in_left(left, right) {
            transforms.push(TransformStamped {
                header: header(&left.header.frame_id),
                child_frame_id: right.header.frame_id.clone(),
                transform: Transform {
                    translation: Vector3 {
                        x: t.x,
                        y: t.y,
                        z: t.z,
                    },
                    rotation: ros_quaternion(UnitQuaternion::from_rotation_matrix(&r)),
                },
            });
        }
    }
    TFMessage { transforms }
}

/// Every viewer message, in a fixed topic order, in the registration's world frame
/// (`world` when there is none).
pub fn viewer_messages(
    messages: &RunMessages,
    cloud: &[ColouredPoint],
    tracks: &[TrackSeries],
) -> Result<Vec<ViewerMessage>, MsgError> {
    let frame = messages
        .similarity
        .as_ref()
        .map(|s| s.parent_frame.as_str())
        .filter(|f| !f.is_empty())
        .unwrap_or("world");
    // Without a registration the trajectories stay in their own (event) frame, the cloud
    // in the SfM model's.
    let tracks_frame = match &messages.similarity {
        Some(_) => frame,
        None => messages
            .trajectories
            .first()
            .map(|t| t.header.frame_id.as_str())
            .filter(|f| !f.is_empty())
            .unwrap_or(frame),
    };
    let mut out = vec![
        message(topic::CLOUD, &cloud_message(cloud, frame))?,
        message(
            topic::TRAJECTORIES,
            &trajectory_markers(tracks, tracks_frame),
        )?,
        message(topic::FLOWERS, &flower_markers(messages, frame))?,
        message(topic::MARKERS, &box_markers(messages, frame))?,
    ];
    let tf = tf_static(messages);
    if !tf.transforms.is_empty() {
        out.push(message(topic::TF_STATIC, &tf)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Products of YAML decimals and unit rotations: rounding error ~1e-15.
    const ARITHMETIC_TOLERANCE: f64 = 1e-12;

    fn info(frame: &str, r: [f64; 9], p3: f64) -> CameraInfo {
        let mut p = [0.0; 12];
        p[0] = 1000.0;
        p[3] = p3;
        CameraInfo {
            header: header(frame),
            r,
            p,
            ..CameraInfo::default()
        }
    }

    #[test]
    fn the_right_camera_sits_one_baseline_along_the_rectified_x_axis() {
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        // A 90° turn about y for the left rectification: rectified x is the left camera's -z.
        let quarter_y = [0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0];
        let left = info("left_camera", quarter_y, 0.0);
        let right = info("right_camera", quarter_y, -1000.0 * 0.12);
        let (r, t) = right_in_left(&left, &right).unwrap();
        assert!((r.into_inner() - Matrix3::identity()).abs().max() < ARITHMETIC_TOLERANCE);
        // R_lᵀ·(0.12, 0, 0) is 0.12 times R_l's first row: the rectified x axis is the
        // left camera's -z.
        assert!(
            (t - V3::new(0.0, 0.0, -0.12)).norm() < ARITHMETIC_TOLERANCE,
            "{t}"
        );
        let plain = right_in_left(
            &info("l", identity, 0.0),
            &info("r", identity, -1000.0 * 0.1),
        )
        .unwrap();
        assert!((plain.1 - V3::new(0.1, 0.0, 0.0)).norm() < ARITHMETIC_TOLERANCE);
        let not_rotation = [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(right_in_left(&info("l", not_rotation, 0.0), &info("r", identity, -1.0)).is_none());
    }

    #[test]
    fn without_a_registration_the_trajectories_keep_their_event_frame() {
        use beeline_msgs::tracks::Trajectory;
        let messages = RunMessages {
            trajectories: vec![Trajectory {
                header: header("left_camera"),
                ..Trajectory::default()
            }],
            ..RunMessages::default()
        };
        let tracks = [TrackSeries {
            id: 0,
            samples: vec![(0.0, [0.0, 0.0, 1.0]), (0.1, [0.01, 0.0, 1.0])],
        }];
        let out = viewer_messages(&messages, &[], &tracks).unwrap();
        let strips: MarkerArray = beeline_msgs::from_cdr(
            &out.iter()
                .find(|m| m.topic == topic::TRAJECTORIES)
                .unwrap()
                .cdr,
        )
        .unwrap();
        assert_eq!(strips.markers[0].header.frame_id, "left_camera");
        let cloud: PointCloud2 =
            beeline_msgs::from_cdr(&out.iter().find(|m| m.topic == topic::CLOUD).unwrap().cdr)
                .unwrap();
        assert_eq!(cloud.header.frame_id, "world");
        // No registration, no camera_info: nothing to put on /tf_static.
        assert!(out.iter().all(|m| m.topic != topic::TF_STATIC));
    }

    #[test]
    fn the_cloud_packs_rgb_as_0x00rrggbb() {
        let cloud = [ColouredPoint {
            xyz_m: [1.0, -2.0, 0.5],
            rgb: [0x12, 0x34, 0x56],
        }];
        let m = cloud_message(&cloud, "world");
        assert_eq!(m.width, 1);
        assert_eq!(m.data.len(), 16);
        assert_eq!(&m.data[12..16], &[0x56, 0x34, 0x12, 0x00]);
        assert_eq!(
            f32::from_le_bytes([m.data[4], m.data[5], m.data[6], m.data[7]]),
            -2.0
        );
    }

    #[test]
    fn each_trajectory_is_a_time_coloured_strip_with_a_label() {
        let track = |id: u32, t0: f64| TrackSeries {
            id,
            samples: (0..4)
                .map(|i| (t0 + i as f64, [i as f64, 0.0, 1.0]))
                .collect(),
        };
        let array = trajectory_markers(&[track(4, 0.0), track(9, 2.0)], "world");
        let strips: Vec<&Marker> = array
            .markers
            .iter()
            .filter(|m| m.marker_type == Marker::LINE_STRIP)
            .collect();
        assert_eq!(strips.len(), 2);
        assert_eq!(strips[1].id, 9);
        assert_eq!(strips[0].points.len(), strips[0].colors.len());
        // The first point of the first track is the earliest time (dark end of the map),
        // the last of the second the latest (yellow end).
        assert_eq!(strips[0].colors[0], rgba(time_colour(0.0), 1.0));
        assert_eq!(strips[1].colors[3], rgba(time_colour(1.0), 1.0));
        let labels = array
            .markers
            .iter()
            .filter(|m| m.marker_type == Marker::TEXT_VIEW_FACING)
            .count();
        assert_eq!(labels, 2);
        assert!(array.markers.iter().all(|m| m.header.frame_id == "world"));
    }
}
