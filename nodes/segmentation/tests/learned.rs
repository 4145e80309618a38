//! The learned backend: the shipped model loads and gives the outputs PyTorch gave at
//! export time (tools/unet/fixture.py), the Rust encoder is the Python one, bad model
//! files are start-up errors naming the file and the expected shape, runs repeat.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamValue};
use segmentation::core::EventClass;
use segmentation::learned::{
    ClassifiedEvent, LearnedSegmenter, LearnedSettings, UnetModel, WindowEncoder, CHANNELS, CLASSES,
};
use std::path::{Path, PathBuf};

const TILE: usize = 64;
const WINDOW_US: i64 = 20_000;
/// The fixture's sensor (tools/unet/fixture.py): 2 x 2 tiles, the lower row half outside.
const WIDTH: u16 = 128;
const HEIGHT: u16 = 96;
/// The encoder's channels are the same f32 operations in Rust and NumPy except `exp`
/// (f64, then rounded to f32) and `powf` (f32), which may differ by one ulp: values are
/// in [0, 1], so one ulp is below 1.2e-7; 1e-6 leaves room for a leaky count carried
/// over a few windows.
const ENCODING_TOLERANCE: f32 = 1e-6;
/// PyTorch and tract sum the convolutions in different orders (f32, ~7.5 M
/// multiply-adds per tile); the logits are of order 1-10, and such reorderings move
/// them by ~1e-5 in our runs, so 1e-3 is far above that and far below the gaps
/// between classes that matter (fixture.py marks events whose two best logits are
/// closer than 1e-3 as ambiguous).
const LOGIT_TOLERANCE: f32 = 1e-3;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn shipped_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/unet_v1.onnx")
}

fn read_f32(name: &str) -> Vec<f32> {
    std::fs::read(data(name))
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// (t_us, x, y, p, class as PyTorch gave it, -1 ambiguous)
fn fixture_events() -> Vec<(i64, u16, u16, u8, i64)> {
    std::fs::read_to_string(data("unet_v1_events.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| {
            let v: Vec<i64> = line.split(',').map(|f| f.parse().unwrap()).collect();
            (v[0], v[1] as u16, v[2] as u16, v[3] as u8, v[4])
        })
        .collect()
}

fn settings(min_tile_events: u32) -> LearnedSettings {
    LearnedSettings {
        backend: segmentation::learned::Backend::Unet,
        model_path: shipped_model(),
        window_us: WINDOW_US,
        tile_px: TILE,
        min_tile_events,
        max_window_events: 1_000_000,
    }
}

fn classify_fixture() -> Vec<ClassifiedEvent> {
    let model = UnetModel::load(&shipped_model(), TILE).unwrap();
    let mut seg = LearnedSegmenter::new(model, &settings(8), WIDTH, HEIGHT);
    let mut out = Vec::new();
    for (t, x, y, p, _) in fixture_events() {
        seg.push(t, x, y, p, &mut out).unwrap();
    }
    seg.flush(&mut out).unwrap();
    out
}

#[test]
fn encoder_matches_the_python_encoding() {
    let mut enc = WindowEncoder::new(WIDTH.into(), HEIGHT.into(), WINDOW_US);
    let events = fixture_events();
    for k in 0..2 {
        for &(t, x, y, p, _) in events.iter().filter(|e| e.0 / WINDOW_US == k) {
            enc.add(k, t, x, y, p);
        }
        enc.close(k);
    }
    for &(t, x, y, p, _) in events.iter().filter(|e| e.0 / WINDOW_US == 2) {
        enc.add(2, t, x, y, p);
    }
    let mut input = vec![0.0; CHANNELS * TILE * TILE];
    enc.encode_tile(2, 0, 0, TILE, &mut input);
    let expected = read_f32("unet_v1_tile_input.f32");
    assert_eq!(input.len(), expected.len());
    let worst = input
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst <= ENCODING_TOLERANCE, "largest difference {worst}");
    // the fixture exercises every channel
    for c in 0..CHANNELS {
        let plane = &expected[c * TILE * TILE..(c + 1) * TILE * TILE];
        assert!(plane.iter().any(|&v| v > 0.0), "channel {c} is empty");
    }
}

#[test]
fn shipped_model_gives_the_exported_logits() {
    let model = UnetModel::load(&shipped_model(), TILE).unwrap();
    let logits = model.logits(&read_f32("unet_v1_tile_input.f32")).unwrap();
    let expected = read_f32("unet_v1_tile_logits.f32");
    assert_eq!(logits.len(), CLASSES * TILE * TILE);
    let worst = logits
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst <= LOGIT_TOLERANCE, "largest difference {worst}");
}

