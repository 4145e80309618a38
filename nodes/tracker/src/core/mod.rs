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
    gap_ns: i64,
    rejoin_radius_mod: f64,
}

impl Tracker {
    /// A tracker with the given parameters.
    pub fn new(segment: SegmentParams, curve: CurveParams) -> Result<Self, TrackerError> {
        Ok(Tracker {
            gap_ns: (segment.gap_ms * 1e6).round() as i64,
            rejoin_radius_mod: segment.rejoin_radius_mod,
            segmenter: Segmenter::new(segment),
            smoother: CurveSmoother::new(curve)?,
            pending: Vec::new(),
            next_id: 0,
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
        self.segmenter.take_drops()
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
            let (gap_ns, radius_mod) = (self.gap_ns, self.rejoin_radius_mod);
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
            let (end_ns, last_mod) = (self.pending[i].0.end_ns, self.pending[i].0.last_mod);
            let best = (0..self.pending.len())
                .filter_map(|j| {
                    let t = &self.pending[j].0;
                    let gap = t.start_ns - end_ns;
                    let d2: f64 = (0..3).map(|k| (t.first_mod[k] - last_mod[k]).powi(2)).sum();
                    let new_cluster = t.cluster_start_ns > end_ns;
                    (j != i && new_cluster && gap > 0 && gap <= self.gap_ns && d2 <= radius2)
                        .then_some((d2, t.start_ns, j))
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
            .map(|(track, _)| {
                let id = self.next_id;
                self.next_id = self.next_id.saturating_add(1);
                FinishedTrajectory {
                    id,
                    start_ns: track.start_ns,
                    end_ns: track.end_ns,
                    raw_point_count: track.raw_point_count,
                    points: self.smoother.curve(&track.samples),
                }
            })
            .collect()
    }
}
