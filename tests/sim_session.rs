//! `beeline sim` library: determinism, EVT 3.0 files equal to the simulated events, truth
//! pixel centres from the written calibration, and physical sanity checks.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use beeline_calib::CameraCalibration;
use beeline_sim::insects::Phase;
use beeline_sim::{
    render_recording, write_session, Camera, MemorySink, Recording, Scene, SceneParams, SourceClass,
};
use event_codec::{EventColumns, Evt3Decoder, RawHeader, TriggerColumns};
use nalgebra::{Point3, Vector3};
use std::path::Path;

const SEED: u64 = 7;

/// The small preset, shorter still, so that a debug test run stays well under a minute.
fn quick_params() -> SceneParams {
    let mut p = SceneParams::small();
    p.calibration_duration_s = 1.2;
    p.measurement_duration_s = 1.5;
    p
}

fn decode(path: &Path) -> EventColumns {
    let bytes = std::fs::read(path).unwrap();
    let (header, offset) = RawHeader::parse(&bytes).unwrap();
    assert_eq!(header.get("geometry"), Some("1280x720"));
    let mut decoder = Evt3Decoder::new(header.geometry);
    let (mut events, mut triggers) = (EventColumns::default(), TriggerColumns::default());
    decoder.decode(&bytes[offset..], &mut events, &mut triggers);
    decoder.finish().unwrap();
    assert_eq!(
        decoder.stats().dropped(),
        0,
        "{path:?}: {:?}",
        decoder.stats()
    );
    events
}

#[test]
fn same_seed_same_bytes_and_files_decode_to_the_simulated_events() {
    let params = quick_params();
    let sfm = beeline_sim::sfm::SfmParams::small();
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    write_session(&params, &sfm, SEED, a.path()).unwrap();
    write_session(&params, &sfm, SEED, b.path()).unwrap();
    let (ta, tb) = (common::tree_bytes(a.path()), common::tree_bytes(b.path()));
    assert_eq!(ta.len(), tb.len());
    for ((pa, ba), (pb, bb)) in ta.iter().zip(&tb) {
        assert_eq!(pa, pb);
        assert!(ba == bb, "{pa:?} differs between two runs of seed {SEED}");
        let text = String::from_utf8_lossy(ba);
        assert!(
            !text.contains(&a.path().display().to_string()),
            "{pa:?} holds an absolute path"
        );
    }
    for name in [
        "session.yaml",
        "left.yaml",
        "right.yaml",
        "flowers.yaml",
        "truth/markers.json",
        "truth/visits.csv",
        "truth/stays.csv",
        "truth/trajectories_world.csv",
    ] {
        assert!(a.path().join(name).exists(), "{name} missing");
    }

    // The files hold exactly the events the library renders (same order, every field).
    let scene = Scene::build(&params, SEED).unwrap();
    for recording in Recording::BOTH {
        for camera in Camera::BOTH {
            let mut sink = MemorySink::default();
            render_recording(&scene, &params, recording, camera, SEED, &mut sink).unwrap();
            let rel = format!("{}/{}.raw", recording.folder(), camera.name());
            let decoded = decode(&a.path().join(&rel));
            assert_eq!(decoded.len(), sink.events.len(), "{rel}");
            assert!(decoded.t_us == sink.events.t_us, "{rel}: times differ");
            assert!(
                decoded.x == sink.events.x && decoded.y == sink.events.y,
                "{rel}: addresses differ"
            );
            assert!(decoded.p == sink.events.p, "{rel}: polarities differ");
            assert!(
                decoded.t_us.windows(2).all(|w| w[0] <= w[1]),
                "{rel}: not sorted"
            );
            // An independent decoder (the `evt3` crate, header parsing included) reads
            // the same events.
            let peer = evt3::Evt3Decoder::new()
                .decode_file_columns(a.path().join(&rel))
                .unwrap();
            assert_eq!(
                (peer.metadata.width, peer.metadata.height),
                (1280, 720),
                "{rel}: geometry read by evt3"
            );
            assert!(peer.trigger_events.timestamp.is_empty(), "{rel}: triggers");
            let peer_t: Vec<i64> = peer.cd_events.timestamp.iter().map(|&t| t as i64).collect();
            assert!(peer_t == sink.events.t_us, "{rel}: evt3 times differ");
            assert!(
                peer.cd_events.x == sink.events.x && peer.cd_events.y == sink.events.y,
                "{rel}: evt3 addresses differ"
            );
            assert!(
                peer.cd_events.polarity == sink.events.p,
                "{rel}: evt3 polarities differ"
            );
            let labels = std::fs::read(a.path().join(format!(
                "truth/labels/{}_{}.bin",
                recording.folder(),
                camera.name()
            )))
            .unwrap();
            assert_eq!(&labels[..8], beeline_sim::session::LABEL_MAGIC);
            let read = beeline_sim::session::read_labels(&labels, &rel).unwrap();
            assert!(read == sink.labels, "{rel}: labels differ");
        }
    }
}

