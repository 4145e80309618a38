//! `beeline score` against result directories built from the truth itself: perfect →
//! perfect scores; known perturbations → the expected figures.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

#[path = "../nodes/beeline/src/cmd_score.rs"]
#[allow(dead_code)]
mod cmd_score;

use beeline_sim::score::{
    count_segmentation, flight_bins, parse_stays, score_depth, segmentation_score, DepthSample,
    Part, Track, Tracks,
};
use beeline_sim::{write_session, Label, SceneParams, SourceClass};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// Values are copied through JSON/CSV with 6 decimals (truth files) and compared after
/// at most a few arithmetic operations: 1e-5 covers the printed rounding.
const PRINT_TOLERANCE: f64 = 1e-5;
/// Ratios of small integers and a few f64 operations on exact inputs: only rounding.
const EXACT_TOLERANCE: f64 = 1e-12;
/// Depth errors from f64 inputs through a division or two: rounding well under 1e-6.
const DEPTH_TOLERANCE: f64 = 1e-6;
/// trajectories.csv (6 decimals) mapped back through registration.json (rotation and
/// translation with 6 decimals): ~1e-6 per coordinate, a few µm at 1-2 m from the origin.
const ROUND_TRIP_TOLERANCE_M: f64 = 2e-5;
/// acos near 1 turns the 6-decimal rounding of the truth rotation (~1e-7 per entry)
/// into ~0.003°; 0.01° still catches any real rotation error.
const ROTATION_TOLERANCE_DEG: f64 = 0.01;

fn truth_session() -> tempfile::TempDir {
    let mut p = SceneParams::small();
    p.calibration_duration_s = 0.5;
    p.measurement_duration_s = 1.5;
    let dir = tempfile::tempdir().unwrap();
    write_session(&p, &beeline_sim::sfm::SfmParams::small(), 11, dir.path()).unwrap();
    dir
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A result directory that reports the truth, with `edit` applied to its JSON/CSV texts.
fn result_from_truth(truth: &Path, out: &Path, pixel_shift_px: f64, traj_shift_m: f64) {
    let markers = read_json(&truth.join("markers.json"));
    let entries: Vec<Value> = markers
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let l = m["pixel_left"].as_array().unwrap();
            let e = m["centre_event_m"].as_array().unwrap();
            json!({
                "colour": m["colour"], "status": "found",
                "left_px": [l[0].as_f64().unwrap() + pixel_shift_px, l[1]],
                "right_px": m["pixel_right"],
                "event_m": [e[0], e[1], e[2].as_f64().unwrap() + 0.01],
                "sfm": m["centre_sfm"], "world_m": m["centre_world_m"], "residual_m": 0.0,
            })
        })
        .collect();
    std::fs::write(
        out.join("markers.json"),
        json!({ "markers": entries }).to_string(),
    )
    .unwrap();
    let sim = read_json(&truth.join("similarity.json"));
    std::fs::write(
        out.join("registration.json"),
        json!({
            "scale": sim["scale"], "rotation": sim["rotation"],
            "translation": sim["translation_sfm"], "world_scale": 1.0,
            "residuals_m": {"RED": 0.0}, "rms_residual_m": 0.0, "markers_used": 4,
        })
        .to_string(),
    )
    .unwrap();
    let csv = std::fs::read_to_string(truth.join("trajectories_world.csv")).unwrap();
    let mut shifted = String::from("# resampled\ntrajectory_id,t_s,x_m,y_m,z_m\n");
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let x: f64 = f[2].parse().unwrap();
        shifted += &format!("{},{},{},{},{}\n", f[0], f[1], x + traj_shift_m, f[3], f[4]);
    }
    std::fs::write(out.join("trajectories.csv"), shifted).unwrap();
    std::fs::copy(truth.join("visits.csv"), out.join("visits.csv")).unwrap();
}

