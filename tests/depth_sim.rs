//! stereo_depth against simulator truth (issue 7's acceptance, on the small preset): the
//! measurement recording of each seed is rendered in memory, its insect events (the
//! simulator's labels: an oracle segmentation, so depth is judged alone) go through the
//! rectification table and the correlator with the default parameters, and every point is
//! compared with the true position of the insect nearest to it in the rectified image.
//! Figures are printed (`-- --nocapture`); README "Figures" quotes them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

use beeline_calib::StereoRig;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamSet;
use beeline_sim::insects::Phase;
use beeline_sim::{
    render_recording, Camera, MemorySink, Recording, Scene, SceneParams, SourceClass,
};
use stereo_depth::core::{Camera as Side, RectificationTable, RectifiedEvent, StereoCorrelator};
use stereo_depth::DepthConfig;

/// Seeds judged (the issue asks for at least five).
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// Median disparity error allowed (px): one disparity step (≈0.8 cm at 1 m).
const MEDIAN_ERROR_PX: f64 = 1.0;
/// 90th percentile allowed (px): three disparity steps.
const P90_ERROR_PX: f64 = 3.0;
/// Share of the observable flight time (cruising or hovering; landed insects barely
/// move and fire few events) that must have points (the 90 %).
const MIN_COVERAGE: f64 = 0.9;
/// Share of the slices of landed insects (sitting on a swaying flower, a few events per
/// slice) that must have points: `fallback_candidate_bins` raised it from 0.19–0.73 to
/// 0.46–0.91 on these seeds; under 0.4 on any seed means that gain is lost.
const MIN_LANDED_COVERAGE: f64 = 0.4;
/// Flight time is judged in slices of this length (µs).
const SLICE_US: i64 = 10_000;
/// A point is attributed to the nearest insect within this distance in the rectified
/// left image (px): insects are ≤ 2 cm across, ≤ 40 px at the nearest depths.
const ATTRIBUTION_PX: f64 = 40.0;
/// Packets handed to the correlator span this much event time (µs), as the driver's.
const PACKET_US: i64 = 1000;

struct Truth {
    rig: StereoRig,
    scene: Scene,
}

impl Truth {
    /// (insect id, true disparity, distance in px) of the insect nearest to (u, v) at t.
    /// The phase of insect `id` at `t_s`.
    fn phase(&self, id: u32, t_s: f64) -> Option<Phase> {
        let insect = self.scene.insects.iter().find(|i| i.id == id)?;
        let i = ((t_s - insect.start_s) / insect.dt_s).round();
        (i >= 0.0)
            .then(|| insect.phases.get(i as usize).copied())
            .flatten()
    }

    fn nearest(&self, t_us: i64, u: f64, v: f64) -> Option<(u32, f64, f64)> {
        self.scene
            .insects
            .iter()
            .filter_map(|insect| {
                let p = insect.position_at(t_us as f64 * 1e-6)?;
                let e = self.scene.world.world_to_event(&p);
                let (pixel, d) = self.rig.project_rectified(&e)?;
                Some((
                    insect.id,
                    d,
                    ((pixel.x - u).powi(2) + (pixel.y - v).powi(2)).sqrt(),
                ))
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))
    }
}

fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(((q * (v.len().max(1) - 1) as f64).round()) as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

struct SeedFigures {
    points: usize,
    insect_events_left: usize,
    median_px: f64,
    p90_px: f64,
    median_cm: f64,
    coverage: f64,
    landed_coverage: f64,
    unattributed: f64,
}

fn judge(seed: u64) -> SeedFigures {
    let params = SceneParams::small();
    let scene = Scene::build(&params, seed).unwrap();
    let rig = StereoRig::new(scene.rig.left.clone(), scene.rig.right.clone()).unwrap();
    let mut insect_events: Vec<Vec<(RectifiedEvent, u32)>> = Vec::new();
    for (camera, calibration) in [(Camera::Left, &rig.left), (Camera::Right, &rig.right)] {
        let mut sink = MemorySink::default();
        render_recording(
            &scene,
            &params,
            Recording::Measurement,
            camera,
            seed,
            &mut sink,
        )
        .unwrap();
        let table = match camera {
            Camera::Left => RectificationTable::new(calibration, |p| rig.rectify_left(p)),
            Camera::Right => RectificationTable::new(calibration, |p| rig.rectify_right(p)),
        };
        let e = &sink.events;
        insect_events.push(
            (0..e.len())
                .filter(|&i| sink.labels[i].class == SourceClass::Insect)
                .filter_map(|i| {
                    table.lookup(e.x[i], e.y[i]).map(|(u_px, v_px)| {
                        (
                            RectifiedEvent {
                                t_us: e.t_us[i],
                                u_px,
                                v_px,
                                polarity: e.p[i],
                            },
                            sink.labels[i].source_id,
                        )
                    })
                })
                .collect(),
        );
    }
    let node = NodeConfig {
        name: "stereo_depth".into(),
        namespace: "/".into(),
        params: ParamSet::new(),
    };
    let config = DepthConfig::from_node_config(&node).unwrap().0;
    let mut correlator = StereoCorrelator::new(config.correlator_config(
        rig.focal_px,
        rig.baseline_m,
        rig.left.width_px as u16,
        rig.left.height_px as u16,
    ));
    let end_us = insect_events
        .iter()
        .filter_map(|e| e.last().map(|(e, _)| e.t_us))
        .max()
        .unwrap_or(0);
    let mut spans = Vec::new();
    let mut cursor = [0usize; 2];
    let mut t = 0;
    let mut batch = Vec::new();
    while t <= end_us {
        t += PACKET_US;
        for (c, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let events = &insect_events[c];
            let to = cursor[c] + events[cursor[c]..].partition_point(|(e, _)| e.t_us < t);
            batch.clear();
            batch.extend(events[cursor[c]..to].iter().map(|(e, _)| *e));
            correlator.push(side, &batch);
            correlator.mark_reached(side, t);
            cursor[c] = to;
        }
        correlator.process_ready(&mut spans);
    }
    correlator.finish(&mut spans);
    let truth = Truth { rig, scene };
    let (mut errors_px, mut errors_cm) = (Vec::new(), Vec::new());
    let mut unattributed = 0usize;
    let mut covered = std::collections::BTreeSet::new();
    let points: Vec<_> = spans.iter().flat_map(|s| s.points.iter()).collect();
    for p in &points {
        match truth.nearest(p.t_us, f64::from(p.u_px), f64::from(p.v_px)) {
            Some((id, d, dist)) if dist <= ATTRIBUTION_PX => {
                errors_px.push((p.disparity_px - d).abs());
                let fb = truth.rig.focal_px * truth.rig.baseline_m;
                errors_cm.push((fb / p.disparity_px - fb / d).abs() * 100.0);
                covered.insert((id, p.t_us / SLICE_US));
            }
            _ => unattributed += 1,
        }
    }
    // Observable flight time: slices in which an insect fired events in both cameras.
    let slices = |c: usize| -> std::collections::BTreeSet<(u32, i64)> {
        insect_events[c]
            .iter()
            .map(|(e, id)| (*id, e.t_us / SLICE_US))
            .collect()
    };
    let observable: Vec<(u32, i64)> = slices(0).intersection(&slices(1)).copied().collect();
    let airborne = |&&(id, slice): &&(u32, i64)| {
        truth
            .phase(id, (slice * SLICE_US + SLICE_US / 2) as f64 * 1e-6)
            .is_some_and(|p| !matches!(p, Phase::Landed(_)))
    };
    let (air, landed): (Vec<_>, Vec<_>) = observable.iter().partition(airborne);
    let share = |slices: &[&(u32, i64)]| {
        slices.iter().filter(|s| covered.contains(**s)).count() as f64 / slices.len().max(1) as f64
    };
    SeedFigures {
        points: points.len(),
        insect_events_left: insect_events[0].len(),
        median_px: quantile(&errors_px, 0.5),
        p90_px: quantile(&errors_px, 0.9),
        median_cm: quantile(&errors_cm, 0.5),
        coverage: share(&air),
        landed_coverage: share(&landed),
        unattributed: unattributed as f64 / points.len().max(1) as f64,
    }
}

#[test]
fn depth_of_simulated_insects_meets_the_acceptance_on_five_seeds() {
    eprintln!("| seed | left insect events | points | median err (px) | p90 err (px) | median err (cm) | coverage in the air | coverage landed | unattributed |");
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    let mut failures = Vec::new();
    for seed in SEEDS {
        let f = judge(seed);
        eprintln!(
            "| {seed} | {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.4} |",
            f.insect_events_left,
            f.points,
            f.median_px,
            f.p90_px,
            f.median_cm,
            f.coverage,
            f.landed_coverage,
            f.unattributed
        );
        if !(f.median_px <= MEDIAN_ERROR_PX
            && f.p90_px <= P90_ERROR_PX
            && f.coverage >= MIN_COVERAGE
            && f.landed_coverage >= MIN_LANDED_COVERAGE)
        {
            failures.push(seed);
        }
    }
    assert!(
        failures.is_empty(),
        "seeds failing the acceptance: {failures:?}"
    );
}
