//! Scores parameter sets of the classical classifier (held, as the node runs it) on
//! recorded sessions with per-event truth labels (`beeline sim` writes them under
//! `truth/labels/`): precision, recall and F1 of the insect class per session and camera
//! and pooled, every set on the same decoded events. A development tool for sweeps; the
//! figures in the README come from `beeline run` + `beeline score`.
//!
//!   cargo run --release -p segmentation --example sweep -- SESSION_DIR... \
//!       [--params 'a=1,b=2;a=3']
//!
//! Each set is `name=value` pairs separated by commas; sets are separated by `;` (an
//! empty set is the defaults). Markers count as not insect, like `beeline score`. With
//! `--csv-dir D` the events are read from `D/{session name}_{camera}.csv` (`beeline
//! events dump` output) instead of being decoded, so that a sweep keeps the events of
//! one decoder version while the workspace's changes. `SWEEP_BY_SPEED=1` prints the
//! insect events kept by the insect's true speed, per insect (and nearer than 0.5 m),
//! and the false insects by true class; `SWEEP_TIMELINE=1` each insect's share kept
//! per 250 ms; `SWEEP_DUMP_CLASSES=PREFIX` writes the classes given (one byte per
//! event, 0 noise, 1 plant, 2 insect) to `PREFIX_{camera}_{set}.bin`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a development tool, like a test

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamValue};
use event_codec::{EventColumns, Evt3Decoder, RawHeader, TriggerColumns};
use segmentation::core::{ClassifierSettings, EventClass, HeldClassifier};
use std::path::Path;

/// The label file's magic and palette entry size (the simulator's `BLLABEL2` format:
/// magic, u8 index width, u32 palette length, palette of (u8 class, u32 id), indices).
const LABEL_MAGIC: &[u8; 8] = b"BLLABEL2";
const LABEL_RECORD_BYTES: usize = 5;
/// The simulator's class number of an insect.
const INSECT_CLASS: u8 = 3;

/// Per event: the simulator's (class, id) label (classes 0 noise, 1 marker, 2 plant,
/// 3 insect).
fn labels(path: &Path) -> Vec<(u8, u32)> {
    let bytes = std::fs::read(path).expect("label file");
    assert_eq!(&bytes[..8], LABEL_MAGIC, "{}", path.display());
    let width = usize::from(bytes[8]);
    let count = u32::from_le_bytes([bytes[9], bytes[10], bytes[11], bytes[12]]) as usize;
    let palette: Vec<(u8, u32)> = (0..count)
        .map(|k| {
            let r = &bytes[13 + k * LABEL_RECORD_BYTES..13 + (k + 1) * LABEL_RECORD_BYTES];
            (r[0], u32::from_le_bytes([r[1], r[2], r[3], r[4]]))
        })
        .collect();
    let body = 13 + count * LABEL_RECORD_BYTES;
    bytes[body..]
        .chunks_exact(width)
        .map(|c| {
            let i = if width == 1 {
                usize::from(c[0])
            } else {
                usize::from(u16::from_le_bytes([c[0], c[1]]))
            };
            palette[i]
        })
        .collect()
}

/// Per event: the simulator's class number.
fn classes(path: &Path) -> Vec<u8> {
    labels(path).into_iter().map(|(class, _)| class).collect()
}

/// Per event: the insect's id when it is an insect's.
fn insect_labels(path: &Path) -> Vec<Option<u32>> {
    labels(path)
        .into_iter()
        .map(|(class, id)| (class == INSECT_CLASS).then_some(id))
        .collect()
}

fn settings(text: &str) -> ClassifierSettings {
    let mut params = ParamSet::new();
    for pair in text.split(',').filter(|p| !p.trim().is_empty()) {
        let (name, value) = pair.split_once('=').expect("name=value");
        let (name, value) = (name.trim(), value.trim());
        params.insert(name, ParamValue::parse(name, value).unwrap());
    }
    let config = NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params,
    };
    segmentation::config::from_node_config(&config).unwrap().0
}

