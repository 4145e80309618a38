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
use std::collections::{BTreeMap, BTreeSet};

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

/// Where `chain` (blobs in time order) is at `t_ns` when it runs then (its first blob
/// starts before and its last ends after): the mod position of its blob nearest in time.
fn running_at(chain: &[Blob], t_ns: f64) -> Option<[f64; 3]> {
    let (first, last) = (chain.first()?, chain.last()?);
    if (first.min_t_ns as f64) > t_ns || (last.max_t_ns as f64) < t_ns {
        return None;
    }
    let after = chain.partition_point(|b| b.mean_t_ns() < t_ns);
    let nearest = [after.checked_sub(1), Some(after)]
        .into_iter()
        .flatten()
        .filter_map(|i| chain.get(i))
        .min_by(|a, b| {
            (a.mean_t_ns() - t_ns)
                .abs()
                .total_cmp(&(b.mean_t_ns() - t_ns).abs())
        })?;
    Some(nearest.mean_mod())
}

/// The points of one slice's connected cubes.
#[derive(Debug, Clone, Default)]
struct Blob {
    /// The time slice it belongs to (cube key).
    slice: i64,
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
    let slice = cubes.first().map_or(0, |c| c.key.0);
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
                        slice,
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

fn follow(slices: Vec<Vec<Blob>>, params: &SegmentParams, drops: &mut Drops) -> Vec<Vec<Blob>> {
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
    let chains = stitch(followers.into_iter().map(|f| f.blobs).collect(), params);
    merge_alternating(chains, params, drops)
}

/// Share of the slices of the sparser of two overlapping tracks (within their common time
/// span) in which both hold a blob, up to which the two take turns rather than run side
/// by side. Two insects in view at once both make events in almost every 3 ms slice; one
/// insect whose blob the depth noise sometimes splits (a hovering insect's wrong
/// disparities spread it over several cm in depth) gives two blobs in a few slices only,
/// and the followers that lose it in between hand it back and forth.
const MAX_SHARED_SLICE_SHARE: f64 = 0.25;

/// Share of the slices of their common time span in which one of two such tracks holds a
/// blob, from which they are one object handed back and forth: together they are seen as
/// continuously as one insect in flight or hovering (a blob in almost every slice;
/// measured 96-98 % where the followers of one hovering insect took turns, default preset
/// seed 1 with `candidate_hold_ms` 16). A sparse track beside one that has a long silent
/// stretch (clutter near a flower an insect sat at: 18-60 % measured, same preset) stays
/// apart.
const MIN_UNION_COVERAGE: f64 = 0.9;

/// How two tracks of one cluster relate over their common time span: the share of the
/// sparser one's slices there in which both hold a blob, the larger of the two median
/// distances (mod units) from a blob of one to the other's blob nearest in time, and the
/// share of the span's slices in which either holds a blob. `None` when their spans do not
/// overlap.
fn turn_taking(a: &[Blob], b: &[Blob]) -> Option<(f64, f64, f64)> {
    let (a0, a1) = (a.first()?.slice, a.last()?.slice);
    let (b0, b1) = (b.first()?.slice, b.last()?.slice);
    let (from, to) = (a0.max(b0), a1.min(b1));
    if from > to {
        return None;
    }
    let within = |t: &[Blob]| -> Vec<usize> {
        (0..t.len())
            .filter(|&i| (from..=to).contains(&t[i].slice))
            .collect()
    };
    let (ia, ib) = (within(a), within(b));
    if ia.is_empty() || ib.is_empty() {
        return None;
    }
    let slices_b: BTreeSet<i64> = ib.iter().map(|&i| b[i].slice).collect();
    let shared = ia
        .iter()
        .filter(|&&i| slices_b.contains(&a[i].slice))
        .count();
    let share = shared as f64 / ia.len().min(ib.len()) as f64;
    let coverage = (ia.len() + ib.len() - shared) as f64 / (to - from + 1) as f64;
    // Median distance from the blobs `of` of `x` to the blob of `y` nearest in time.
    let median_gap = |x: &[Blob], of: &[usize], y: &[Blob]| -> f64 {
        let mut d: Vec<f64> = of
            .iter()
            .map(|&i| {
                let t = x[i].mean_t_ns();
                let k = y.partition_point(|q| q.mean_t_ns() < t);
                [k.checked_sub(1), Some(k)]
                    .into_iter()
                    .flatten()
                    .filter_map(|k| y.get(k))
                    .min_by(|p, q| {
                        (p.mean_t_ns() - t)
                            .abs()
                            .total_cmp(&(q.mean_t_ns() - t).abs())
                    })
                    .map_or(f64::INFINITY, |q| {
                        distance2(&x[i].mean_mod(), &q.mean_mod()).sqrt()
                    })
            })
            .collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied().unwrap_or(f64::INFINITY)
    };
    let distance = median_gap(a, &ia, b).max(median_gap(b, &ib, a));
    Some((share, distance, coverage))
}

/// Merges tracks of one cluster that take turns at one place (`turn_taking`: both hold a
/// blob in at most `MAX_SHARED_SLICE_SHARE` of the sparser one's slices where their spans
/// overlap, one of them in at least `MIN_UNION_COVERAGE` of those slices, and each stays
/// within `rejoin_radius_mod` of the other, medians) into one, the
/// nearest pair first: they are one insect whose followers lost and re-found it in turns,
/// and kept apart they would be two trajectories at one spot at once (two visits of one
/// flower). In a slice where both hold a blob the larger stays (the other is the depth
/// noise's split-off part, dropped and counted as a side blob).
fn merge_alternating(
    mut chains: Vec<Vec<Blob>>,
    params: &SegmentParams,
    drops: &mut Drops,
) -> Vec<Vec<Blob>> {
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..chains.len() {
            for j in i + 1..chains.len() {
                let Some((share, distance, coverage)) = turn_taking(&chains[i], &chains[j]) else {
                    continue;
                };
                let takes_turns = share <= MAX_SHARED_SLICE_SHARE
                    && coverage >= MIN_UNION_COVERAGE
                    && distance <= params.rejoin_radius_mod;
                if takes_turns && best.is_none_or(|(d, _, _)| distance < d) {
                    best = Some((distance, i, j));
                }
            }
        }
        let Some((_, i, j)) = best else {
            return chains;
        };
        let later = chains.remove(j);
        let mut by_slice: BTreeMap<i64, Blob> = BTreeMap::new();
        for blob in std::mem::take(&mut chains[i]).into_iter().chain(later) {
            match by_slice.remove(&blob.slice) {
                Some(other) => {
                    let (keep, drop) = if other.count >= blob.count {
                        (other, blob)
                    } else {
                        (blob, other)
                    };
                    drops.side_blob_points += drop.count;
                    by_slice.insert(keep.slice, keep);
                }
                None => {
                    by_slice.insert(blob.slice, blob);
                }
            }
        }
        chains[i] = by_slice.into_values().collect();
    }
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
        // A piece that a chain still running at its start is nearer to belongs beside
        // that chain (a stray blob of an insect in view that its follower missed), not
        // to a quiet one: stitched there, it would move the quiet chain's end onto the
        // other insect, and the quiet insect's next piece would go to the wrong chain.
        let best = best.filter(|&(d2, _)| {
            !chains.iter().any(|chain| {
                running_at(chain, start_ns).is_some_and(|m| distance2(&m, &start_mod) < d2)
            })
        });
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
/// A track with `TRAVEL_MIN_SAMPLES` consecutive samples farther than this many
/// `still_extent_m` from its median travelled there: an insect's arrival or departure
/// (16 cm with the defaults, twice the sway of a plant part in strong wind).
const TRAVEL_EXTENT_FACTOR: f64 = 2.0;
/// ... (10 samples: 30 ms of flight at the 3 ms slices, never one stray point).
const TRAVEL_MIN_SAMPLES: usize = 10;
/// A track whose first (or last) this many samples all lie farther than `still_extent_m`
/// from its median arrived from (or left for) elsewhere.
const TRAVEL_END_SAMPLES: usize = 3;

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
    let distance2 = |s: &Sample| {
        let p = s.position_m;
        (p[0] - median[0]).powi(2) + (p[1] - median[1]).powi(2) + (p[2] - median[2]).powi(2)
    };
    let extent2 = params.still_extent_m.powi(2);
    let near = track
        .samples
        .iter()
        .filter(|s| distance2(s) <= extent2)
        .count();
    if (near as f64) < STILL_SHARE * track.samples.len() as f64 {
        return false;
    }
    // An insect that came from elsewhere (or left) and stayed at a flower for most of the
    // track is near its median nearly all the time too, but it starts or ends away from
    // it, or its way there is a run of samples far from it; a swaying plant part never
    // is, bar a stray sample.
    let samples = &track.samples;
    let ends = TRAVEL_END_SAMPLES.min(samples.len());
    let away = |run: &[Sample]| run.iter().all(|s| distance2(s) > extent2);
    if away(&samples[..ends]) || away(&samples[samples.len() - ends..]) {
        return false;
    }
    let far2 = (TRAVEL_EXTENT_FACTOR * params.still_extent_m).powi(2);
    let mut run = 0;
    for s in &track.samples {
        run = if distance2(s) > far2 { run + 1 } else { 0 };
        if run >= TRAVEL_MIN_SAMPLES {
            return false;
        }
    }
    true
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
        follow(slices, params, drops)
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

