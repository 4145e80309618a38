//! A closed cluster → one or more tracks. Per time slice the cluster's cubes are grouped
//! into spatial blobs (single linkage at `link_distance_mod` in mod space). A cluster
//! with fewer than `split_min_slices` slices holding two or more blobs is one track (the
//! largest blob of each slice; side blobs are outliers and are dropped, counted). Else two
//! close tracks merged into it: blobs are associated slice by slice to tracks that
//! predict their position at constant velocity — greedily, nearest pair first, within
//! `split_gate_mod` — so at a crossing, where both insects form one blob, one track takes
//! it and the other coasts (up to `split_coast_ms`) until they separate again. Each track
//! gives one sample per slice: the mean time and unscaled position of its blob's points
//! (the labels mapped back to the points).

use crate::core::curve::Sample;
use crate::core::segment::{Cube, Drops, SegmentParams};

/// A track before smoothing: one sample per time slice.
#[derive(Debug, Clone, PartialEq)]
pub struct RawTrack {
    /// Time of its first point (ns).
    pub start_ns: i64,
    /// Time of its last point (ns).
    pub end_ns: i64,
    /// Points assigned to it.
    pub raw_point_count: u64,
    /// Samples in time order.
    pub samples: Vec<Sample>,
    /// First point of the cluster it came from (ns).
    pub cluster_start_ns: i64,
    /// Log-scaled position (mod units) of its first and last sample.
    pub first_mod: [f64; 3],
    /// See `first_mod`.
    pub last_mod: [f64; 3],
    /// Velocity over its first `START_VELOCITY_MS` (mod units per ms; zero for a single
    /// sample).
    pub start_velocity_mod_per_ms: [f64; 3],
    /// Velocity over its last `START_VELOCITY_MS` (mod units per ms).
    pub end_velocity_mod_per_ms: [f64; 3],
}

/// The span over which a track's first velocity is measured (ms): several 3 ms slices, so
/// a cube's jitter of the slice centroids averages out, short enough for an accelerating
/// take-off.
const START_VELOCITY_MS: f64 = 15.0;

/// Velocity between the first blob of `blobs` (in time order, or reversed) and the first
/// one `START_VELOCITY_MS` from it (or the last), mod units per ms of the direction the
/// blobs run in.
fn velocity<'a>(mut blobs: impl Iterator<Item = &'a Blob> + Clone) -> [f64; 3] {
    let Some(first) = blobs.next() else {
        return [0.0; 3];
    };
    let t0 = first.mean_t_ns();
    let later = blobs
        .clone()
        .find(|b| (b.mean_t_ns() - t0).abs() >= START_VELOCITY_MS * 1e6)
        .or(blobs.last());
    match later {
        Some(b) if b.mean_t_ns() != t0 => {
            let dt_ms = (b.mean_t_ns() - t0) * 1e-6;
            let (m0, m1) = (first.mean_mod(), b.mean_mod());
            [0, 1, 2].map(|k| (m1[k] - m0[k]) / dt_ms)
        }
        _ => [0.0; 3],
    }
}

/// The points of one slice's connected cubes.
#[derive(Debug, Clone, Default)]
struct Blob {
    count: u64,
    sum_t_ns: i128,
    min_t_ns: i64,
    max_t_ns: i64,
    sum_position_m: [f64; 3],
    sum_mod: [f64; 3],
}

impl Blob {
    fn mean_t_ns(&self) -> f64 {
        self.sum_t_ns as f64 / self.count.max(1) as f64
    }
    fn mean_mod(&self) -> [f64; 3] {
        let n = self.count.max(1) as f64;
        [
            self.sum_mod[0] / n,
            self.sum_mod[1] / n,
            self.sum_mod[2] / n,
        ]
    }
    fn sample(&self) -> Sample {
        let n = self.count.max(1) as f64;
        Sample {
            t_ns: self.mean_t_ns().round() as i64,
            position_m: [
                self.sum_position_m[0] / n,
                self.sum_position_m[1] / n,
                self.sum_position_m[2] / n,
            ],
        }
    }
}