#[test]
fn score_of_the_truth_is_perfect_and_perturbations_show_up() {
    let session = truth_session();
    let truth = session.path().join("truth");

    // Nothing produced: every part says so.
    let empty = tempfile::tempdir().unwrap();
    let report = cmd_score::score(empty.path(), &truth).unwrap();
    assert!(matches!(report.markers, Part::NotProduced { .. }));
    assert!(matches!(report.trajectories, Part::NotProduced { .. }));
    assert!(report.table().contains("not produced"));

    // The truth itself.
    let perfect = tempfile::tempdir().unwrap();
    result_from_truth(&truth, perfect.path(), 0.0, 0.0);
    let report = cmd_score::score(perfect.path(), &truth).unwrap();
    let Part::Scored(m) = &report.markers else {
        panic!("markers not scored")
    };
    assert!(m.all_found);
    assert!(m.pixel_error.unwrap().max < PRINT_TOLERANCE);
    // The result's event_m is 1 cm off in z on purpose.
    assert!((m.event_error_m.unwrap().median - 0.01).abs() < PRINT_TOLERANCE);
    let Part::Scored(r) = &report.registration else {
        panic!("registration not scored")
    };
    assert!(
        r.rotation_error_deg < ROTATION_TOLERANCE_DEG,
        "{}",
        r.rotation_error_deg
    );
    assert!(r.translation_error_m < PRINT_TOLERANCE);
    assert!(r.scale_error_rel.abs() < PRINT_TOLERANCE);
    let Part::Scored(t) = &report.trajectories else {
        panic!("trajectories not scored")
    };
    assert!(t.true_count >= 1);
    assert_eq!(t.matched, t.true_count);
    assert_eq!((t.identity_switches, t.merges, t.spurious), (0, 0, 0));
    assert!(t.error_m.unwrap().max < PRINT_TOLERANCE);
    // The same trajectories mapped back through registration.json into the event frame
    // are the event-frame truth where both cameras see the insect.
    let Part::Scored(e) = &report.trajectories_event else {
        panic!("event-frame trajectories not scored")
    };
    assert!(e.true_count >= 1, "{e:?}");
    assert_eq!(e.true_count + e.unobservable, t.true_count);
    assert_eq!(e.matched, e.true_count);
    assert_eq!(
        (e.identity_switches, e.merges, e.spurious, e.fragments),
        (0, 0, 0, 0)
    );
    assert!(e.error_m.unwrap().max < ROUND_TRIP_TOLERANCE_M, "{e:?}");
    let Part::Scored(v) = &report.visits else {
        panic!("visits not scored")
    };
    assert_eq!((v.precision, v.recall), (1.0, 1.0));
    assert!(report.table().contains("markers: all found"));

    // 0.3 px off in the left camera; trajectories 1 cm off (still matched, 1 cm error).
    let off = tempfile::tempdir().unwrap();
    result_from_truth(&truth, off.path(), 0.3, 0.01);
    let report = cmd_score::score(off.path(), &truth).unwrap();
    let Part::Scored(m) = &report.markers else {
        panic!()
    };
    let left: Vec<f64> = m.markers.iter().filter_map(|k| k.left_px_error).collect();
    assert!(
        left.iter().all(|e| (e - 0.3).abs() < PRINT_TOLERANCE),
        "{left:?}"
    );
    let Part::Scored(t) = &report.trajectories else {
        panic!()
    };
    assert_eq!(t.matched, t.true_count);
    assert!((t.error_m.unwrap().median - 0.01).abs() < PRINT_TOLERANCE);
    // A rotation keeps lengths: 1 cm in the world is 1 cm in the event frame.
    let Part::Scored(e) = &report.trajectories_event else {
        panic!()
    };
    assert_eq!(e.matched, e.true_count);
    assert!((e.error_m.unwrap().median - 0.01).abs() < ROUND_TRIP_TOLERANCE_M);

    // 5 cm off: nothing matches, everything is spurious.
    let far = tempfile::tempdir().unwrap();
    result_from_truth(&truth, far.path(), 0.0, 0.05);
    let json_path = far.path().join("score.json");
    cmd_score::run_score(&cmd_score::ScoreArgs {
        result_dir: far.path().to_path_buf(),
        truth: truth.clone(),
        json: Some(json_path.clone()),
    })
    .unwrap();
    let written = read_json(&json_path);
    assert_eq!(written["trajectories"]["status"], "scored");
    assert_eq!(written["trajectories"]["matched"], 0);
    assert_eq!(
        written["trajectories"]["spurious"],
        written["trajectories"]["output_count"]
    );
    assert_eq!(written["segmentation"]["status"], "not_produced");
    assert_eq!(written["trajectories_event"]["matched"], 0);

    // No registration: trajectories.csv in the event frame (its header says so) is
    // scored as it is; without that header it cannot be put in the event frame.
    let event = tempfile::tempdir().unwrap();
    let csv = std::fs::read_to_string(truth.join("trajectories_event.csv")).unwrap();
    let body = csv.lines().skip(1).collect::<Vec<_>>().join("\n");
    std::fs::write(
        event.path().join("trajectories.csv"),
        format!("# beeline trajectories: EVENT FRAME (left camera)\ntrajectory_id,t_s,x_m,y_m,z_m\n{body}\n"),
    )
    .unwrap();
    let report = cmd_score::score(event.path(), &truth).unwrap();
    let Part::Scored(e) = &report.trajectories_event else {
        panic!("event-frame csv not scored")
    };
    assert_eq!(e.matched, e.true_count);
    assert!(e.error_m.unwrap().max < PRINT_TOLERANCE);
    std::fs::write(
        event.path().join("trajectories.csv"),
        format!("trajectory_id,t_s,x_m,y_m,z_m\n{body}\n"),
    )
    .unwrap();
    let report = cmd_score::score(event.path(), &truth).unwrap();
    assert!(matches!(
        report.trajectories_event,
        Part::NotProduced { .. }
    ));
}

