//! The flower_visits node: world-frame trajectories into the visit engine, the
//! `query_visits` service, and the summary at the end.

use crate::config::VisitsConfig;
use crate::core::detect::{detect_flower_heads, ColouredPoint};
use crate::core::flowers::{merge_flowers, parse_flowers, FlowerList, FlowerSource, FlowerUnits};
use crate::core::ground::fit_ground_plane;
use crate::core::query::{Answer, Query, Target, VisitEngine};
use crate::core::tracks::TrackPoint;
use crate::core::transform::{rotation_from_quaternion, WorldTransform};
use crate::error::VisitsError;
use beeline_msgs::registration::SimilarityTransform;
use beeline_msgs::ros::{Header, Point, TFMessage, Time};
use beeline_msgs::tracks::Trajectory;
use beeline_msgs::visits::{
    Flower, FlowerVisit, QueryVisitsRequest, QueryVisitsResponse, TrajectoryVisitStats,
    VisitSummary, QUERY_VISITS_REQUEST, QUERY_VISITS_RESPONSE,
};
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, Node, NodeConfig, NodeError, Outbox, Port, ServicePort};
use beeline_runtime::RuntimeError;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Input ports.
const TRAJECTORIES: usize = 0;
const SIMILARITY: usize = 1;
const TF_STATIC: usize = 2;
/// Output ports.
const SUMMARY: usize = 0;
const WORLD_TRAJECTORIES: usize = 1;

/// What the node has read at start-up, before the scale is known.
#[derive(Debug, Default)]
struct SceneInputs {
    flowers: Option<FlowerList>,
    /// SfM cloud in SfM units.
    cloud: Vec<ColouredPoint>,
}

/// Counts visits of world-frame trajectories to flowers; answers `query_visits`. See
/// README.md.
#[derive(Debug)]
pub struct FlowerVisits {
    config: VisitsConfig,
    scene: SceneInputs,
    engine: Option<VisitEngine>,
    /// Child frame → transform into the world frame, from the similarity (preferred)
    /// and from tf_static.
    similarity: BTreeMap<String, WorldTransform>,
    tf: BTreeMap<String, WorldTransform>,
    pending: Vec<Trajectory>,
    last_stamp_ns: i64,
}

fn read_text(path: &str) -> Result<String, VisitsError> {
    std::fs::read_to_string(path).map_err(|source| VisitsError::Io {
        path: PathBuf::from(path),
        source,
    })
}

impl FlowerVisits {
    /// The topic of trajectories (event or world frame).
    pub const TRAJECTORIES: &'static str = "trajectories";
    /// The registration's similarity (latched).
    pub const SIMILARITY: &'static str = "registration/similarity";
    /// tf_static.
    pub const TF_STATIC: &'static str = "/tf_static";
    /// The summary, published once at the end (latched).
    pub const SUMMARY: &'static str = "visits/summary";
    /// The trajectories in the world frame, as they become known.
    pub const WORLD_TRAJECTORIES: &'static str = "world/trajectories";
    /// The service.
    pub const SERVICE: &'static str = "query_visits";

    /// A node from its configuration, reading `flowers_file` and `colmap_model`.
    pub fn open(config: VisitsConfig) -> Result<Self, VisitsError> {
        let mut scene = SceneInputs::default();
        if !config.flowers_file.is_empty() {
            let text = read_text(&config.flowers_file)?;
            scene.flowers =
                Some(
                    parse_flowers(&text).map_err(|problem| VisitsError::FlowersFile {
                        path: PathBuf::from(&config.flowers_file),
                        problem,
                    })?,
                );
        }
        if !config.colmap_model.is_empty() {
            let path = PathBuf::from(&config.colmap_model);
            let (model, _format) =
                beeline_colmap::read_model(&path).map_err(|source| VisitsError::Colmap {
                    path,
                    source: Box::new(source),
                })?;
            scene.cloud = model
                .points3d
                .values()
                .map(|p| ColouredPoint {
                    position_m: p.xyz,
                    rgb: p.rgb,
                })
                .collect();
        }
        Ok(Self::with_scene(config, scene.flowers, scene.cloud))
    }

    /// A node from already-read inputs (tests, tools): a flowers list and an SfM cloud
    /// in SfM units.
    pub fn with_scene(
        config: VisitsConfig,
        flowers: Option<FlowerList>,
        cloud: Vec<ColouredPoint>,
    ) -> Self {
        let mut node = FlowerVisits {
            config,
            scene: SceneInputs { flowers, cloud },
            engine: None,
            similarity: BTreeMap::new(),
            tf: BTreeMap::new(),
            pending: Vec::new(),
            last_stamp_ns: i64::MIN,
        };
        if !node.needs_scale() {
            node.build_engine(1.0);
        } else if node.config.sfm_units_per_m > 0.0 {
            node.build_engine(node.config.sfm_units_per_m);
        }
        node
    }

