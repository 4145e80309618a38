//! The result files of `beeline run` (DESIGN.md §2.6), read back from the run's bag:
//! markers.json, registration.json, trajectories.csv, visits.csv, flowers.csv.
//! Each export says what it could not find instead of inventing it.

use anyhow::Context;
use beeline_msgs::depth::InsectPoints;
use beeline_msgs::markers::{Marker3DArray, MarkerObservationArray};
use beeline_msgs::registration::SimilarityTransform;
use beeline_msgs::registration_markers::{RegisteredMarker, RegisteredMarkerArray};
use beeline_msgs::ros::CameraInfo;
use beeline_msgs::tracks::Trajectory;
use beeline_msgs::visits::VisitSummary;
use beeline_msgs::{from_cdr, RosMessage};
use beeline_runtime::bag::BagReader;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The topics the exports read (as pipeline.launch.yaml names them).
pub mod topic {
    pub const LEFT_MARKERS: &str = "/calibration/left/markers";
    pub const RIGHT_MARKERS: &str = "/calibration/right/markers";
    pub const MARKERS_3D: &str = "/calibration/markers_3d";
    pub const SIMILARITY: &str = "/registration/similarity";
    pub const REGISTERED_MARKERS: &str = "/registration/markers";
    pub const TRAJECTORIES: &str = "/trajectories";
    pub const VISITS: &str = "/visits/summary";
    pub const LEFT_CAMERA_INFO: &str = "/left/camera_info";
    pub const RIGHT_CAMERA_INFO: &str = "/right/camera_info";
    pub const INSECT_POINTS: &str = "/insect_points";
}

/// The last message of every topic the exports need, and all trajectories.
#[derive(Debug, Default)]
pub struct RunMessages {
    pub left_markers: Option<MarkerObservationArray>,
    pub right_markers: Option<MarkerObservationArray>,
    pub markers_3d: Option<Marker3DArray>,
    pub similarity: Option<SimilarityTransform>,
    pub registered_markers: Option<RegisteredMarkerArray>,
    pub trajectories: Vec<Trajectory>,
    pub visits: Option<VisitSummary>,
    pub left_camera_info: Option<CameraInfo>,
    pub right_camera_info: Option<CameraInfo>,
    /// 3D insect points of stereo_depth for the figures: (t_ns, event-frame position in
    /// m); every one up to `MAX_FIGURE_POINTS`, beyond that an even thinning of them
    /// (`insect_point_stride` says which share is kept).
    pub insect_points: Vec<(i64, [f64; 3])>,
    /// One point in this many is in `insect_points` (1 until the cap is reached).
    pub insect_point_stride: u64,
    /// Points seen, kept or not.
    pub insect_points_seen: u64,
}

/// Most insect points kept for the figures (32 MB): a long recording has tens of millions,
/// which would make the memory of `beeline run` grow with its length; a scatter of a
/// million points draws the same picture. When the cap is reached every other kept point
/// is dropped and the stride doubles, so the kept ones stay evenly spread over the run
/// (deterministic: the same bag keeps the same points).
pub const MAX_FIGURE_POINTS: usize = 1 << 20;

impl RunMessages {
    fn keep_insect_point(&mut self, point: (i64, [f64; 3])) {
        let stride = self.insect_point_stride.max(1);
        if self.insect_points_seen.is_multiple_of(stride) {
            if self.insect_points.len() >= MAX_FIGURE_POINTS {
                let mut k = 0;
                self.insect_points.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.insect_point_stride = stride * 2;
                if self.insect_points_seen.is_multiple_of(stride * 2) {
                    self.insect_points.push(point);
                }
            } else {
                self.insect_points.push(point);
            }
        }
        self.insect_points_seen += 1;
    }
}

fn decode<M: RosMessage>(topic: &str, data: &[u8]) -> anyhow::Result<M> {
    from_cdr(data).with_context(|| format!("topic {topic}: undecodable message"))
}