#[test]
fn event_frame_counts_only_what_both_cameras_see() {
    use beeline_sim::score::{score_trajectories_observed, TRAJECTORY_MIN_OBSERVABLE_S};
    let line = |t0: f64, t1: f64| {
        let n = ((t1 - t0) * 1000.0).round() as usize;
        let t_s: Vec<f64> = (0..=n).map(|i| t0 + i as f64 * 1e-3).collect();
        Track {
            xyz_m: t_s.iter().map(|&t| [t, 0.0, 1.0]).collect(),
            t_s,
        }
    };
    // Truth 0 flies for 1 s, seen only in its second half; truth 1 is seen for 0.1 s.
    let truth: Tracks = BTreeMap::from([(0, line(0.0, 1.0)), (1, line(5.0, 6.0))]);
    let observable = BTreeMap::from([
        (0, (0..=1000).map(|i| i >= 500).collect::<Vec<bool>>()),
        (1, (0..=1000).map(|i| i < 100).collect::<Vec<bool>>()),
    ]);
    let all = BTreeMap::from([(0, vec![true; 1001]), (1, vec![true; 1001])]);
    // The output follows the seen half of truth 0, plus a second piece of it (a fragment).
    let output: Tracks = BTreeMap::from([(2, line(0.5, 1.0)), (3, line(0.2, 0.3))]);
    let seen =
        score_trajectories_observed(&truth, &observable, TRAJECTORY_MIN_OBSERVABLE_S, &output);
    assert_eq!((seen.true_count, seen.unobservable), (1, 1));
    assert_eq!(
        (seen.matched, seen.identity_switches, seen.merges),
        (1, 0, 0)
    );
    assert_eq!((seen.spurious, seen.fragments), (0, 1));
    // Every sample counted: half of truth 0 is not covered and truth 1 not at all.
    let every = score_trajectories_observed(&truth, &all, TRAJECTORY_MIN_OBSERVABLE_S, &output);
    assert_eq!((every.true_count, every.matched), (2, 0));
    // Between the piece at 0.2-0.3 s and the one from 0.5 s the cover changes id.
    assert_eq!(every.identity_switches, 1);
}

