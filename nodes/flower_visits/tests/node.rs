//! The node on small synthetic scenes: trajectories in the event frame wait for the
//! registration, land in the world frame, and the service and the summary agree with
//! visits computed by hand.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

use beeline_msgs::registration::SimilarityTransform;
use beeline_msgs::ros::{Header, Point, Quaternion, Time, Vector3};
use beeline_msgs::tracks::{Trajectory, TrajectoryPoint};
use beeline_msgs::visits::{QueryVisitsRequest, QueryVisitsResponse, VisitSummary};
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, Node, NodeConfig, Outbox};
use beeline_runtime::params::{ParamSet, ParamValue};
use flower_visits::core::flowers::parse_flowers;
use flower_visits::{FlowerVisits, VisitsConfig};

/// Interpolated crossing times on straight, uniformly timed segments: rounding only.
const TIME_TOLERANCE_S: f64 = 1e-6;
/// SfM scale of the synthetic registration (units per metre).
const SCALE: f64 = 4.0;

fn config(extra: &[(&str, ParamValue)]) -> VisitsConfig {
    let mut params = ParamSet::new();
    for (name, value) in extra {
        params.insert(*name, value.clone());
    }
    let node = NodeConfig {
        name: "flower_visits".into(),
        namespace: "/".into(),
        params,
    };
    VisitsConfig::from_node_config(&node).unwrap().0
}

/// Flowers at world (1, 0, 0) and (-1, 0, 0) m, written in SfM units (× SCALE).
fn flowers_yaml() -> &'static str {
    "- {id: 5, position: [4.0, 0.0, 0.0], species: clover}\n- {id: 8, position: [-4.0, 0.0, 0.0], species: daisy}\n"
}

/// The event frame is the world frame shifted by +10 m in x (event = world - (10,0,0)),
/// so world = event + (10, 0, 0): translation 40 SfM units.
fn similarity() -> SimilarityTransform {
    SimilarityTransform {
        header: Header {
            stamp: Time::from_nanos(0),
            frame_id: "world".into(),
        },
        parent_frame: "world".into(),
        child_frame: "event".into(),
        scale: SCALE,
        rotation: Quaternion::default(),
        translation: Vector3 {
            x: 10.0 * SCALE,
            y: 0.0,
            z: 0.0,
        },
        rms_residual_m: 0.001,
    }
}

/// A straight flight along world x from `x0` to `x1` (m) at y = z = 0, one point per
/// 10 ms, starting at `t0_s`; positions given in the event frame.
fn flight(id: u32, t0_s: f64, x0: f64, x1: f64, n: usize) -> Trajectory {
    let points: Vec<TrajectoryPoint> = (0..n)
        .map(|i| {
            let s = i as f64 / (n - 1) as f64;
            TrajectoryPoint {
                t_ns: ((t0_s + i as f64 * 0.01) * 1e9).round() as i64,
                x: x0 + s * (x1 - x0) - 10.0,
                y: 0.0,
                z: 0.0,
                speed_m_s: ((x1 - x0) / ((n - 1) as f64 * 0.01)).abs(),
                curvature_per_m: 0.0,
            }
        })
        .collect();
    Trajectory {
        header: Header {
            stamp: Time::from_nanos(points.last().unwrap().t_ns),
            frame_id: "event".into(),
        },
        id,
        start_ns: points[0].t_ns,
        end_ns: points.last().unwrap().t_ns,
        raw_point_count: n as u32,
        points,
    }
}

fn feed<M: beeline_msgs::RosMessage>(
    node: &mut dyn Node,
    port: usize,
    stamp_ns: i64,
    message: &M,
    out: &mut Outbox,
) {
    let cdr = to_cdr(message).unwrap();
    node.on_input(
        Input {
            port,
            stamp_ns,
            cdr: &cdr,
        },
        out,
    )
    .unwrap();
}

