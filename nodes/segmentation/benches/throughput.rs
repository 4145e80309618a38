//! Events per second through the segmentation stage on one core: the classifier alone
//! (decoded events in, classes out), the held classifier with a 16 ms hold (the same,
//! with candidates' events held until their tests decide them) and the whole node (evt3 packets in, CDR messages
//! out: decode, classify, re-encode the insect events, counts), default parameters.
//! The input is a synthetic 1280x720 scene made here (no simulator dependency): six
//! fast compact insects, twelve stems swaying in place, and uniform sensor noise; the
//! classes the classifier gives are printed with the figures. Prints a Markdown table.
//!   cargo bench -p segmentation --bench throughput
#![allow(clippy::unwrap_used)] // a bench binary, like a test, may unwrap

use beeline_msgs::ros::{EventPacket, Header, Time};
use beeline_msgs::to_cdr;
use beeline_runtime::node::{Input, Node, NodeConfig, Outbox};
use beeline_runtime::params::ParamSet;
use event_codec::{EventColumns, Evt3Encoder, TriggerColumns};
use segmentation::core::{Classifier, ClassifierSettings, HeldClassifier};
use segmentation::Segmentation;
use std::time::Instant;

/// Hold of the held-classifier row, µs (`candidate_hold_ms` 16).
const HOLD_US: i64 = 16_000;
/// Repetitions; the median is reported.
const RUNS: usize = 5;
/// Passes over the scene per repetition, each with its own fresh classifier (or node),
/// built before the clock starts: one pass is ≈ 30 ms, and the thread's CPU time
/// (`/proc/thread-self/schedstat`) advances in scheduler ticks of 4 ms on this kernel, so
/// one pass alone read 14 % steps; eight read under 2 %.
const PASSES: usize = 8;
/// Sensor size, pixels.
const WIDTH: u16 = 1280;
const HEIGHT: u16 = 720;
/// Scene length, µs.
const DURATION_US: i64 = 2_000_000;
/// Packet length, µs (the drivers' default).
const PACKET_US: i64 = 10_000;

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
}

/// A shape that moves: is the pixel centre (x, y) inside it at time `s` (seconds)?
#[derive(Clone, Copy)]
enum Shape {
    /// A disc of radius 4 px flying at (vx, vy) px/s from (x0, y0), wrapping round.
    Insect { x0: f64, y0: f64, vx: f64, vy: f64 },
    /// A 3 px wide, 120 px tall stem at `x0` whose top sways ±25 px at `hz`.
    Stem { x0: f64, hz: f64, phase: f64 },
}

impl Shape {
    fn bounds(self, s: f64) -> (f64, f64, f64, f64) {
        match self {
            Shape::Insect { .. } => {
                let (cx, cy) = self.centre(s);
                (cx - 6.0, cy - 6.0, cx + 6.0, cy + 6.0)
            }
            Shape::Stem { x0, .. } => (
                x0 - 27.0,
                f64::from(HEIGHT) - 132.0,
                x0 + 30.0,
                f64::from(HEIGHT) - 8.0,
            ),
        }
    }
    fn centre(self, s: f64) -> (f64, f64) {
        match self {
            Shape::Insect { x0, y0, vx, vy } => (
                (x0 + vx * s).rem_euclid(f64::from(WIDTH) - 20.0) + 10.0,
                (y0 + vy * s).rem_euclid(f64::from(HEIGHT) - 20.0) + 10.0,
            ),
            Shape::Stem { x0, .. } => (x0, 0.0),
        }
    }
    fn contains(self, s: f64, x: f64, y: f64) -> bool {
        match self {
            Shape::Insect { .. } => {
                let (cx, cy) = self.centre(s);
                (x - cx).powi(2) + (y - cy).powi(2) <= 16.0
            }
            Shape::Stem { x0, hz, phase } => {
                let bottom = f64::from(HEIGHT) - 10.0;
                let along = (bottom - y) / 120.0;
                if !(0.0..=1.0).contains(&along) {
                    return false;
                }
                let sway = 25.0 * (std::f64::consts::TAU * hz * s + phase).sin();
                let left = x0 + sway * along * along;
                (left..left + 3.0).contains(&x)
            }
        }
    }
}

