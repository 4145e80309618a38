//! The tracker's parameters: typed, with units in their names, validated at start-up.

use crate::core::curve::CurveParams;
use crate::core::segment::SegmentParams;
use crate::error::TrackerError;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamTable;
use beeline_runtime::RuntimeError;

/// Longest event time between two points of a published curve (ms). Arc-length
/// resampling alone leaves a hovering or sitting insect without points for as long as it
/// stays (seconds); 20 ms (50 Hz) keeps its place in time at a fraction of the points of a
/// flight (5 mm at 0.5-3 m/s is every 1.7-10 ms). Not a launch parameter: it changes no
/// position, only how densely a still insect is written.
pub const MAX_CURVE_INTERVAL_MS: f64 = 20.0;

/// A pause between two samples longer than this (ms) ... An insect in flight gives a
/// sample every time slice (3 ms); 40 ms without one is two curve intervals, so holding the
/// position changes the curve only where it had points to change.
pub const REST_MIN_MS: f64 = 40.0;
/// ... over which the insect moved slower than this on average (m/s) is a rest (landed,
/// or hovering too still to make events): 0.2 m/s is under the slowest cruise (0.5 m/s)
/// and above the sway of a flower it sits on (about 0.1 m/s). The curve then holds where
/// the landing ended instead of drifting in a straight line to where the take-off was
/// first seen, which is often 5-7 cm away (the camera sees the insect only once it moves
/// fast enough, by then it has flown off).
pub const REST_SPEED_M_S: f64 = 0.2;
/// The curve leaves the rest position this long (ms) before the first sample after the
/// rest: the take-off the camera did not see (about one curve interval).
pub const REST_RELEASE_MS: f64 = 20.0;

/// How long (ms) an insect may move unseen at the end of a landing or the start of a
/// take-off: it is seen only while it moves fast enough for the segmentation, so the last
/// point before a stop at a flower and the first after it can lie several cm from where
/// it sat (measured 30-40 ms and 4-7 cm on `beeline sim --preset small`, seeds 1-5);
/// 50 ms covers that with a margin. A quiet track continues a later one when the two,
/// run on along their end / first velocities for up to this long, come within
/// `rejoin_radius_mod`.
pub const UNSEEN_MOTION_MS: f64 = 50.0;
/// The end and first velocities are clamped to this (mod units per ms) there:
/// 3 m/s, a fast insect, is 4.3 mod/ms at 0.5 m (the near end of the working range) and
/// less farther away.
pub const UNSEEN_MAX_SPEED_MOD_PER_MS: f64 = 5.0;

/// A trajectory that stays within 8 cm of its median position (95 % of its samples) ...
/// (m). An insect comes and goes: between flowers it travels tens of centimetres in view;
/// a plant part that the segmentation mistakes for an insect sways in place (strong
/// wind: ±4 cm, measured 90 % extents of 1.4-7.3 cm on `beeline sim --preset small
/// --wind strong`, against 33-60 cm for insect trajectories). On the default preset in
/// strong wind the clutter reaches further (95 % extents of 9-25 cm: the segmentation's
/// tracks slide between neighbouring plant parts); 16 cm removed 21 of its 58 spurious
/// outputs but also an insect circling a flower at 15 cm radius
/// (`tests/tracker_streams.rs`), so it stays 8 cm.
pub const STILL_EXTENT_M: f64 = 0.08;
/// ... whatever its point rate (f64::INFINITY: swaying plant parts under strong wind gather
/// 1 000-78 000 points/s, as many as an insect in flight) is clutter, dropped.
pub const STILL_MIN_POINTS_PER_S: f64 = f64::INFINITY;