fn ask(node: &mut dyn Node, request: &QueryVisitsRequest) -> QueryVisitsResponse {
    from_cdr(&node.on_request(0, &to_cdr(request).unwrap()).unwrap()).unwrap()
}

fn node() -> FlowerVisits {
    FlowerVisits::with_scene(
        config(&[]),
        Some(parse_flowers(flowers_yaml()).unwrap()),
        Vec::new(),
    )
}

#[test]
fn trajectories_wait_for_the_registration_then_visits_are_found() {
    let mut node = node();
    let mut out = Outbox::new();
    // 201 points from x = -2 to 2 m: 2 cm per 10 ms, i.e. 2 m/s.
    let pass = flight(1, 0.0, -2.0, 2.0, 201);
    feed(&mut node, 0, pass.header.stamp.to_nanos(), &pass, &mut out);
    assert!(
        out.take_published().is_empty(),
        "no transform yet: buffered"
    );
    let waiting = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 5,
            ..Default::default()
        },
    );
    assert!(
        !waiting.ok && waiting.error.contains("not ready"),
        "{waiting:?}"
    );

    feed(&mut node, 1, 2_000_000_000, &similarity(), &mut out);
    let published = out.take_published();
    assert_eq!(
        published.len(),
        1,
        "the buffered trajectory, now in the world frame"
    );
    let world: Trajectory = from_cdr(&published[0].cdr).unwrap();
    assert_eq!(world.header.frame_id, "world");
    assert!((world.points[0].x - -2.0).abs() < TIME_TOLERANCE_S);
    assert!(published[0].stamp_ns >= 2_000_000_000);

    // Flower 8 at x = -1: inside from x = -1.1 to -0.9, i.e. t = 0.45 .. 0.55 s.
    let r = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 8,
            ..Default::default()
        },
    );
    assert!(r.ok, "{r:?}");
    assert_eq!((r.visit_count, r.visitor_count, r.visits.len()), (1, 1, 1));
    assert!(
        (r.visits[0].t_enter_s - 0.45).abs() < TIME_TOLERANCE_S,
        "{:?}",
        r.visits[0]
    );
    assert!((r.visits[0].t_exit_s - 0.55).abs() < TIME_TOLERANCE_S);
    // The same sphere asked by position, with a larger radius (0.3 m: 0.4 .. 0.6 s... x = -1.3..-0.7 → 0.35 .. 0.65 s).
    let r = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::POSITION,
            position: Point {
                x: -1.0,
                y: 0.0,
                z: 0.0,
            },
            radius_m: 0.3,
            ..Default::default()
        },
    );
    assert!(
        (r.visits[0].duration_s - 0.3).abs() < TIME_TOLERANCE_S,
        "{r:?}"
    );
    // Its ordered visits: flower 8 first, then 5.
    let r = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::TRAJECTORY,
            trajectory_id: 1,
            ..Default::default()
        },
    );
    let order: Vec<u32> = r.visits.iter().map(|v| v.flower_id).collect();
    assert_eq!(order, vec![8, 5]);
    assert_eq!(r.visitor_count, 2);
}