/// Events of the synthetic scene, time ordered: each millisecond, every pixel that a
/// shape's edge crossed fires (ON when covered, OFF when uncovered), at a random time
/// inside the millisecond, plus uniform noise at 0.1 Hz/px.
fn scene() -> EventColumns {
    let mut rng = Lcg(7);
    let mut shapes = Vec::new();
    for i in 0..6 {
        let fi = f64::from(i);
        shapes.push(Shape::Insect {
            x0: 100.0 + 150.0 * fi,
            y0: 100.0 + 90.0 * fi,
            vx: 600.0 + 150.0 * fi,
            vy: 300.0 - 100.0 * fi,
        });
    }
    for i in 0..12 {
        let fi = f64::from(i);
        shapes.push(Shape::Stem {
            x0: 60.0 + 100.0 * fi,
            hz: 0.5 + 0.08 * fi,
            phase: fi,
        });
    }
    let noise_per_ms = 0.1 * f64::from(WIDTH) * f64::from(HEIGHT) * 1e-3;
    let mut events = EventColumns::default();
    let mut batch: Vec<(i64, u16, u16, u8)> = Vec::new();
    for step in 1..DURATION_US / 1000 {
        let t0 = step * 1000;
        let (before, now) = ((t0 - 1000) as f64 * 1e-6, t0 as f64 * 1e-6);
        batch.clear();
        for shape in &shapes {
            let (a0, b0, a1, b1) = shape.bounds(before);
            let (c0, d0, c1, d1) = shape.bounds(now);
            let (x0, y0) = (a0.min(c0).max(0.0) as u16, b0.min(d0).max(0.0) as u16);
            let x1 = (a1.max(c1) as u16).min(WIDTH - 1);
            let y1 = (b1.max(d1) as u16).min(HEIGHT - 1);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let (fx, fy) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
                    let (was, is) = (shape.contains(before, fx, fy), shape.contains(now, fx, fy));
                    if was != is {
                        let t = t0 - 1000 + (rng.next_f64() * 1000.0) as i64;
                        batch.push((t, x, y, u8::from(is)));
                    }
                }
            }
        }
        let noise =
            noise_per_ms.floor() as usize + usize::from(rng.next_f64() < noise_per_ms.fract());
        for _ in 0..noise {
            let x = ((rng.next_f64() * f64::from(WIDTH)) as u16).min(WIDTH - 1);
            let y = ((rng.next_f64() * f64::from(HEIGHT)) as u16).min(HEIGHT - 1);
            let t = t0 - 1000 + (rng.next_f64() * 1000.0) as i64;
            batch.push((t, x, y, u8::from(rng.next_f64() < 0.5)));
        }
        batch.sort_by_key(|e| e.0);
        for &(t, x, y, p) in &batch {
            events.push(t, x, y, p);
        }
    }
    events
}

/// Nanoseconds this thread has been on a core (Linux scheduler account): on a shared,
/// busy machine the wall clock also counts time the core spent on other jobs.
fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

/// Runs `f` and returns (events/s in wall time, events/s in CPU time if known).
fn rates(n: f64, f: impl FnOnce()) -> (f64, Option<f64>) {
    let cpu_before = thread_cpu_ns();
    let started = Instant::now();
    f();
    let wall = started.elapsed().as_secs_f64();
    let cpu = match (cpu_before, thread_cpu_ns()) {
        (Some(a), Some(b)) if b > a => Some(n / ((b - a) as f64 * 1e-9)),
        _ => None,
    };
    (n / wall, cpu)
}

fn median_of(rates: &[(f64, Option<f64>)]) -> (f64, Option<f64>) {
    let wall = median(rates.iter().map(|r| r.0).collect());
    let cpu: Option<Vec<f64>> = rates.iter().map(|r| r.1).collect();
    (wall, cpu.map(median))
}

fn cell(rate: Option<f64>) -> String {
    rate.map_or("n/a".into(), |r| format!("{:.1}", r * 1e-6))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn config() -> NodeConfig {
    NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params: ParamSet::new(),
    }
}