/// A trajectory whose smoothed curve has a median speed above this (m/s) is dropped:
/// insects fly at 0.5-3 m/s, so this is twice the fastest. Clutter clusters whose
/// per-slice means jump between wrong-disparity points along a line of sight or between
/// plant parts move at 6-25 m/s median (default preset seeds 601-603, strong wind: 9 of
/// 83 outputs, all spurious; no output mostly within 3 cm of an insect, on those or the
/// default or small sessions, is above 2.9 m/s).
pub const MAX_MEDIAN_SPEED_M_S: f64 = 6.0;
/// A trajectory shorter than this (s) is dropped too when the 95th percentile of its
/// curve's speeds is above `MAX_MEDIAN_SPEED_M_S`: short clutter clusters in strong wind
/// jitter between plant parts (0.1-0.8 s, 95th percentiles of 8.5-14 m/s: 5 of the 45
/// outputs of the default preset's seeds 601-603 in strong wind, all spurious), while a
/// short insect flight is smooth (under 1 s, every output within 3 cm of an insect on
/// those, the default and the 1 Hz/px noise sessions is at most 3.6 m/s). Longer
/// trajectories keep the median rule alone: a held rest, or a take-off first seen some
/// centimetres from where the insect sat, puts a few fast samples in a real insect's curve
/// (up to 18 m/s at the 95th percentile on the default preset).
pub const SHORT_TRAJECTORY_S: f64 = 1.0;

/// Parameters of the tracker node (see the README's table).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// The 4D instance segmentation.
    pub segment: SegmentParams,
    /// The curve smoothing and resampling.
    pub curve: CurveParams,
    /// Width of the MarkerArray line strips (m).
    pub line_width_m: f64,
}

impl Default for TrackerConfig {
    /// The defaults of the parameter table.
    fn default() -> Self {
        TrackerConfig {
            segment: SegmentParams {
                time_scale_mod_per_ms: 1.0,
                cube_edge_mod: 3.0,
                link_distance_mod: 12.0,
                gap_ms: 5000.0,
                rejoin_radius_mod: 30.0,
                max_trajectory_s: 600.0,
                split_min_slices: 5,
                split_min_blob_points: 5,
                split_gate_mod: 15.0,
                split_coast_ms: 100.0,
                min_points: 50,
                min_duration_ms: 100.0,
                still_extent_m: STILL_EXTENT_M,
                still_min_points_per_s: STILL_MIN_POINTS_PER_S,
                max_median_speed_m_s: MAX_MEDIAN_SPEED_M_S,
                short_trajectory_s: SHORT_TRAJECTORY_S,
                unseen_motion_ms: UNSEEN_MOTION_MS,
                unseen_max_speed_mod_per_ms: UNSEEN_MAX_SPEED_MOD_PER_MS,
            },
            curve: CurveParams {
                median_window: 5,
                average_window: 7,
                savgol_window: 15,
                savgol_order: 2,
                spacing_m: 0.005,
                max_interval_ms: MAX_CURVE_INTERVAL_MS,
                rest_min_ms: REST_MIN_MS,
                rest_speed_m_s: REST_SPEED_M_S,
                rest_release_ms: REST_RELEASE_MS,
            },
            line_width_m: 0.003,
        }
    }
}

impl TrackerConfig {
    /// Checks what single ranges cannot: odd windows, the gap against the link reach.
    pub fn validate(&self) -> Result<(), TrackerError> {
        for (name, value) in [
            ("median_window", self.curve.median_window),
            ("average_window", self.curve.average_window),
        ] {
            if value.is_multiple_of(2) {
                return Err(TrackerError::EvenWindow { name, value });
            }
        }
        if self.curve.savgol_window.is_multiple_of(2)
            || self.curve.savgol_window <= self.curve.savgol_order
        {
            return Err(TrackerError::SavitzkyGolayWindow {
                window: self.curve.savgol_window,
                order: self.curve.savgol_order,
            });
        }
        let s = &self.segment;
        let reach_ms = s.link_distance_mod / s.time_scale_mod_per_ms;
        if s.gap_ms < reach_ms {
            return Err(TrackerError::GapShorterThanLinkReach {
                gap_ms: s.gap_ms,
                reach_ms,
            });
        }
        Ok(())
    }

