//! The optimised classifier gives, event for event, the class and the track of the
//! frozen copy of the classifier before the speed-ups (`reference/mod.rs`), on synthetic
//! scenes that reach every branch: flying discs and bars, stems swaying in place, noise,
//! events on the sensor's border, clocks that step back, a gap long enough to move the
//! planes' origin, and several parameter sets. The simulator recordings are compared in
//! the workspace's `tests/segmentation_sim.rs`.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

mod reference;

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamValue};
use reference::ReferenceClassifier;
use segmentation::core::{Classifier, ClassifierSettings};

const WIDTH: u16 = 320;
const HEIGHT: u16 = 200;
/// Time step of the synthetic sensor, µs.
const STEP_US: i64 = 250;

/// A small deterministic generator (64-bit LCG, high bits).
struct Lcg(u64);
impl Lcg {
    fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: u32) -> u32 {
        ((self.next_f64() * f64::from(n)) as u32).min(n - 1)
    }
}

/// The settings of `pairs` over the defaults, with the behaviours added after the
/// reference was frozen switched off (the rest radius: landed insects kept alive by
/// unsupported events, `tests/classifier.rs`; the take-off rule: tracks an insect left
/// behind end when its flight is confirmed, and the drift limit: tracks dragged far by
/// slow events end, both `tests/segmentation_sim.rs`).
fn settings(pairs: &[(&str, &str)]) -> ClassifierSettings {
    let mut params = ParamSet::new();
    params.insert("rest_radius_px", ParamValue::Double(0.0));
    params.insert("takeoff_radius_px", ParamValue::Double(0.0));
    params.insert("slow_drift_max_px", ParamValue::Double(0.0));
    for (name, value) in pairs {
        params.insert(*name, ParamValue::parse(name, value).unwrap());
    }
    let config = NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params,
    };
    segmentation::config::from_node_config(&config).unwrap().0
}

/// Is the pixel centre (x, y) inside one of the scene's shapes at `t` seconds?
fn inside(t: f64, x: f64, y: f64) -> bool {
    let (w, h) = (f64::from(WIDTH), f64::from(HEIGHT));
    // Discs of radius 3–6 px flying across (wrapping round, so they cross the border).
    let discs = [
        (10.0, 30.0, 900.0, 150.0, 4.0),
        (300.0, 150.0, -600.0, -250.0, 6.0),
        (50.0, 180.0, 400.0, -500.0, 3.0),
    ];
    for (x0, y0, vx, vy, radius) in discs {
        let cx = (x0 + vx * t).rem_euclid(w + 20.0) - 10.0;
        let cy = (y0 + vy * t).rem_euclid(h + 20.0) - 10.0;
        if (x - cx).powi(2) + (y - cy).powi(2) <= radius * radius {
            return true;
        }
    }
    // A 3 × 50 px bar sliding sideways: a plant edge that is fast.
    let bx = (700.0 * t).rem_euclid(w);
    if (bx..bx + 3.0).contains(&x) && (60.0..110.0).contains(&y) {
        return true;
    }
    // Stems swaying ±20 px about fixed feet.
    for (foot, hz) in [(40.0, 1.3), (160.0, 0.9), (250.0, 2.1)] {
        let along = (h - y) / 90.0;
        if (0.0..=1.0).contains(&along) {
            let left = foot + 20.0 * (std::f64::consts::TAU * hz * t).sin() * along * along;
            if (left..left + 4.0).contains(&x) {
                return true;
            }
        }
    }
    false
}

