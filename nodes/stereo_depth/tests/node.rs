//! The node on synthetic packets: camera_info then evt3 packets of both cameras in stamp
//! order, as the replay executor hands them over; bad inputs are per-message errors.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

mod common;

use beeline_msgs::depth::InsectPoints;
use beeline_msgs::ros::{CameraInfo, EventPacket, Header, PointCloud2, Time};
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, Node, NodeConfig, Outbox, Published};
use beeline_runtime::params::{ParamSet, ParamValue};
use common::{quantile, render, true_disparity, Event, Flight};
use event_codec::{EventColumns, Evt3Encoder, TriggerColumns};
use nalgebra::{Point3, Vector3};
use stereo_depth::StereoDepthNode;

/// Median disparity error allowed (px): the one disparity step.
const MEDIAN_ERROR_PX: f64 = 1.0;
/// Packets span this much event time (µs), as the driver's default.
const PACKET_US: i64 = 1000;
/// The event clock is shifted by this in the stamps (ns) to check the offset handling.
const STAMP_OFFSET_NS: i64 = 5_000_000_000;

fn node_config(params: &[(&str, ParamValue)]) -> NodeConfig {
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

fn packets(events: &[Event]) -> Vec<EventPacket> {
    let mut out = Vec::new();
    let mut encoder = Evt3Encoder::new();
    for (seq, chunk) in events
        .chunk_by(|a, b| a.t_us / PACKET_US == b.t_us / PACKET_US)
        .enumerate()
    {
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
        out.push(EventPacket {
            header: Header {
                stamp: Time::from_nanos(t_ns + STAMP_OFFSET_NS),
                frame_id: "camera".into(),
            },
            height: common::HEIGHT_PX,
            width: common::WIDTH_PX,
            seq: seq as u64,
            time_base: t_ns as u64,
            encoding: "evt3".into(),
            is_bigendian: false,
            events: bytes,
        });
    }
    out
}

fn feed(node: &mut dyn Node, port: usize, stamp_ns: i64, cdr: &[u8], out: &mut Outbox) {
    node.on_input(
        Input {
            port,
            stamp_ns,
            cdr,
        },
        out,
    )
    .unwrap();
}

fn infos(rig: &beeline_calib::StereoRig) -> [CameraInfo; 2] {
    let header = |frame: &str| Header {
        stamp: Time::from_nanos(0),
        frame_id: frame.into(),
    };
    [
        rig.left.to_message(header("left_camera")),
        rig.right.to_message(header("right_camera")),
    ]
}

#[test]
fn points_come_out_in_the_stamp_clock_with_true_depth() {
    let rig = common::distorted_rig();
    let flights = vec![Flight {
        start_m: Point3::new(-0.3, -0.05, 0.9),
        velocity_m_per_s: Vector3::new(0.5, 0.1, 0.1),
        radius_m: 0.006,
        t0_us: 5_000,
        t1_us: 1_200_000,
    }];
    let (left, right) = render(&rig, &flights, 1_250_000, 50, 0.0, 7);
    let mut node = StereoDepthNode::from_node_config(&node_config(&[])).unwrap();
    let mut out = Outbox::new();
    for (port, info) in [(2, &infos(&rig)[0]), (3, &infos(&rig)[1])] {
        feed(node.as_mut(), port, 0, &to_cdr(info).unwrap(), &mut out);
    }
    let mut inputs: Vec<(i64, usize, Vec<u8>)> = Vec::new();
    for (port, events) in [(0, &left), (1, &right)] {
        for p in packets(events) {
            inputs.push((p.header.stamp.to_nanos(), port, to_cdr(&p).unwrap()));
        }
    }
    inputs.sort_by_key(|(stamp, port, _)| (*stamp, *port));
    let mut published: Vec<(i64, Published)> = Vec::new();
    for (stamp, port, cdr) in &inputs {
        feed(node.as_mut(), *port, *stamp, cdr, &mut out);
        published.extend(out.take_published().into_iter().map(|p| (*stamp, p)));
    }
    node.finish(&mut out).unwrap();
    let last = inputs.last().unwrap().0;
    published.extend(out.take_published().into_iter().map(|p| (last, p)));
    let mut errors = Vec::new();
    let mut clouds = 0;
    let mut previous_end = None;
    for (input_stamp, p) in &published {
        assert!(
            p.stamp_ns >= *input_stamp,
            "output stamped before its input"
        );
        match p.port {
            0 => {
                let message: InsectPoints = from_cdr(&p.cdr).unwrap();
                assert_eq!(message.header.frame_id, "left_camera");
                assert_eq!(message.header.stamp.to_nanos(), p.stamp_ns);
                if let Some(end) = previous_end {
                    assert_eq!(message.span_start_ns, end, "spans must tile the time");
                }
                previous_end = Some(message.span_end_ns);
                for point in &message.points {
                    assert!(
                        point.t_ns >= message.span_start_ns && point.t_ns < message.span_end_ns
                    );
                    assert!(point.t_ns <= p.stamp_ns);
                    let t_us = (point.t_ns - STAMP_OFFSET_NS) / 1000;
                    // The disparity the depth implies, against the truth at that pixel.
                    let d = message.focal_px * message.baseline_m / f64::from(point.z_m);
                    let centre = flights[0].centre(t_us.min(flights[0].t1_us)).unwrap();
                    let (pixel, _) = rig.project_rectified(&centre).unwrap();
                    let (truth, _) = true_disparity(
                        &rig,
                        &flights,
                        t_us.min(flights[0].t1_us),
                        pixel.x,
                        pixel.y,
                    )
                    .unwrap();
                    errors.push((d - truth).abs());
                    let z_mod =
                        message.focal_px * message.baseline_m * f64::from(point.disparity_px).ln();
                    // float32 fields: 1e-6 relative is float32 rounding of values near 100.
                    assert!(
                        (f64::from(point.z_mod) - z_mod).abs()
                            <= 1e-6 * z_mod.abs().max(1.0) * 10.0
                    );
                }
            }
            1 => {
                let cloud: PointCloud2 = from_cdr(&p.cdr).unwrap();
                assert_eq!(cloud.data.len(), (cloud.point_step * cloud.width) as usize);
                clouds += 1;
            }
            other => panic!("unexpected port {other}"),
        }
    }
    assert!(clouds > 0);
    assert!(errors.len() > 1000, "only {} points", errors.len());
    let median = quantile(&errors, 0.5);
    eprintln!(
        "node: {} points, median disparity error {median:.3} px",
        errors.len()
    );
    assert!(median <= MEDIAN_ERROR_PX, "median {median} px");
}

#[test]
fn events_before_camera_info_are_counted_and_bad_packets_are_errors() {
    let rig = common::parallel_rig();
    let mut node = StereoDepthNode::from_node_config(&node_config(&[])).unwrap();
    let mut out = Outbox::new();
    let events: Vec<Event> = (0..20)
        .map(|i| Event {
            t_us: i * 10,
            x: 100 + i as u16,
            y: 50,
            p: 1,
        })
        .collect();
    let packet = packets(&events).remove(0);
    feed(node.as_mut(), 0, 0, &to_cdr(&packet).unwrap(), &mut out);
    assert_eq!(
        out.take_drops().get("events before both camera_info"),
        Some(&20)
    );

    let mut evt2 = packet.clone();
    evt2.encoding = "evt2".into();
    let error = node
        .on_input(
            Input {
                port: 1,
                stamp_ns: 0,
                cdr: &to_cdr(&evt2).unwrap(),
            },
            &mut out,
        )
        .unwrap_err();
    assert_eq!(error.reason, "unsupported event encoding");
    assert!(error.detail.contains("evt2"), "{}", error.detail);

    let [left_info, mut right_info] = infos(&rig);
    right_info.p[3] = 0.0; // no baseline: not a stereo pair
    feed(node.as_mut(), 2, 0, &to_cdr(&left_info).unwrap(), &mut out);
    let error = node
        .on_input(
            Input {
                port: 3,
                stamp_ns: 0,
                cdr: &to_cdr(&right_info).unwrap(),
            },
            &mut out,
        )
        .unwrap_err();
    assert_eq!(error.reason, "camera_info not a stereo pair");
    assert!(error.detail.contains("P[0,3]"), "{}", error.detail);
}

#[test]
fn parameters_are_validated_at_start_up() {
    let message = |params: &[(&str, ParamValue)]| {
        StereoDepthNode::from_node_config(&node_config(params))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let even = message(&[("neighbourhood_px", ParamValue::Integer(18))]);
    assert!(
        even.contains("neighbourhood_px") && even.contains("18") && even.contains("odd"),
        "{even}"
    );
    let short = message(&[("window_overlap_ms", ParamValue::Double(4.0))]);
    assert!(
        short.contains("window_overlap_ms") && short.contains("9 ms"),
        "{short}"
    );
    let depth = message(&[("max_depth_m", ParamValue::Double(0.2))]);
    assert!(
        depth.contains("max_depth_m") && depth.contains("min_depth_m"),
        "{depth}"
    );
    let far = message(&[("fallback_candidate_bins", ParamValue::Integer(10))]);
    assert!(
        far.contains("fallback_candidate_bins") && far.contains("10") && far.contains("9 bins"),
        "{far}"
    );
    let unknown = message(&[("window_s", ParamValue::Double(1.0))]);
    assert!(unknown.contains("window_s"), "{unknown}");
    let range = message(&[("time_bin_us", ParamValue::Integer(1))]);
    assert!(range.contains("time_bin_us"), "{range}");
}

#[test]
fn the_launch_fragment_and_its_params_file_start_the_node() {
    use beeline_runtime::launch::LaunchPlan;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../launch_yaml/depth.launch.yaml")
        .canonicalize()
        .unwrap();
    let plan = LaunchPlan::load(&path, &[], &|_| None).unwrap();
    assert_eq!(plan.nodes.len(), 1);
    let spec = &plan.nodes[0];
    assert_eq!(
        (spec.pkg.as_str(), spec.exec.as_str()),
        (stereo_depth::PKG, stereo_depth::EXEC)
    );
    assert_eq!(
        spec.params.get("neighbourhood_px"),
        Some(&ParamValue::Integer(19))
    );
    let config = NodeConfig {
        name: spec.name.clone(),
        namespace: spec.namespace.clone(),
        params: spec.params.clone(),
    };
    // Every parameter of the file is one the node knows, within its range.
    StereoDepthNode::from_node_config(&config).unwrap();
}