    /// Builds the node from a launch-file configuration.
    pub fn from_node_config(config: &NodeConfig) -> Result<Box<dyn Node>, RuntimeError> {
        let (visits_config, _table) = VisitsConfig::from_node_config(config)?;
        let node = FlowerVisits::open(visits_config).map_err(|e| RuntimeError::NodeStart {
            node: config.full_name(),
            source: Box::new(e),
        })?;
        Ok(Box::new(node))
    }

    /// The engine, once flowers and the scale are known.
    pub fn engine(&self) -> Option<&VisitEngine> {
        self.engine.as_ref()
    }

    fn needs_scale(&self) -> bool {
        !self.scene.cloud.is_empty()
            || self
                .scene
                .flowers
                .as_ref()
                .is_some_and(|f| f.units == FlowerUnits::Sfm && !f.flowers.is_empty())
    }

    fn build_engine(&mut self, sfm_units_per_m: f64) {
        let to_m = |p: [f64; 3]| p.map(|c| c / sfm_units_per_m);
        let cloud_m: Vec<ColouredPoint> = self
            .scene
            .cloud
            .iter()
            .map(|p| ColouredPoint {
                position_m: to_m(p.position_m),
                rgb: p.rgb,
            })
            .collect();
        let positions: Vec<[f64; 3]> = cloud_m.iter().map(|p| p.position_m).collect();
        let ground = fit_ground_plane(&positions, &self.config.ground);
        let manual = self
            .scene
            .flowers
            .as_ref()
            .map(|f| f.to_world(sfm_units_per_m))
            .unwrap_or_default();
        let detected = detect_flower_heads(&cloud_m, &self.config.species, &self.config.clustering);
        let (flowers, _dropped) = merge_flowers(manual, detected, self.config.merge_radius_m);
        self.engine = Some(
            VisitEngine::new(
                flowers,
                ground,
                self.config.radius_m,
                self.config.hysteresis_s,
            )
            .with_rejoin_gap_s(self.config.rejoin_gap_s),
        );
    }

    fn transform_for(&self, frame: &str) -> Option<WorldTransform> {
        if frame == self.config.world_frame {
            return Some(WorldTransform::IDENTITY);
        }
        self.similarity
            .get(frame)
            .or_else(|| self.tf.get(frame))
            .copied()
    }

    /// Moves every pending trajectory whose transform is known into the engine.
    fn release(&mut self, stamp_ns: i64, out: &mut Outbox) -> Result<(), NodeError> {
        if self.engine.is_none() {
            return Ok(());
        }
        let pending = std::mem::take(&mut self.pending);
        for trajectory in pending {
            match self.transform_for(&trajectory.header.frame_id) {
                Some(transform) => self.store(trajectory, &transform, stamp_ns, out)?,
                None => self.pending.push(trajectory),
            }
        }
        Ok(())
    }

    fn store(
        &mut self,
        mut trajectory: Trajectory,
        transform: &WorldTransform,
        stamp_ns: i64,
        out: &mut Outbox,
    ) -> Result<(), NodeError> {
        let Some(engine) = self.engine.as_mut() else {
            self.pending.push(trajectory);
            return Ok(());
        };
        let points: Vec<TrackPoint> = trajectory
            .points
            .iter_mut()
            .map(|p| {
                let [x, y, z] = transform.apply(&[p.x, p.y, p.z]);
                (p.x, p.y, p.z) = (x, y, z);
                TrackPoint {
                    t_s: (p.t_ns - self.config.time_zero_ns) as f64 * 1e-9,
                    position_m: [x, y, z],
                    speed_m_s: if p.speed_m_s.is_finite() {
                        p.speed_m_s
                    } else {
                        f64::NAN
                    },
                }
            })
            .collect();
        match engine.store.add(trajectory.id, &points) {
            Ok(added) => out.count_dropped(
                "trajectory points with a non-finite time or position",
                added.dropped_non_finite as u64,
            ),
            Err(rejection) => return Err(NodeError::new("trajectory not stored", rejection)),
        }
        trajectory.header.frame_id = self.config.world_frame.clone();
        let stamp_ns = stamp_ns.max(self.last_stamp_ns);
        self.last_stamp_ns = stamp_ns;
        out.publish(WORLD_TRAJECTORIES, stamp_ns, &trajectory)
    }

