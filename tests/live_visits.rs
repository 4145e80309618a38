//! The flower_visits node live: it runs as its own process over DDS, gets world-frame
//! trajectories from a source node in a second process, and this test process calls its
//! `query_visits` service (`beeline_msgs/srv/QueryVisits`) as a ROS 2 client would. Every
//! answer must equal, field for field, the answer of the same node fed the same
//! trajectories in-process (what a replay computes).
//!
//! A `harness = false` test like live_dds: it re-executes itself in a private network
//! namespace (multicast loopback) and starts copies of itself as node processes
//! (`--as-beeline-node PKG EXEC ...`, the same code as `beeline node`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![forbid(unsafe_code)]

#[path = "../nodes/beeline/src/cmd_live.rs"]
#[allow(dead_code)]
mod cmd_live;
#[path = "live_support.rs"]
mod live_support;

use beeline_msgs::ros::{Header, Point, Time};
use beeline_msgs::tracks::{Trajectory, TrajectoryPoint};
use beeline_msgs::visits::{QueryVisitsRequest, QueryVisitsResponse};
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{
    Input, Node, NodeConfig, NodeError, NodeRegistry, Outbox, Port, Production,
};
use beeline_runtime::params::{ParamSet, ParamValue};
use beeline_runtime::RuntimeError;
use clap::Parser;
use live_support::{summary_count, TestProcess, AS_NODE, IN_NETNS};
use ros2_client::{
    Context, ContextOptions, Name, NodeName, NodeOptions, ServiceMapping, ServiceTypeName,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The package of this test's own source node.
const TEST_PACKAGE: &str = "live_visits";
/// Trajectories the source publishes.
const TRAJECTORIES: u32 = 12;
/// Samples per trajectory (one per 10 ms: 6 s of flight each).
const POINTS: usize = 600;
/// Bound on discovery + delivery of the trajectories and on one service answer.
const STEP_TIMEOUT: Duration = Duration::from_secs(30);
/// How often an unanswered request is sent again (discovery of the service may still
/// be under way when the first goes out; a repeated request gets the same answer).
const RESEND_INTERVAL: Duration = Duration::from_millis(500);
/// How long the node may take to stop after SIGTERM (it flushes for at most 5 s).
const STOP_LIMIT: Duration = Duration::from_secs(15);

#[derive(Parser)]
struct AsNode {
    #[command(flatten)]
    node: cmd_live::NodeArgs,
}

fn registry() -> NodeRegistry {
    let mut registry = NodeRegistry::new();
    flower_visits::register(&mut registry);
    registry.register(TEST_PACKAGE, "trajectory_source", |_config| {
        Ok(Box::new(TrajectorySource { next: 0 }) as Box<dyn Node>)
    });
    registry
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some(AS_NODE) {
        let parsed = AsNode::parse_from(
            std::iter::once("beeline-node".to_string()).chain(args[2..].iter().cloned()),
        );
        return match cmd_live::run_node(&parsed.node, &registry()) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("beeline node: error: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    if std::env::var_os(IN_NETNS).is_none() {
        return live_support::reexec_in_netns("live_visits", &args);
    }
    live_support::run_scenarios(&[(
        "service_over_dds_answers_as_the_replay",
        service_over_dds_answers_as_the_replay,
    )])
}

/// Flowers in metres (no registration needed): 1 at (1, 0.15, 0.5), 2 at (-1, 0.3, 0.5),
/// 3 at (0, 2, 0.5), which no flight comes near.
const FLOWERS_YAML: &str = "units: m\nflowers:\n\
    - {id: 1, position: [1.0, 0.15, 0.5], species: clover}\n\
    - {id: 2, position: [-1.0, 0.3, 0.5], species: daisy}\n\
    - {id: 3, position: [0.0, 2.0, 0.5], species: daisy}\n";

/// Flight `k`: from x = +2 to x = -2 m along a gentle wave, 0.012·k m beside flower 1
/// and 0.15 − 0.012·k m beside flower 2 (so the later flights miss flower 1's 10 cm
/// sphere and the earlier ones flower 2's), starting at k seconds.
fn flight(k: u32) -> Trajectory {
    let t0_ns = i64::from(k) * 1_000_000_000;
    let offset_m = 0.012 * f64::from(k);
    let points: Vec<TrajectoryPoint> = (0..POINTS)
        .map(|i| {
            let s = i as f64 / (POINTS - 1) as f64;
            let x = 2.0 - 4.0 * s;
            TrajectoryPoint {
                t_ns: t0_ns + i as i64 * 10_000_000,
                x,
                y: offset_m + 0.15 * (1.0 - (x * std::f64::consts::FRAC_PI_2).cos()),
                z: 0.5 + 0.02 * (7.0 * s).sin(),
                speed_m_s: f64::NAN,
                curvature_per_m: 0.0,
            }
        })
        .collect();
    let end_ns = points.last().map_or(t0_ns, |p| p.t_ns);
    Trajectory {
        header: Header {
            stamp: Time::from_nanos(end_ns),
            frame_id: "world".into(),
        },
        id: 100 + k,
        start_ns: t0_ns,
        end_ns,
        raw_point_count: POINTS as u32,
        points,
    }
}

/// Publishes the flights in stamp order, one per call.
struct TrajectorySource {
    next: u32,
}

impl Node for TrajectorySource {
    fn inputs(&self) -> Vec<Port> {
        Vec::new()
    }

    fn outputs(&self) -> Vec<Port> {
        vec![Port::data::<Trajectory>("trajectories")]
    }

    fn on_input(&mut self, input: Input<'_>, _out: &mut Outbox) -> Result<(), NodeError> {
        Err(NodeError::new(
            "unexpected input",
            format!(
                "trajectory_source has no inputs, got one on port {}",
                input.port
            ),
        ))
    }

    fn produce(&mut self, out: &mut Outbox) -> Result<Production, NodeError> {
        if self.next >= TRAJECTORIES {
            return Ok(Production::Exhausted);
        }
        let trajectory = flight(self.next);
        out.publish(0, trajectory.end_ns, &trajectory)?;
        self.next += 1;
        Ok(if self.next >= TRAJECTORIES {
            Production::Exhausted
        } else {
            Production::More
        })
    }
}

// ros2-client's clients need `ros2_client::Message` types; these wrappers give the
// service's types that trait without changing their CDR.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
struct Request(QueryVisitsRequest);
impl ros2_client::Message for Request {}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
struct Response(QueryVisitsResponse);
impl ros2_client::Message for Response {}

/// The requests asked both ways: every kind, windows, a radius override, and errors.
fn requests() -> Vec<QueryVisitsRequest> {
    let flower = |id: u32| QueryVisitsRequest {
        kind: QueryVisitsRequest::FLOWER,
        flower_id: id,
        ..Default::default()
    };
    vec![
        flower(1),
        flower(2),
        QueryVisitsRequest {
            has_time_window: true,
            from_s: 3.5,
            to_s: 6.0,
            ..flower(1)
        },
        QueryVisitsRequest {
            radius_m: 0.05,
            ..flower(2)
        },
        // Known, never visited: an empty answer that says why.
        flower(3),
        QueryVisitsRequest {
            kind: QueryVisitsRequest::POSITION,
            position: Point {
                x: 0.0,
                y: 0.0,
                z: 0.5,
            },
            radius_m: 0.2,
            ..Default::default()
        },
        QueryVisitsRequest {
            kind: QueryVisitsRequest::TRAJECTORY,
            trajectory_id: 102,
            ..Default::default()
        },
        // Errors: an unknown flower, a NaN radius, an empty window.
        flower(99),
        QueryVisitsRequest {
            radius_m: f64::NAN,
            ..flower(1)
        },
        QueryVisitsRequest {
            has_time_window: true,
            from_s: 5.0,
            to_s: 5.0,
            ..flower(1)
        },
    ]
}

fn node_params(flowers_file: &Path) -> Vec<(String, ParamValue)> {
    vec![(
        "flowers_file".to_string(),
        ParamValue::String(flowers_file.display().to_string()),
    )]
}

/// The answers of the node fed in-process, as a replay runs it.
fn replay_answers(flowers_file: &Path) -> Result<Vec<QueryVisitsResponse>, String> {
    let mut params = ParamSet::new();
    for (name, value) in node_params(flowers_file) {
        params.insert(name, value);
    }
    let config = NodeConfig {
        name: "flower_visits".into(),
        namespace: "/".into(),
        params,
    };
    let mut node = registry()
        .build("flower_visits", "flower_visits", &config)
        .map_err(|e| e.to_string())?;
    let mut out = Outbox::new();
    for k in 0..TRAJECTORIES {
        let trajectory = flight(k);
        let cdr = to_cdr(&trajectory).map_err(|e| e.to_string())?;
        node.on_input(
            Input {
                port: 0,
                stamp_ns: trajectory.end_ns,
                cdr: &cdr,
            },
            &mut out,
        )
        .map_err(|e| e.to_string())?;
    }
    requests()
        .iter()
        .map(|request| {
            let cdr = to_cdr(request).map_err(|e| e.to_string())?;
            let answer = node.on_request(0, &cdr).map_err(|e| e.to_string())?;
            from_cdr(&answer).map_err(|e| e.to_string())
        })
        .collect()
}

/// A ROS 2 client of `service` on domain 0 (the namespace isolates it).
struct Client {
    _context: Context,
    _node: ros2_client::Node,
    client: ros2_client::Client<Request, Response>,
}

fn client(service: &str) -> Result<Client, RuntimeError> {
    let dds = |what: &str, reason: String| RuntimeError::LiveDds {
        node: "live_visits client".to_string(),
        what: what.to_string(),
        reason,
    };
    let context = Context::with_options(ContextOptions::new().domain_id(0))
        .map_err(|e| dds("DDS participant", e.to_string()))?;
    let name = NodeName::new("/", &format!("live_visits_client_{}", std::process::id()))
        .map_err(|e| dds("ROS 2 node name", e.to_string()))?;
    let mut node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| dds("ROS 2 node", e.to_string()))?;
    let qos = ros2_client::QosProfile::publisher_default()
        .history(ros2_client::qos::History::KeepLast { depth: 10 });
    let service_name = Name::parse(service).map_err(|e| dds("service name", e.to_string()))?;
    let client = node
        .create_client::<Request, Response>(
            ServiceMapping::Enhanced,
            &service_name,
            &ServiceTypeName::new("beeline_msgs", "QueryVisits"),
            qos.clone(),
            qos,
        )
        .map_err(|e| dds("service client", e.to_string()))?;
    Ok(Client {
        _context: context,
        _node: node,
        client,
    })
}

impl Client {
    /// Sends `request` (again every [`RESEND_INTERVAL`]) until its answer comes.
    fn call(&self, request: &QueryVisitsRequest) -> Result<QueryVisitsResponse, String> {
        let deadline = Instant::now() + STEP_TIMEOUT;
        while Instant::now() < deadline {
            let sent = self
                .client
                .send_request(Request(request.clone()))
                .map_err(|e| format!("send: {e}"))?;
            let resend_at = Instant::now() + RESEND_INTERVAL;
            while Instant::now() < resend_at.min(deadline) {
                match self.client.receive_response() {
                    Ok(Some((id, Response(response)))) if id == sent => return Ok(response),
                    Ok(_) => std::thread::sleep(Duration::from_millis(5)),
                    Err(e) => return Err(format!("receive: {e}")),
                }
            }
        }
        Err(format!(
            "no answer to {request:?} within {} s",
            STEP_TIMEOUT.as_secs()
        ))
    }
}

/// Same answers, compared as CDR bytes (NaN means and times compare equal as bits).
fn same(a: &QueryVisitsResponse, b: &QueryVisitsResponse) -> Result<bool, String> {
    Ok(to_cdr(a).map_err(|e| e.to_string())? == to_cdr(b).map_err(|e| e.to_string())?)
}

fn service_over_dds_answers_as_the_replay() -> Result<(), String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let flowers_file = dir.path().join("flowers.yaml");
    std::fs::write(&flowers_file, FLOWERS_YAML).map_err(|e| e.to_string())?;
    let expected = replay_answers(&flowers_file)?;
    // The scene must exercise the comparison: visits to both visited flowers, several
    // flights missing them, an empty answer and errors.
    let visits_of = |i: usize| expected[i].visits.len();
    if !(visits_of(0) > 2 && visits_of(0) < TRAJECTORIES as usize && visits_of(1) > 2) {
        return Err(format!(
            "the scene does not exercise the comparison: {} and {} visits to flowers 1 and 2",
            visits_of(0),
            visits_of(1)
        ));
    }
    let windowed = visits_of(2) > 0 && visits_of(2) < visits_of(0);
    let errors = [7, 8, 9]
        .iter()
        .all(|&i| !expected[i].ok && !expected[i].error.is_empty());
    if !windowed || !errors || !expected[4].ok || !expected[4].visits.is_empty() {
        return Err(format!(
            "unexpected replay answers: window {} of {} visits; {:?}; {:?}",
            visits_of(2),
            visits_of(0),
            expected[4],
            &expected[7..]
        ));
    }

    let name = format!("visits_{}", std::process::id());
    let node_arg = format!("__node:={name}");
    let flowers_arg = format!("flowers_file:={}", flowers_file.display());
    let mut visits = TestProcess::node(
        "flower_visits/flower_visits",
        &[
            "--keep-running",
            "--ros-args",
            "-r",
            &node_arg,
            "-p",
            &flowers_arg,
        ],
    )?;
    let mut source = TestProcess::node(
        &format!("{TEST_PACKAGE}/trajectory_source"),
        &[
            "--speed",
            "0",
            "--wait-for-subscribers",
            "1",
            "--ros-args",
            "-r",
            "__node:=trajectory_source",
        ],
    )?;
    let (ok, source_out, source_err) = source.wait(STEP_TIMEOUT)?;
    let published = summary_count(&source_out, "/trajectories", "published");
    if !ok || published != Some(u64::from(TRAJECTORIES)) {
        let (_, out, err) = visits.wait(Duration::from_secs(1))?;
        return Err(format!(
            "the source published {published:?} of {TRAJECTORIES}\n{source_out}\n{source_err}\n--- visits\n{out}\n{err}"
        ));
    }
    // The node has every trajectory when its counters say so.
    let deadline = Instant::now() + STEP_TIMEOUT;
    loop {
        let status = beeline_runtime::live::call_get_status(
            0,
            &format!("/{name}"),
            "/trajectories",
            STEP_TIMEOUT,
        )
        .map_err(|e| format!("get_status: {e}"))?;
        let received: u64 = status.topics.iter().map(|t| t.received).sum();
        if received >= u64::from(TRAJECTORIES) {
            break;
        }
        if Instant::now() >= deadline {
            let (_, out, err) = visits.wait(Duration::from_secs(1))?;
            return Err(format!(
                "the node received {received} of {TRAJECTORIES} trajectories\n{out}\n{err}"
            ));
        }
        std::thread::sleep(Duration::from_millis(100));
    }

    let client = client("/query_visits").map_err(|e| e.to_string())?;
    let mut mismatches = Vec::new();
    for (request, replay) in requests().iter().zip(&expected) {
        let live = client.call(request)?;
        if !same(&live, replay)? {
            mismatches.push(format!(
                "request {request:?}\n  live   {live:?}\n  replay {replay:?}"
            ));
        }
    }
    drop(client);

    let stopped_at = Instant::now();
    visits.terminate();
    let (_, out, err) = visits.wait(STOP_LIMIT)?;
    if !mismatches.is_empty() {
        return Err(format!(
            "live answers differ from the replay's:\n{}\n--- visits\n{out}\n{err}",
            mismatches.join("\n")
        ));
    }
    if !out.contains(&format!("summary node=/{name} reason=Requested")) {
        return Err(format!(
            "the node did not stop cleanly on SIGTERM within {:.1} s\n{out}\n{err}",
            stopped_at.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}