#[test]
fn a_match_is_one_output_within_3_cm_not_the_nearest_one() {
    use beeline_sim::score::score_trajectories;
    // Two insects 1 cm apart for 1 s; two outputs between them that trade places halfway
    // (2 mm from one insect and 8 mm from the other, then the other way round).
    let track = |y: &dyn Fn(f64) -> f64| {
        let t_s: Vec<f64> = (0..=1000).map(|i| i as f64 * 1e-3).collect();
        Track {
            xyz_m: t_s.iter().map(|&t| [t, y(t), 1.0]).collect(),
            t_s,
        }
    };
    let truth: Tracks = BTreeMap::from([(0, track(&|_| 0.0)), (1, track(&|_| 0.01))]);
    let output: Tracks = BTreeMap::from([
        (5, track(&|t| if t < 0.5 { 0.002 } else { 0.008 })),
        (6, track(&|t| if t < 0.5 { 0.008 } else { 0.002 })),
    ]);
    let s = score_trajectories(&truth, &output);
    // Each output stays within 3 cm of both insects all the time: both are matched (the
    // issue's definition); the nearest output changes halfway for each: a switch each, and
    // neither has one nearest output over 80 % of its time.
    assert_eq!((s.matched, s.matched_nearest), (2, 0));
    assert_eq!(s.identity_switches, 2);
}

#[test]
fn visits_split_trajectories_and_missing_markers() {
    use beeline_sim::score::{
        parse_visits, score_markers, score_trajectories, score_visits, ResultMarkers, TruthMarker,
    };
    let truth_visits = parse_visits(
        "flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s\n1,0,1.0,2.0,1.0\n2,0,3.0,4.0,1.0\n",
        "t",
    )
    .unwrap();
    let out_visits = parse_visits(
        "flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s\n1,7,1.05,2.0,0.95\n5,7,3.0,4.0,1.0\n",
        "o",
    )
    .unwrap();
    let v = score_visits(&truth_visits, &out_visits);
    assert_eq!((v.matched, v.precision, v.recall), (1, 0.5, 0.5));
    assert!((v.entry_error_s.unwrap().median - 0.05).abs() < PRINT_TOLERANCE);

    // A straight 1 m/s flight over 1 s, reported as two halves with different ids.
    let line = |t0: f64, t1: f64| {
        let n = ((t1 - t0) * 1000.0).round() as usize;
        let t_s: Vec<f64> = (0..=n).map(|i| t0 + i as f64 * 1e-3).collect();
        Track {
            xyz_m: t_s.iter().map(|&t| [t, 0.0, 1.0]).collect(),
            t_s,
        }
    };
    let truth: Tracks = BTreeMap::from([(0, line(0.0, 1.0))]);
    let split: Tracks = BTreeMap::from([(3, line(0.0, 0.5)), (4, line(0.5005, 1.0))]);
    let s = score_trajectories(&truth, &split);
    assert_eq!((s.matched, s.identity_switches, s.spurious), (0, 1, 0));
    // One half is the best cover; the other is a fragment, not spurious.
    assert_eq!(s.fragments, 1);

    let truth_markers: Vec<TruthMarker> = serde_json::from_value(json!([
        {"colour": "RED", "centre_event_m": [0.0, 0.0, 1.0], "centre_sfm": [0.0, 0.0, 0.0],
         "pixel_left": [10.0, 10.0], "pixel_right": [5.0, 10.0]},
        {"colour": "BLUE", "centre_event_m": [0.1, 0.0, 1.0], "centre_sfm": [0.0, 0.0, 0.0],
         "pixel_left": [20.0, 10.0], "pixel_right": [15.0, 10.0]}
    ]))
    .unwrap();
    let result: ResultMarkers = serde_json::from_value(json!({"markers": [
        {"colour": "RED", "status": "found", "left_px": [10.0, 10.4], "right_px": [5.0, 10.0],
         "event_m": [0.0, 0.0, 1.0], "sfm": null, "world_m": null, "residual_m": null},
        {"colour": "BLUE", "status": "missing", "reason": "no period", "left_px": null,
         "right_px": null, "event_m": null, "sfm": null, "world_m": null, "residual_m": null}
    ]}))
    .unwrap();
    let m = score_markers(&truth_markers, &result);
    assert!(!m.all_found);
    assert!((m.markers[0].left_px_error.unwrap() - 0.4).abs() < PRINT_TOLERANCE);
    assert!(!m.markers[1].found);
}

