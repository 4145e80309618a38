//! The tracker's pure algorithm: [`segment`] (streaming 4D instance segmentation),
//! [`split`] (clusters where two tracks merged → tracks), [`filters`] and [`curve`]
//! (smooth, uniformly resampled 3D curves), and [`Tracker`], which chains them, joins a
//! closed track to a later one that starts where it went quiet, and numbers the
//! trajectories in order of their first point.

pub mod curve;
pub mod filters;
pub mod segment;
pub mod split;

use crate::error::TrackerError;
use curve::{CurveParams, CurvePoint, CurveSmoother};
use segment::{DepthSample, Drops, SegmentParams, Segmenter};
use split::RawTrack;

/// One finished trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedTrajectory {
    /// Unique within a run, in order of the first point.
    pub id: u32,
    /// Time of the first point (ns).
    pub start_ns: i64,
    /// Time of the last point (ns).
    pub end_ns: i64,
    /// Points assigned to it before smoothing.
    pub raw_point_count: u64,
    /// The smoothed curve, resampled along its arc length.
    pub points: Vec<CurvePoint>,
}

/// Segmentation, then curves, then release in order of first point.
#[derive(Debug)]
pub struct Tracker {
    segmenter: Segmenter,
    smoother: CurveSmoother,
    /// Closed tracks waiting until no open cluster can start before them, and whether
    /// each is settled (no later track can continue it any more).
    pending: Vec<(RawTrack, bool)>,
    next_id: u32,
    /// Trajectories with a faster median speed (m/s) are dropped after the curve stage.
    max_median_speed_m_s: f64,
    /// Trajectories shorter than this (s) are dropped when their 95th-percentile speed is
    /// above `max_median_speed_m_s`.
    short_trajectory_s: f64,
    /// Points dropped after the curve stage (too fast for an insect).
    drops: Drops,
    gap_ns: i64,
    rejoin_radius_mod: f64,
    unseen_motion_ms: f64,
    unseen_max_speed_mod_per_ms: f64,
}

/// Steps along the landing's extrapolated path in [`unseen_gap_distance2`].
const LOOKBACK_STEPS: usize = 25;

/// `velocity` (mod units per ms) clamped to `max_speed`.
pub(crate) fn clamped(velocity: &[f64; 3], max_speed: f64) -> [f64; 3] {
    let speed = velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
    let scale = if speed > max_speed {
        max_speed / speed
    } else {
        1.0
    };
    velocity.map(|c| c * scale)
}

/// Squared distance from `at` to the segment `start − v·τ`, τ in [0, `lookback_ms`], and
/// the segment's point nearest to it.
pub(crate) fn distance2_to_path(
    at: &[f64; 3],
    start: &[f64; 3],
    v: &[f64; 3],
    lookback_ms: f64,
) -> (f64, [f64; 3]) {
    let vv: f64 = v.iter().map(|c| c * c).sum();
    let tau = if vv > 0.0 {
        let dot: f64 = (0..3).map(|k| v[k] * (start[k] - at[k])).sum();
        (dot / vv).clamp(0.0, lookback_ms)
    } else {
        0.0
    };
    let on_path = [0, 1, 2].map(|k| start[k] - v[k] * tau);
    let d2 = (0..3).map(|k| (on_path[k] - at[k]).powi(2)).sum();
    (d2, on_path)
}

/// Squared distance (any length unit) between the paths of an unseen landing and
/// take-off: the end of the first run (`end`, `end_velocity`) on along its last velocity
/// and the start of the second (`start`, `start_velocity`) back along its first velocity,
/// each for up to `lookback_ms` (an insect slowing down to land, and one taking off, are
/// seen only while they move fast enough; velocities per ms, clamped to `max_speed`); the
/// nearest approach, the landing's path sampled in `LOOKBACK_STEPS` steps.
pub fn unseen_gap_distance2(
    end: &[f64; 3],
    end_velocity: &[f64; 3],
    start: &[f64; 3],
    start_velocity: &[f64; 3],
    max_speed: f64,
    lookback_ms: f64,
) -> f64 {
    let (ve, vs) = (
        clamped(end_velocity, max_speed),
        clamped(start_velocity, max_speed),
    );
    (0..=LOOKBACK_STEPS)
        .map(|i| {
            let tau = lookback_ms * i as f64 / LOOKBACK_STEPS as f64;
            let at = [0, 1, 2].map(|k| end[k] + ve[k] * tau);
            distance2_to_path(&at, start, &vs, lookback_ms).0
        })
        .fold(f64::INFINITY, f64::min)
}