    fn on_similarity(&mut self, input: &Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        let message: SimilarityTransform = input.decode()?;
        let q = &message.rotation;
        let t = &message.translation;
        let transform =
            WorldTransform::from_similarity(message.scale, [q.x, q.y, q.z, q.w], [t.x, t.y, t.z])
                .map_err(|e| {
                NodeError::new(
                    "unusable similarity transform",
                    format!("{} → {}: {e}", message.child_frame, message.parent_frame),
                )
            })?;
        if message.parent_frame != self.config.world_frame {
            return Err(NodeError::new(
                "similarity transform into another frame",
                format!(
                    "parent_frame {:?}, but world_frame is {:?}",
                    message.parent_frame, self.config.world_frame
                ),
            ));
        }
        self.check_agreement(&message.child_frame, &transform, None, out);
        self.similarity
            .insert(message.child_frame.clone(), transform);
        if self.engine.is_none() {
            let scale = if self.config.sfm_units_per_m > 0.0 {
                self.config.sfm_units_per_m
            } else {
                message.scale
            };
            self.build_engine(scale);
        }
        self.release(input.stamp_ns, out)
    }

    fn check_agreement(
        &self,
        child: &str,
        similarity: &WorldTransform,
        tf: Option<&WorldTransform>,
        out: &mut Outbox,
    ) {
        if let Some(tf) = tf.or_else(|| self.tf.get(child)) {
            let (_, translation_m) = similarity.difference(tf);
            if translation_m > self.config.transform_agreement_m {
                out.count_dropped(
                    "tf_static disagrees with the similarity (similarity used)",
                    1,
                );
            }
        }
    }

    fn on_tf(&mut self, input: &Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        let message: TFMessage = input.decode()?;
        for stamped in &message.transforms {
            if stamped.header.frame_id != self.config.world_frame {
                continue;
            }
            let q = &stamped.transform.rotation;
            let t = &stamped.transform.translation;
            let Some(rotation) = rotation_from_quaternion(q.x, q.y, q.z, q.w) else {
                out.count_dropped("tf_static transform with a non-unit rotation", 1);
                continue;
            };
            let transform = WorldTransform {
                rotation,
                translation_m: [t.x, t.y, t.z],
            };
            if !transform.translation_m.iter().all(|c| c.is_finite()) {
                out.count_dropped("tf_static transform with a non-finite translation", 1);
                continue;
            }
            if let Some(similarity) = self.similarity.get(&stamped.child_frame_id) {
                self.check_agreement(&stamped.child_frame_id, similarity, Some(&transform), out);
            }
            self.tf.insert(stamped.child_frame_id.clone(), transform);
        }
        self.release(input.stamp_ns, out)
    }

    /// Answers one decoded request.
    pub fn answer(&mut self, request: &QueryVisitsRequest) -> QueryVisitsResponse {
        let failure = |error: String| QueryVisitsResponse {
            ok: false,
            error,
            mean_visit_s: f64::NAN,
            ..QueryVisitsResponse::default()
        };
        let Some(engine) = self.engine.as_mut() else {
            return failure(
                "not ready: the flowers are in SfM units and no SimilarityTransform (scale) has arrived yet"
                    .to_string(),
            );
        };
        let p = &request.position;
        let target = match request.kind {
            QueryVisitsRequest::FLOWER => Target::Flower(request.flower_id),
            QueryVisitsRequest::POSITION => Target::Position([p.x, p.y, p.z]),
            QueryVisitsRequest::TRAJECTORY => Target::Trajectory(request.trajectory_id),
            kind => return failure(VisitsError::UnknownKind { kind }.to_string()),
        };
        let query = Query {
            target,
            radius_m: (request.radius_m != 0.0).then_some(request.radius_m),
            window_s: request
                .has_time_window
                .then_some((request.from_s, request.to_s)),
        };
        match engine.query(&query) {
            Ok(answer) => {
                let mut response = response_from(&answer);
                if !self.pending.is_empty() && response.visits.is_empty() {
                    response.note.push_str(&format!(
                        "; {} trajectories wait for their world transform",
                        self.pending.len()
                    ));
                }
                response
            }
            Err(e) => failure(e.to_string()),
        }
    }