#[derive(Default, Clone, Copy)]
struct Score {
    tp: u64,
    fp: u64,
    fn_: u64,
}

impl Score {
    fn add(&mut self, o: Score) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
    }
    fn text(&self) -> String {
        let p = self.tp as f64 / (self.tp + self.fp).max(1) as f64;
        let r = self.tp as f64 / (self.tp + self.fn_).max(1) as f64;
        let f = if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        };
        format!("{p:.3} / {r:.3} / {f:.3}")
    }
}

/// Prints, per insect and 250 ms, its events and the share kept (`SWEEP_TIMELINE`).
fn timeline(out: &[segmentation::core::HeldEvent], labels: &[Option<u32>]) {
    use std::collections::BTreeMap;
    // (insect, bin) -> (events, kept, taken for noise)
    let mut bins: BTreeMap<(u32, i64), (u64, u64, u64)> = BTreeMap::new();
    for (e, l) in out.iter().zip(labels) {
        if let Some(id) = l {
            let b = bins.entry((*id, e.t_us / 250_000)).or_default();
            b.0 += 1;
            b.1 += u64::from(e.class == EventClass::Insect);
            b.2 += u64::from(e.class == EventClass::Noise);
        }
    }
    let mut line = String::new();
    let mut current = None;
    for ((id, bin), (n, kept, noise)) in bins {
        if current != Some(id) {
            if !line.is_empty() {
                println!("{line}");
            }
            line = format!("insect {id}:");
            current = Some(id);
        }
        line.push_str(&format!(
            " {:.2}s:{n}/{:.0}%/n{:.0}%",
            bin as f64 * 0.25,
            100.0 * kept as f64 / n as f64,
            100.0 * noise as f64 / n as f64
        ));
    }
    println!("{line}");
}

/// Per insect: (t_s, speed m/s) from `truth/trajectories_event.csv`, sorted by time.
fn insect_speeds(path: &Path) -> std::collections::BTreeMap<u32, Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).expect("truth trajectories");
    let mut points: std::collections::BTreeMap<u32, Vec<(f64, [f64; 3])>> = Default::default();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        points
            .entry(f[0] as u32)
            .or_default()
            .push((f[1], [f[2], f[3], f[4]]));
    }
    points
        .into_iter()
        .map(|(id, p)| {
            let speeds = p
                .windows(2)
                .map(|w| {
                    let d: f64 = (0..3).map(|k| (w[1].1[k] - w[0].1[k]).powi(2)).sum();
                    (w[0].0, d.sqrt() / (w[1].0 - w[0].0))
                })
                .collect();
            (id, speeds)
        })
        .collect()
}

/// Per insect: (t_s, depth z in m) from `truth/trajectories_event.csv`, sorted by time.
fn insect_depths(path: &Path) -> std::collections::BTreeMap<u32, Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).expect("truth trajectories");
    let mut depths: std::collections::BTreeMap<u32, Vec<(f64, f64)>> = Default::default();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        depths.entry(f[0] as u32).or_default().push((f[1], f[4]));
    }
    depths
}

