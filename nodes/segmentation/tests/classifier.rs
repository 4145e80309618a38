//! The classifier on tiny synthetic scenes: a compact blob that flies is insect,
//! isolated events are noise.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamValue};
use segmentation::core::{Classifier, EventClass};

const WIDTH: u16 = 240;
const HEIGHT: u16 = 120;
/// Time step of the synthetic sensor, µs: a shape moving at 1000 px/s moves 0.1 px.
const STEP_US: i64 = 100;
/// Scene length, µs.
const DURATION_US: i64 = 200_000;
/// Events of the first part are left out of the fractions: a track needs
/// `confirm_events` fast events and `confirm_travel_px` before it is an insect.
const WARM_UP_US: i64 = 30_000;
/// Least share of a flying disc's events taken for insect after the warm-up: the disc's
/// edge events that lack neighbours or a plane fit are caught by its track, so almost
/// all are insect; 0.9 leaves room for the pixels at the scene's border.
const MIN_INSECT_SHARE: f64 = 0.9;

fn classifier() -> Classifier {
    classifier_with(&[])
}

/// A classifier with the defaults but for `overrides` (name, value).
fn classifier_with(overrides: &[(&str, &str)]) -> Classifier {
    let mut params = ParamSet::new();
    for (name, value) in overrides {
        params.insert(*name, ParamValue::parse(name, value).unwrap());
    }
    let config = NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params,
    };
    let (settings, _) = segmentation::config::from_node_config(&config).unwrap();
    Classifier::new(settings, WIDTH, HEIGHT)
}

/// Events of a shape moving over the sensor: a pixel fires once each time its centre
/// enters or leaves the shape; `inside(t_s, x, y)`.
fn render(inside: impl Fn(f64, f64, f64) -> bool) -> Vec<(i64, u16, u16)> {
    let mut state = vec![false; usize::from(WIDTH) * usize::from(HEIGHT)];
    let mut events = Vec::new();
    for t_us in (0..DURATION_US).step_by(STEP_US as usize) {
        let t_s = t_us as f64 * 1e-6;
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let now = inside(t_s, f64::from(x), f64::from(y));
                let pixel = usize::from(y) * usize::from(WIDTH) + usize::from(x);
                if now != state[pixel] {
                    state[pixel] = now;
                    events.push((t_us, x, y));
                }
            }
        }
    }
    events
}

/// Share of the events after the warm-up that the classifier takes for insect.
fn insect_share(events: &[(i64, u16, u16)]) -> f64 {
    let mut classifier = classifier();
    let (mut insect, mut total) = (0u32, 0u32);
    for &(t_us, x, y) in events {
        let class = classifier.classify(t_us, x, y);
        if t_us >= WARM_UP_US {
            total += 1;
            insect += u32::from(class == EventClass::Insect);
        }
    }
    assert!(total > 100, "too few events to judge: {total}");
    f64::from(insect) / f64::from(total)
}

#[test]
fn a_small_disc_flying_is_insect() {
    // Radius 4 px, 1000 px/s to the right and 200 px/s down.
    let share = insect_share(&render(|t, x, y| {
        let (cx, cy) = (20.0 + 1000.0 * t, 40.0 + 200.0 * t);
        (x - cx).powi(2) + (y - cy).powi(2) <= 16.0
    }));
    assert!(share >= MIN_INSECT_SHARE, "insect share {share:.3}");
}

#[test]
fn isolated_events_are_noise() {
    let mut classifier = classifier();
    // One event every 10 ms, each 10 px from the last: nobody supports any of them.
    for i in 0..20u16 {
        let class = classifier.classify(i64::from(i) * 10_000, 10 + 10 * i, 60);
        assert_eq!(class, EventClass::Noise, "event {i}");
    }
}

#[test]
fn planes_rebased_after_a_long_gap_classify_as_a_fresh_start() {
    // One event, then the flying disc 2^30 µs (≈ 18 min) later: the per-pixel planes
    // move their 32-bit origin; the old event is forgotten, so every class equals the
    // one a classifier that never saw it gives.
    let offset_us = (1i64 << 30) + 1000;
    let events = render(|t, x, y| {
        let (cx, cy) = (20.0 + 1000.0 * t, 40.0 + 200.0 * t);
        (x - cx).powi(2) + (y - cy).powi(2) <= 16.0
    });
    let mut rebased = classifier();
    rebased.classify(0, 25, 40);
    let mut fresh = classifier();
    for &(t_us, x, y) in &events {
        let t_us = t_us + offset_us;
        assert_eq!(
            rebased.classify(t_us, x, y),
            fresh.classify(t_us, x, y),
            "event at {t_us} µs, ({x}, {y})"
        );
    }
}