/// Truth pixel centres are the projections of the truth 3D centres through the written
/// left.yaml / right.yaml (right camera pose recovered from the rectification matrices).
#[test]
fn truth_marker_pixels_follow_from_the_written_calibration() {
    // 1e-6 px: both sides evaluate the same closed-form projection; the YAML keeps ~15
    // significant digits, so only rounding of the matrices differs.
    const PIXEL_TOLERANCE_PX: f64 = 1e-6;
    let dir = tempfile::tempdir().unwrap();
    let params = quick_params();
    write_session(
        &params,
        &beeline_sim::sfm::SfmParams::small(),
        SEED + 1,
        dir.path(),
    )
    .unwrap();
    let read = |name: &str| {
        CameraCalibration::from_yaml(
            &std::fs::read_to_string(dir.path().join(name)).unwrap(),
            name,
        )
        .unwrap()
    };
    let (left, right) = (read("left.yaml"), read("right.yaml"));
    let baseline_m = -right.projection[(0, 3)] / right.projection[(0, 0)];
    let markers: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("truth/markers.json")).unwrap(),
    )
    .unwrap();
    let markers = markers.as_array().unwrap();
    assert_eq!(markers.len(), 4);
    for m in markers {
        let c: Vec<f64> = m["centre_event_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let x = Point3::new(c[0], c[1], c[2]);
        assert!(
            (0.7..=1.15).contains(&x.z),
            "marker depth {} outside 0.7..1.15 m",
            x.z
        );
        let pl = left.lens.project(&x).unwrap();
        let rect = left.rectification * x.coords - Vector3::new(baseline_m, 0.0, 0.0);
        let pr = right
            .lens
            .project(&Point3::from(right.rectification.transpose() * rect))
            .unwrap();
        for (pixel, key) in [(pl, "pixel_left"), (pr, "pixel_right")] {
            let truth = m[key].as_array().unwrap();
            assert!(
                (pixel.x - truth[0].as_f64().unwrap()).abs() < PIXEL_TOLERANCE_PX,
                "{key} x"
            );
            assert!(
                (pixel.y - truth[1].as_f64().unwrap()).abs() < PIXEL_TOLERANCE_PX,
                "{key} y"
            );
        }
    }
}