/// Per insect: its events, the share kept, and the share kept when nearer than 0.5 m.
fn by_insect(
    out: &[segmentation::core::HeldEvent],
    labels: &[Option<u32>],
    depths: &std::collections::BTreeMap<u32, Vec<(f64, f64)>>,
) -> String {
    // id -> (events, kept, near events, near kept)
    let mut per: std::collections::BTreeMap<u32, [u64; 4]> = Default::default();
    for (e, l) in out.iter().zip(labels) {
        let Some(id) = l else { continue };
        let t = e.t_us as f64 * 1e-6;
        let z = depths.get(id).map_or(f64::INFINITY, |track| {
            let i = track.partition_point(|(ts, _)| *ts <= t).saturating_sub(1);
            track.get(i).map_or(f64::INFINITY, |s| s.1)
        });
        let kept = u64::from(e.class == EventClass::Insect);
        let c = per.entry(*id).or_default();
        c[0] += 1;
        c[1] += kept;
        if z < 0.5 {
            c[2] += 1;
            c[3] += kept;
        }
    }
    per.iter()
        .map(|(id, c)| {
            format!(
                "#{id} {}/{:.0}% near {}/{:.0}%",
                c[0],
                100.0 * c[1] as f64 / c[0].max(1) as f64,
                c[2],
                100.0 * c[3] as f64 / c[2].max(1) as f64
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Speed classes of `by_speed` (upper bounds, m/s).
const SPEED_BOUNDS: [f64; 5] = [0.02, 0.1, 0.3, 1.0, f64::INFINITY];

/// Recall of insect events by the insect's true speed at the event (`SWEEP_BY_SPEED`).
fn by_speed(
    out: &[segmentation::core::HeldEvent],
    labels: &[Option<u32>],
    speeds: &std::collections::BTreeMap<u32, Vec<(f64, f64)>>,
    totals: &mut [(u64, u64); 5],
) -> String {
    let mut here = [(0u64, 0u64); 5];
    for (e, l) in out.iter().zip(labels) {
        let Some(id) = l else { continue };
        let Some(track) = speeds.get(id) else {
            continue;
        };
        let t = e.t_us as f64 * 1e-6;
        let i = track.partition_point(|(ts, _)| *ts <= t).saturating_sub(1);
        let v = track.get(i).map_or(0.0, |s| s.1);
        let class = SPEED_BOUNDS.iter().position(|b| v < *b).unwrap_or(4);
        here[class].0 += 1;
        here[class].1 += u64::from(e.class == EventClass::Insect);
    }
    let mut text = String::new();
    for (k, (n, kept)) in here.iter().enumerate() {
        totals[k].0 += n;
        totals[k].1 += kept;
        text.push_str(&format!(
            " <{}:{n}/{:.0}%",
            SPEED_BOUNDS[k],
            100.0 * *kept as f64 / (*n).max(1) as f64
        ));
    }
    text
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sessions = Vec::new();
    let mut sets_text = String::new();
    let mut csv_dir: Option<String> = None;
    let mut i = 0;
    while i < args.len() {
        if args[i] == "--csv-dir" {
            csv_dir = Some(args[i + 1].clone());
            i += 2;
        } else if args[i] == "--params" {
            sets_text = args[i + 1].clone();
            i += 2;
        } else {
            sessions.push(args[i].clone());
            i += 1;
        }
    }
    let sets: Vec<&str> = sets_text.split(';').collect();
    let all: Vec<ClassifierSettings> = sets.iter().map(|s| settings(s)).collect();
    let mut pooled = vec![Score::default(); sets.len()];
    let mut speed_totals = vec![[(0u64, 0u64); 5]; sets.len()];
    for session in &sessions {
        for camera in ["left", "right"] {
            let dir = Path::new(session);
            let bytes = std::fs::read(dir.join(format!("meas/{camera}.raw"))).unwrap();
            let (header, offset) = RawHeader::parse(&bytes).unwrap();
            let geometry = header.geometry.expect("geometry in the header");
            let (mut events, mut triggers) = (EventColumns::default(), TriggerColumns::default());
            if let Some(csv) = &csv_dir {
                let name = dir.file_name().unwrap().to_string_lossy();
                let text = std::fs::read_to_string(format!("{csv}/{name}_{camera}.csv")).unwrap();
                for line in text.lines().skip(1) {
                    let mut f = line.split(',');
                    let mut next = || f.next().unwrap();
                    let t: i64 = next().parse().unwrap();
                    let x: u16 = next().parse().unwrap();
                    let y: u16 = next().parse().unwrap();
                    let p: u8 = next().parse().unwrap();
                    events.push(t, x, y, p);
                }
            } else {
                let mut decoder = Evt3Decoder::new(Some(geometry));
                decoder.decode(&bytes[offset..], &mut events, &mut triggers);
            }
            let labels = insect_labels(&dir.join(format!("truth/labels/meas_{camera}.bin")));
            assert_eq!(labels.len(), events.len(), "{session} {camera}");
            let mut line = format!("{session} {camera}:");
            for (k, s) in all.iter().enumerate() {
                let mut classifier = HeldClassifier::new(*s, geometry.width, geometry.height);
                let mut out = Vec::with_capacity(events.len());
                for j in 0..events.len() {
                    classifier.push(
                        events.t_us[j],
                        events.x[j],
                        events.y[j],
                        events.p[j],
                        &mut out,
                    );
                }
                classifier.flush(&mut out);
                assert_eq!(out.len(), events.len());
                let mut score = Score::default();
                if let Some(dump) = std::env::var_os("SWEEP_DUMP_CLASSES") {
                    let classes: Vec<u8> = out.iter().map(|e| e.class as u8).collect();
                    let name = format!("{}_{camera}_{k}.bin", dump.to_string_lossy());
                    std::fs::write(name, classes).unwrap();
                }
                if k == 0 && std::env::var_os("SWEEP_TIMELINE").is_some() {
                    timeline(&out, &labels);
                }
                if std::env::var_os("SWEEP_BY_SPEED").is_some() {
                    let speeds = insect_speeds(&dir.join("truth/trajectories_event.csv"));
                    let text = by_speed(&out, &labels, &speeds, &mut speed_totals[k]);
                    println!("  [{k}] insect events by true speed (m/s): kept{text}");
                    let depths = insect_depths(&dir.join("truth/trajectories_event.csv"));
                    println!("  [{k}] per insect: {}", by_insect(&out, &labels, &depths));
                    let truth = classes(&dir.join(format!("truth/labels/meas_{camera}.bin")));
                    let mut false_insect = [0u64; 4];
                    for (e, c) in out.iter().zip(&truth) {
                        if e.class == EventClass::Insect && *c != INSECT_CLASS {
                            false_insect[usize::from(*c).min(3)] += 1;
                        }
                    }
                    println!(
                        "  [{k}] taken for insect: {} noise, {} marker, {} plant",
                        false_insect[0], false_insect[1], false_insect[2]
                    );
                    if std::env::var_os("SWEEP_FP_TIMELINE").is_some() {
                        let mut bins = std::collections::BTreeMap::<i64, u64>::new();
                        for (e, c) in out.iter().zip(&truth) {
                            if e.class == EventClass::Insect && *c != INSECT_CLASS {
                                *bins.entry(e.t_us / 250_000).or_default() += 1;
                            }
                        }
                        let text: Vec<String> = bins
                            .iter()
                            .filter(|(_, n)| **n >= 200)
                            .map(|(b, n)| format!("{:.2}s:{n}", *b as f64 * 0.25))
                            .collect();
                        println!(
                            "  [{k}] false insect per 250 ms (>= 200): {}",
                            text.join(" ")
                        );
                    }
                }
                for (e, truth) in out.iter().zip(&labels) {
                    let truth = truth.is_some();
                    let insect = e.class == EventClass::Insect;
                    score.tp += u64::from(insect && truth);
                    score.fp += u64::from(insect && !truth);
                    score.fn_ += u64::from(!insect && truth);
                }
                pooled[k].add(score);
                line.push_str(&format!("  [{k}] {}", score.text()));
            }
            println!("{line}");
        }
    }
    for (k, set) in sets.iter().enumerate() {
        println!(
            "pooled [{k}] {:<60} P/R/F1 {}",
            format!("'{set}'"),
            pooled[k].text()
        );
        if std::env::var_os("SWEEP_BY_SPEED").is_some() {
            let parts: Vec<String> = speed_totals[k]
                .iter()
                .zip(SPEED_BOUNDS)
                .map(|((n, kept), b)| {
                    format!("<{b}:{n}/{:.0}%", 100.0 * *kept as f64 / (*n).max(1) as f64)
                })
                .collect();
            println!("pooled [{k}] kept by true speed (m/s): {}", parts.join(" "));
        }
    }
}
