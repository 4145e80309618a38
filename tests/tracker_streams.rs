//! The tracker on synthetic 4D point streams in the stereo_depth message type: smooth 3D
//! paths (a sine, a circle, two insects crossing at the same place and time, one that
//! sits still longer than the link reach), projected through this project's rig (f =
//! 1030 px, b = 0.125 m), with pixel and disparity noise, wrong-disparity outliers and
//! uniform clutter. Checks matching, accuracy, splitting, streaming (span size does not
//! change a byte of the output), the gap, ids, and bounded memory.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use beeline_msgs::depth::{DepthPoint, InsectPoints};
use beeline_msgs::ros::{Header, MarkerArray, Time};
use beeline_msgs::tracks::Trajectory;
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, Node, Outbox};
use tracker::core::segment::DepthSample;
use tracker::core::Tracker;
use tracker::{TrackerConfig, TrackerNode};

const FOCAL_PX: f64 = 1030.0;
const BASELINE_M: f64 = 0.125;
const CX_PX: f64 = 640.0;
const CY_PX: f64 = 360.0;
/// The acceptance radius of issue 8: a true position is covered within 3 cm.
const MATCH_RADIUS_M: f64 = 0.03;
/// Issue 8: median 3D error of the resampled curve ≤ 1.5 cm.
const MEDIAN_ERROR_M: f64 = 0.015;
/// Issue 8: a match covers ≥ 80 % of the true duration.
const COVERAGE: f64 = 0.8;
const MS: i64 = 1_000_000;

/// A small deterministic generator (SplitMix64), so the test needs no crate.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// One true insect: position (m) at a time (s) within [start_s, end_s].
struct Truth {
    start_s: f64,
    end_s: f64,
    /// Seconds with no events (sitting still), within the flight.
    silent: Option<(f64, f64)>,
    path: fn(f64) -> [f64; 3],
}

fn sine(t: f64) -> [f64; 3] {
    [-0.25 + 0.3 * t, 0.05 * (6.0 * t).sin(), 0.9 + 0.05 * t]
}
fn circle(t: f64) -> [f64; 3] {
    let a = 8.0 * t;
    [0.15 * a.cos(), -0.15 + 0.1 * a.sin(), 1.1 + 0.05 * a.sin()]
}
/// Two insects crossing at (0.1, 0.1, 1.0) at t = 2 s, 1 m/s each, at right angles.
fn crossing_a(t: f64) -> [f64; 3] {
    [0.1 + 0.7 * (t - 2.0), 0.1 + 0.7 * (t - 2.0), 1.0]
}
fn crossing_b(t: f64) -> [f64; 3] {
    [0.1 - 0.7 * (t - 2.0), 0.1 + 0.7 * (t - 2.0), 1.0]
}
/// Flies, sits 1 s at (0.2, 0.25, 0.8), flies on.
fn sitter(t: f64) -> [f64; 3] {
    let s = if t < 6.0 {
        t - 6.0
    } else if t < 7.0 {
        0.0
    } else {
        t - 7.0
    };
    [0.2 + 0.4 * s, 0.25, 0.8 + 0.1 * s]
}

fn scene() -> Vec<Truth> {
    vec![
        Truth {
            start_s: 0.2,
            end_s: 2.2,
            silent: None,
            path: sine,
        },
        Truth {
            start_s: 0.5,
            end_s: 3.0,
            silent: None,
            path: circle,
        },
        Truth {
            start_s: 1.4,
            end_s: 2.6,
            silent: None,
            path: crossing_a,
        },
        Truth {
            start_s: 1.5,
            end_s: 2.7,
            silent: None,
            path: crossing_b,
        },
        Truth {
            start_s: 5.5,
            end_s: 7.6,
            silent: Some((6.0, 7.0)),
            path: sitter,
        },
    ]
}

/// A DepthPoint of a true position with pixel noise σ = 0.4 px and disparity noise
/// σ = 0.25 px (stereo_depth's sub-pixel figures), or a wrong disparity (outlier).
fn observe(rng: &mut Rng, t_ns: i64, p: [f64; 3], disparity_offset_px: f64) -> DepthPoint {
    let u = CX_PX + FOCAL_PX * p[0] / p[2] + 0.4 * rng.normal();
    let v = CY_PX + FOCAL_PX * p[1] / p[2] + 0.4 * rng.normal();
    let d = FOCAL_PX * BASELINE_M / p[2] + 0.25 * rng.normal() + disparity_offset_px;
    let z = FOCAL_PX * BASELINE_M / d;
    let z_mod = FOCAL_PX * BASELINE_M * d.ln();
    DepthPoint {
        t_ns,
        x_m: ((u - CX_PX) * z / FOCAL_PX) as f32,
        y_m: ((v - CY_PX) * z / FOCAL_PX) as f32,
        z_m: z as f32,
        disparity_px: d as f32,
        x_mod: ((u - CX_PX) * z_mod / FOCAL_PX) as f32,
        y_mod: ((v - CY_PX) * z_mod / FOCAL_PX) as f32,
        z_mod: z_mod as f32,
        overlaps: 0,
    }
}

