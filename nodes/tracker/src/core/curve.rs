//! From the time-ordered samples of one trajectory (unscaled 3D, metres) to a smooth curve
//! resampled uniformly along its arc length, with speed and curvature (paper §3.1.3):
//! moving median → moving average → second-order Savitzky–Golay, per coordinate;
//! cumulative arc length; a point every `spacing_m` of arc length, or sooner where
//! `max_interval_ms` of event time would pass without one (a hovering or sitting insect
//! keeps its place in time; time and position interpolated linearly along the smoothed
//! polyline); speed ds/dt and curvature
//! |r′ × r″| / |r′|³ (the circle through a sample and its neighbours half a
//! Savitzky–Golay window away), interpolated to the resampled points.

use crate::core::filters::{moving_average, moving_median, SavitzkyGolay};
use crate::error::TrackerError;

/// One time sample of a trajectory before smoothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Event time (ns).
    pub t_ns: i64,
    /// Position in the event frame (m).
    pub position_m: [f64; 3],
}

/// One point of the smoothed, resampled curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Event time (ns), interpolated along the arc length.
    pub t_ns: i64,
    /// Position (m).
    pub position_m: [f64; 3],
    /// Speed along the curve (m/s).
    pub speed_m_s: f64,
    /// Curvature (1/m).
    pub curvature_per_m: f64,
}

/// Parameters of the curve stage.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveParams {
    /// Moving-median window (samples, odd; 1 = off).
    pub median_window: usize,
    /// Moving-average window (samples, odd; the paper's 7).
    pub average_window: usize,
    /// Savitzky–Golay window (samples, odd).
    pub savgol_window: usize,
    /// Savitzky–Golay polynomial order (the paper's 2).
    pub savgol_order: usize,
    /// Arc length between resampled points (m).
    pub spacing_m: f64,
    /// Longest event time between resampled points (ms): a point is inserted earlier
    /// where the curve moves less than `spacing_m` in this time.
    pub max_interval_ms: f64,
    /// A pause between two samples longer than this (ms) ...
    pub rest_min_ms: f64,
    /// ... across which the insect moved slower than this on average (m/s) is a rest: the
    /// runs on either side are smoothed apart and the curve stays where the first ended ...
    pub rest_speed_m_s: f64,
    /// ... until this long (ms) before the first sample after it (the take-off, which
    /// the camera sees only once the insect moves fast enough).
    pub rest_release_ms: f64,
}