#[test]
fn bad_requests_are_errors_and_empty_results_say_why() {
    let mut node = node();
    let mut out = Outbox::new();
    feed(&mut node, 1, 0, &similarity(), &mut out);
    let none = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 5,
            ..Default::default()
        },
    );
    assert!(
        none.ok && none.visits.is_empty() && none.note.contains("no trajectories"),
        "{none:?}"
    );
    let pass = flight(3, 10.0, -2.0, 2.0, 201);
    feed(&mut node, 0, pass.header.stamp.to_nanos(), &pass, &mut out);

    let unknown = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 99,
            ..Default::default()
        },
    );
    assert!(
        !unknown.ok
            && unknown.error.contains("unknown flower id 99")
            && unknown.error.contains("5, 8"),
        "{unknown:?}"
    );
    for radius_m in [-0.1, f64::NAN, f64::INFINITY] {
        let bad = ask(
            &mut node,
            &QueryVisitsRequest {
                kind: QueryVisitsRequest::FLOWER,
                flower_id: 5,
                radius_m,
                ..Default::default()
            },
        );
        assert!(!bad.ok && bad.error.contains("radius_m"), "{bad:?}");
    }
    let empty_window = QueryVisitsRequest {
        kind: QueryVisitsRequest::FLOWER,
        flower_id: 5,
        has_time_window: true,
        from_s: 3.0,
        to_s: 3.0,
        ..Default::default()
    };
    assert!(ask(&mut node, &empty_window).error.contains("is empty"));
    let kind = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: 7,
            ..Default::default()
        },
    );
    assert!(kind.error.contains("unknown query kind 7"));
    let trajectory = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::TRAJECTORY,
            trajectory_id: 4,
            ..Default::default()
        },
    );
    assert!(trajectory.error.contains("unknown trajectory id 4"));
    // A window before the flight: a known flower without visits is an empty success.
    let early = QueryVisitsRequest {
        kind: QueryVisitsRequest::FLOWER,
        flower_id: 5,
        has_time_window: true,
        from_s: 0.0,
        to_s: 5.0,
        ..Default::default()
    };
    let early = ask(&mut node, &early);
    assert!(
        early.ok && early.visits.is_empty() && early.note.contains("between 0 s and 5 s"),
        "{early:?}"
    );
    assert!(early.mean_visit_s.is_nan());
    // Garbage bytes are a per-request error, not a panic.
    assert!(node.on_request(0, &[0, 1, 0, 0, 1]).is_err());
    assert!(node.on_request(1, &[]).is_err());
}

#[test]
fn the_summary_counts_visits_per_flower_and_trajectory() {
    let mut node = node();
    let mut out = Outbox::new();
    feed(&mut node, 1, 0, &similarity(), &mut out);
    for (id, t0) in [(1, 0.0), (2, 5.0)] {
        let pass = flight(id, t0, -2.0, 2.0, 201);
        feed(&mut node, 0, pass.header.stamp.to_nanos(), &pass, &mut out);
    }
    // A hover near flower 5 that wobbles across the boundary: x = 1.08, 1.12, 1.08 …
    // every 10 ms, so it is out for 10 ms at a time, well under the 0.1 s hysteresis.
    let mut hover = flight(3, 20.0, 0.0, 0.0, 50);
    for (i, p) in hover.points.iter_mut().enumerate() {
        p.x = if i % 2 == 0 { 1.08 } else { 1.12 } - 10.0;
    }
    feed(
        &mut node,
        0,
        hover.header.stamp.to_nanos(),
        &hover,
        &mut out,
    );
    out.take_published();
    node.finish(&mut out).unwrap();
    let published = out.take_published();
    assert_eq!(published.len(), 1);
    let summary: VisitSummary = from_cdr(&published[0].cdr).unwrap();
    assert_eq!(
        summary.visits.len(),
        5,
        "two passes × two flowers + one hover"
    );
    let five = summary.flowers.iter().find(|f| f.id == 5).unwrap();
    assert_eq!((five.visit_count, five.visitor_count), (3, 3));
    let hover_stats = summary
        .trajectories
        .iter()
        .find(|t| t.trajectory_id == 3)
        .unwrap();
    assert_eq!(hover_stats.flower_sequence, vec![5]);
    assert!(!summary.has_ground_plane && hover_stats.mean_altitude_m.is_nan());
    let times: Vec<f64> = summary.visits.iter().map(|v| v.t_enter_s).collect();
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "sorted by entry: {times:?}"
    );
}