/// The scene's points, time-ordered: 15 points per ms per flying insect, 5 % of them
/// with a disparity 6–12 px off, and 300 clutter points per second in the volume.
fn points(truths: &[Truth], seed: u64, end_s: f64) -> Vec<DepthPoint> {
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    let end_ms = (end_s * 1000.0) as i64;
    for ms in 0..end_ms {
        for truth in truths {
            let t = ms as f64 / 1000.0;
            let silent = truth.silent.is_some_and(|(a, b)| t >= a && t < b);
            if t < truth.start_s || t > truth.end_s || silent {
                continue;
            }
            for _ in 0..15 {
                let t_ns = ms * MS + (rng.uniform() * MS as f64) as i64;
                let p = (truth.path)(t_ns as f64 * 1e-9);
                let offset = if rng.uniform() < 0.05 {
                    (6.0 + 6.0 * rng.uniform()) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 }
                } else {
                    0.0
                };
                out.push(observe(&mut rng, t_ns, p, offset));
            }
        }
        if rng.uniform() < 0.3 {
            let p = [
                rng.uniform() - 0.5,
                rng.uniform() * 0.6 - 0.3,
                0.6 + 0.6 * rng.uniform(),
            ];
            let t_ns = ms * MS + (rng.uniform() * MS as f64) as i64;
            out.push(observe(&mut rng, t_ns, p, 0.0));
        }
    }
    out.sort_by_key(|p| p.t_ns);
    out
}

/// Messages of `span_ms` each, as stereo_depth publishes them.
fn messages(points: &[DepthPoint], span_ms: i64, end_ns: i64) -> Vec<InsectPoints> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut i = 0;
    while start < end_ns {
        let end = start + span_ms * MS;
        let first = i;
        while i < points.len() && points[i].t_ns < end {
            i += 1;
        }
        out.push(InsectPoints {
            header: Header {
                stamp: Time::from_nanos(end),
                frame_id: "left_optical".into(),
            },
            span_start_ns: start,
            span_end_ns: end,
            focal_px: FOCAL_PX,
            baseline_m: BASELINE_M,
            cx_px: CX_PX,
            cy_px: CY_PX,
            points: points[first..i].to_vec(),
        });
        start = end;
    }
    out
}

/// Runs the node on `messages`; returns the trajectories with the stamp of their
/// publication and the stamp of the last input, and the marker arrays.
fn run_node(
    config: TrackerConfig,
    messages: &[InsectPoints],
) -> (Vec<(i64, Trajectory)>, Vec<MarkerArray>) {
    let mut node = TrackerNode::new(config).unwrap();
    let mut outbox = Outbox::new();
    let mut trajectories = Vec::new();
    let mut markers = Vec::new();
    let mut collect = |outbox: &mut Outbox| {
        for published in outbox.take_published() {
            match published.port {
                0 => trajectories.push((published.stamp_ns, from_cdr(&published.cdr).unwrap())),
                _ => markers.push(from_cdr(&published.cdr).unwrap()),
            }
        }
    };
    for message in messages {
        let cdr = to_cdr(message).unwrap();
        let input = Input {
            port: 0,
            stamp_ns: message.header.stamp.to_nanos(),
            cdr: &cdr,
        };
        node.on_input(input, &mut outbox).unwrap();
        collect(&mut outbox);
    }
    node.finish(&mut outbox).unwrap();
    collect(&mut outbox);
    (trajectories, markers)
}

