//! The flower-visit service (`query_visits`) as a DDS client reaches it: any request
//! bytes give a response or an error, never a panic. The node holds two flowers (in
//! metres) and one trajectory through the first; a decoded response that is `ok` has
//! finite, ordered visits.
#![no_main]

use beeline_msgs::ros::{Header, Time};
use beeline_msgs::tracks::{Trajectory, TrajectoryPoint};
use beeline_msgs::visits::QueryVisitsResponse;
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, Node, NodeConfig, Outbox};
use beeline_runtime::params::ParamSet;
use flower_visits::core::flowers::parse_flowers;
use flower_visits::{FlowerVisits, VisitsConfig};
use libfuzzer_sys::fuzz_target;
use std::sync::Mutex;

const FLOWERS: &str = "units: m\nflowers:\n- {id: 5, position: [1.0, 0.0, 0.0], species: clover}\n- {id: 8, position: [-1.0, 0.0, 0.0], species: daisy}\n";

/// A flight along x from -0.5 to 2 m through flower 5, in the world frame.
fn flight() -> Trajectory {
    let n = 251;
    let points: Vec<TrajectoryPoint> = (0..n)
        .map(|i| TrajectoryPoint {
            t_ns: i64::from(i) * 10_000_000,
            x: -0.5 + 0.01 * f64::from(i),
            y: 0.0,
            z: 0.0,
            speed_m_s: 1.0,
            curvature_per_m: 0.0,
        })
        .collect();
    Trajectory {
        header: Header { stamp: Time::from_nanos(2_500_000_000), frame_id: "world".into() },
        id: 3,
        start_ns: 0,
        end_ns: 2_500_000_000,
        raw_point_count: n as u32,
        points,
    }
}

fn node() -> FlowerVisits {
    let config = NodeConfig { name: "flower_visits".into(), namespace: "/".into(), params: ParamSet::new() };
    let (config, _) = VisitsConfig::from_node_config(&config).expect("default parameters are valid");
    let flowers = parse_flowers(FLOWERS).expect("the fixed flowers parse");
    let mut node = FlowerVisits::with_scene(config, Some(flowers), Vec::new());
    let cdr = to_cdr(&flight()).expect("the fixed flight encodes");
    let mut out = Outbox::new();
    node.on_input(Input { port: 0, stamp_ns: 2_500_000_000, cdr: &cdr }, &mut out)
        .expect("the fixed flight is accepted");
    node
}

static NODE: Mutex<Option<FlowerVisits>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut guard = NODE.lock().unwrap_or_else(|p| p.into_inner());
    let node = guard.get_or_insert_with(node);
    let Some((&service, request)) = data.split_first() else {
        return;
    };
    let Ok(reply) = node.on_request(usize::from(service % 2), request) else {
        return;
    };
    let response: QueryVisitsResponse = from_cdr(&reply).expect("the node's reply decodes");
    if response.ok {
        assert!(response.error.is_empty());
        for v in &response.visits {
            assert!(v.t_enter_s.is_finite() && v.t_exit_s.is_finite(), "{v:?}");
            assert!(v.t_enter_s <= v.t_exit_s, "{v:?}");
        }
    } else {
        assert!(!response.error.is_empty(), "a failed answer says why");
    }
});
