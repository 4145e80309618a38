//! Insect events per second through stereo_depth: the correlator alone (rectified events
//! in, points out) and the whole node (evt3 packets in, CDR messages out), with the
//! default parameters and, as the peer in the same run, the paper's configuration
//! (same-bin candidates only, polarity ignored). Prints a Markdown table.
//!   cargo bench -p stereo_depth --bench throughput
#![allow(clippy::unwrap_used)] // a bench binary, like a test, may unwrap

#[path = "../tests/common/mod.rs"]
mod common;

use beeline_msgs::ros::{EventPacket, Header, Time};
use beeline_msgs::to_cdr;
use beeline_runtime::node::{Input, NodeConfig, Outbox};
use beeline_runtime::params::{ParamSet, ParamValue};
use common::{render, Event, Flight};
use event_codec::{EventColumns, Evt3Encoder, TriggerColumns};
use nalgebra::{Point3, Vector3};
use std::time::Instant;
use stereo_depth::core::{Camera, RectificationTable, RectifiedEvent, StereoCorrelator};
use stereo_depth::{DepthConfig, StereoDepthNode};

/// Repetitions; the median is reported.
const RUNS: usize = 5;

fn config(params: &[(&str, ParamValue)]) -> NodeConfig {
    let mut set = ParamSet::new();
    for (k, v) in params {
        set.insert(*k, v.clone());
    }
    NodeConfig {
        name: "stereo_depth".into(),
        namespace: "/".into(),
        params: set,
    }
}