impl RunMessages {
    /// Reads them from the run's bag (a directory, or an MCAP file flushed but not yet
    /// finished).
    pub fn read(bag: &Path) -> anyhow::Result<Self> {
        let reader =
            BagReader::open(bag).with_context(|| format!("cannot open {}", bag.display()))?;
        let mut out = RunMessages::default();
        let wanted = [
            topic::LEFT_MARKERS,
            topic::RIGHT_MARKERS,
            topic::MARKERS_3D,
            topic::SIMILARITY,
            topic::REGISTERED_MARKERS,
            topic::TRAJECTORIES,
            topic::VISITS,
            topic::LEFT_CAMERA_INFO,
            topic::RIGHT_CAMERA_INFO,
            topic::INSECT_POINTS,
        ];
        for message in reader.messages() {
            let message = message.with_context(|| format!("cannot read {}", bag.display()))?;
            let name = &*message.topic_name;
            if !wanted.contains(&name) {
                continue;
            }
            let data = &message.data;
            match name {
                topic::LEFT_MARKERS => out.left_markers = Some(decode(name, data)?),
                topic::RIGHT_MARKERS => out.right_markers = Some(decode(name, data)?),
                topic::MARKERS_3D => out.markers_3d = Some(decode(name, data)?),
                topic::SIMILARITY => out.similarity = Some(decode(name, data)?),
                topic::REGISTERED_MARKERS => out.registered_markers = Some(decode(name, data)?),
                topic::TRAJECTORIES => out.trajectories.push(decode(name, data)?),
                topic::VISITS => out.visits = Some(decode(name, data)?),
                topic::LEFT_CAMERA_INFO => out.left_camera_info = Some(decode(name, data)?),
                topic::RIGHT_CAMERA_INFO => out.right_camera_info = Some(decode(name, data)?),
                topic::INSECT_POINTS => {
                    let points: InsectPoints = decode(name, data)?;
                    for p in &points.points {
                        out.keep_insect_point((
                            p.t_ns,
                            [f64::from(p.x_m), f64::from(p.y_m), f64::from(p.z_m)],
                        ));
                    }
                }
                _ => {}
            }
        }
        Ok(out)
    }
}

/// Event frame → world frame (metres, the SfM model's origin and axes), from the
/// registration: `X_world = R·X_event + t/scale`.
#[derive(Debug, Clone, Copy)]
pub struct WorldFromEvent {
    rotation: UnitQuaternion<f64>,
    translation_m: Vector3<f64>,
}

impl WorldFromEvent {
    pub fn from_similarity(s: &SimilarityTransform) -> Self {
        let q = &s.rotation;
        WorldFromEvent {
            rotation: UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
            translation_m: Vector3::new(s.translation.x, s.translation.y, s.translation.z)
                / s.scale,
        }
    }

    /// A point of the event frame in the world frame (m).
    pub fn apply(&self, x: f64, y: f64, z: f64) -> Vector3<f64> {
        self.rotation * Vector3::new(x, y, z) + self.translation_m
    }
}

fn round6(v: f64) -> Value {
    // Six decimals: µm for metres, 1e-6 px: far below every error we report, and the
    // files stay readable and stable across platforms.
    json!((v * 1e6).round() / 1e6)
}

fn point_json(p: Vector3<f64>) -> Value {
    json!([round6(p.x), round6(p.y), round6(p.z)])
}