    /// Reads and validates the parameters of `config`.
    pub fn from_node_config(config: &NodeConfig) -> Result<(Self, ParamTable), RuntimeError> {
        let d = TrackerConfig::default();
        let mut p = config.params.reader(&config.full_name());
        let segment = SegmentParams {
            time_scale_mod_per_ms: p
                .doc("Mod units one millisecond of event time counts as in the 4D clustering.")
                .f64_in("time_scale_mod_per_ms", d.segment.time_scale_mod_per_ms, 0.001..=1000.0)?,
            cube_edge_mod: p
                .doc("Edge of the 4D subsampling cubes (mod units; the time edge is this over the time scale).")
                .f64_in("cube_edge_mod", d.segment.cube_edge_mod, 0.05..=1000.0)?,
            link_distance_mod: p
                .doc("Single-linkage distance between cube centroids in 4D (mod units).")
                .f64_in("link_distance_mod", d.segment.link_distance_mod, 0.05..=10_000.0)?,
            gap_ms: p
                .doc("A trajectory closes when no point joined it for this long (event time).")
                .f64_in("gap_ms", d.segment.gap_ms, 0.01..=3_600_000.0)?,
            rejoin_radius_mod: p
                .doc("A new cluster continues a quiet trajectory whose last position is this close (mod units; 0: never).")
                .f64_in("rejoin_radius_mod", d.segment.rejoin_radius_mod, 0.0..=100_000.0)?,
            max_trajectory_s: p
                .doc("A trajectory is closed at this length anyway, bounding memory.")
                .f64_in("max_trajectory_s", d.segment.max_trajectory_s, 0.01..=86_400.0)?,
            split_min_slices: p
                .doc("Time slices with two or more separate blobs before a cluster is split into tracks.")
                .usize_in("split_min_slices", d.segment.split_min_slices, 1..=1_000_000)?,
            split_min_blob_points: p
                .doc("A blob beside a time slice's largest one counts as another track from this many points (fewer: outliers, dropped).")
                .i64_in("split_min_blob_points", d.segment.split_min_blob_points as i64, 1..=i64::from(u32::MAX))?
                as u64,
            split_gate_mod: p
                .doc("Largest distance from a track's predicted position to the blob it takes when splitting (mod units).")
                .f64_in("split_gate_mod", d.segment.split_gate_mod, 0.05..=10_000.0)?,
            split_coast_ms: p
                .doc("How long a track of a split cluster may go without a blob.")
                .f64_in("split_coast_ms", d.segment.split_coast_ms, 0.0..=600_000.0)?,
            min_points: p
                .doc("Trajectories with fewer 3D points are dropped as noise.")
                .i64_in("min_points", d.segment.min_points as i64, 1..=i64::from(u32::MAX))?
                as u64,
            min_duration_ms: p
                .doc("Trajectories shorter than this are dropped as noise.")
                .f64_in("min_duration_ms", d.segment.min_duration_ms, 0.0..=3_600_000.0)?,
            still_extent_m: d.segment.still_extent_m,
            still_min_points_per_s: d.segment.still_min_points_per_s,
            max_median_speed_m_s: d.segment.max_median_speed_m_s,
            short_trajectory_s: d.segment.short_trajectory_s,
            unseen_motion_ms: d.segment.unseen_motion_ms,
            unseen_max_speed_mod_per_ms: d.segment.unseen_max_speed_mod_per_ms,
        };
        let curve = CurveParams {
            median_window: p
                .doc("Moving-median window (samples, odd; 1: off).")
                .usize_in("median_window", d.curve.median_window, 1..=1001)?,
            average_window: p
                .doc("Moving-average window (samples, odd; 1: off).")
                .usize_in("average_window", d.curve.average_window, 1..=1001)?,
            savgol_window: p
                .doc("Savitzky-Golay window (samples, odd, longer than the order).")
                .usize_in("savgol_window", d.curve.savgol_window, 1..=1001)?,
            savgol_order: p.doc("Savitzky-Golay polynomial order.").usize_in(
                "savgol_order",
                d.curve.savgol_order,
                0..=6,
            )?,
            spacing_m: p.doc("Arc length between resampled curve points.").f64_in(
                "spacing_m",
                d.curve.spacing_m,
                0.000_01..=10.0,
            )?,
            max_interval_ms: d.curve.max_interval_ms,
            rest_min_ms: d.curve.rest_min_ms,
            rest_speed_m_s: d.curve.rest_speed_m_s,
            rest_release_ms: d.curve.rest_release_ms,
        };
        let line_width_m = p.doc("Width of the MarkerArray line strips.").f64_in(
            "line_width_m",
            d.line_width_m,
            0.0001..=1.0,
        )?;
        let table = p.finish()?;
        let tracker = TrackerConfig {
            segment,
            curve,
            line_width_m,
        };
        tracker.validate().map_err(|e| RuntimeError::NodeStart {
            node: config.full_name(),
            source: Box::new(e),
        })?;
        Ok((tracker, table))
    }
}
