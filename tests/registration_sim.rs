//! The registration against the simulator's truth: a small session written once
//! (beeline_sim::write_session, small preset, short measurement — the SfM photos and
//! model are what the registration reads), the registration node built from the
//! shipped parameter file, fed the truth event-frame marker centres; the similarity it
//! finds must match truth/similarity.json. The same photos reconstructed by pycolmap (an
//! arbitrary frame and scale) must give the same metric geometry.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use beeline_msgs::markers::{Marker3D, Marker3DArray};
use beeline_msgs::ros::Point;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamValue, ParamsFile};
use beeline_sim::{write_session, SceneParams};
use nalgebra::{Matrix3, Rotation3, Vector3};
use registration::{Registration, RegistrationConfig};

/// Seed 1 of the small preset: four marker boxes and two marker-hued distractors.
const SEED: u64 = 1;
/// Rotation error (rad): marker centres ~0.3 m apart, each triangulated to 1-2 mm (the
/// ring fit; README, Figures), tilt the fit by 0.0014 rad (0.08°) on this seed; 0.006 rad
/// (0.34°) is four times that, and far below the 0.0156 rad of the mean-LED-pixel centres
/// this replaced.
const ROTATION_TOLERANCE_RAD: f64 = 0.006;
/// Relative scale error: 1-2 mm over the ~0.3 m marker spread is ~0.5 %: 0.5 % allowed
/// (measured 0.12 %).
const SCALE_TOLERANCE: f64 = 0.005;
/// Translation error (SfM units, ≈ m in this model): the mm centre errors, levered by
/// the rotation error over the ~1 m from the event origin to the markers (1.3 mm here):
/// 5 mm.
const TRANSLATION_TOLERANCE: f64 = 0.005;
/// The acceptance target of the registration residual (issue 9): mean ≤ 1 cm.
const RMS_RESIDUAL_LIMIT_M: f64 = 0.01;
/// The acceptance target of the SfM marker centres (issue 9): ≤ 5 mm (measured ≤ 1.6 mm).
const SFM_CENTRE_LIMIT: f64 = 0.005;

fn vec3(v: &serde_json::Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The session, written once for both tests.
fn session() -> &'static Path {
    static SESSION: OnceLock<tempfile::TempDir> = OnceLock::new();
    SESSION
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let mut scene = SceneParams::small();
            scene.measurement_duration_s = 0.5;
            write_session(
                &scene,
                &beeline_sim::sfm::SfmParams::small(),
                SEED,
                dir.path(),
            )
            .unwrap();
            dir
        })
        .path()
}

/// The registration of the truth event-frame centres against `model` (the session's
/// photos).
fn register(dir: &Path, model: &Path) -> registration::node::Outcome {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let file = ParamsFile::load(&root.join("launch_yaml/params/registration.yaml")).unwrap();
    let mut params = file.params_for("/registration");
    let path = |p: &Path| ParamValue::String(p.display().to_string());
    params.insert("sfm_model", path(model));
    params.insert("sfm_images", path(&dir.join("sfm/images")));
    let node_config = NodeConfig {
        name: "registration".into(),
        namespace: "/".into(),
        params,
    };
    let (config, _) = RegistrationConfig::from_node_config(&node_config).unwrap();
    let node = Registration::open(config).unwrap();
    let truth = read_json(&dir.join("truth/markers.json"));
    let event = Marker3DArray {
        markers: truth
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                let p = vec3(&m["centre_event_m"]);
                Marker3D {
                    colour: m["colour"].as_str().unwrap().to_string(),
                    found: true,
                    position_m: Point {
                        x: p.x,
                        y: p.y,
                        z: p.z,
                    },
                    ..Default::default()
                }
            })
            .collect(),
        ..Default::default()
    };
    node.register(&event)
}

/// World-frame (metres) marker centres by colour.
fn world_centres(outcome: &registration::node::Outcome) -> Vec<(String, Vector3<f64>)> {
    outcome
        .markers
        .markers
        .iter()
        .filter(|m| m.found)
        .map(|m| {
            let p = &m.position_world_m;
            (m.colour.clone(), Vector3::new(p.x, p.y, p.z))
        })
        .collect()
}