/// markers.json: per marker colour, its pixel centres, event-frame and world centres
/// and its residual after registration — or that it is missing and why.
pub fn markers_json(messages: &RunMessages) -> Value {
    let world = messages
        .similarity
        .as_ref()
        .map(WorldFromEvent::from_similarity);
    let mut colours: Vec<String> = Vec::new();
    for array in [&messages.left_markers, &messages.right_markers]
        .into_iter()
        .flatten()
    {
        for m in &array.markers {
            if !colours.contains(&m.colour) {
                colours.push(m.colour.clone());
            }
        }
    }
    if let Some(array) = &messages.markers_3d {
        for m in &array.markers {
            if !colours.contains(&m.colour) {
                colours.push(m.colour.clone());
            }
        }
    }
    let pixel = |array: &Option<MarkerObservationArray>, colour: &str| -> (Value, Option<String>) {
        match array
            .as_ref()
            .and_then(|a| a.markers.iter().find(|m| m.colour == colour))
        {
            Some(m) if m.found => (json!([round6(m.centre_x_px), round6(m.centre_y_px)]), None),
            Some(m) => (Value::Null, Some(m.reason.clone())),
            None => (Value::Null, Some("no observation published".to_string())),
        }
    };
    let markers: Vec<Value> = colours
        .iter()
        .map(|colour| {
            let (left_px, left_reason) = pixel(&messages.left_markers, colour);
            let (right_px, right_reason) = pixel(&messages.right_markers, colour);
            let three_d = messages
                .markers_3d
                .as_ref()
                .and_then(|a| a.markers.iter().find(|m| &m.colour == colour));
            let (event_m, world_m, reason) = match three_d {
                Some(m) if m.found => {
                    let p = &m.position_m;
                    let event = Vector3::new(p.x, p.y, p.z);
                    let world_m = world.map(|w| point_json(w.apply(p.x, p.y, p.z)));
                    (point_json(event), world_m.unwrap_or(Value::Null), None)
                }
                Some(m) => (Value::Null, Value::Null, Some(m.reason.clone())),
                None => (
                    Value::Null,
                    Value::Null,
                    left_reason
                        .clone()
                        .or(right_reason.clone())
                        .or(Some("not triangulated".into())),
                ),
            };
            let registered = registered_marker(messages, colour);
            // The marker's own centre in the SfM model (triangulated from the photos),
            // not the event-frame centre carried through the transform.
            let sfm = registered
                .filter(|r| r.found)
                .map(|r| {
                    let p = &r.position_sfm;
                    point_json(Vector3::new(p.x, p.y, p.z))
                })
                .unwrap_or(Value::Null);
            let residual_m = registered
                .filter(|r| r.found && r.has_event && r.residual_m.is_finite())
                .map(|r| round6(r.residual_m))
                .unwrap_or(Value::Null);
            let found = reason.is_none();
            let mut entry = json!({
                "colour": colour,
                "status": if found { "found" } else { "missing" },
                "left_px": left_px,
                "right_px": right_px,
                "event_m": event_m,
                "sfm": sfm,
                "world_m": world_m,
                "residual_m": residual_m,
            });
            if let Some(reason) = reason.or(left_reason).or(right_reason) {
                if !found {
                    entry["reason"] = json!(reason);
                }
            }
            entry
        })
        .collect();
    json!({ "markers": markers })
}

/// The registration's row for one marker colour, when the registration succeeded.
fn registered_marker<'a>(messages: &'a RunMessages, colour: &str) -> Option<&'a RegisteredMarker> {
    messages
        .registered_markers
        .as_ref()
        .filter(|a| a.registered)
        .and_then(|a| a.markers.iter().find(|m| m.colour == colour))
}

/// registration.json, or None when the registration published nothing.
pub fn registration_json(messages: &RunMessages) -> Option<Value> {
    let s = messages.similarity.as_ref()?;
    let w = WorldFromEvent::from_similarity(s);
    let r = w.rotation.to_rotation_matrix().into_inner();
    let rows: Vec<Value> = (0..3)
        .map(|i| json!([round6(r[(i, 0)]), round6(r[(i, 1)]), round6(r[(i, 2)])]))
        .collect();
    let mut residuals_m = serde_json::Map::new();
    let mut markers_used = 0_u32;
    if let Some(array) = messages
        .registered_markers
        .as_ref()
        .filter(|a| a.registered)
    {
        markers_used = array.markers_used;
        for m in &array.markers {
            if m.found && m.has_event && m.residual_m.is_finite() {
                residuals_m.insert(m.colour.clone(), round6(m.residual_m));
            }
        }
    }
    Some(json!({
        "scale": s.scale,
        "rotation": rows,
        "translation": [round6(s.translation.x), round6(s.translation.y), round6(s.translation.z)],
        "world_scale": 1.0 / s.scale,
        "residuals_m": residuals_m,
        "rms_residual_m": round6(s.rms_residual_m),
        "markers_used": markers_used,
        "parent_frame": s.parent_frame,
        "child_frame": s.child_frame,
    }))
}

