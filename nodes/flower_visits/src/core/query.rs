//! The questions an ecologist asks, answered from the stored trajectories: visitors of
//! a flower (or of any point) in a time window, the flower sequence of one insect, and
//! the statistics per flower and per trajectory.

use super::flowers::FlowerSite;
use super::ground::GroundPlane;
use super::tracks::{Track, TrackStore};
use super::visits::{
    join_unseen_stays, seen_visits, segment_visits, Sphere, Visit, DEFAULT_REJOIN_GAP_S,
};
use crate::error::VisitsError;
use std::collections::BTreeSet;

/// What is asked about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Visits to a known flower.
    Flower(u32),
    /// Visits to a sphere around a world-frame position (m).
    Position([f64; 3]),
    /// The ordered visits of one trajectory to every known flower.
    Trajectory(u32),
}

/// One query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Query {
    pub target: Target,
    /// `None`: the engine's radius.
    pub radius_m: Option<f64>,
    /// Only visits overlapping `[from_s, to_s]`.
    pub window_s: Option<(f64, f64)>,
}

/// The answer to a query.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// Sorted by (t_enter_s, trajectory_id, flower_id).
    pub visits: Vec<Visit>,
    /// Distinct trajectories (flower and position queries) or flowers (trajectory
    /// queries) among the visits.
    pub visitor_count: usize,
    pub total_visit_s: f64,
    /// NaN without visits.
    pub mean_visit_s: f64,
    /// Why the answer is empty, when it is.
    pub note: String,
}

/// Per-flower statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowerStats {
    pub flower: FlowerSite,
    /// NaN without a ground plane.
    pub height_above_ground_m: f64,
    pub visit_count: usize,
    pub visitor_count: usize,
    pub total_visit_s: f64,
    pub mean_visit_s: f64,
}

/// Per-trajectory statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryStats {
    pub trajectory_id: u32,
    pub start_s: f64,
    pub end_s: f64,
    pub point_count: usize,
    pub visit_count: usize,
    pub total_visit_s: f64,
    pub mean_visit_s: f64,
    pub flower_sequence: Vec<u32>,
    /// Above the ground plane; NaN without one.
    pub mean_altitude_m: f64,
    pub min_altitude_m: f64,
    pub max_altitude_m: f64,
    pub mean_speed_m_s: f64,
    pub max_speed_m_s: f64,
}

/// Trajectories, flowers and the visit definition.
#[derive(Debug)]
pub struct VisitEngine {
    pub store: TrackStore,
    /// Sorted by id.
    pub flowers: Vec<FlowerSite>,
    pub ground: Option<GroundPlane>,
    /// Default visit radius (m).
    pub radius_m: f64,
    /// Excursions out of the radius up to this long belong to the visit (s).
    pub hysteresis_s: f64,
    /// A trajectory lost inside a sphere and another found inside it at most this long
    /// after make one visit (s; 0: never). See [`join_unseen_stays`].
    pub rejoin_gap_s: f64,
    scratch: Vec<u32>,
}

fn sort_visits(visits: &mut [Visit]) {
    visits.sort_by(|a, b| {
        a.t_enter_s
            .total_cmp(&b.t_enter_s)
            .then(a.trajectory_id.cmp(&b.trajectory_id))
            .then(a.flower_id.cmp(&b.flower_id))
    });
}

fn totals(visits: &[Visit]) -> (f64, f64) {
    let total: f64 = visits.iter().map(Visit::duration_s).sum();
    let mean = if visits.is_empty() {
        f64::NAN
    } else {
        total / visits.len() as f64
    };
    (total, mean)
}

impl VisitEngine {
    /// An engine over `flowers` with no trajectories yet.
    pub fn new(
        mut flowers: Vec<FlowerSite>,
        ground: Option<GroundPlane>,
        radius_m: f64,
        hysteresis_s: f64,
    ) -> Self {
        flowers.sort_by_key(|f| f.id);
        VisitEngine {
            store: TrackStore::new(),
            flowers,
            ground,
            radius_m,
            hysteresis_s,
            rejoin_gap_s: DEFAULT_REJOIN_GAP_S,
            scratch: Vec::new(),
        }
    }