/// Self-contained evt3 packets of `PACKET_US`, as CDR.
fn packets(events: &EventColumns) -> Vec<(i64, Vec<u8>)> {
    let mut out = Vec::new();
    let mut encoder = Evt3Encoder::new();
    let mut start = 0;
    let mut seq = 0;
    while start < events.len() {
        let end_us = (events.t_us[start] / PACKET_US + 1) * PACKET_US;
        let mut chunk = EventColumns::default();
        let mut i = start;
        while i < events.len() && events.t_us[i] < end_us {
            chunk.push(events.t_us[i], events.x[i], events.y[i], events.p[i]);
            i += 1;
        }
        let mut bytes = Vec::new();
        encoder.start_self_contained();
        encoder
            .encode(&chunk, &TriggerColumns::default(), &mut bytes)
            .unwrap();
        let stamp_ns = end_us * 1000;
        let packet = EventPacket {
            header: Header {
                stamp: Time {
                    sec: (stamp_ns / 1_000_000_000) as i32,
                    nanosec: (stamp_ns % 1_000_000_000) as u32,
                },
                frame_id: "left".into(),
            },
            height: u32::from(HEIGHT),
            width: u32::from(WIDTH),
            seq,
            time_base: 0,
            encoding: "evt3".into(),
            is_bigendian: false,
            events: bytes,
        };
        out.push((stamp_ns, to_cdr(&packet).unwrap()));
        seq += 1;
        start = i;
    }
    out
}

fn main() {
    let events = scene();
    let settings = segmentation::config::from_node_config(&config()).unwrap().0;
    let n = events.len() as f64;
    let mut class_counts = [0u64; 3];
    let core: Vec<(f64, Option<f64>)> = (0..RUNS)
        .map(|_| {
            let mut classifiers: Vec<Classifier> = (0..PASSES)
                .map(|_| Classifier::new(settings, WIDTH, HEIGHT))
                .collect();
            rates(n * PASSES as f64, || {
                for classifier in &mut classifiers {
                    class_counts = [0; 3];
                    for i in 0..events.len() {
                        let class = classifier.classify(events.t_us[i], events.x[i], events.y[i]);
                        class_counts[class as usize] += 1;
                    }
                }
            })
        })
        .collect();
    // The held classifier with a 16 ms hold (the node's default is no holding).
    let held_settings = ClassifierSettings {
        hold_us: HOLD_US,
        ..settings
    };
    let mut held_out = Vec::with_capacity(events.len());
    let held: Vec<(f64, Option<f64>)> = (0..RUNS)
        .map(|_| {
            let mut classifiers: Vec<HeldClassifier> = (0..PASSES)
                .map(|_| HeldClassifier::new(held_settings, WIDTH, HEIGHT))
                .collect();
            rates(n * PASSES as f64, || {
                for classifier in &mut classifiers {
                    held_out.clear();
                    for i in 0..events.len() {
                        let (t, x, y, p) = (events.t_us[i], events.x[i], events.y[i], events.p[i]);
                        classifier.push(t, x, y, p, &mut held_out);
                    }
                    classifier.flush(&mut held_out);
                }
            })
        })
        .collect();
    let packets = packets(&events);
    let node: Vec<(f64, Option<f64>)> = (0..RUNS)
        .map(|_| {
            let mut nodes: Vec<Box<dyn Node>> = (0..PASSES)
                .map(|_| Segmentation::from_node_config(&config()).unwrap())
                .collect();
            let mut outbox = Outbox::new();
            rates(n * PASSES as f64, || {
                for node in &mut nodes {
                    for (stamp_ns, cdr) in &packets {
                        node.on_input(
                            Input {
                                port: 0,
                                stamp_ns: *stamp_ns,
                                cdr,
                            },
                            &mut outbox,
                        )
                        .unwrap();
                        outbox.take_published();
                    }
                }
            })
        })
        .collect();
    let [noise, plant, insect] = class_counts;
    println!(
        "synthetic {WIDTH}x{HEIGHT}, {:.1} s, {} events ({:.2} Mev/s of sensor time); classified noise {noise}, plant {plant}, insect {insect}; median of {RUNS} runs of {PASSES} passes",
        DURATION_US as f64 * 1e-6,
        events.len(),
        n / (DURATION_US as f64 * 1e-6) * 1e-6
    );
    println!("| path | Mev/s, wall time | Mev/s, CPU time of the thread |");
    println!("|---|---|---|");
    let (wall, cpu) = median_of(&core);
    println!(
        "| classifier (decoded events) | {:.1} | {} |",
        wall * 1e-6,
        cell(cpu)
    );
    let (wall, cpu) = median_of(&held);
    println!(
        "| held classifier (decoded events, candidate_hold_ms 16) | {:.1} | {} |",
        wall * 1e-6,
        cell(cpu)
    );
    let (wall, cpu) = median_of(&node);
    println!(
        "| node (evt3 CDR in, insect evt3 + counts out) | {:.1} | {} |",
        wall * 1e-6,
        cell(cpu)
    );
}