/// trajectories.csv: `trajectory_id,t_s,x_m,y_m,z_m` in the world frame (the event frame
/// when no registration exists, which the header comment then says).
pub fn trajectories_csv(messages: &RunMessages, time_zero_ns: i64) -> String {
    let world = messages
        .similarity
        .as_ref()
        .map(WorldFromEvent::from_similarity);
    let mut out = String::new();
    match world {
        Some(_) => out.push_str("# beeline trajectories: world frame (the SfM model's origin and axes, metres); t_s from the start of the measurement recording\n"),
        None => out.push_str("# beeline trajectories: EVENT FRAME (left camera, metres): the registration produced no transform; t_s from the start of the measurement recording\n"),
    }
    out.push_str("trajectory_id,t_s,x_m,y_m,z_m\n");
    let mut sorted: Vec<&Trajectory> = messages.trajectories.iter().collect();
    sorted.sort_by_key(|t| t.id);
    for trajectory in sorted {
        for p in &trajectory.points {
            let v = match world {
                Some(w) => w.apply(p.x, p.y, p.z),
                None => Vector3::new(p.x, p.y, p.z),
            };
            let t_s = (p.t_ns - time_zero_ns) as f64 * 1e-9;
            let _ = writeln!(
                out,
                "{},{t_s:.6},{:.6},{:.6},{:.6}",
                trajectory.id, v.x, v.y, v.z
            );
        }
    }
    out
}

/// visits.csv.
pub fn visits_csv(summary: &VisitSummary) -> String {
    let mut out = String::from("flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s\n");
    for v in &summary.visits {
        let _ = writeln!(
            out,
            "{},{},{:.6},{:.6},{:.6}",
            v.flower_id, v.trajectory_id, v.t_enter_s, v.t_exit_s, v.duration_s
        );
    }
    out
}

/// flowers.csv: per flower its position and statistics.
pub fn flowers_csv(summary: &VisitSummary) -> String {
    let mut out = String::from(
        "flower_id,species,x_m,y_m,z_m,source,height_above_ground_m,visit_count,visitor_count,total_visit_s,mean_visit_s\n",
    );
    for f in &summary.flowers {
        let source = if f.source == beeline_msgs::visits::Flower::SOURCE_MANUAL {
            "manual"
        } else {
            "detected"
        };
        let _ = writeln!(
            out,
            "{},{},{:.6},{:.6},{:.6},{source},{:.6},{},{},{:.6},{:.6}",
            f.id,
            f.species,
            f.position.x,
            f.position.y,
            f.position.z,
            f.height_above_ground_m,
            f.visit_count,
            f.visitor_count,
            f.total_visit_s,
            f.mean_visit_s
        );
    }
    out
}

/// Counts for the headline of a run.
pub fn headline(messages: &RunMessages) -> BTreeMap<&'static str, String> {
    let mut h = BTreeMap::new();
    let found = |a: &Option<MarkerObservationArray>| {
        a.as_ref()
            .map(|a| {
                format!(
                    "{}/{}",
                    a.markers.iter().filter(|m| m.found).count(),
                    a.markers.len()
                )
            })
            .unwrap_or_else(|| "not produced".into())
    };
    h.insert("markers found (left)", found(&messages.left_markers));
    h.insert("markers found (right)", found(&messages.right_markers));
    h.insert(
        "registration rms residual",
        messages
            .similarity
            .as_ref()
            .map(|s| format!("{:.4} m", s.rms_residual_m))
            .unwrap_or_else(|| "not produced".into()),
    );
    h.insert("trajectories", messages.trajectories.len().to_string());
    h.insert(
        "visits",
        messages
            .visits
            .as_ref()
            .map(|v| v.visits.len().to_string())
            .unwrap_or_else(|| "not produced".into()),
    );
    h
}

pub mod figures;
pub mod ply;
pub mod report;
pub mod scenes;
pub mod viewer;

/// The SfM model's points in the world frame (m): `world_scale` m per SfM unit (1 when
/// no registration exists; the points then stay in SfM units).
pub fn world_cloud(model: &beeline_colmap::Model, world_scale: f64) -> Vec<ply::ColouredPoint> {
    model
        .points3d
        .values()
        .map(|p| ply::ColouredPoint {
            xyz_m: p.xyz.map(|v| v * world_scale),
            rgb: p.rgb,
        })
        .collect()
}