    /// The same engine with another [`Self::rejoin_gap_s`].
    pub fn with_rejoin_gap_s(mut self, rejoin_gap_s: f64) -> Self {
        self.rejoin_gap_s = rejoin_gap_s;
        self
    }

    /// The flower with id `id`.
    pub fn flower(&self, id: u32) -> Option<&FlowerSite> {
        self.flowers
            .binary_search_by_key(&id, |f| f.id)
            .ok()
            .map(|i| &self.flowers[i])
    }

    fn unknown_flower(&self, id: u32) -> VisitsError {
        let mut known: Vec<String> = self
            .flowers
            .iter()
            .take(20)
            .map(|f| f.id.to_string())
            .collect();
        if self.flowers.len() > 20 {
            known.push(format!("… {} in all", self.flowers.len()));
        }
        VisitsError::UnknownFlower {
            id,
            known: if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            },
        }
    }

    /// Visits of every trajectory to `sphere`, labelled `flower_id`, unsorted; with
    /// `only`, the visits of that trajectory alone (not joined to others').
    fn visits_to(&mut self, sphere: &Sphere, flower_id: u32, only: Option<u32>) -> Vec<Visit> {
        self.store.prepare_index();
        let mut scratch = std::mem::take(&mut self.scratch);
        let mut visits = Vec::new();
        for (track, inside) in
            self.store
                .points_within(&sphere.centre_m, sphere.radius_m, &mut scratch)
        {
            if only.is_some_and(|id| id != track.id) {
                continue;
            }
            let own = segment_visits(track, &inside, sphere, self.hysteresis_s, flower_id);
            visits.extend(seen_visits(track, &inside, own));
        }
        self.scratch = scratch;
        if only.is_some() {
            visits.into_iter().map(|v| v.visit).collect()
        } else {
            join_unseen_stays(visits, self.rejoin_gap_s)
        }
    }

    /// Answers one query. Unknown ids, a bad radius or position, and an empty window
    /// are errors; a valid query without visits is an empty answer with a note.
    pub fn query(&mut self, query: &Query) -> Result<Answer, VisitsError> {
        let radius_m = match query.radius_m {
            None => self.radius_m,
            Some(r) if r.is_finite() && r >= 0.0 => r,
            Some(r) => return Err(VisitsError::BadRadius { radius_m: r }),
        };
        if let Some((from_s, to_s)) = query.window_s {
            // NaN compares false: refused with the empty windows.
            if from_s.is_nan() || to_s.is_nan() || from_s >= to_s {
                return Err(VisitsError::EmptyWindow { from_s, to_s });
            }
        }
        let mut visits = match query.target {
            Target::Flower(id) => {
                let flower = self.flower(id).ok_or_else(|| self.unknown_flower(id))?;
                let sphere = Sphere {
                    centre_m: flower.position_m,
                    radius_m,
                };
                self.visits_to(&sphere, id, None)
            }
            Target::Position(centre_m) => {
                if !centre_m.iter().all(|c| c.is_finite()) {
                    return Err(VisitsError::BadPosition { position: centre_m });
                }
                // A position query is about no flower: its visits carry id u32::MAX.
                self.visits_to(&Sphere { centre_m, radius_m }, u32::MAX, None)
            }
            Target::Trajectory(id) => {
                if self.store.track(id).is_none() {
                    return Err(VisitsError::UnknownTrajectory {
                        id,
                        known: self.store.tracks().len(),
                    });
                }
                let spheres: Vec<(u32, Sphere)> = self
                    .flowers
                    .iter()
                    .map(|f| {
                        (
                            f.id,
                            Sphere {
                                centre_m: f.position_m,
                                radius_m,
                            },
                        )
                    })
                    .collect();
                let mut visits = Vec::new();
                for (flower_id, sphere) in &spheres {
                    visits.extend(self.visits_to(sphere, *flower_id, Some(id)));
                }
                visits
            }
        };
        if let Some((from_s, to_s)) = query.window_s {
            visits.retain(|v| v.overlaps(from_s, to_s));
        }
        sort_visits(&mut visits);
        let visitor_count = match query.target {
            Target::Trajectory(_) => visits
                .iter()
                .map(|v| v.flower_id)
                .collect::<BTreeSet<_>>()
                .len(),
            _ => visits
                .iter()
                .map(|v| v.trajectory_id)
                .collect::<BTreeSet<_>>()
                .len(),
        };
        let note = if !visits.is_empty() {
            String::new()
        } else if self.store.tracks().is_empty() {
            "no trajectories have been received (yet)".to_string()
        } else if matches!(query.target, Target::Trajectory(_)) && self.flowers.is_empty() {
            "no flowers are known".to_string()
        } else if let Some((from_s, to_s)) = query.window_s {
            format!(
                "no visits within {radius_m} m between {from_s} s and {to_s} s ({} trajectories searched)",
                self.store.tracks().len()
            )
        } else {
            format!(
                "no visits within {radius_m} m ({} trajectories searched)",
                self.store.tracks().len()
            )
        };
        let (total_visit_s, mean_visit_s) = totals(&visits);
        Ok(Answer {
            visits,
            visitor_count,
            total_visit_s,
            mean_visit_s,
            note,
        })
    }

    /// Every visit of every trajectory to every flower, sorted.
    pub fn all_visits(&mut self) -> Vec<Visit> {
        let spheres: Vec<(u32, Sphere)> = self
            .flowers
            .iter()
            .map(|f| {
                (
                    f.id,
                    Sphere {
                        centre_m: f.position_m,
                        radius_m: self.radius_m,
                    },
                )
            })
            .collect();
        let mut visits = Vec::new();
        for (id, sphere) in &spheres {
            visits.extend(self.visits_to(sphere, *id, None));
        }
        sort_visits(&mut visits);
        visits
    }

    /// Statistics per flower (in id order) from `visits` (as [`Self::all_visits`] gives).
    pub fn flower_stats(&self, visits: &[Visit]) -> Vec<FlowerStats> {
        self.flowers
            .iter()
            .map(|flower| {
                let mine: Vec<Visit> = visits
                    .iter()
                    .filter(|v| v.flower_id == flower.id)
                    .copied()
                    .collect();
                let (total_visit_s, mean_visit_s) = totals(&mine);
                FlowerStats {
                    height_above_ground_m: self
                        .ground
                        .map_or(f64::NAN, |g| g.altitude_m(&flower.position_m)),
                    visit_count: mine.len(),
                    visitor_count: mine
                        .iter()
                        .map(|v| v.trajectory_id)
                        .collect::<BTreeSet<_>>()
                        .len(),
                    total_visit_s,
                    mean_visit_s,
                    flower: flower.clone(),
                }
            })
            .collect()
    }

    /// Statistics per trajectory (in arrival order) from `visits`.
    pub fn trajectory_stats(&self, visits: &[Visit]) -> Vec<TrajectoryStats> {
        self.store
            .tracks()
            .iter()
            .map(|track| trajectory_stats(track, visits, self.ground.as_ref()))
            .collect()
    }
}