fn distance2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Spatial blobs of one slice's cubes (single linkage at `link_mod`).
fn blobs_of_slice(cubes: &[Cube], link_mod: f64) -> Vec<Blob> {
    let n = cubes.len();
    let centroids: Vec<[f64; 3]> = cubes.iter().map(Cube::mean_mod).collect();
    let mut label: Vec<usize> = (0..n).collect();
    fn root(label: &mut [usize], mut i: usize) -> usize {
        while label[i] != i {
            label[i] = label[label[i]];
            i = label[i];
        }
        i
    }
    let link2 = link_mod * link_mod;
    for i in 0..n {
        for j in i + 1..n {
            if distance2(&centroids[i], &centroids[j]) <= link2 {
                let (a, b) = (root(&mut label, i), root(&mut label, j));
                label[a.max(b)] = a.min(b);
            }
        }
    }
    let mut blobs: Vec<(usize, Blob)> = Vec::new();
    for (i, cube) in cubes.iter().enumerate() {
        let r = root(&mut label, i);
        let position = match blobs.iter().position(|(root, _)| *root == r) {
            Some(p) => p,
            None => {
                blobs.push((
                    r,
                    Blob {
                        min_t_ns: i64::MAX,
                        max_t_ns: i64::MIN,
                        ..Blob::default()
                    },
                ));
                blobs.len() - 1
            }
        };
        let blob = &mut blobs[position].1;
        blob.count += cube.count;
        blob.sum_t_ns += cube.sum_t_ns;
        blob.min_t_ns = blob.min_t_ns.min(cube.min_t_ns);
        blob.max_t_ns = blob.max_t_ns.max(cube.max_t_ns);
        for axis in 0..3 {
            blob.sum_position_m[axis] += cube.sum_position_m[axis];
            blob.sum_mod[axis] += cube.sum_mod[axis];
        }
    }
    blobs.into_iter().map(|(_, b)| b).collect()
}

/// One track of a cluster being split.
#[derive(Debug, Default)]
struct Follower {
    blobs: Vec<Blob>,
    last_t_ns: f64,
    last_mod: [f64; 3],
    /// Mod units per ns.
    velocity: [f64; 3],
}

/// Weight of the newest displacement in a follower's velocity (exponential average):
/// slice centroids jitter by about a cube, so one displacement alone is a poor velocity.
const VELOCITY_SMOOTHING: f64 = 0.3;