/// Shares of insect among the sparse events near and farther from a disc of `radius_px`
/// that flew and then landed at (120, 60): (near, the events at `near` offsets from
/// where it sat; far, those at (0, `far_px`) from it).
fn landed_shares(
    classifier: &mut Classifier,
    radius_px: f64,
    near: &[(i32, i32)],
    far_px: i32,
) -> (f64, f64) {
    // 1000 px/s to the right for 100 ms, then still at (120, 60).
    let flight = render(|t, x, y| {
        let cx = 20.0 + 1000.0 * t.min(0.1);
        (x - cx).powi(2) + (y - 60.0).powi(2) <= radius_px * radius_px
    });
    for &(t_us, x, y) in &flight {
        classifier.classify(t_us, x, y);
    }
    // On the landed insect (a slowly swaying flower moves it) events come one at a time,
    // none with a neighbour: one every 5 ms for a second, each at the next of the
    // `near` offsets; and every 20 ms one `far_px` away.
    let (mut near_insect, mut near_total, mut far_insect, mut far_total) = (0, 0, 0, 0);
    for k in 0..200i32 {
        let t_us = 150_000 + i64::from(k) * 5_000;
        let (dx, dy) = near[k as usize % near.len()];
        let class = classifier.classify(t_us, (120 + dx) as u16, (60 + dy) as u16);
        near_total += 1;
        near_insect += u32::from(class == EventClass::Insect);
        if k % 4 == 2 {
            let class = classifier.classify(t_us + 1000, 120, (60 + far_px) as u16);
            far_total += 1;
            far_insect += u32::from(class == EventClass::Insect);
        }
    }
    (
        f64::from(near_insect) / f64::from(near_total),
        f64::from(far_insect) / f64::from(far_total),
    )
}

/// Offsets within 3 px of a landed disc's centre.
const WITHIN_3_PX: [(i32, i32); 7] = [(0, 0), (2, 1), (-1, 2), (-3, 0), (1, -2), (3, 1), (-2, -2)];

/// The track of a disc that flew follows its trailing half: a leading-edge pixel has
/// recent neighbours only behind it, too few for the plane fit (`min_plane_points` 16 of
/// 24), so only the trailing edge's events are fast and move the centre, which ends up
/// about the disc's radius behind where it sat. The tolerances below allow for that.
#[test]
fn a_landed_insect_firing_sparsely_stays_insect_near_where_it_sat() {
    // The disc came to rest 50 ms before the sparse events start; without them the
    // track would end after insect_memory_ms (100). The far events are 10 px away:
    // inside the flying gate (14 px), outside what a disc of radius 4 px keeps at rest.
    // Measured: 0.86 near and 0 far; 0.8 / 0.1 leave room for the lagging centre.
    let (near, far) = landed_shares(&mut classifier(), 4.0, &WITHIN_3_PX, 10);
    assert!(near >= 0.8, "near share {near:.3}");
    assert!(far <= 0.1, "far share {far:.3}");
    // With rest_radius_px 0 nothing keeps the resting track alive: the events are noise.
    let (near, _) = landed_shares(
        &mut classifier_with(&[("rest_radius_px", "0")]),
        4.0,
        &WITHIN_3_PX,
        10,
    );
    assert!(near <= 0.1, "near share without rest radius {near:.3}");
}

#[test]
fn a_large_landed_insect_is_followed_over_its_whole_blob() {
    // A disc of radius 9 px (a 15 mm insect at 0.85 m): the sparse events on its rim,
    // 7–8 px from where it sat, lie beyond rest_radius_px (5) from the track's centre
    // (which lags, see above) but mostly within its flying spread times
    // rest_reach_spreads (capped at the 14 px gate); events 17 px below, outside the
    // gate, stay noise. Measured 0.575 of the rim with the spread, 0.145 with the fixed
    // radius alone; the bounds 0.5 and 0.2 keep the two apart with room on each side.
    let rim = [(7, 0), (0, 7), (-7, 2), (-2, -7), (5, 5), (-5, -5), (6, -4)];
    let (near, far) = landed_shares(&mut classifier(), 9.0, &rim, 17);
    assert!(near >= 0.5, "rim share {near:.3}");
    assert!(far <= 0.1, "far share {far:.3}");
    let (near, _) = landed_shares(
        &mut classifier_with(&[("rest_reach_spreads", "0")]),
        9.0,
        &rim,
        17,
    );
    assert!(
        near <= 0.2,
        "rim share with the fixed rest radius {near:.3}"
    );
}
