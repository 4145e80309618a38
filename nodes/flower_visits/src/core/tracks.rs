//! World-frame trajectories kept for queries: their points in arrays, every point in one
//! [`GridIndex`].

use super::grid::GridIndex;
use std::collections::BTreeMap;

/// One point of a world-frame trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Seconds from the start of the measurement recording.
    pub t_s: f64,
    /// World frame (m).
    pub position_m: [f64; 3],
    /// Speed along the curve (m/s); NaN when unknown (then it is derived from the
    /// positions).
    pub speed_m_s: f64,
}

/// A trajectory as stored: time-ordered, finite points.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub id: u32,
    pub t_s: Vec<f64>,
    pub position_m: Vec<[f64; 3]>,
    pub speed_m_s: Vec<f64>,
    /// Number of the first point in the store's index.
    pub first_point: u32,
}

impl Track {
    /// Points of the trajectory.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether it has no points.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// Why a trajectory was not stored.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackRejection {
    /// A trajectory with this id is already stored.
    DuplicateId(u32),
    /// No finite point was left.
    NoPoints(u32),
    /// The index is full.
    IndexFull(u32),
}

impl std::fmt::Display for TrackRejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrackRejection::DuplicateId(id) => {
                write!(
                    f,
                    "trajectory {id} was already received; the second copy is ignored"
                )
            }
            TrackRejection::NoPoints(id) => {
                write!(
                    f,
                    "trajectory {id} has no point with finite time and position"
                )
            }
            TrackRejection::IndexFull(id) => {
                write!(
                    f,
                    "trajectory {id} does not fit: the index holds 2^32 - 1 points"
                )
            }
        }
    }
}

/// What [`TrackStore::add`] stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Added {
    /// Points stored.
    pub points: usize,
    /// Points dropped for a non-finite time or coordinate.
    pub dropped_non_finite: usize,
}

/// Every trajectory received so far and the grid index over all their points.
#[derive(Debug, Default)]
pub struct TrackStore {
    tracks: Vec<Track>,
    by_id: BTreeMap<u32, usize>,
    /// Point number → index into `tracks`.
    owner: Vec<u32>,
    index: GridIndex,
}

impl TrackStore {
    /// An empty store.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stores one trajectory: drops points with a non-finite time or position, orders
    /// the rest by time (stable), fills unknown speeds from the positions, and adds
    /// every point to the index.
    pub fn add(&mut self, id: u32, points: &[TrackPoint]) -> Result<Added, TrackRejection> {
        if self.by_id.contains_key(&id) {
            return Err(TrackRejection::DuplicateId(id));
        }
        let mut kept: Vec<TrackPoint> = points
            .iter()
            .copied()
            .filter(|p| p.t_s.is_finite() && p.position_m.iter().all(|c| c.is_finite()))
            .collect();
        let dropped_non_finite = points.len() - kept.len();
        if kept.is_empty() {
            return Err(TrackRejection::NoPoints(id));
        }
        if self.index.len() + kept.len() >= u32::MAX as usize {
            return Err(TrackRejection::IndexFull(id));
        }
        kept.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let first_point = self.index.len() as u32;
        let track_index = self.tracks.len() as u32;
        let mut track = Track {
            id,
            t_s: Vec::with_capacity(kept.len()),
            position_m: Vec::with_capacity(kept.len()),
            speed_m_s: Vec::with_capacity(kept.len()),
            first_point,
        };
        for p in &kept {
            track.t_s.push(p.t_s);
            track.position_m.push(p.position_m);
            track.speed_m_s.push(p.speed_m_s);
        }
        fill_unknown_speeds(&mut track);
        for p in &track.position_m {
            // Finite and below the size limit, checked above: the index takes it.
            if self.index.add(*p).is_some() {
                self.owner.push(track_index);
            }
        }
        let points = track.len();
        self.by_id.insert(id, self.tracks.len());
        self.tracks.push(track);
        Ok(Added {
            points,
            dropped_non_finite,
        })
    }

    /// The stored trajectories, in arrival order.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The trajectory with id `id`.
    pub fn track(&self, id: u32) -> Option<&Track> {
        self.by_id.get(&id).map(|&i| &self.tracks[i])
    }

    /// Points stored over all trajectories.
    pub fn point_count(&self) -> usize {
        self.index.len()
    }

    /// Sorts the points added since the last call into the index's grid (queries are
    /// faster after it; their answers are the same without it).
    pub fn prepare_index(&mut self) {
        self.index.prepare();
    }

    /// Every point within `radius_m` of `centre`, grouped by trajectory: for each
    /// trajectory with a hit (in arrival order), the indices of its points inside,
    /// ascending. `scratch` is reused between calls.
    pub fn points_within(
        &self,
        centre: &[f64; 3],
        radius_m: f64,
        scratch: &mut Vec<u32>,
    ) -> Vec<(&Track, Vec<usize>)> {
        scratch.clear();
        self.index.within(centre, radius_m, scratch);
        // Point numbers are contiguous per trajectory, so sorting groups them.
        scratch.sort_unstable();
        let mut groups: Vec<(&Track, Vec<usize>)> = Vec::new();
        for &point in scratch.iter() {
            let track = &self.tracks[self.owner[point as usize] as usize];
            let local = (point - track.first_point) as usize;
            match groups.last_mut() {
                Some((last, indices)) if last.id == track.id => indices.push(local),
                _ => groups.push((track, vec![local])),
            }
        }
        groups
    }
}

/// Replaces NaN speeds by central differences of the positions (one-sided at the ends;
/// 0 for a single point or coincident times).
fn fill_unknown_speeds(track: &mut Track) {
    let n = track.len();
    for i in 0..n {
        if track.speed_m_s[i].is_finite() {
            continue;
        }
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = track.t_s[b] - track.t_s[a];
        track.speed_m_s[i] = if dt > 0.0 {
            distance(&track.position_m[a], &track.position_m[b]) / dt
        } else {
            0.0
        };
    }
}

/// Euclidean distance (m).
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