/// The curve stage with its precomputed Savitzky–Golay weights.
#[derive(Debug, Clone)]
pub struct CurveSmoother {
    params: CurveParams,
    savgol: SavitzkyGolay,
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl CurveSmoother {
    /// A smoother for `params` (windows odd, `spacing_m` > 0).
    pub fn new(params: CurveParams) -> Result<Self, TrackerError> {
        if !(params.spacing_m.is_finite() && params.spacing_m > 0.0) {
            return Err(TrackerError::InvalidSpacing {
                spacing_m: params.spacing_m,
            });
        }
        if !(params.max_interval_ms.is_finite() && params.max_interval_ms > 0.0) {
            return Err(TrackerError::InvalidInterval {
                max_interval_ms: params.max_interval_ms,
            });
        }
        let savgol = SavitzkyGolay::new(params.savgol_window, params.savgol_order)?;
        Ok(CurveSmoother { params, savgol })
    }

    /// Where the samples pause at rest (see [`CurveParams::rest_min_ms`]): the index of
    /// each sample that follows a rest.
    fn rest_starts(&self, samples: &[Sample]) -> Vec<usize> {
        let min_ns = self.params.rest_min_ms * 1e6;
        (1..samples.len())
            .filter(|&i| {
                let (a, b) = (&samples[i - 1], &samples[i]);
                let dt_ns = (b.t_ns - a.t_ns) as f64;
                dt_ns > min_ns
                    && distance(&a.position_m, &b.position_m)
                        < self.params.rest_speed_m_s * dt_ns * 1e-9
            })
            .collect()
    }

    /// The knots of the curve: the smoothed samples, each run between rests smoothed on
    /// its own (a filter window across a rest would mix the approach and the take-off),
    /// and at each rest two more knots, `rest_release_ms` after the landing's last sample
    /// and before the take-off's first, at the place where the insect sat
    /// ([`rest_place`]). Times in ns.
    fn knots(&self, samples: &[Sample]) -> (Vec<f64>, Vec<[f64; 3]>) {
        let mut bounds = self.rest_starts(samples);
        bounds.push(samples.len());
        let release_ns = self.params.rest_release_ms * 1e6;
        let (mut times, mut positions): (Vec<f64>, Vec<[f64; 3]>) = (Vec::new(), Vec::new());
        let mut start = 0;
        let mut previous_run = 0..0;
        for end in bounds {
            let run = &samples[start..end];
            let smoothed = self.smooth(run);
            let run_times: Vec<f64> = run.iter().map(|s| s.t_ns as f64).collect();
            if let (Some(&t_a), Some(&t_b)) = (times.last(), run_times.first()) {
                if t_b - t_a > 2.0 * release_ns {
                    let (a_times, a_positions) = (
                        &times[previous_run.clone()],
                        &positions[previous_run.clone()],
                    );
                    let (end_at, end_v) = end_velocity(a_times, a_positions);
                    let (start_at, start_v) = start_velocity(&run_times, &smoothed);
                    let sat = rest_place(&end_at, &end_v, &start_at, &start_v);
                    times.extend([t_a + release_ns, t_b - release_ns]);
                    positions.extend([sat, sat]);
                }
            }
            let first = times.len();
            times.extend(run_times);
            positions.extend(smoothed);
            previous_run = first..times.len();
            start = end;
        }
        (times, positions)
    }

    /// The smoothed positions of `samples` (same length and times).
    pub fn smooth(&self, samples: &[Sample]) -> Vec<[f64; 3]> {
        let mut axes: [Vec<f64>; 3] = Default::default();
        for (axis, series) in axes.iter_mut().enumerate() {
            let raw: Vec<f64> = samples.iter().map(|s| s.position_m[axis]).collect();
            let median = moving_median(&raw, self.params.median_window);
            let average = moving_average(&median, self.params.average_window);
            *series = self.savgol.apply(&average);
        }
        (0..samples.len())
            .map(|i| [axes[0][i], axes[1][i], axes[2][i]])
            .collect()
    }

    /// Smooths `samples` (time-ordered) and resamples the result every `spacing_m` of
    /// arc length or `max_interval_ms` of time, whichever comes first, from the first
    /// sample to the last (the last point closes the curve even when it is nearer than
    /// that to the one before).
    pub fn curve(&self, samples: &[Sample]) -> Vec<CurvePoint> {
        let (times, smoothed) = self.knots(samples);
        let Some(first) = smoothed.first() else {
            return Vec::new();
        };
        let mut arc = Vec::with_capacity(smoothed.len());
        let mut length = 0.0;
        arc.push(0.0);
        for pair in smoothed.windows(2) {
            length += distance(&pair[0], &pair[1]);
            arc.push(length);
        }
        let curvature = sample_curvature(&smoothed, self.params.savgol_window / 2);
        let spacing = self.params.spacing_m;
        let interval_ns = self.params.max_interval_ms * 1e6;
        let t_end = times[times.len() - 1];
        let mut points: Vec<Resampled> = vec![(0.0, times[0], *first, curvature[0])];
        // The next point is due at this arc length (a fixed grid, so that the spacing
        // stays uniform along flights) or this time, whichever the polyline reaches first.
        let mut k = 1u64;
        let mut t_due = times[0] + interval_ns;
        for segment in 0..smoothed.len().saturating_sub(1) {
            let (s0, s1) = (arc[segment], arc[segment + 1]);
            let (t0, t1) = (times[segment], times[segment + 1]);
            let (a, b) = (&smoothed[segment], &smoothed[segment + 1]);
            loop {
                let s_due = k as f64 * spacing;
                let w_s = if s1 > s0 {
                    (s_due - s0) / (s1 - s0)
                } else {
                    f64::INFINITY
                };
                let w_t = if t1 > t0 {
                    (t_due - t0) / (t1 - t0)
                } else {
                    f64::INFINITY
                };
                let w = w_s.min(w_t).max(0.0);
                let (s, t) = (s0 + w * (s1 - s0), t0 + w * (t1 - t0));
                // Points strictly inside the curve; the last sample closes it below.
                if w >= 1.0 || s >= length || t >= t_end {
                    break;
                }
                points.push((
                    s,
                    t,
                    [
                        a[0] + w * (b[0] - a[0]),
                        a[1] + w * (b[1] - a[1]),
                        a[2] + w * (b[2] - a[2]),
                    ],
                    curvature[segment] + w * (curvature[segment + 1] - curvature[segment]),
                ));
                if w_s <= w_t {
                    k += 1;
                }
                t_due = t + interval_ns;
            }
        }
        if smoothed.len() > 1 {
            let last = smoothed[smoothed.len() - 1];
            points.push((length, t_end, last, curvature[curvature.len() - 1]));
        }
        derivatives(&points)
    }
}

/// How long an insect may move unseen before and after a rest (ms), as the tracker's
/// `UNSEEN_MOTION_MS` (config.rs) ...
const UNSEEN_MOTION_MS: f64 = crate::config::UNSEEN_MOTION_MS;
/// ... at most this fast (m per ms): 3 m/s, a fast insect.
const UNSEEN_MAX_SPEED_M_PER_MS: f64 = 0.003;
/// The span over which the velocity at a run's end is measured (ns): several 3 ms
/// samples, short enough for a landing's deceleration.
const END_VELOCITY_NS: f64 = 15e6;

/// Where an insect sat between a landing that ended at `end` with `end_velocity` and a
/// take-off first seen at `start` with `start_velocity` (m, m per ms): the end of a
/// landing and the start of a take-off can go unseen (the insect is seen while it moves
/// fast enough), so one of the two seen ends is where it sat, and the other lies on the
/// unseen path from there. The end that the other one's path (run on from the landing,
/// back from the take-off, up to `UNSEEN_MOTION_MS` at up to `UNSEEN_MAX_SPEED_M_PER_MS`)
/// passes nearer is taken.
fn rest_place(
    end: &[f64; 3],
    end_velocity: &[f64; 3],
    start: &[f64; 3],
    start_velocity: &[f64; 3],
) -> [f64; 3] {
    let clamp = |v: &[f64; 3]| crate::core::clamped(v, UNSEEN_MAX_SPEED_M_PER_MS);
    let backwards = clamp(end_velocity).map(|c| -c);
    let (end_off_takeoff, _) =
        crate::core::distance2_to_path(end, start, &clamp(start_velocity), UNSEEN_MOTION_MS);
    let (start_off_landing, _) =
        crate::core::distance2_to_path(start, end, &backwards, UNSEEN_MOTION_MS);
    if end_off_takeoff <= start_off_landing {
        *end
    } else {
        *start
    }
}

/// Position and velocity (m per ms) at the last knot of a run.
fn end_velocity(times: &[f64], positions: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let (Some(&t1), Some(&p1)) = (times.last(), positions.last()) else {
        return ([0.0; 3], [0.0; 3]);
    };
    let i = times
        .iter()
        .rposition(|&t| t1 - t >= END_VELOCITY_NS)
        .unwrap_or(0);
    velocity_between(times[i], &positions[i], t1, &p1, p1)
}

/// Position and velocity (m per ms) at the first knot of a run.
fn start_velocity(times: &[f64], positions: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let (Some(&t0), Some(&p0)) = (times.first(), positions.first()) else {
        return ([0.0; 3], [0.0; 3]);
    };
    let i = times
        .iter()
        .position(|&t| t - t0 >= END_VELOCITY_NS)
        .unwrap_or(times.len() - 1);
    velocity_between(t0, &p0, times[i], &positions[i], p0)
}

fn velocity_between(
    t0: f64,
    p0: &[f64; 3],
    t1: f64,
    p1: &[f64; 3],
    at: [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let dt_ms = (t1 - t0) * 1e-6;
    if dt_ms <= 0.0 {
        return (at, [0.0; 3]);
    }
    (at, [0, 1, 2].map(|k| (p1[k] - p0[k]) / dt_ms))
}

/// A resampled point: arc length (m), time (ns), position (m), curvature (1/m).
type Resampled = (f64, f64, [f64; 3], f64);

/// Curvature at each smoothed sample from the circle through it and the samples `reach`
/// before and after (clamped inside at the ends). Spanning the Savitzky–Golay half window
/// keeps the three points as far apart as the smoothing scale, where the residual jitter
/// of the smoothed curve no longer dominates the chord's sagitta.
fn sample_curvature(smoothed: &[[f64; 3]], reach: usize) -> Vec<f64> {
    let n = smoothed.len();
    if n < 3 {
        return vec![0.0; n];
    }
    let reach = reach.clamp(1, (n - 1) / 2);
    (0..n)
        .map(|i| {
            let c = i.clamp(reach, n - 1 - reach);
            menger_curvature(&smoothed[c - reach], &smoothed[c], &smoothed[c + reach])
        })
        .collect()
}

/// Speed ds/dt at each resampled point by central differences (one-sided at the ends).
fn derivatives(points: &[Resampled]) -> Vec<CurvePoint> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (_, t, position_m, curvature_per_m) = points[i];
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let mut speed_m_s = 0.0;
            if hi > lo {
                let ds = points[hi].0 - points[lo].0;
                let dt_s = (points[hi].1 - points[lo].1) * 1e-9;
                if dt_s > 0.0 {
                    speed_m_s = ds / dt_s;
                }
            }
            CurvePoint {
                t_ns: t.round() as i64,
                position_m,
                speed_m_s,
                curvature_per_m,
            }
        })
        .collect()
}