fn trajectory_stats(
    track: &Track,
    visits: &[Visit],
    ground: Option<&GroundPlane>,
) -> TrajectoryStats {
    let mine: Vec<Visit> = visits
        .iter()
        .filter(|v| v.trajectory_id == track.id)
        .copied()
        .collect();
    let (total_visit_s, mean_visit_s) = totals(&mine);
    let n = track.len().max(1) as f64;
    let (mut mean_alt, mut min_alt, mut max_alt) = (f64::NAN, f64::NAN, f64::NAN);
    if let Some(ground) = ground {
        let altitudes: Vec<f64> = track
            .position_m
            .iter()
            .map(|p| ground.altitude_m(p))
            .collect();
        mean_alt = altitudes.iter().sum::<f64>() / n;
        min_alt = altitudes.iter().copied().fold(f64::INFINITY, f64::min);
        max_alt = altitudes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    }
    TrajectoryStats {
        trajectory_id: track.id,
        start_s: track.t_s.first().copied().unwrap_or(f64::NAN),
        end_s: track.t_s.last().copied().unwrap_or(f64::NAN),
        point_count: track.len(),
        visit_count: mine.len(),
        total_visit_s,
        mean_visit_s,
        flower_sequence: mine.iter().map(|v| v.flower_id).collect(),
        mean_altitude_m: mean_alt,
        min_altitude_m: min_alt,
        max_altitude_m: max_alt,
        mean_speed_m_s: track.speed_m_s.iter().sum::<f64>() / n,
        max_speed_m_s: track.speed_m_s.iter().copied().fold(0.0, f64::max),
    }
}