#[test]
fn unknown_parameters_and_mismatched_species_fail_at_start_up() {
    let mut params = ParamSet::new();
    params.insert("radius", ParamValue::Double(0.1));
    let node = NodeConfig {
        name: "fv".into(),
        namespace: "/".into(),
        params,
    };
    assert!(VisitsConfig::from_node_config(&node)
        .unwrap_err()
        .to_string()
        .contains("radius"));
    let mut params = ParamSet::new();
    params.insert(
        "detection.species",
        ParamValue::StringArray(vec!["clover".into()]),
    );
    let node = NodeConfig {
        name: "fv".into(),
        namespace: "/".into(),
        params,
    };
    let error = VisitsConfig::from_node_config(&node)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("detection.hue_min_deg has 0 entries"),
        "{error}"
    );
    let mut params = ParamSet::new();
    params.insert("radius_m", ParamValue::Double(-1.0));
    let node = NodeConfig {
        name: "fv".into(),
        namespace: "/".into(),
        params,
    };
    assert!(VisitsConfig::from_node_config(&node).is_err());
}

#[test]
fn the_shipped_params_file_is_valid() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../launch_yaml/params/flower_visits.yaml");
    let file = beeline_runtime::params::ParamsFile::load(&path).unwrap();
    let node = NodeConfig {
        name: "flower_visits".into(),
        namespace: "/".into(),
        params: file.params_for("/flower_visits"),
    };
    let (config, table) = VisitsConfig::from_node_config(&node).unwrap();
    assert_eq!(config.radius_m, 0.10);
    assert!(config.species.is_empty());
    assert!(
        table.params.len() >= 10,
        "the file sets the parameters it documents"
    );
}

#[test]
fn an_insect_lost_on_a_flower_and_found_again_is_one_visit() {
    // Trajectory 1 flies from x = 0 to the flower at x = 1 m and ends there (the insect
    // sits still: no events); trajectory 2 starts there 2 s later and flies on to x = 2.
    let mut node = node();
    let mut out = Outbox::new();
    feed(&mut node, 1, 0, &similarity(), &mut out);
    let arrive = flight(1, 0.0, 0.0, 1.0, 101);
    let leave = flight(2, 3.0, 1.0, 2.0, 101);
    for t in [&arrive, &leave] {
        feed(&mut node, 0, t.header.stamp.to_nanos(), t, &mut out);
    }
    let flower = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 5,
            ..Default::default()
        },
    );
    // Enters 0.1 m before the flower at 1 cm/10 ms (t = 0.9 s), leaves 0.1 m after it on
    // the second flight (t = 3.1 s).
    assert_eq!(flower.visits.len(), 1, "{flower:?}");
    let visit = &flower.visits[0];
    assert_eq!(visit.trajectory_id, 1);
    assert!(
        (visit.t_enter_s - 0.9).abs() < TIME_TOLERANCE_S,
        "{visit:?}"
    );
    assert!((visit.t_exit_s - 3.1).abs() < TIME_TOLERANCE_S, "{visit:?}");
    // A trajectory's own visits are not joined to another's.
    let own = ask(
        &mut node,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::TRAJECTORY,
            trajectory_id: 2,
            ..Default::default()
        },
    );
    assert_eq!(own.visits.len(), 1, "{own:?}");
    assert!((own.visits[0].t_enter_s - 3.0).abs() < TIME_TOLERANCE_S);
    // Switched off, the two stay apart.
    let mut apart = FlowerVisits::with_scene(
        config(&[("rejoin_gap_s", ParamValue::Double(0.0))]),
        Some(parse_flowers(flowers_yaml()).unwrap()),
        Vec::new(),
    );
    feed(&mut apart, 1, 0, &similarity(), &mut out);
    for t in [&arrive, &leave] {
        feed(&mut apart, 0, t.header.stamp.to_nanos(), t, &mut out);
    }
    let split = ask(
        &mut apart,
        &QueryVisitsRequest {
            kind: QueryVisitsRequest::FLOWER,
            flower_id: 5,
            ..Default::default()
        },
    );
    assert_eq!(split.visits.len(), 2, "{split:?}");
}