/// Every trajectory's samples in the world frame (the event frame without a
/// registration), by id, times from `time_zero_ns`.
pub fn track_series(messages: &RunMessages, time_zero_ns: i64) -> Vec<figures::TrackSeries> {
    let world = messages
        .similarity
        .as_ref()
        .map(WorldFromEvent::from_similarity);
    let mut sorted: Vec<&Trajectory> = messages.trajectories.iter().collect();
    sorted.sort_by_key(|t| t.id);
    sorted
        .into_iter()
        .map(|t| figures::TrackSeries {
            id: t.id,
            samples: t
                .points
                .iter()
                .map(|p| {
                    let v = match world {
                        Some(w) => w.apply(p.x, p.y, p.z),
                        None => Vector3::new(p.x, p.y, p.z),
                    };
                    ((p.t_ns - time_zero_ns) as f64 * 1e-9, [v.x, v.y, v.z])
                })
                .collect(),
        })
        .collect()
}

/// Every 3D insect point of stereo_depth in the world frame (the event frame without a
/// registration): (t_s from `time_zero_ns`, position in m), in bag order.
pub fn insect_points_world(messages: &RunMessages, time_zero_ns: i64) -> Vec<(f64, [f64; 3])> {
    let world = messages
        .similarity
        .as_ref()
        .map(WorldFromEvent::from_similarity);
    messages
        .insect_points
        .iter()
        .map(|(t_ns, p)| {
            let v = match world {
                Some(w) => w.apply(p[0], p[1], p[2]),
                None => Vector3::from(*p),
            };
            ((t_ns - time_zero_ns) as f64 * 1e-9, [v.x, v.y, v.z])
        })
        .collect()
}

/// The trajectories as PLY polylines, each point coloured by its time over the whole
/// measurement.
pub fn track_polylines(tracks: &[figures::TrackSeries]) -> Vec<ply::Polyline> {
    let times = || tracks.iter().flat_map(|t| t.samples.iter().map(|s| s.0));
    let first = times().fold(f64::INFINITY, f64::min);
    let last = times().fold(f64::NEG_INFINITY, f64::max);
    let span = (last - first).max(f64::MIN_POSITIVE);
    tracks
        .iter()
        .map(|t| ply::Polyline {
            points: t
                .samples
                .iter()
                .map(|(t_s, xyz_m)| ply::ColouredPoint {
                    xyz_m: *xyz_m,
                    rgb: figures::time_colour((t_s - first) / span),
                })
                .collect(),
        })
        .collect()
}

/// Altitude over time per trajectory: above the visit service's ground plane when it
/// fitted one, else the world z.
pub fn altitude_series(
    tracks: &[figures::TrackSeries],
    ground_plane: Option<[f64; 4]>,
) -> Vec<(u32, Vec<(f64, f64)>)> {
    tracks
        .iter()
        .map(|t| {
            let samples = t
                .samples
                .iter()
                .map(|(t_s, p)| {
                    let altitude = match ground_plane {
                        Some([a, b, c, d]) => a * p[0] + b * p[1] + c * p[2] + d,
                        None => p[2],
                    };
                    (*t_s, altitude)
                })
                .collect();
            (t.id, samples)
        })
        .collect()
}

