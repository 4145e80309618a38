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
        let smoothed = self.smooth(samples);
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
        let t_end = samples[samples.len() - 1].t_ns as f64;
        let mut points: Vec<Resampled> = vec![(0.0, samples[0].t_ns as f64, *first, curvature[0])];
        // The next point is due at this arc length (a fixed grid, so that the spacing
        // stays uniform along flights) or this time, whichever the polyline reaches first.
        let mut k = 1u64;
        let mut t_due = samples[0].t_ns as f64 + interval_ns;
        for segment in 0..smoothed.len().saturating_sub(1) {
            let (s0, s1) = (arc[segment], arc[segment + 1]);
            let t0 = samples[segment].t_ns as f64;
            let t1 = samples[segment + 1].t_ns as f64;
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
        })
        .unwrap()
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