#[test]
fn segmentation_and_depth_metrics() {
    let insect = Label {
        class: SourceClass::Insect,
        source_id: 0,
    };
    let noise = Label {
        class: SourceClass::Noise,
        source_id: 0,
    };
    // 4 insect events, 2 noise events; kept: 3 insect + 1 noise + 1 unknown.
    let truth = vec![
        ((10, 1, 1), insect),
        ((10, 2, 1), insect),
        ((11, 1, 1), insect),
        ((12, 5, 5), insect),
        ((12, 9, 9), noise),
        ((13, 9, 9), noise),
    ];
    let kept = vec![(10, 1, 1), (10, 2, 1), (11, 1, 1), (12, 9, 9), (99, 0, 0)];
    let (tp, fp, fn_) = count_segmentation(&truth, &kept);
    assert_eq!((tp, fp, fn_), (3, 2, 1));
    let s = segmentation_score(tp, fp, fn_);
    assert!(
        (s.precision - 0.6).abs() < EXACT_TOLERANCE && (s.recall - 0.75).abs() < EXACT_TOLERANCE
    );

    // An insect at z = 1 m; points 5 mm too far in the first half second only.
    let t_s: Vec<f64> = (0..=1000).map(|i| i as f64 * 1e-3).collect();
    let track = Track {
        xyz_m: t_s.iter().map(|_| [0.0, 0.0, 1.0]).collect(),
        t_s,
    };
    let tracks: Tracks = BTreeMap::from([(0, track)]);
    let points: Vec<DepthSample> = (0..500)
        .map(|i| DepthSample {
            t_s: i as f64 * 1e-3,
            xyz_m: [0.0, 0.0, 1.005],
        })
        .collect();
    let visible = BTreeMap::from([(0u32, (0..100).collect::<Vec<i64>>())]);
    let d = score_depth(&points, &tracks, &visible, 1000.0, 0.125);
    // f·b/z: 125 px at 1 m, 124.378 px at 1.005 m.
    let expected_steps = 125.0 - 125.0 / 1.005;
    assert!((d.depth_error_m.unwrap().median - 0.005).abs() < DEPTH_TOLERANCE);
    assert!((d.disparity_error_steps.unwrap().median - expected_steps).abs() < DEPTH_TOLERANCE);
    // Points in bins 0..49 of the 100 visible bins.
    assert!((d.flight_time_covered - 0.5).abs() < EXACT_TOLERANCE);

    // Landed for 0.7-0.899 s (bins 70-89, whose middles lie inside), hovering 0.2-0.4 s,
    // and another insect landed at 0.1-0.3 s: only insect 0's landing leaves the flight
    // time, which is then bins 0-69 and 90-99, half of them (0-49) covered.
    let stays = parse_stays(
        "trajectory_id,flower_id,kind,t_start_s,t_end_s\n\
         0,3,hover,0.200000,0.400000\n\
         0,4,landed,0.700000,0.899000\n\
         1,4,landed,0.100000,0.300000\n",
        "truth/stays.csv",
    )
    .unwrap();
    let (flight, left_out) = flight_bins(&visible, &stays);
    assert_eq!(left_out, 20);
    let expected: Vec<i64> = (0..70).chain(90..100).collect();
    assert_eq!(flight[&0], expected);
    let d = score_depth(&points, &tracks, &flight, 1000.0, 0.125);
    assert!((d.flight_time_covered - 50.0 / 80.0).abs() < EXACT_TOLERANCE);
    // A kind that is neither is an error naming the file, the line and the value.
    let err = parse_stays(
        "trajectory_id,flower_id,kind,t_start_s,t_end_s\n0,3,perched,0.1,0.2\n",
        "truth/stays.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("truth/stays.csv") && err.contains('2') && err.contains("perched"),
        "{err}"
    );
}