#[test]
fn shipped_model_classifies_the_fixture_events_as_pytorch_did() {
    let out = classify_fixture();
    let events = fixture_events();
    assert_eq!(out.len(), events.len());
    let mut compared = 0;
    let mut per_class = [0usize; 3];
    for (got, &(t, x, y, p, class)) in out.iter().zip(&events) {
        assert_eq!((got.t_us, got.x, got.y, got.p), (t, x, y, p));
        if class < 0 {
            continue;
        }
        assert_eq!(got.class as i64, class, "event at {t} us ({x}, {y})");
        compared += 1;
        per_class[got.class as usize] += 1;
    }
    // almost every event is unambiguous, and the scene shows more than one class
    assert!(compared * 100 >= events.len() * 99, "{compared}");
    assert!(
        per_class.iter().filter(|&&n| n > 0).count() >= 2,
        "{per_class:?}"
    );
}

#[test]
fn runs_repeat_exactly() {
    assert_eq!(classify_fixture(), classify_fixture());
}

#[test]
fn sparse_tiles_are_noise_without_inference() {
    let model = UnetModel::load(&shipped_model(), TILE).unwrap();
    let mut seg = LearnedSegmenter::new(model, &settings(1_000_000), WIDTH, HEIGHT);
    let mut out = Vec::new();
    for (t, x, y, p, _) in fixture_events() {
        seg.push(t, x, y, p, &mut out).unwrap();
    }
    seg.flush(&mut out).unwrap();
    assert!(out.iter().all(|e| e.class == EventClass::Noise));
}

#[test]
fn a_window_beyond_its_capacity_drops_and_counts() {
    let model = UnetModel::load(&shipped_model(), TILE).unwrap();
    let capped = LearnedSettings {
        max_window_events: 100,
        ..settings(8)
    };
    let mut seg = LearnedSegmenter::new(model, &capped, WIDTH, HEIGHT);
    let mut out = Vec::new();
    let events = fixture_events();
    let first_window = events.iter().filter(|e| e.0 < WINDOW_US).count();
    for &(t, x, y, p, _) in events.iter().filter(|e| e.0 < WINDOW_US) {
        seg.push(t, x, y, p, &mut out).unwrap();
    }
    seg.flush(&mut out).unwrap();
    assert_eq!(out.len(), 100);
    assert_eq!(seg.dropped() as usize, first_window - 100);
}

fn node_config(params: &[(&str, &str)]) -> NodeConfig {
    let mut set = ParamSet::new();
    for (name, value) in params {
        set.insert(*name, ParamValue::parse(name, value).unwrap());
    }
    NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params: set,
    }
}

fn start_error(params: &[(&str, &str)]) -> String {
    match segmentation::Segmentation::from_node_config(&node_config(params)) {
        Ok(_) => panic!("the node started with {params:?}"),
        Err(e) => {
            let mut message = e.to_string();
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                message += &format!(": {s}");
                source = s.source();
            }
            message
        }
    }
}

#[test]
fn a_missing_model_is_a_start_up_error_naming_the_file() {
    let message = start_error(&[
        ("backend", "unet"),
        ("unet_model_path", "/nonexistent/unet.onnx"),
    ]);
    assert!(message.contains("/nonexistent/unet.onnx"), "{message}");
    assert!(message.contains("cannot read"), "{message}");
    assert!(message.contains("/left/segmentation"), "{message}");
}

#[test]
fn a_corrupt_model_is_an_error_naming_the_file() {
    let bytes = std::fs::read(shipped_model()).unwrap();
    let path = Path::new("cut.onnx");
    for garbage in [
        &bytes[..bytes.len() / 2],
        b"not an onnx model at all".as_slice(),
    ] {
        let message = UnetModel::from_bytes(garbage, path, TILE)
            .unwrap_err()
            .to_string();
        assert!(message.contains("cut.onnx"), "{message}");
        assert!(message.contains("not a valid ONNX model"), "{message}");
    }
}

#[test]
fn a_model_of_another_input_shape_is_an_error_naming_the_expected_shape() {
    let model = shipped_model();
    let message = start_error(&[
        ("backend", "unet"),
        ("unet_model_path", model.to_str().unwrap()),
        ("unet_tile_px", "32"),
    ]);
    assert!(message.contains("unet_v1.onnx"), "{message}");
    assert!(message.contains("expected [1, 5, 32, 32] f32"), "{message}");
    assert!(message.contains("64"), "{message}");
}

#[test]
fn the_shipped_model_starts_the_node_and_classical_needs_no_model() {
    let model = shipped_model();
    segmentation::Segmentation::from_node_config(&node_config(&[
        ("backend", "unet"),
        ("unet_model_path", model.to_str().unwrap()),
    ]))
    .unwrap();
    segmentation::Segmentation::from_node_config(&node_config(&[(
        "unet_model_path",
        "/nonexistent/unet.onnx",
    )]))
    .unwrap();
    let message = start_error(&[("backend", "cnn")]);
    assert!(message.contains("backend"), "{message}");
}

#[test]
fn readme_learned_parameter_table_is_the_declared_one() {
    let (_, table) = segmentation::learned::from_node_config(&node_config(&[])).unwrap();
    let generated = table.to_markdown();
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    assert!(
        readme.contains(&generated),
        "README.md's learned-backend table differs from the declarations; it should read:\n{generated}"
    );
}