impl Tracker {
    /// A tracker with the given parameters.
    pub fn new(segment: SegmentParams, curve: CurveParams) -> Result<Self, TrackerError> {
        Ok(Tracker {
            gap_ns: (segment.gap_ms * 1e6).round() as i64,
            rejoin_radius_mod: segment.rejoin_radius_mod,
            unseen_motion_ms: segment.unseen_motion_ms,
            unseen_max_speed_mod_per_ms: segment.unseen_max_speed_mod_per_ms,
            max_median_speed_m_s: segment.max_median_speed_m_s,
            short_trajectory_s: segment.short_trajectory_s,
            segmenter: Segmenter::new(segment),
            smoother: CurveSmoother::new(curve)?,
            pending: Vec::new(),
            next_id: 0,
            drops: Drops::default(),
        })
    }

    /// Adds `points` and the watermark (every point before it has arrived); returns the
    /// trajectories that closed and can be numbered.
    pub fn push(&mut self, points: &[DepthSample], watermark_ns: i64) -> Vec<FinishedTrajectory> {
        let closed = self.segmenter.push(points, watermark_ns);
        self.release(closed, false)
    }

    /// All input has ended: the remaining trajectories.
    pub fn finish(&mut self) -> Vec<FinishedTrajectory> {
        let closed = self.segmenter.finish();
        self.release(closed, true)
    }

    /// Takes the drop counters.
    pub fn take_drops(&mut self) -> Drops {
        let mut drops = self.segmenter.take_drops();
        drops.add(&std::mem::take(&mut self.drops));
        drops
    }

    /// Open clusters and cubes held, and closed tracks waiting for their number.
    pub fn held(&self) -> (usize, usize, usize) {
        let (clusters, cubes) = self.segmenter.held();
        (clusters, cubes, self.pending.len())
    }