/// The trajectory's position at `t_ns`, linear between its points.
fn position_at(trajectory: &Trajectory, t_ns: i64) -> Option<[f64; 3]> {
    let points = &trajectory.points;
    let i = points.partition_point(|p| p.t_ns <= t_ns);
    if i == 0 || i == points.len() && points.last()?.t_ns < t_ns {
        return None;
    }
    let (a, b) = (&points[i - 1], &points[i.min(points.len() - 1)]);
    let w = if b.t_ns > a.t_ns {
        (t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64
    } else {
        0.0
    };
    Some([
        a.x + w * (b.x - a.x),
        a.y + w * (b.y - a.y),
        a.z + w * (b.z - a.z),
    ])
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// For a truth: the best trajectory's index, its coverage and its errors.
fn best_match(truth: &Truth, trajectories: &[Trajectory]) -> (usize, f64, Vec<f64>) {
    let times: Vec<f64> = (0..)
        .map(|k| truth.start_s + k as f64 * 0.005)
        .take_while(|t| *t <= truth.end_s)
        .collect();
    let mut best = (usize::MAX, 0.0, Vec::new());
    for (j, trajectory) in trajectories.iter().enumerate() {
        let errors: Vec<f64> = times
            .iter()
            .filter_map(|t| {
                let p = position_at(trajectory, (t * 1e9) as i64)?;
                Some(distance(p, (truth.path)(*t)))
            })
            .filter(|e| *e <= MATCH_RADIUS_M)
            .collect();
        let coverage = errors.len() as f64 / times.len() as f64;
        if coverage > best.1 {
            best = (j, coverage, errors);
        }
    }
    best
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn synthetic_scene_is_tracked_within_the_acceptance_figures() {
    let truths = scene();
    // Insects for 8 s, then 7 s more of (empty) input: a trajectory closes a 5 s gap
    // after its last point.
    let end_ns = 15_000 * MS;
    let pts = points(&truths, 7, 8.0);
    let (published, markers) = run_node(TrackerConfig::default(), &messages(&pts, 50, end_ns));
    let trajectories: Vec<Trajectory> = published.iter().map(|(_, t)| t.clone()).collect();
    let mut matched = vec![false; trajectories.len()];
    for (k, truth) in truths.iter().enumerate() {
        let (j, coverage, errors) = best_match(truth, &trajectories);
        assert!(
            coverage >= COVERAGE,
            "truth {k}: best coverage {coverage:.2}"
        );
        assert!(
            !matched[j],
            "truth {k}: trajectory {j} already matched another insect (merge)"
        );
        matched[j] = true;
        let m = median(errors);
        assert!(m <= MEDIAN_ERROR_M, "truth {k}: median error {m} m");
    }
    assert_eq!(
        trajectories.len(),
        truths.len(),
        "spurious trajectories: {:?}",
        trajectories
            .iter()
            .map(|t| (t.id, t.start_ns, t.end_ns, t.raw_point_count))
            .collect::<Vec<_>>()
    );
    // Ids in order of first point, from 0; stamps after the gap; one line strip each.
    for (i, t) in trajectories.iter().enumerate() {
        assert_eq!(t.id as usize, i);
        assert_eq!(t.header.frame_id, "left_optical");
    }
    assert!(trajectories
        .windows(2)
        .all(|w| w[0].start_ns <= w[1].start_ns));
    let strips: usize = markers.iter().map(|m| m.markers.len()).sum();
    assert_eq!(strips, trajectories.len());
    // Published while the recording goes on: the first one before its end (a closed
    // trajectory waits up to another gap for a cluster near its end that may continue
    // it), and never before its last point plus the gap.
    let gap_ns = (TrackerConfig::default().segment.gap_ms * 1e6) as i64;
    assert!(
        published[0].0 < end_ns,
        "first published at {}",
        published[0].0
    );
    for (stamp, t) in &published {
        assert!(
            *stamp >= t.end_ns + gap_ns.min(end_ns - t.end_ns),
            "{stamp} vs end {}",
            t.end_ns
        );
    }
}

#[test]
fn the_span_size_changes_nothing_so_no_trajectory_is_cut_at_a_border() {
    let truths = scene();
    let end_ns = 8000 * MS;
    let pts = points(&truths, 11, 8.0);
    let strip = |runs: Vec<(i64, Trajectory)>| -> Vec<Trajectory> {
        runs.into_iter()
            .map(|(_, mut t)| {
                t.header.stamp = Time::default();
                t
            })
            .collect()
    };
    let (a, _) = run_node(TrackerConfig::default(), &messages(&pts, 50, end_ns));
    let (b, _) = run_node(TrackerConfig::default(), &messages(&pts, 7, end_ns));
    let (c, _) = run_node(TrackerConfig::default(), &messages(&pts, 1024, end_ns));
    let (a, b, c) = (strip(a), strip(b), strip(c));
    assert!(!a.is_empty());
    assert_eq!(a, b, "50 ms vs 7 ms spans");
    assert_eq!(a, c, "50 ms vs 1024 ms spans");
}

#[test]
fn a_silence_longer_than_the_gap_closes_the_trajectory() {
    // The sitter, silent 1 s: one trajectory with the default 5 s gap, two with 0.5 s.
    let truths = vec![Truth {
        start_s: 5.5,
        end_s: 7.6,
        silent: Some((6.0, 7.0)),
        path: sitter,
    }];
    let pts = points(&truths, 3, 8.0);
    let msgs = messages(&pts, 50, 8000 * MS);
    let (one, _) = run_node(TrackerConfig::default(), &msgs);
    assert_eq!(one.len(), 1);
    let mut short_gap = TrackerConfig::default();
    short_gap.segment.gap_ms = 500.0;
    let (two, _) = run_node(short_gap, &msgs);
    assert_eq!(
        two.len(),
        2,
        "{:?}",
        two.iter()
            .map(|(_, t)| (t.start_ns, t.end_ns))
            .collect::<Vec<_>>()
    );
    // The first one was published half a second after its last point, before the second began.
    assert!(two[0].0 >= two[0].1.end_ns + 500 * MS && two[0].0 < two[1].1.start_ns + 100 * MS);
}

#[test]
fn memory_stays_flat_over_a_long_recording() {
    // The same 3 s of insects repeated every 4 s for 80 s: what the tracker holds in
    // the last repetitions must not exceed what it held in the first ones.
    let truths = scene();
    let one = points(&truths[..4], 5, 4.0);
    let config = TrackerConfig::default();
    let mut tracker = Tracker::new(config.segment.clone(), config.curve.clone()).unwrap();
    let mut peaks = Vec::new();
    let mut emitted = 0;
    for repetition in 0..20i64 {
        let mut peak = 0;
        for ms in (0..4000).step_by(20) {
            let base = repetition * 4000 * MS;
            let batch: Vec<DepthSample> = one
                .iter()
                .filter(|p| p.t_ns >= ms * MS && p.t_ns < (ms + 20) * MS)
                .map(|p| DepthSample {
                    t_ns: base + p.t_ns,
                    position_m: [f64::from(p.x_m), f64::from(p.y_m), f64::from(p.z_m)],
                    mod_coords: [f64::from(p.x_mod), f64::from(p.y_mod), f64::from(p.z_mod)],
                })
                .collect();
            emitted += tracker.push(&batch, base + (ms + 20) * MS).len();
            let (clusters, cubes, pending) = tracker.held();
            peak = peak.max(clusters + cubes + pending);
        }
        peaks.push(peak);
    }
    emitted += tracker.finish().len();
    assert_eq!(emitted, 4 * 20);
    // The slice phase against the 4 s period repeats every 3 repetitions: compare with
    // the peak of repetitions 1..7, which covers two such cycles.
    let early = peaks[1..7].iter().max().unwrap();
    let late = peaks[16..].iter().max().unwrap();
    assert!(late <= early, "held items per repetition: {peaks:?}");
}

/// Flies in at 0.5 m/s, lands at (0.1, 0.2, 0.9) at t = 2 s, sits 3 s (longer than the
/// old 2 s gap, within the 0.5-5 s that insects stay at a flower), takes off at 1.5 m/s.
fn lander(t: f64) -> [f64; 3] {
    let s = if t < 2.0 {
        0.5 * (t - 2.0)
    } else if t < 5.0 {
        0.0
    } else {
        1.5 * (t - 5.0)
    };
    [0.1 + 0.8 * s, 0.2 - 0.6 * s, 0.9]
}

#[test]
fn a_long_landing_with_an_unseen_takeoff_stays_one_trajectory_at_its_place() {
    // Silent from the landing until 40 ms into the take-off: the depth points resume
    // 6 cm from the place where it sat (as at the simulator's flowers).
    let truth = Truth {
        start_s: 1.0,
        end_s: 5.6,
        silent: Some((2.0, 5.04)),
        path: lander,
    };
    let pts = points(std::slice::from_ref(&truth), 13, 6.0);
    let (published, _) = run_node(TrackerConfig::default(), &messages(&pts, 50, 6000 * MS));
    let trajectories: Vec<Trajectory> = published.into_iter().map(|(_, t)| t).collect();
    assert_eq!(
        trajectories.len(),
        1,
        "{:?}",
        trajectories
            .iter()
            .map(|t| (t.start_ns, t.end_ns, t.raw_point_count))
            .collect::<Vec<_>>()
    );
    let (_, coverage, errors) = best_match(&truth, &trajectories);
    // The whole stay is covered within the match radius (the curve holds the landing
    // place instead of drifting 6 cm towards where the take-off was first seen).
    assert!(coverage >= COVERAGE, "coverage {coverage:.2}");
    let m = median(errors);
    assert!(m <= MEDIAN_ERROR_M, "median error {m} m");
    // While it sits, the curve is at the landing place. 1 cm: the end of the approach is
    // smoothed on its own (a few mm of filter bias) and observed with 0.25 px of
    // disparity noise (about 2 mm in depth at 0.9 m), far below the 3 cm match radius.
    const SITTING_TOLERANCE_M: f64 = 0.01;
    for t_ns in (2100..4900).step_by(100).map(|ms| ms * MS) {
        let p = position_at(&trajectories[0], t_ns).unwrap();
        let e = distance(p, lander(t_ns as f64 * 1e-9));
        assert!(e < SITTING_TOLERANCE_M, "{e} m at {t_ns} ns");
    }
}