fn follow(slices: Vec<Vec<Blob>>, params: &SegmentParams) -> Vec<Vec<Blob>> {
    let gate2 = params.split_gate_mod.powi(2);
    let coast_ns = params.split_coast_ms * 1e6;
    let mut followers: Vec<Follower> = Vec::new();
    for blobs in slices {
        let mut pairs = Vec::new();
        for (f, follower) in followers.iter().enumerate() {
            for (b, blob) in blobs.iter().enumerate() {
                let dt = blob.mean_t_ns() - follower.last_t_ns;
                if dt > coast_ns {
                    continue;
                }
                let predicted = [
                    follower.last_mod[0] + follower.velocity[0] * dt,
                    follower.last_mod[1] + follower.velocity[1] * dt,
                    follower.last_mod[2] + follower.velocity[2] * dt,
                ];
                let d2 = distance2(&predicted, &blob.mean_mod());
                if d2 <= gate2 {
                    pairs.push((d2, f, b));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut follower_taken = vec![false; followers.len()];
        let mut owner: Vec<Option<usize>> = vec![None; blobs.len()];
        for (_, f, b) in pairs {
            if !follower_taken[f] && owner[b].is_none() {
                follower_taken[f] = true;
                owner[b] = Some(f);
            }
        }
        for (blob, owner) in blobs.into_iter().zip(owner) {
            let (t, m) = (blob.mean_t_ns(), blob.mean_mod());
            match owner {
                Some(f) => {
                    let follower = &mut followers[f];
                    let dt = (t - follower.last_t_ns).max(1.0);
                    let first_step = follower.blobs.len() == 1;
                    for ((velocity, now), last) in
                        follower.velocity.iter_mut().zip(&m).zip(&follower.last_mod)
                    {
                        let v = (now - last) / dt;
                        *velocity = if first_step {
                            v
                        } else {
                            VELOCITY_SMOOTHING * v + (1.0 - VELOCITY_SMOOTHING) * *velocity
                        };
                    }
                    follower.last_t_ns = t;
                    follower.last_mod = m;
                    follower.blobs.push(blob);
                }
                None => followers.push(Follower {
                    blobs: vec![blob],
                    last_t_ns: t,
                    last_mod: m,
                    velocity: [0.0; 3],
                }),
            }
        }
    }
    stitch(followers.into_iter().map(|f| f.blobs).collect(), params)
}

/// Joins a track that ended to one that began after it, within `gap_ms` and
/// `rejoin_radius_mod` of its end (nearest first): a follower that lost its insect while
/// coasting through a merge (its constant-velocity guess drifted off a turn) and the one
/// that picked the insect up again are one flight, and so are the flight before and after
/// an insect sat still (no events) at a flower — the same rule by which the segmenter
/// continues a quiet cluster, so a cluster that is split keeps what an unsplit one keeps.
fn stitch(mut tracks: Vec<Vec<Blob>>, params: &SegmentParams) -> Vec<Vec<Blob>> {
    tracks.retain(|t| !t.is_empty());
    tracks.sort_by_key(|t| t.first().map_or(i64::MAX, |b| b.min_t_ns));
    let max_gap_ns = params.gap_ms * 1e6;
    let radius2 = params.rejoin_radius_mod.powi(2);
    let mut chains: Vec<Vec<Blob>> = Vec::new();
    for track in tracks {
        let Some(first) = track.first() else {
            continue;
        };
        let (start_ns, start_mod) = (first.min_t_ns as f64, first.mean_mod());
        let best = chains
            .iter()
            .enumerate()
            .filter_map(|(c, chain)| {
                let last = chain.last()?;
                let gap_ns = start_ns - last.max_t_ns as f64;
                let d2 = distance2(&last.mean_mod(), &start_mod);
                (gap_ns > 0.0 && gap_ns <= max_gap_ns && d2 <= radius2).then_some((d2, c))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        match best {
            Some((_, c)) => chains[c].extend(track),
            None => chains.push(track),
        }
    }
    chains
}

fn raw_track(blobs: &[Blob], cluster_start_ns: i64) -> RawTrack {
    RawTrack {
        cluster_start_ns,
        start_ns: blobs.iter().map(|b| b.min_t_ns).min().unwrap_or(0),
        end_ns: blobs.iter().map(|b| b.max_t_ns).max().unwrap_or(0),
        raw_point_count: blobs.iter().map(|b| b.count).sum(),
        samples: blobs.iter().map(Blob::sample).collect(),
        first_mod: blobs.first().map_or([0.0; 3], Blob::mean_mod),
        last_mod: blobs.last().map_or([0.0; 3], Blob::mean_mod),
        start_velocity_mod_per_ms: velocity(blobs.iter()),
        end_velocity_mod_per_ms: velocity(blobs.iter().rev()),
    }
}

/// Keeps a slice's largest blob and the others of at least `min_points` points; the rest
/// (a few wrong-disparity points beside the track) are dropped and counted.
fn without_minor_blobs(blobs: Vec<Blob>, min_points: u64, drops: &mut Drops) -> Vec<Blob> {
    let largest =
        (0..blobs.len()).max_by(|&a, &b| blobs[a].count.cmp(&blobs[b].count).then(b.cmp(&a)));
    let mut kept = Vec::with_capacity(blobs.len());
    for (i, blob) in blobs.into_iter().enumerate() {
        if Some(i) == largest || blob.count >= min_points {
            kept.push(blob);
        } else {
            drops.side_blob_points += blob.count;
        }
    }
    kept
}

/// Drops the islands of a track — runs of blobs separated from the rest by more than the
/// link reach in time (joined by a rejoin) — that hold fewer than `min_points` points:
/// clutter that happened to start near where a quiet trajectory ended.
fn without_small_islands(
    blobs: Vec<Blob>,
    reach_ns: f64,
    min_points: u64,
    drops: &mut Drops,
) -> Vec<Blob> {
    let mut runs: Vec<Vec<Blob>> = Vec::new();
    for blob in blobs {
        let joins_last = runs
            .last()
            .and_then(|run| run.last())
            .is_some_and(|last| (blob.min_t_ns as f64) - (last.max_t_ns as f64) <= reach_ns);
        match runs.last_mut() {
            Some(run) if joins_last => run.push(blob),
            _ => runs.push(vec![blob]),
        }
    }
    let mut kept = Vec::new();
    for run in runs {
        let count: u64 = run.iter().map(|b| b.count).sum();
        if count >= min_points {
            kept.extend(run);
        } else {
            drops.small_track_points += count;
        }
    }
    kept
}

/// Share of a track's samples that must lie within `still_extent_m` of their median
/// position for it to count as still: a sample is the mean of one slice's few clutter
/// points, so a wrong-disparity point now and then throws one far off; but an insect that
/// hovers long after a short approach must keep its trajectory (its flight is a few
/// percent of its samples at least: silent sitting adds none).
const STILL_SHARE: f64 = 0.95;

/// Whether `STILL_SHARE` of the samples of `track` lie within `still_extent_m` of the
/// samples' median position and the track gathered fewer than `still_min_points_per_s`
/// points per second: a spot of the scene that flickers or sways in place (segmentation
/// false positives gather a few hundred points a second there), where an insect both
/// travels (it comes and goes) and is dense (tens of thousands of points a second in
/// flight).
fn is_still_and_sparse(track: &RawTrack, params: &SegmentParams) -> bool {
    let duration_s = (track.end_ns - track.start_ns) as f64 * 1e-9;
    if duration_s <= 0.0
        || track.raw_point_count as f64 >= params.still_min_points_per_s * duration_s
    {
        return false;
    }
    let median: Vec<f64> = (0..3)
        .map(|axis| {
            let mut v: Vec<f64> = track.samples.iter().map(|s| s.position_m[axis]).collect();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        })
        .collect();
    let extent2 = params.still_extent_m.powi(2);
    let near = track
        .samples
        .iter()
        .filter(|s| {
            let p = s.position_m;
            (p[0] - median[0]).powi(2) + (p[1] - median[1]).powi(2) + (p[2] - median[2]).powi(2)
                <= extent2
        })
        .count();
    near as f64 >= STILL_SHARE * track.samples.len() as f64
}

/// The tracks of one closed cluster, the small ones dropped (counted in `drops`).
pub(crate) fn tracks_of_cluster(
    mut cubes: Vec<Cube>,
    params: &SegmentParams,
    drops: &mut Drops,
) -> Vec<RawTrack> {
    cubes.sort_by_key(|c| c.key);
    let cluster_start_ns = cubes.iter().map(|c| c.min_t_ns).min().unwrap_or(0);
    let mut slices: Vec<Vec<Blob>> = Vec::new();
    let mut start = 0;
    while start < cubes.len() {
        let slice = cubes[start].key.0;
        let end = start
            + cubes[start..]
                .iter()
                .take_while(|c| c.key.0 == slice)
                .count();
        let blobs = blobs_of_slice(&cubes[start..end], params.link_distance_mod);
        slices.push(without_minor_blobs(
            blobs,
            params.split_min_blob_points,
            drops,
        ));
        start = end;
    }
    let crowded = slices.iter().filter(|b| b.len() >= 2).count();
    let groups: Vec<Vec<Blob>> = if crowded < params.split_min_slices {
        let mut track = Vec::with_capacity(slices.len());
        for blobs in slices {
            let largest = (0..blobs.len())
                .max_by(|&a, &b| blobs[a].count.cmp(&blobs[b].count).then(b.cmp(&a)));
            for (i, blob) in blobs.into_iter().enumerate() {
                if Some(i) == largest {
                    track.push(blob);
                } else {
                    drops.side_blob_points += blob.count;
                }
            }
        }
        vec![track]
    } else {
        follow(slices, params)
    };
    let min_duration_ns = params.min_duration_ms * 1e6;
    let reach_ns = params.link_distance_mod / params.time_scale_mod_per_ms * 1e6;
    let mut tracks = Vec::new();
    for blobs in groups {
        let blobs = without_small_islands(blobs, reach_ns, params.min_points, drops);
        let track = raw_track(&blobs, cluster_start_ns);
        let long_enough = (track.end_ns - track.start_ns) as f64 >= min_duration_ns;
        if !(track.raw_point_count >= params.min_points && long_enough && track.samples.len() >= 2)
        {
            drops.small_track_points += track.raw_point_count;
        } else if is_still_and_sparse(&track, params) {
            drops.still_track_points += track.raw_point_count;
        } else {
            tracks.push(track);
        }
    }
    tracks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TrackerConfig;

    fn track(position: impl Fn(f64) -> [f64; 3]) -> RawTrack {
        // 2 s, one sample every 3 ms, 20 points each (an insect's density).
        let samples: Vec<Sample> = (0..667)
            .map(|i| {
                let t_s = i as f64 * 0.003;
                Sample {
                    t_ns: (t_s * 1e9) as i64,
                    position_m: position(t_s),
                }
            })
            .collect();
        RawTrack {
            start_ns: 0,
            end_ns: samples[samples.len() - 1].t_ns,
            raw_point_count: 20 * samples.len() as u64,
            samples,
            cluster_start_ns: 0,
            first_mod: [0.0; 3],
            last_mod: [0.0; 3],
            start_velocity_mod_per_ms: [0.0; 3],
            end_velocity_mod_per_ms: [0.0; 3],
        }
    }

    #[test]
    fn a_swaying_spot_is_still_and_a_flight_is_not() {
        let params = TrackerConfig::default().segment;
        // A flower head swaying ±4 cm at 1 Hz (strong wind), however dense.
        let sway = track(|t| [0.04 * (std::f64::consts::TAU * t).sin(), 0.0, 1.0]);
        assert!(is_still_and_sparse(&sway, &params));
        // An insect hovering for 1.6 s after a 0.4 s, 40 cm approach.
        let visit = track(|t| [0.4 * (0.4 - t).max(0.0) / 0.4, 0.0, 1.0]);
        assert!(
            !is_still_and_sparse(&visit, &params),
            "it came from 40 cm away"
        );
        let flight = track(|t| [0.3 * t, 0.0, 1.0]);
        assert!(!is_still_and_sparse(&flight, &params));
    }
}