/// Speed over time per trajectory (m/s), from consecutive samples, at their mid-time.
pub fn speed_series(tracks: &[figures::TrackSeries]) -> Vec<(u32, Vec<(f64, f64)>)> {
    tracks
        .iter()
        .map(|t| {
            let samples = t
                .samples
                .windows(2)
                .filter_map(|w| {
                    let ((t0, a), (t1, b)) = (w[0], w[1]);
                    let dt = t1 - t0;
                    (dt > 0.0).then(|| {
                        let d = Vector3::from(b) - Vector3::from(a);
                        (0.5 * (t0 + t1), d.norm() / dt)
                    })
                })
                .collect();
            (t.id, samples)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sums of a few products of small decimals: rounding error is ~1e-15.
    const ARITHMETIC_TOLERANCE: f64 = 1e-12;

    #[test]
    fn figure_points_are_thinned_evenly_beyond_the_cap() {
        let mut messages = RunMessages::default();
        let total = 3 * MAX_FIGURE_POINTS as i64 + 5;
        for i in 0..total {
            messages.keep_insect_point((i, [0.0; 3]));
        }
        // 3.0 M points: the stride doubled twice, to 4; every kept point is a multiple of
        // it, none is missing in between, and the kept ones reach the end of the run.
        assert_eq!(messages.insect_point_stride, 4);
        assert_eq!(messages.insect_points_seen, total as u64);
        assert!(messages.insect_points.len() <= MAX_FIGURE_POINTS);
        for (k, (t, _)) in messages.insect_points.iter().enumerate() {
            assert_eq!(*t, 4 * k as i64, "kept point {k}");
        }
        let last = messages.insect_points.last().map_or(0, |p| p.0);
        assert!(total - last <= 4, "last kept {last} of {total}");
        // Under the cap every point is kept.
        let mut few = RunMessages::default();
        for i in 0..1000 {
            few.keep_insect_point((i, [0.0; 3]));
        }
        assert_eq!(few.insect_points.len(), 1000);
    }

    #[test]
    fn speed_of_a_uniform_motion_is_its_speed() {
        let tracks = vec![figures::TrackSeries {
            id: 1,
            samples: (0..5)
                .map(|i| (i as f64 * 0.5, [i as f64 * 0.3, i as f64 * 0.4, 1.0]))
                .collect(),
        }];
        let speed = speed_series(&tracks);
        assert_eq!(speed[0].1.len(), 4);
        for (t, v) in &speed[0].1 {
            // 0.5 m per 0.5 s.
            assert!((v - 1.0).abs() < ARITHMETIC_TOLERANCE, "{t}: {v}");
        }
        let flat = altitude_series(&tracks, Some([0.0, 0.0, 1.0, -0.25]));
        assert!((flat[0].1[3].1 - 0.75).abs() < ARITHMETIC_TOLERANCE);
        let raw = altitude_series(&tracks, None);
        assert!((raw[0].1[0].1 - 1.0).abs() < ARITHMETIC_TOLERANCE);
    }

    #[test]
    fn per_marker_residuals_come_from_the_registration_rows() {
        use beeline_msgs::ros::Point;
        let row = |colour: &str, found: bool, residual_m: f64| RegisteredMarker {
            colour: colour.to_string(),
            found,
            has_event: true,
            position_sfm: Point {
                x: 1.5,
                y: -2.0,
                z: 0.25,
            },
            residual_m,
            ..Default::default()
        };
        let messages = RunMessages {
            similarity: Some(SimilarityTransform {
                scale: 2.0,
                rotation: beeline_msgs::ros::Quaternion {
                    w: 1.0,
                    ..Default::default()
                },
                ..Default::default()
            }),
            registered_markers: Some(RegisteredMarkerArray {
                registered: true,
                markers_used: 2,
                markers: vec![
                    row("RED", true, 0.003),
                    row("BLUE", true, 0.0045),
                    row("WHITE", false, f64::NAN),
                ],
                ..Default::default()
            }),
            markers_3d: Some(Marker3DArray {
                markers: ["RED", "BLUE", "WHITE"]
                    .iter()
                    .map(|c| beeline_msgs::markers::Marker3D {
                        colour: c.to_string(),
                        found: true,
                        ..Default::default()
                    })
                    .collect(),
                ..Default::default()
            }),
            ..Default::default()
        };
        let registration = registration_json(&messages).unwrap();
        assert_eq!(registration["markers_used"], 2);
        let residuals = registration["residuals_m"].as_object().unwrap();
        assert_eq!(residuals.len(), 2, "{residuals:?}");
        assert!((residuals["BLUE"].as_f64().unwrap() - 0.0045).abs() < ARITHMETIC_TOLERANCE);
        let markers = markers_json(&messages);
        let by_colour = |c: &str| {
            markers["markers"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["colour"] == c)
                .unwrap()
                .clone()
        };
        assert!(
            (by_colour("RED")["residual_m"].as_f64().unwrap() - 0.003).abs() < ARITHMETIC_TOLERANCE
        );
        assert_eq!(by_colour("RED")["sfm"], json!([1.5, -2.0, 0.25]));
        assert!(by_colour("WHITE")["residual_m"].is_null());
        assert!(by_colour("WHITE")["sfm"].is_null());
    }
}