#[test]
fn noise_rate_marker_periods_insect_speeds_and_sources() {
    let mut params = SceneParams::small();
    // Two ON onsets of every marker, WHITE (2·551.5 ms) included, after any onset phase.
    params.calibration_duration_s = 3.5;
    params.measurement_duration_s = 2.0;
    let scene = Scene::build(&params, SEED).unwrap();
    let mut calib = MemorySink::default();
    let stats = render_recording(
        &scene,
        &params,
        Recording::Calibration,
        Camera::Left,
        SEED,
        &mut calib,
    )
    .unwrap();
    let pixels = 1280.0 * 720.0;
    let noise_rate = stats.per_class[SourceClass::Noise as usize] as f64
        / (pixels * params.calibration_duration_s);
    // ±10 %: the bound; the Poisson spread over ~3e5 events is ~0.2 %.
    const NOISE_RATE_TOLERANCE: f64 = 0.10;
    assert!(
        (noise_rate / params.events.noise_hz_per_px - 1.0).abs() < NOISE_RATE_TOLERANCE,
        "noise {noise_rate} Hz/px"
    );
    assert_eq!(
        stats.per_class[SourceClass::Insect as usize],
        0,
        "insects in the calibration"
    );
    assert!(
        stats.per_class[SourceClass::Plant as usize] > 0,
        "no plant events"
    );

    // ON-to-ON period per marker: per pixel, ON bursts start > 100 ms after that pixel's
    // previous ON event; the median of onset differences is the period.
    // 1.5 ms: the 1 ms time step of the small preset plus latency jitter (σ 30 µs) and
    // the refractory delay (100 µs) of the first event of a burst.
    const PERIOD_TOLERANCE_MS: f64 = 1.5;
    for (m, timing) in scene.marker_timing.iter().enumerate() {
        let mut last_on: std::collections::BTreeMap<(u16, u16), (i64, i64)> = Default::default();
        let mut diffs = Vec::new();
        let mut count = 0u64;
        for (i, label) in calib.labels.iter().enumerate() {
            if label.class != SourceClass::Marker || label.source_id != m as u32 {
                continue;
            }
            count += 1;
            if calib.events.p[i] != 1 {
                continue;
            }
            let t = calib.events.t_us[i];
            // LEDs already ON when the recording starts fire at t ≈ 0: not an onset.
            if t < 5_000 {
                continue;
            }
            let key = (calib.events.x[i], calib.events.y[i]);
            match last_on.get_mut(&key) {
                Some((onset, last)) => {
                    if t - *last > 100_000 {
                        diffs.push((t - *onset) as f64 * 1e-3);
                        *onset = t;
                    }
                    *last = t;
                }
                None => {
                    last_on.insert(key, (t, t));
                }
            }
        }
        // Every LED pixel fires: ≥ 59 LEDs × a few pixels × several events per toggle.
        assert!(count > 2_000, "marker {m}: only {count} events");
        diffs.sort_by(f64::total_cmp);
        assert!(!diffs.is_empty(), "marker {m}: no repeated ON bursts");
        let median = diffs[diffs.len() / 2];
        let period = 2.0 * timing.half_period_ms;
        assert!(
            (median - period).abs() < PERIOD_TOLERANCE_MS,
            "marker {m}: period {median} ms, expected {period}"
        );
    }

    let mut meas = MemorySink::default();
    let stats = render_recording(
        &scene,
        &params,
        Recording::Measurement,
        Camera::Right,
        SEED,
        &mut meas,
    )
    .unwrap();
    assert_eq!(
        stats.per_class[SourceClass::Marker as usize],
        0,
        "markers blink in the measurement"
    );
    for insect in &scene.insects {
        let n = meas
            .labels
            .iter()
            .filter(|l| l.class == SourceClass::Insect && l.source_id == insect.id)
            .count();
        assert!(n > 100, "insect {} produced only {n} events", insect.id);
        // Speeds between consecutive flight samples.
        // 2 %: the arc-length table (400 points per flight) makes steps slightly uneven.
        const SPEED_TOLERANCE: f64 = 0.02;
        for w in 0..insect.positions_m.len().saturating_sub(2) {
            if insect.phases[w] != Phase::Flight
                || insect.phases[w + 1] != Phase::Flight
                || insect.phases[w + 2] != Phase::Flight
            {
                continue;
            }
            let v = (insect.positions_m[w + 2] - insect.positions_m[w + 1]).norm() / insect.dt_s;
            assert!(
                (0.5 * (1.0 - SPEED_TOLERANCE)..=3.0 * (1.0 + SPEED_TOLERANCE)).contains(&v),
                "insect {} speed {v} m/s",
                insect.id
            );
        }
        assert!(insect
            .cruise_speeds_mps
            .iter()
            .all(|v| (0.5..=3.0).contains(v)));
    }
}