/// Curvature of the circle through three points: 4·area / (|ab|·|bc|·|ca|), the discrete
/// |r′ × r″| / |r′|³; 0 for coincident or collinear points.
fn menger_curvature(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> f64 {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let cross = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let twice_area = (cross[0].powi(2) + cross[1].powi(2) + cross[2].powi(2)).sqrt();
    let product = distance(a, b) * distance(b, c) * distance(c, a);
    if product > 0.0 {
        2.0 * twice_area / product
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smoother(spacing_m: f64) -> CurveSmoother {
        CurveSmoother::new(CurveParams {
            median_window: 5,
            average_window: 7,
            savgol_window: 15,
            savgol_order: 2,
            spacing_m,
            max_interval_ms: 20.0,
            rest_min_ms: 40.0,
            rest_speed_m_s: 0.2,
            rest_release_ms: 20.0,
        })
        .unwrap()
    }

    /// 0.3 s decelerating to a stop at `rest`, `silence_s` without samples, then a
    /// take-off first seen `first_seen_m` away, moving on at 1.5 m/s (one sample per 3 ms).
    fn landing(rest: [f64; 3], silence_s: f64, first_seen_m: f64) -> Vec<Sample> {
        let step_ns = 3_000_000i64;
        let mut samples = Vec::new();
        // Approach along x: x(t) = rest - 0.5 a (T - t)^2 with T = 0.3 s, 1.5 m/s at t = 0.
        let (approach_s, a) = (0.3, 1.5 / 0.3);
        for i in 0..100 {
            let t_s = i as f64 * 0.003;
            let left = approach_s - t_s;
            samples.push(Sample {
                t_ns: i * step_ns,
                position_m: [rest[0] - 0.5 * a * left * left, rest[1], rest[2]],
            });
        }
        let t0_ns = 100 * step_ns + (silence_s * 1e9) as i64;
        for i in 0..100 {
            let t_s = i as f64 * 0.003;
            samples.push(Sample {
                t_ns: t0_ns + i * step_ns,
                position_m: [rest[0], rest[1] + first_seen_m + 1.5 * t_s, rest[2]],
            });
        }
        samples
    }

    #[test]
    fn an_unseen_landing_rests_where_the_takeoff_began() {
        // The approach at 1 m/s along x is seen until 4 cm short of the flower (the last
        // of it too slow for the camera), the insect sits 1 s, then takes off from the
        // flower along y, seen from the start.
        let rest = [0.2, 0.0, 1.0];
        let step_ns = 3_000_000i64;
        let mut samples: Vec<Sample> = (0..100)
            .map(|i| Sample {
                t_ns: i * step_ns,
                position_m: [rest[0] - 0.04 - 0.003 * (99 - i) as f64, 0.0, 1.0],
            })
            .collect();
        let t0_ns = 100 * step_ns + 1_000_000_000;
        samples.extend((0..100).map(|i| Sample {
            t_ns: t0_ns + i * step_ns,
            position_m: [rest[0], 0.0045 * i as f64, 1.0],
        }));
        let curve = smoother(0.005).curve(&samples);
        // The take-off's first samples, smoothed on their own: a few mm at most.
        const REST_TOLERANCE_M: f64 = 0.005;
        let sitting: Vec<&CurvePoint> = curve
            .iter()
            .filter(|p| p.t_ns > 340_000_000 && p.t_ns < t0_ns - 20_000_000)
            .collect();
        assert!(
            sitting.len() >= 40,
            "{} points while sitting",
            sitting.len()
        );
        for p in sitting {
            assert!(distance(&p.position_m, &rest) < REST_TOLERANCE_M, "{p:?}");
        }
    }

    #[test]
    fn a_rest_holds_where_the_landing_ended() {
        let rest = [0.2, 0.0, 1.0];
        // The take-off is first seen 6 cm away (as measured on the simulator's flowers).
        let samples = landing(rest, 1.0, 0.06);
        let curve = smoother(0.005).curve(&samples);
        // While it sits (from 30 ms after landing, past the smoothing's end window, to
        // the release before the take-off) the curve stays at the rest position: the end of
        // a run smoothed on its own is biased by under 2 mm for this deceleration, far
        // below the 3 cm a trajectory is matched within.
        const REST_TOLERANCE_M: f64 = 0.002;
        let (landed_ns, takeoff_ns) = (330_000_000, 300_000_000 + 1_000_000_000 - 20_000_000);
        let sitting: Vec<&CurvePoint> = curve
            .iter()
            .filter(|p| p.t_ns > landed_ns && p.t_ns < takeoff_ns)
            .collect();
        assert!(
            sitting.len() >= 40,
            "{} points while sitting",
            sitting.len()
        );
        for p in sitting {
            assert!(distance(&p.position_m, &rest) < REST_TOLERANCE_M, "{p:?}");
        }
        // A gap crossed at flight speed (a lost stretch of a flight) is not a rest: the
        // curve goes straight through it. 0.1 s at 1 m/s: the middle of the gap lies on
        // the chord between the samples either side, up to the smoothing near its ends.
        let mut flight: Vec<Sample> = (0..200)
            .map(|i| Sample {
                t_ns: i * 3_000_000 + if i >= 100 { 100_000_000 } else { 0 },
                position_m: [
                    (i * 3) as f64 * 1e-3 + if i >= 100 { 0.1 } else { 0.0 },
                    0.0,
                    1.0,
                ],
            })
            .collect();
        flight.sort_by_key(|s| s.t_ns);
        let curve = smoother(0.005).curve(&flight);
        let middle_ns = 300_000_000 + 50_000_000;
        let mid = curve
            .iter()
            .min_by_key(|p| (p.t_ns - middle_ns).abs())
            .unwrap();
        // 1 m/s: x = t. The filter windows count samples, so near the gap they mix
        // samples 0.1 m apart and move the chord's ends by a few mm; 1 cm allows that and
        // still fails a hold (5 cm off in the middle of the gap).
        const CHORD_TOLERANCE_M: f64 = 0.01;
        assert!(
            (mid.position_m[0] - mid.t_ns as f64 * 1e-9).abs() < CHORD_TOLERANCE_M,
            "{mid:?}"
        );
    }

    #[test]
    fn a_circle_at_constant_speed_gives_its_radius_speed_and_spacing() {
        // Radius 0.2 m at 1 m/s, sampled every 2 ms for 1 s.
        let (radius_m, speed_m_s, dt_ns) = (0.2, 1.0, 2_000_000i64);
        let samples: Vec<Sample> = (0..500)
            .map(|i| {
                let t_s = i as f64 * dt_ns as f64 * 1e-9;
                let angle = speed_m_s * t_s / radius_m;
                Sample {
                    t_ns: i * dt_ns,
                    position_m: [radius_m * angle.cos(), radius_m * angle.sin(), 1.0],
                }
            })
            .collect();
        let curve = smoother(0.005).curve(&samples);
        // The smoothing filters shrink a 0.2 m circle by well under 1 % at 2 mm steps.
        const RELATIVE: f64 = 0.01;
        // The median and average repeat the end values ('nearest'), which slows the
        // first and last (5 / 2 + 7 / 2 + 15 / 2) samples = 24 ms: judge the inside.
        let edge_ns = 30 * 1_000_000;
        let end_ns = samples[samples.len() - 1].t_ns;
        let inside = curve
            .iter()
            .filter(|p| p.t_ns > edge_ns && p.t_ns < end_ns - edge_ns);
        for p in inside {
            assert!(
                (p.curvature_per_m * radius_m - 1.0).abs() < RELATIVE,
                "{p:?}"
            );
            assert!((p.speed_m_s / speed_m_s - 1.0).abs() < RELATIVE, "{p:?}");
        }
        for pair in curve[..curve.len() - 1].windows(2) {
            let chord = distance(&pair[0].position_m, &pair[1].position_m);
            // A 5 mm chord on a 0.2 m circle is shorter than its arc by ~1e-4 relative.
            assert!((chord / 0.005 - 1.0).abs() < RELATIVE, "chord {chord}");
        }
    }

    #[test]
    fn a_still_insect_keeps_points_in_time_and_flights_keep_their_spacing() {
        // 0.3 s along x at 1 m/s, 0.5 s sitting still (one sample every 3 ms), then a
        // 0.2 s silence without samples, then 0.3 s flying on.
        let mut samples = Vec::new();
        let mut t_ns = 0i64;
        let step_ns = 3_000_000i64;
        let mut x = 0.0;
        for phase_speed in [1.0, 0.0, 1.0] {
            for _ in 0..100 {
                samples.push(Sample {
                    t_ns,
                    position_m: [x, 0.0, 1.0],
                });
                t_ns += step_ns;
                x += phase_speed * step_ns as f64 * 1e-9;
            }
            if phase_speed == 0.0 {
                t_ns += 200_000_000;
            }
        }
        let curve = smoother(0.005).curve(&samples);
        // Time steps are exact up to the rounding of t to whole nanoseconds.
        const NS_TOLERANCE: i64 = 1;
        let max_ns = 20_000_000;
        for pair in curve.windows(2) {
            let dt = pair[1].t_ns - pair[0].t_ns;
            assert!(dt <= max_ns + NS_TOLERANCE, "{dt} ns between {pair:?}");
            assert!(dt >= 0, "time goes back: {pair:?}");
        }
        // The sitting phase and the silence (0.7 s) hold about 35 points, not one.
        let still = curve
            .iter()
            .filter(|p| p.t_ns > 320_000_000 && p.t_ns < 980_000_000)
            .count();
        assert!(still >= 30, "{still} points while sitting");
        // In flight (away from the smoothed corners) the points stay 5 mm apart: the
        // grid is along the arc length, so an inserted time point does not shift it.
        // A 5 mm straight chord: only rounding, 1e-9 m.
        const CHORD_TOLERANCE_M: f64 = 1e-9;
        let flight: Vec<&CurvePoint> = curve
            .iter()
            .filter(|p| p.t_ns > 30_000_000 && p.t_ns < 250_000_000)
            .collect();
        for pair in flight.windows(2) {
            let chord = distance(&pair[0].position_m, &pair[1].position_m);
            assert!((chord - 0.005).abs() < CHORD_TOLERANCE_M, "chord {chord}");
        }
    }
}