    /// Joins closed tracks across clusters: a track that went quiet is continued by the
    /// nearest closed track of a cluster that began within `gap_ms` after its end, whose
    /// first sample lies within `rejoin_radius_mod` of its last position. The segmenter does this for a quiet
    /// cluster; this catches a flight whose cluster still held another insect (two
    /// insects at one flower: their cluster never went quiet, so the one that sat still
    /// and flew on started a new cluster). A track is settled once no cluster that could
    /// continue it can still be open or begin (none starts within the gap after its
    /// end), in order of end, so the result does not depend on how the input is cut
    /// into messages.
    fn stitch_pending(&mut self, all: bool) {
        let radius2 = self.rejoin_radius_mod.powi(2);
        loop {
            let segmenter = &self.segmenter;
            // The lookback reaches at most this much farther than the radius.
            let (gap_ns, radius_mod) = (
                self.gap_ns,
                self.rejoin_radius_mod
                    + 2.0 * self.unseen_max_speed_mod_per_ms * self.unseen_motion_ms,
            );
            let complete = |t: &RawTrack| {
                all || !segmenter.may_start_within(
                    t.end_ns,
                    t.end_ns.saturating_add(gap_ns),
                    &t.last_mod,
                    radius_mod,
                )
            };
            let next = (0..self.pending.len())
                .filter(|&i| !self.pending[i].1 && complete(&self.pending[i].0))
                .min_by_key(|&i| (self.pending[i].0.end_ns, self.pending[i].0.start_ns, i));
            let Some(i) = next else {
                break;
            };
            let end_ns = self.pending[i].0.end_ns;
            let (gap_ns, unseen_speed, unseen_ms) = (
                self.gap_ns,
                self.unseen_max_speed_mod_per_ms,
                self.unseen_motion_ms,
            );
            // How well `later` continues `earlier`: the unseen-path distance², if it may.
            let continues = |earlier: &RawTrack, later: &RawTrack| {
                let gap = later.start_ns - earlier.end_ns;
                let d2 = unseen_gap_distance2(
                    &earlier.last_mod,
                    &earlier.end_velocity_mod_per_ms,
                    &later.first_mod,
                    &later.start_velocity_mod_per_ms,
                    unseen_speed,
                    unseen_ms,
                );
                let new_cluster = later.cluster_start_ns > earlier.end_ns;
                (new_cluster && gap > 0 && gap <= gap_ns && d2 <= radius2).then_some(d2)
            };
            let pending = &self.pending;
            let best = (0..pending.len())
                .filter_map(|j| {
                    let t = &pending[j].0;
                    let d2 = continues(&pending[i].0, t).filter(|_| j != i)?;
                    // A track that went quiet later and continues into it better claims
                    // it (two insects at one flower: the one that left unseen must not
                    // take over the take-off of the one that came after it).
                    let claimed = (0..pending.len()).any(|k| {
                        k != i
                            && k != j
                            && !pending[k].1
                            && continues(&pending[k].0, t).is_some_and(|dk| dk < d2)
                            && pending[k].0.end_ns > end_ns
                    });
                    (!claimed).then_some((d2, t.start_ns, j))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
            match best {
                Some((_, _, j)) => {
                    let (later, _) = self.pending.remove(j);
                    let i = if j < i { i - 1 } else { i };
                    let track = &mut self.pending[i].0;
                    track.end_ns = later.end_ns;
                    track.raw_point_count += later.raw_point_count;
                    track.last_mod = later.last_mod;
                    track.end_velocity_mod_per_ms = later.end_velocity_mod_per_ms;
                    track.samples.extend(later.samples);
                }
                None => self.pending[i].1 = true,
            }
        }
    }

    /// Pending tracks in order of first point (ties: end, size, first position).
    fn sort_pending(&mut self) {
        self.pending.sort_by(|(a, _), (b, _)| {
            (a.start_ns, a.end_ns, a.raw_point_count)
                .cmp(&(b.start_ns, b.end_ns, b.raw_point_count))
                .then_with(|| {
                    let first = |t: &RawTrack| t.samples.first().map(|s| s.position_m);
                    let (fa, fb) = (first(a).unwrap_or_default(), first(b).unwrap_or_default());
                    fa.iter()
                        .zip(&fb)
                        .map(|(x, y)| x.total_cmp(y))
                        .find(|o| o.is_ne())
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
        });
    }

    fn release(&mut self, closed: Vec<RawTrack>, all: bool) -> Vec<FinishedTrajectory> {
        self.pending.extend(closed.into_iter().map(|t| (t, false)));
        let bound = self.segmenter.earliest_open_start_ns();
        self.sort_pending();
        self.stitch_pending(all);
        self.sort_pending();
        let ready = self
            .pending
            .iter()
            .take_while(|(t, settled)| all || (*settled && t.start_ns < bound))
            .count();
        self.pending
            .drain(..ready)
            .collect::<Vec<_>>()
            .into_iter()
            .filter_map(|(track, _)| {
                let points = self.smoother.curve(&track.samples);
                let duration_s = (track.end_ns - track.start_ns) as f64 * 1e-9;
                let jittery = duration_s < self.short_trajectory_s
                    && speed_quantile_m_s(&points, 0.95) > self.max_median_speed_m_s;
                if jittery || speed_quantile_m_s(&points, 0.5) > self.max_median_speed_m_s {
                    self.drops.fast_track_points += track.raw_point_count;
                    return None;
                }
                let id = self.next_id;
                self.next_id = self.next_id.saturating_add(1);
                Some(FinishedTrajectory {
                    id,
                    start_ns: track.start_ns,
                    end_ns: track.end_ns,
                    raw_point_count: track.raw_point_count,
                    points,
                })
            })
            .collect()
    }
}

/// The `quantile` (0.5: the median) of the curve's speeds (m/s; 0 for an empty curve).
fn speed_quantile_m_s(points: &[CurvePoint], quantile: f64) -> f64 {
    let mut speeds: Vec<f64> = points.iter().map(|p| p.speed_m_s).collect();
    speeds.sort_by(f64::total_cmp);
    let k = ((speeds.len() as f64 * quantile) as usize).min(speeds.len().saturating_sub(1));
    speeds.get(k).copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed track of `samples` (in time order, at least one) and `raw_point_count`
    /// points, standing still at either end, first at `first` and last at `last` (mod
    /// units), in a cluster of its own.
    fn closed_track(
        samples: Vec<curve::Sample>,
        raw_point_count: u64,
        first: [f64; 3],
        last: [f64; 3],
    ) -> RawTrack {
        let start_ns = samples.first().map_or(0, |s| s.t_ns);
        RawTrack {
            start_ns,
            end_ns: samples.last().map_or(0, |s| s.t_ns),
            raw_point_count,
            samples,
            cluster_start_ns: start_ns,
            first_mod: first,
            last_mod: last,
            start_velocity_mod_per_ms: [0.0; 3],
            end_velocity_mod_per_ms: [0.0; 3],
        }
    }

    /// A closed track from `start_s` to `end_s` that begins at `first` and ends at `last`
    /// (mod units), standing still at either end, in a cluster of its own.
    fn still_ended(start_s: f64, end_s: f64, first: [f64; 3], last: [f64; 3]) -> RawTrack {
        let sample = |t_s: f64, at: [f64; 3]| curve::Sample {
            t_ns: (t_s * 1e9) as i64,
            position_m: at.map(|c| c * 1e-3),
        };
        let samples = vec![sample(start_s, first), sample(end_s, last)];
        closed_track(samples, 1000, first, last)
    }

    #[test]
    fn a_take_off_continues_the_insect_that_went_quiet_last_nearer_to_it() {
        let config = crate::TrackerConfig::default();
        let mut tracker = Tracker::new(config.segment, config.curve).unwrap();
        let flower = [0.0, 0.0, 600.0];
        let near = |dx: f64| [flower[0] + dx, flower[1], flower[2]];
        // Insect A went quiet at the flower at 1.0 s (and left unseen); insect B came,
        // went quiet 3 mod units from it at 2.3 s; a take-off is first seen at 2.4 s, 4
        // mod units from A's end and 1 from B's: both within rejoin_radius_mod (30).
        tracker.pending = vec![
            (still_ended(0.0, 1.0, near(-200.0), near(0.0)), false),
            (still_ended(1.5, 2.3, near(200.0), near(3.0)), false),
            (still_ended(2.4, 3.0, near(4.0), near(150.0)), false),
        ];
        tracker.sort_pending();
        tracker.stitch_pending(true);
        let spans: Vec<(i64, i64)> = tracker
            .pending
            .iter()
            .map(|(t, _)| (t.start_ns / 100_000_000, t.end_ns / 100_000_000))
            .collect();
        // A stays alone; B takes the take-off (A ended first and used to take it).
        assert_eq!(spans, vec![(0, 10), (15, 30)]);
        assert!(tracker.pending.iter().all(|(_, settled)| *settled));
    }

    #[test]
    fn unseen_landing_and_takeoff_paths_meet_where_the_insect_sat() {
        // Sat at the origin; the landing was last seen 4 cm before it at 1 mm/ms (1 m/s),
        // the take-off first seen 6 cm after it at 1.5 mm/ms: 50 ms reach 5 and 7.5 cm.
        let (end, ve) = ([-0.04, 0.0, 0.0], [0.001, 0.0, 0.0]);
        let (start, vs) = ([0.0, 0.06, 0.0], [0.0, 0.0015, 0.0]);
        // Both paths pass the origin: distance 0 up to the 25 sampling steps of the
        // landing's path (2 mm each here).
        const STEP_TOLERANCE_M: f64 = 0.002;
        let d = unseen_gap_distance2(&end, &ve, &start, &vs, 0.003, 50.0).sqrt();
        assert!(d < STEP_TOLERANCE_M, "{d}");
        // The ends themselves are 7.2 cm apart; 20 ms of lookback leaves the paths
        // 2 cm and 3 cm short of the origin, 3.6 cm apart.
        let d20 = unseen_gap_distance2(&end, &ve, &start, &vs, 0.003, 20.0).sqrt();
        assert!((d20 - 0.036).abs() < STEP_TOLERANCE_M, "{d20}");
        // A velocity above the clamp reaches no farther than the clamp allows: at
        // 0.5 mm/ms for 50 ms the landing reaches x = -1.5 cm and a take-off along x first
        // seen at x = 6 cm reaches back to 3.5 cm, 5 cm apart (unclamped, the landing's
        // 100 mm/ms would run through the take-off's path).
        let fast = unseen_gap_distance2(
            &end,
            &[0.1, 0.0, 0.0],
            &[0.06, 0.0, 0.0],
            &[0.0005, 0.0, 0.0],
            0.0005,
            50.0,
        )
        .sqrt();
        assert!((fast - 0.05).abs() < STEP_TOLERANCE_M, "{fast}");
    }

    /// A closed track of one sample per 3 ms slice for 1 s whose position takes a step
    /// of `step_m` along x each slice, in a direction that a fixed-stride sequence
    /// turns now and then (so the smoothing cannot average the steps away).
    fn wandering(step_m: f64, start_s: f64) -> RawTrack {
        let mut fraction = 0.0f64;
        let mut position = [0.0, 0.0, 1.0];
        let samples = (0..333)
            .map(|k| {
                fraction = (fraction + 0.618_034) % 1.0;
                let sign = if fraction < 0.75 { 1.0 } else { -1.0 };
                position[0] += sign * step_m;
                curve::Sample {
                    t_ns: ((start_s + k as f64 * 0.003) * 1e9) as i64,
                    position_m: position,
                }
            })
            .collect::<Vec<_>>();
        // Far apart in mod units, so that the two tracks of a test are not stitched.
        let at = [start_s * 1000.0, 0.0, 600.0];
        closed_track(samples, 10_000, at, at)
    }

    /// A track of `slices` 3 ms slices from `start_s` moving at 2.7 m/s, that jumps 20 cm
    /// aside for 8 slices in every 64 (a clutter cluster whose per-slice means jump
    /// between two plant parts now and then).
    fn jumpy(slices: usize, start_s: f64) -> RawTrack {
        let samples = (0..slices)
            .map(|k| curve::Sample {
                t_ns: ((start_s + k as f64 * 0.003) * 1e9) as i64,
                position_m: [k as f64 * 0.008, if k % 64 < 8 { 0.2 } else { 0.0 }, 1.0],
            })
            .collect::<Vec<_>>();
        let at = [start_s * 1000.0, 0.0, 600.0];
        closed_track(samples, 10_000, at, at)
    }

    #[test]
    fn a_short_trajectory_that_jitters_faster_than_an_insect_is_dropped() {
        let short_s = crate::config::SHORT_TRAJECTORY_S;
        let limit = crate::config::MAX_MEDIAN_SPEED_M_S;
        // Without the rule: a 0.3 s and a 2 s jumpy track both come out, slow at the
        // median, far faster than an insect at the 95th percentile.
        let mut config = crate::TrackerConfig::default();
        config.segment.short_trajectory_s = 0.0;
        let mut tracker = Tracker::new(config.segment, config.curve).unwrap();
        let out = tracker.release(vec![jumpy(100, 0.0), jumpy(667, 10.0)], true);
        assert_eq!(out.len(), 2, "{} trajectories", out.len());
        for t in &out {
            let (median, p95) = (
                speed_quantile_m_s(&t.points, 0.5),
                speed_quantile_m_s(&t.points, 0.95),
            );
            assert!(median < limit && p95 > limit, "median {median}, p95 {p95}");
        }
        // With it the short one (under SHORT_TRAJECTORY_S) is dropped and counted; the
        // long one stays (a real insect's held rest puts fast samples in its curve too).
        let config = crate::TrackerConfig::default();
        assert!(0.3 < short_s && 2.0 > short_s);
        let mut tracker = Tracker::new(config.segment, config.curve).unwrap();
        let out = tracker.release(vec![jumpy(100, 0.0), jumpy(667, 10.0)], true);
        assert_eq!(out.len(), 1, "{} trajectories", out.len());
        assert_eq!(out[0].start_ns, 10_000_000_000);
        assert_eq!(tracker.take_drops().fast_track_points, 10_000);
    }

    #[test]
    fn a_trajectory_faster_than_an_insect_is_dropped_and_counted() {
        let config = crate::TrackerConfig::default();
        let mut tracker = Tracker::new(config.segment, config.curve).unwrap();
        // 6 mm per 3 ms slice (forward three times in four: ≈ 1 m/s) is an insect; 100 mm
        // (≈ 17 m/s) is clutter whose per-slice means jump between wrong-disparity points
        // or plant parts.
        let out = tracker.release(vec![wandering(0.006, 0.0), wandering(0.1, 2.0)], true);
        assert_eq!(out.len(), 1, "{} trajectories", out.len());
        let median = speed_quantile_m_s(&out[0].points, 0.5);
        assert!(
            median < crate::config::MAX_MEDIAN_SPEED_M_S / 2.0,
            "median speed {median}"
        );
        assert_eq!(out[0].start_ns, 0);
        assert_eq!(tracker.take_drops().fast_track_points, 10_000);
        // Without the rule the fast one comes out too, its median far above the limit.
        let mut config = crate::TrackerConfig::default();
        config.segment.max_median_speed_m_s = f64::INFINITY;
        let mut tracker = Tracker::new(config.segment, config.curve).unwrap();
        let out = tracker.release(vec![wandering(0.006, 0.0), wandering(0.1, 2.0)], true);
        assert_eq!(out.len(), 2, "{} trajectories", out.len());
        let median = speed_quantile_m_s(&out[1].points, 0.5);
        assert!(
            median > 2.0 * crate::config::MAX_MEDIAN_SPEED_M_S,
            "median speed {median}"
        );
    }
}