    /// The summary of everything received so far.
    pub fn summary(&mut self) -> Option<VisitSummary> {
        let engine = self.engine.as_mut()?;
        let visits = engine.all_visits();
        let flowers = engine
            .flower_stats(&visits)
            .into_iter()
            .map(|s| Flower {
                id: s.flower.id,
                species: s.flower.species.clone(),
                source: match s.flower.source {
                    FlowerSource::Manual => Flower::SOURCE_MANUAL,
                    FlowerSource::Detected => Flower::SOURCE_DETECTED,
                },
                position: Point {
                    x: s.flower.position_m[0],
                    y: s.flower.position_m[1],
                    z: s.flower.position_m[2],
                },
                support_points: s.flower.support_points,
                height_above_ground_m: s.height_above_ground_m,
                visit_count: s.visit_count as u32,
                visitor_count: s.visitor_count as u32,
                total_visit_s: s.total_visit_s,
                mean_visit_s: s.mean_visit_s,
            })
            .collect();
        let trajectories = engine
            .trajectory_stats(&visits)
            .into_iter()
            .map(|s| TrajectoryVisitStats {
                trajectory_id: s.trajectory_id,
                start_s: s.start_s,
                end_s: s.end_s,
                point_count: s.point_count as u32,
                visit_count: s.visit_count as u32,
                total_visit_s: s.total_visit_s,
                mean_visit_s: s.mean_visit_s,
                flower_sequence: s.flower_sequence,
                mean_altitude_m: s.mean_altitude_m,
                min_altitude_m: s.min_altitude_m,
                max_altitude_m: s.max_altitude_m,
                mean_speed_m_s: s.mean_speed_m_s,
                max_speed_m_s: s.max_speed_m_s,
            })
            .collect();
        Some(VisitSummary {
            header: Header {
                stamp: Time::from_nanos(self.last_stamp_ns.max(0)),
                frame_id: self.config.world_frame.clone(),
            },
            flowers,
            visits: visits.iter().map(visit_message).collect(),
            trajectories,
            has_ground_plane: engine.ground.is_some(),
            ground_plane: engine.ground.map_or([f64::NAN; 4], |g| g.coefficients()),
            radius_m: engine.radius_m,
            hysteresis_s: engine.hysteresis_s,
        })
    }
}

fn visit_message(v: &crate::core::visits::Visit) -> FlowerVisit {
    FlowerVisit {
        flower_id: v.flower_id,
        trajectory_id: v.trajectory_id,
        t_enter_s: v.t_enter_s,
        t_exit_s: v.t_exit_s,
        duration_s: v.duration_s(),
    }
}

fn response_from(answer: &Answer) -> QueryVisitsResponse {
    QueryVisitsResponse {
        ok: true,
        error: String::new(),
        note: answer.note.clone(),
        visit_count: answer.visits.len() as u32,
        visitor_count: answer.visitor_count as u32,
        total_visit_s: answer.total_visit_s,
        mean_visit_s: answer.mean_visit_s,
        visits: answer.visits.iter().map(visit_message).collect(),
    }
}

impl Node for FlowerVisits {
    fn inputs(&self) -> Vec<Port> {
        vec![
            Port::data::<Trajectory>(Self::TRAJECTORIES),
            Port::latched::<SimilarityTransform>(Self::SIMILARITY),
            Port::latched::<TFMessage>(Self::TF_STATIC),
        ]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![
            Port::latched::<VisitSummary>(Self::SUMMARY),
            Port::data::<Trajectory>(Self::WORLD_TRAJECTORIES),
        ]
    }

    fn services(&self) -> Vec<ServicePort> {
        vec![ServicePort {
            name: Self::SERVICE,
            service_type: "beeline_msgs/srv/QueryVisits",
            request: &QUERY_VISITS_REQUEST,
            response: &QUERY_VISITS_RESPONSE,
        }]
    }

    fn on_input(&mut self, input: Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        self.last_stamp_ns = self.last_stamp_ns.max(input.stamp_ns);
        match input.port {
            TRAJECTORIES => {
                let trajectory: Trajectory = input.decode()?;
                self.pending.push(trajectory);
                self.release(input.stamp_ns, out)
            }
            SIMILARITY => self.on_similarity(&input, out),
            TF_STATIC => self.on_tf(&input, out),
            port => Err(NodeError::new(
                "unexpected input",
                format!("flower_visits has 3 inputs, got one on port {port}"),
            )),
        }
    }

    fn finish(&mut self, out: &mut Outbox) -> Result<(), NodeError> {
        out.count_dropped(
            "trajectories without a world transform at the end",
            self.pending.len() as u64,
        );
        if let Some(summary) = self.summary() {
            out.publish(SUMMARY, self.last_stamp_ns.max(0), &summary)?;
        }
        Ok(())
    }

    fn on_request(&mut self, service: usize, request: &[u8]) -> Result<Vec<u8>, NodeError> {
        if service != 0 {
            return Err(NodeError::new(
                "unknown service",
                format!("flower_visits has one service, got a request for {service}"),
            ));
        }
        let request: QueryVisitsRequest =
            from_cdr(request).map_err(|e| NodeError::new("undecodable request", e))?;
        let response = self.answer(&request);
        to_cdr(&response).map_err(|e| NodeError::new("unencodable response", e))
    }
}