/// Distance between the world centres of two markers in either model (m): the
/// reconstructions differ by a similarity, which the registration's scale turns into a
/// rigid motion, so these must agree. Two triangulations of 1-2 mm error each: 5 mm.
const SAME_GEOMETRY_TOLERANCE_M: f64 = 0.005;

#[test]
fn a_pycolmap_reconstruction_gives_the_same_metric_geometry() {
    let Some(python) = common::python(
        "a_pycolmap_reconstruction_gives_the_same_metric_geometry",
        "pycolmap",
    ) else {
        return;
    };
    let dir = session();
    let work = tempfile::tempdir().unwrap();
    let script: PathBuf = common::repo_root().join("tests/python/pycolmap_reconstruct.py");
    let output = Command::new(python)
        .arg(&script)
        .arg(dir.join("sfm/images"))
        .arg(work.path())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let ours = register(dir, &dir.join("sfm/sparse"));
    let theirs = register(dir, &work.path().join("model"));
    let fit = theirs.fit.as_ref().unwrap();
    assert_eq!(theirs.markers.markers_used, 4, "{:?}", theirs.markers);
    assert!(
        fit.rms_residual_m < RMS_RESIDUAL_LIMIT_M,
        "{}",
        fit.rms_residual_m
    );
    let (a, b) = (world_centres(&ours), world_centres(&theirs));
    assert_eq!(a.len(), 4);
    assert_eq!(b.len(), 4);
    for i in 0..4 {
        for j in i + 1..4 {
            assert_eq!((&a[i].0, &a[j].0), (&b[i].0, &b[j].0));
            let da = (a[i].1 - a[j].1).norm();
            let db = (b[i].1 - b[j].1).norm();
            assert!(
                (da - db).abs() < SAME_GEOMETRY_TOLERANCE_M,
                "{} to {}: {da} m in the simulator's model, {db} m in pycolmap's",
                a[i].0,
                a[j].0
            );
        }
    }
}

#[test]
fn registration_recovers_the_simulated_similarity() {
    let dir = session();
    let outcome = register(dir, &dir.join("sfm/sparse"));
    let fit = outcome.fit.unwrap();
    for m in &outcome.markers.markers {
        eprintln!(
            "{}: found {} used {} views {} residual {:.4} m",
            m.colour, m.found, m.used, m.views, m.residual_m
        );
    }
    assert_eq!(outcome.markers.markers_used, 4, "{:?}", outcome.markers);
    let truth = read_json(&dir.join("truth/markers.json"));
    for m in &outcome.markers.markers {
        let truth_row = truth
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["colour"] == m.colour.as_str())
            .unwrap();
        let true_sfm = vec3(&truth_row["centre_sfm"]);
        let p = &m.position_sfm;
        let error = (Vector3::new(p.x, p.y, p.z) - true_sfm).norm();
        assert!(
            error < SFM_CENTRE_LIMIT,
            "{}: SfM centre {error} off",
            m.colour
        );
    }

    let expected = read_json(&dir.join("truth/similarity.json"));
    let rows = expected["rotation"].as_array().unwrap();
    let true_rotation = Matrix3::from_fn(|i, j| rows[i][j].as_f64().unwrap());
    let true_scale = expected["scale"].as_f64().unwrap();
    let true_translation = vec3(&expected["translation_sfm"]);

    let s = &fit.similarity;
    let rotation_error_rad =
        Rotation3::from_matrix_unchecked(s.rotation.transpose() * true_rotation).angle();
    let scale_error = (s.scale / true_scale - 1.0).abs();
    let translation_error = (s.translation - true_translation).norm();
    eprintln!(
        "rotation error {rotation_error_rad:.5} rad, scale error {scale_error:.5}, translation error {translation_error:.5}, rms residual {:.4} m",
        fit.rms_residual_m
    );
    assert!(
        rotation_error_rad < ROTATION_TOLERANCE_RAD,
        "{rotation_error_rad}"
    );
    assert!(scale_error < SCALE_TOLERANCE, "{} vs {true_scale}", s.scale);
    assert!(
        translation_error < TRANSLATION_TOLERANCE,
        "{translation_error}"
    );
    assert!(
        fit.rms_residual_m < RMS_RESIDUAL_LIMIT_M,
        "{}",
        fit.rms_residual_m
    );
}