    /// A blob of `count` points at `at` (mod units) in slice `slice` (3 ms slices).
    fn blob(slice: i64, at: [f64; 3], count: u64) -> Blob {
        let t_ns = slice * 3_000_000 + 1_500_000;
        let n = count as f64;
        Blob {
            slice,
            count,
            sum_t_ns: i128::from(t_ns) * i128::from(count),
            min_t_ns: t_ns,
            max_t_ns: t_ns,
            sum_position_m: at.map(|c| c * 1e-3 * n),
            sum_mod: at.map(|c| c * n),
        }
    }

    /// A hovering insect's place in slice `slice`: jitter of ±4 mod units (a cube).
    fn hover(slice: i64, at: [f64; 3]) -> [f64; 3] {
        let phase = slice as f64 * 0.7;
        [at[0] + 4.0 * phase.sin(), at[1] + 4.0 * phase.cos(), at[2]]
    }

    #[test]
    fn one_insect_handed_back_and_forth_between_followers_is_one_track() {
        let params = TrackerConfig::default().segment;
        let at = [0.0, 0.0, 600.0];
        // 200 slices, every one seen; the followers take turns every 20 slices, and in
        // two slices the depth noise split the insect's blob (both hold one there).
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for slice in 0..200 {
            let turn = if (slice / 20) % 2 == 0 {
                &mut a
            } else {
                &mut b
            };
            turn.push(blob(slice, hover(slice, at), 20));
        }
        for slice in [10, 50] {
            b.push(blob(slice, [at[0], at[1], at[2] + 20.0], 6));
        }
        b.sort_by_key(|x| x.slice);
        let mut drops = Drops::default();
        let merged = merge_alternating(vec![a, b], &params, &mut drops);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].len(), 200, "one blob per slice");
        assert!(merged[0].windows(2).all(|w| w[0].slice < w[1].slice));
        assert_eq!(drops.side_blob_points, 12, "the split-off parts");
        assert!(merged[0].iter().all(|x| x.count == 20));
    }

    #[test]
    fn two_insects_side_by_side_and_turns_far_apart_stay_apart() {
        let params = TrackerConfig::default().segment;
        let mut drops = Drops::default();
        // Two insects hovering 15 mod units apart (about 2.5 cm at 1 m), both seen in
        // every slice.
        let a: Vec<Blob> = (0..200)
            .map(|s| blob(s, hover(s, [0.0, 0.0, 600.0]), 20))
            .collect();
        let b: Vec<Blob> = (0..200)
            .map(|s| blob(s, hover(s, [15.0, 0.0, 600.0]), 20))
            .collect();
        assert_eq!(merge_alternating(vec![a, b], &params, &mut drops).len(), 2);
        // Two insects seen in turns, 100 mod units apart (beyond rejoin_radius_mod).
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for slice in 0..200 {
            if (slice / 20) % 2 == 0 {
                a.push(blob(slice, hover(slice, [0.0, 0.0, 600.0]), 20));
            } else {
                b.push(blob(slice, hover(slice, [100.0, 0.0, 600.0]), 20));
            }
        }
        assert_eq!(merge_alternating(vec![a, b], &params, &mut drops).len(), 2);
        assert_eq!(drops.side_blob_points, 0);
    }

    #[test]
    fn a_sparse_track_beside_a_silent_stay_stays_apart() {
        let params = TrackerConfig::default().segment;
        let at = [0.0, 0.0, 600.0];
        // An insect lands (seen in slices 0-29), sits silent, takes off (170-199); a
        // sparse clutter track 8 mod units away has a blob every 10th slice from 15 to
        // 185: they share 4 of its 18 slices (under MAX_SHARED_SLICE_SHARE) and stay
        // close, but together they fill only 45 of the 171 slices they span.
        let a: Vec<Blob> = (0..30)
            .chain(170..200)
            .map(|s| blob(s, hover(s, at), 20))
            .collect();
        let b: Vec<Blob> = (0..18)
            .map(|k| 15 + 10 * k)
            .map(|s| blob(s, [8.0, 0.0, 600.0], 5))
            .collect();
        let (share, distance, coverage) = turn_taking(&a, &b).unwrap();
        assert!(share <= MAX_SHARED_SLICE_SHARE && distance <= params.rejoin_radius_mod);
        assert!(coverage < MIN_UNION_COVERAGE, "{coverage}");
        let mut drops = Drops::default();
        assert_eq!(merge_alternating(vec![a, b], &params, &mut drops).len(), 2);
    }

    #[test]
    fn a_stray_blob_of_an_insect_in_view_does_not_move_a_quiet_chain() {
        let params = TrackerConfig::default().segment;
        // Two insects at one flower, 25 mod units apart (within rejoin_radius_mod 30):
        // `seated` is seen in slices 0-49, then sits silent; `active` is seen throughout
        // (0-299) and takes off at slice 250. One stray blob of `active` at slice 100
        // was missed by its follower (a follower of its own), and `seated` is seen again
        // from slice 280 (a new follower).
        let (seat, spot) = ([0.0, 0.0, 600.0], [25.0, 0.0, 600.0]);
        let seated: Vec<Blob> = (0..50).map(|s| blob(s, hover(s, seat), 5)).collect();
        let active: Vec<Blob> = (0..300)
            .filter(|&s| s != 100)
            .map(|s| {
                let away = (s - 250).max(0) as f64 * 3.0;
                blob(s, [spot[0] + away, spot[1], spot[2]], 20)
            })
            .collect();
        let stray = vec![blob(100, spot, 3)];
        let again: Vec<Blob> = (280..300).map(|s| blob(s, hover(s, seat), 5)).collect();
        let chains = stitch(vec![seated, active, stray, again], &params);
        // The seated insect's chain holds its own pieces, before and after its silence;
        // the stray blob stays a chain of its own (dropped later as too small).
        let seated_chain = chains
            .iter()
            .find(|c| c.first().is_some_and(|b| b.slice == 0 && b.count == 5))
            .unwrap();
        assert_eq!(seated_chain.len(), 70, "50 + 20 blobs of the seated insect");
        assert!(seated_chain.iter().all(|b| b.count == 5 && b.slice != 100));
        assert_eq!(chains.len(), 3);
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
        // An insect that flew 40 cm in 60 ms and then sat on a swaying flower for the
        // rest of the 2 s (97 % of the samples within 1 cm): it came from elsewhere.
        let stay = track(|t| {
            let arrival = 0.4 * (0.06 - t).max(0.0) / 0.06;
            [arrival + 0.01 * (std::f64::consts::TAU * t).sin(), 0.0, 1.0]
        });
        assert!(
            !is_still_and_sparse(&stay, &params),
            "it came from 40 cm away"
        );
        // The same stay whose cluster began near the end of the approach: only its first
        // 3 samples are farther than 8 cm (16, 12.8, 9.6 cm).
        let late = track(|t| {
            let arrival = 0.16 * (0.015 - t).max(0.0) / 0.015;
            [arrival + 0.01 * (std::f64::consts::TAU * t).sin(), 0.0, 1.0]
        });
        assert!(!is_still_and_sparse(&late, &params), "it began 16 cm away");
        // A swaying spot with a few stray samples far away (wrong disparities) is still.
        let mut stray = track(|t| [0.04 * (std::f64::consts::TAU * t).sin(), 0.0, 1.0]);
        for i in (50..stray.samples.len()).step_by(60) {
            stray.samples[i].position_m[2] += 0.5;
        }
        assert!(
            is_still_and_sparse(&stray, &params),
            "stray samples are no journey"
        );
    }
}
