//! Events per second of the learned backend (the shipped U-Net, tract-onnx, one thread)
//! beside the classical classifier on the same decoded events, same run. The input is a
//! recording given on the command line (e.g. a `beeline sim` measurement):
//!   cargo bench -p segmentation --bench learned_throughput -- S/meas/left.raw
//! Prints a Markdown table (wall time; classes per backend).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a bench binary, like a test, may unwrap

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamSet;
use event_codec::{EventColumns, Evt3Decoder, RawHeader, TriggerColumns};
use segmentation::core::Classifier;
use segmentation::learned::{LearnedSegmenter, UnetModel};
use std::path::Path;
use std::time::Instant;

fn main() {
    let raw = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .expect("usage: learned_throughput RECORDING.raw");
    let bytes = std::fs::read(&raw).unwrap();
    let (header, body) = RawHeader::parse(&bytes).unwrap();
    let geometry = header.geometry.unwrap();
    let mut events = EventColumns::default();
    Evt3Decoder::new(Some(geometry)).decode(
        &bytes[body..],
        &mut events,
        &mut TriggerColumns::default(),
    );
    let n = events.len();
    let config = NodeConfig {
        name: "segmentation".into(),
        namespace: "/".into(),
        params: ParamSet::new(),
    };
    let (classical, _) = segmentation::config::from_node_config(&config).unwrap();
    let (learned, _) = segmentation::learned::from_node_config(&config).unwrap();
    let model_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/unet_v1.onnx");

    let start = Instant::now();
    let mut classifier = Classifier::new(classical, geometry.width, geometry.height);
    let mut classical_counts = [0usize; 3];
    for i in 0..n {
        let c = classifier.classify(events.t_us[i], events.x[i], events.y[i]);
        classical_counts[c as usize] += 1;
    }
    let classical_s = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let model = UnetModel::load(&model_path, learned.tile_px).unwrap();
    let mut seg = LearnedSegmenter::new(model, &learned, geometry.width, geometry.height);
    let mut out = Vec::new();
    let mut learned_counts = [0usize; 3];
    for i in 0..n {
        seg.push(
            events.t_us[i],
            events.x[i],
            events.y[i],
            events.p[i],
            &mut out,
        )
        .unwrap();
        for e in out.drain(..) {
            learned_counts[e.class as usize] += 1;
        }
    }
    seg.flush(&mut out).unwrap();
    for e in out.drain(..) {
        learned_counts[e.class as usize] += 1;
    }
    let learned_s = start.elapsed().as_secs_f64();

    println!("{raw}: {n} events, {}x{}", geometry.width, geometry.height);
    println!("| backend | wall s | Mev/s | noise / plant / insect |");
    println!("|---|---|---|---|");
    for (name, s, c) in [
        ("classical", classical_s, classical_counts),
        ("unet (model load included)", learned_s, learned_counts),
    ] {
        println!(
            "| {name} | {s:.2} | {:.3} | {} / {} / {} |",
            n as f64 / s / 1e6,
            c[0],
            c[1],
            c[2]
        );
    }
}