/// Events of the scene from `start_us` for `duration_us`: a pixel fires (at a random
/// time inside the step) each time its centre enters or leaves a shape, plus noise at
/// `noise_hz_per_px`; a few events per step get a clock up to 20 µs behind (as real
/// EVT 3.0 streams do).
fn events(
    rng: &mut Lcg,
    start_us: i64,
    duration_us: i64,
    noise_hz_per_px: f64,
) -> Vec<(i64, u16, u16)> {
    let mut state = vec![false; usize::from(WIDTH) * usize::from(HEIGHT)];
    let mut out = Vec::new();
    let noise_per_step =
        noise_hz_per_px * f64::from(WIDTH) * f64::from(HEIGHT) * STEP_US as f64 * 1e-6;
    let mut batch = Vec::new();
    for step in 0..duration_us / STEP_US {
        let t0 = start_us + step * STEP_US;
        let t_s = (step * STEP_US) as f64 * 1e-6;
        batch.clear();
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let now = inside(t_s, f64::from(x) + 0.5, f64::from(y) + 0.5);
                let pixel = usize::from(y) * usize::from(WIDTH) + usize::from(x);
                if now != state[pixel] {
                    state[pixel] = now;
                    batch.push((t0 + i64::from(rng.below(STEP_US as u32)), x, y));
                }
            }
        }
        let noise =
            noise_per_step.floor() as u32 + u32::from(rng.next_f64() < noise_per_step.fract());
        for _ in 0..noise {
            let (x, y) = (rng.below(u32::from(WIDTH)), rng.below(u32::from(HEIGHT)));
            batch.push((
                t0 + i64::from(rng.below(STEP_US as u32)),
                x as u16,
                y as u16,
            ));
        }
        batch.sort_by_key(|e| e.0);
        for e in &mut batch {
            if rng.below(50) == 0 {
                e.0 -= i64::from(rng.below(20));
            }
        }
        out.extend_from_slice(&batch);
    }
    out
}

/// Runs both classifiers over `events` and asserts the same class and track each time;
/// returns how many events each class got (so a test sees that its scene reaches them).
fn assert_same(settings: ClassifierSettings, events: &[(i64, u16, u16)]) -> [u64; 3] {
    let mut fast = Classifier::new(settings, WIDTH, HEIGHT);
    let mut reference = ReferenceClassifier::new(settings, WIDTH, HEIGHT);
    let mut counts = [0u64; 3];
    for (i, &(t_us, x, y)) in events.iter().enumerate() {
        let (a, b) = (fast.classify(t_us, x, y), reference.classify(t_us, x, y));
        assert_eq!(a, b, "event {i} at {t_us} µs, ({x}, {y}): class");
        assert_eq!(
            fast.last_track(),
            reference.last_track(),
            "event {i} at {t_us} µs, ({x}, {y}): track"
        );
        counts[a as usize] += 1;
    }
    counts
}

/// Parameter sets: the defaults and ones that move every threshold.
const PARAMETER_SETS: &[&[(&str, &str)]] = &[
    &[],
    &[
        ("min_support", "1"),
        ("confirm_tests", "1"),
        ("confirm_events", "5"),
    ],
    &[
        ("revisit_window_ms", "0"),
        ("min_plane_points", "3"),
        ("track_radius_px", "30"),
    ],
    &[
        ("support_window_ms", "1"),
        ("plane_window_ms", "10"),
        ("min_insect_speed_px_s", "150"),
        ("max_blob_width_px", "4"),
        ("confirm_travel_px", "0"),
    ],
    &[
        ("insect_memory_ms", "5"),
        ("hover_max_ms", "20"),
        ("confirm_window_ms", "40"),
    ],
];

#[test]
fn every_event_gets_the_reference_class_and_track() {
    for (set, pairs) in PARAMETER_SETS.iter().enumerate() {
        let mut rng = Lcg(11 + set as u64);
        let counts = assert_same(settings(pairs), &events(&mut rng, 0, 400_000, 0.5));
        // The scene must reach all three classes, or the comparison proves little.
        assert!(
            counts.iter().all(|&c| c > 100),
            "set {set}: classes {counts:?}"
        );
    }
}

#[test]
fn a_gap_that_moves_the_origin_keeps_the_reference_classes() {
    // 0.1 s of the scene, then 0.1 s more 2^30 µs later: the planes shift.
    let mut rng = Lcg(5);
    let mut all = events(&mut rng, 0, 100_000, 0.2);
    all.extend(events(&mut rng, (1 << 30) + 50_000, 100_000, 0.2));
    let counts = assert_same(settings(&[]), &all);
    assert!(counts[2] > 100, "classes {counts:?}");
}