fn scene() -> (Vec<Event>, Vec<Event>) {
    let rig = common::parallel_rig();
    let flights: Vec<Flight> = (0..8)
        .map(|i| {
            let f = f64::from(i);
            Flight {
                start_m: Point3::new(-0.4 + 0.05 * f, -0.2 + 0.05 * f, 0.6 + 0.2 * f),
                velocity_m_per_s: Vector3::new(0.3 + 0.05 * f, 0.1, 0.05),
                radius_m: 0.007,
                t0_us: 0,
                t1_us: 3_000_000,
            }
        })
        .collect();
    render(&rig, &flights, 3_000_000, 50, 2000.0, 11)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn core_rate(left: &[Event], right: &[Event], depth: &DepthConfig) -> (f64, usize) {
    let rig = common::parallel_rig();
    let tables = [
        RectificationTable::new(&rig.left, |p| rig.rectify_left(p)),
        RectificationTable::new(&rig.right, |p| rig.rectify_right(p)),
    ];
    let rectify = |table: &RectificationTable, events: &[Event]| -> Vec<RectifiedEvent> {
        events
            .iter()
            .filter_map(|e| {
                table.lookup(e.x, e.y).map(|(u_px, v_px)| RectifiedEvent {
                    t_us: e.t_us,
                    u_px,
                    v_px,
                    polarity: e.p,
                })
            })
            .collect()
    };
    let (l, r) = (rectify(&tables[0], left), rectify(&tables[1], right));
    let mut points = 0;
    let times = (0..RUNS)
        .map(|_| {
            let start = Instant::now();
            let mut correlator = StereoCorrelator::new(depth.correlator_config(
                rig.focal_px,
                rig.baseline_m,
                640,
                480,
            ));
            let mut spans = Vec::new();
            for (lc, rc) in l.chunks(2000).zip(r.chunks(2000)) {
                correlator.push(Camera::Left, lc);
                correlator.push(Camera::Right, rc);
                correlator.mark_reached(Camera::Left, lc.last().map_or(0, |e| e.t_us));
                correlator.mark_reached(Camera::Right, rc.last().map_or(0, |e| e.t_us));
                correlator.process_ready(&mut spans);
            }
            correlator.finish(&mut spans);
            points = spans.iter().map(|s| s.points.len()).sum();
            start.elapsed().as_secs_f64()
        })
        .collect();
    ((l.len() + r.len()) as f64 / median(times), points)
}

fn packets(events: &[Event], port: usize) -> Vec<(i64, usize, Vec<u8>)> {
    let mut encoder = Evt3Encoder::new();
    events
        .chunk_by(|a, b| a.t_us / 1000 == b.t_us / 1000)
        .enumerate()
        .map(|(seq, chunk)| {
            let mut columns = EventColumns::default();
            for e in chunk {
                columns.push(e.t_us, e.x, e.y, e.p);
            }
            let mut bytes = Vec::new();
            encoder.start_self_contained();
            encoder
                .encode(&columns, &TriggerColumns::default(), &mut bytes)
                .unwrap();
            let t_ns = chunk[0].t_us * 1000;
            let packet = EventPacket {
                header: Header {
                    stamp: Time::from_nanos(t_ns),
                    frame_id: "camera".into(),
                },
                height: common::HEIGHT_PX,
                width: common::WIDTH_PX,
                seq: seq as u64,
                time_base: t_ns as u64,
                encoding: "evt3".into(),
                is_bigendian: false,
                events: bytes,
            };
            (t_ns, port, to_cdr(&packet).unwrap())
        })
        .collect()
}

fn node_rate(left: &[Event], right: &[Event]) -> f64 {
    let rig = common::parallel_rig();
    let header = |frame: &str| Header {
        stamp: Time::from_nanos(0),
        frame_id: frame.into(),
    };
    let infos = [
        to_cdr(&rig.left.to_message(header("left"))).unwrap(),
        to_cdr(&rig.right.to_message(header("right"))).unwrap(),
    ];
    let mut inputs = packets(left, 0);
    inputs.extend(packets(right, 1));
    inputs.sort_by_key(|(t, p, _)| (*t, *p));
    let times = (0..RUNS)
        .map(|_| {
            let mut node = StereoDepthNode::from_node_config(&config(&[])).unwrap();
            let mut out = Outbox::new();
            for (port, cdr) in [(2, &infos[0]), (3, &infos[1])] {
                node.on_input(
                    Input {
                        port,
                        stamp_ns: 0,
                        cdr,
                    },
                    &mut out,
                )
                .unwrap();
            }
            // The rectification tables are built on camera_info, before the clock starts.
            let start = Instant::now();
            for (stamp_ns, port, cdr) in &inputs {
                node.on_input(
                    Input {
                        port: *port,
                        stamp_ns: *stamp_ns,
                        cdr,
                    },
                    &mut out,
                )
                .unwrap();
                out.take_published();
            }
            node.finish(&mut out).unwrap();
            start.elapsed().as_secs_f64()
        })
        .collect();
    (left.len() + right.len()) as f64 / median(times)
}

fn main() {
    let (left, right) = scene();
    let threads = rayon::current_num_threads();
    let default = DepthConfig::from_node_config(&config(&[])).unwrap().0;
    let paper = DepthConfig::from_node_config(&config(&[
        ("candidate_bins", ParamValue::Integer(0)),
        ("fallback_candidate_bins", ParamValue::Integer(0)),
        ("match_polarity", ParamValue::Bool(false)),
    ]))
    .unwrap()
    .0;
    let no_fallback = DepthConfig::from_node_config(&config(&[(
        "fallback_candidate_bins",
        ParamValue::Integer(0),
    )]))
    .unwrap()
    .0;
    let (core_default, points_default) = core_rate(&left, &right, &default);
    let (core_no_fallback, points_no_fallback) = core_rate(&left, &right, &no_fallback);
    let (core_paper, points_paper) = core_rate(&left, &right, &paper);
    let node = node_rate(&left, &right);
    println!(
        "scene: 8 insects, 3 s, 2000 noise events/s per camera: {} + {} events; rayon threads: {threads}",
        left.len(),
        right.len()
    );
    println!("| what | events/s (both cameras) | points |");
    println!("|---|---|---|");
    println!(
        "| correlator, default parameters | {:.2} M | {points_default} |",
        core_default / 1e6
    );
    println!(
        "| correlator, default without the far-candidate fallback | {:.2} M | {points_no_fallback} |",
        core_no_fallback / 1e6
    );
    println!(
        "| correlator, paper configuration (peer) | {:.2} M | {points_paper} |",
        core_paper / 1e6
    );
    println!(
        "| node (evt3 decode + rectify + correlate + CDR out), default | {:.2} M | |",
        node / 1e6
    );
}
