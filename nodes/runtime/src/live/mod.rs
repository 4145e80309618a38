//! The live shell: runs ONE node in this process as a ROS 2 node over DDS
//! (ros2-client on RustDDS), interoperating with other vendors on the same domain.
//!
//! * One DDS reader per input port and one writer per output port, on `rt/<topic>`
//!   with the ROS 2 type name `<pkg>::msg::dds_::<Name>_`. Messages stay CDR bytes
//!   end to end ([`raw`]): what the node published goes on the wire as it is, and what
//!   arrives is handed to the node as it came.
//! * A taker thread takes every input reader's samples as they come (RustDDS would
//!   evict what is not taken, see `InputTaker`); they feed ONE sequential loop that
//!   calls [`Node::on_input`] in arrival order (or the replay's stamp order). What waits
//!   for the node is bounded ([`LiveOptions::input_backlog_max_bytes`],
//!   [`flow::InputBacklog`]): beyond it new data samples are dropped and counted per
//!   input topic ("input backlog full on TOPIC"). A source node (no inputs) is driven by [`Node::produce`], paced against
//!   its stamps at `speed` × real time: this loop is the only place a clock is read.
//! * Flow control ([`flow`]): a writer waits for its readers' acknowledgements after
//!   every [`LiveOptions::ack_budget_bytes`], so a flat-out publisher cannot overrun
//!   a reader's socket; every gap in a writer's sequence numbers is counted as lost
//!   and logged.
//! * `<node>/get_status` (`beeline_msgs/srv/GetNodeStatus`) answers the counters,
//!   `/beeline/diagnostics` gets them periodically and at shutdown, log lines go to
//!   stderr and `/rosout`, and the node's own services are served with opaque CDR.
//! * On a stop request (SIGINT/SIGTERM through [`install_stop_signals`]), or when
//!   every input's publishers are gone, the node's [`Node::finish`] output is
//!   published and acknowledged before [`run`] returns.

pub mod flow;
pub mod raw;
pub mod recorder;

use crate::node::{Durability, Input, Node, NodeConfig, Outbox, Port, Production, Published};
use crate::RuntimeError;
use beeline_msgs::beeline::{
    DropCount, GetNodeStatusRequest, GetNodeStatusResponse, NodeDiagnostics, TopicCount,
};
use beeline_msgs::ros::{Header, Time};
use beeline_msgs::to_cdr;
use flow::{
    AckWindow, ArrivalQueue, InputBacklog, MergeStep, Pacer, SequenceGaps, SequenceStep, StampMerge,
};
use raw::{OpaqueBody, RawCdr, RawCdrAdapter};
use ros2_client::{
    log::LogLevel, rosout, Context, ContextOptions, Name, NodeName, NodeOptions, QosProfile,
    Server, ServiceMapping, ServiceTypeName,
};
use rustdds::{
    no_key::{DataWriter, SimpleDataReader},
    policy, DataWriterStatus, DomainParticipant, QosPolicies, QosPolicyBuilder, StatusEvented,
    TopicKind,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The topic every node's shell publishes its counters on.
pub const DIAGNOSTICS_TOPIC: &str = beeline_msgs::topics::DIAGNOSTICS;

/// How the shell runs a node. [`LiveOptions::default`] is what `beeline node` uses.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The DDS domain (the CLI reads `ROS_DOMAIN_ID`; ros2-client does not).
    pub domain_id: u16,
    /// Pacing of source nodes: messages go out at `speed` × real time of their stamps;
    /// 0 is as fast as possible.
    pub speed: f64,
    /// Period of the `/beeline/diagnostics` message.
    pub diagnostics_period_ms: u64,
    /// A writer waits for all its readers' acknowledgements after writing this many
    /// bytes (see [`flow`]); keep it well below the readers' UDP receive buffer.
    pub ack_budget_bytes: usize,
    /// ... and after this many messages, whatever their size.
    pub ack_budget_messages: usize,
    /// How long one wait for acknowledgements lasts before it is logged and retried.
    pub ack_wait_ms: u64,
    /// After waiting this long in all for one window's acknowledgements, the writer
    /// stops waiting (counted as "gave up waiting for acknowledgements on TOPIC") and
    /// writes on without waiting until its readers have acknowledged everything
    /// again. A killed reader stays matched until its participant's lease expires
    /// (50 s in RustDDS 0.15) and never acknowledges; without this its writer, and
    /// everything upstream of it, would stand still that long. At least
    /// `ack_wait_ms`. The default, 20 s, is well above what a live but starved reader
    /// takes on a loaded machine (5 s was passed once in a CI rehearsal at load 10, with
    /// nothing lost) and well below the lease.
    pub ack_give_up_ms: u64,
    /// Print `progress topic=T received=N before_first=M` on stdout for every input
    /// at each diagnostics period and at the end (the launcher reads them to report what a node that died
    /// had handled).
    pub progress_lines: bool,
    /// A node starts publishing (a source: producing) only when each of its outputs
    /// has this many matched subscribers (0: start at once, as ROS 2 publishers do).
    pub wait_for_subscribers: usize,
    /// Give up waiting for subscribers after this long and fail.
    pub wait_for_subscribers_timeout_ms: u64,
    /// Stop (finish the node) once every input topic had a publisher and none is left.
    pub exit_when_inputs_close: bool,
    /// How long the shutdown waits for readers to acknowledge the last messages.
    pub shutdown_flush_ms: u64,
    /// How many received samples RustDDS keeps per input topic (RESOURCE_LIMITS
    /// max_samples of the reader). RustDDS acknowledges a sample once it is in this
    /// cache and evicts the oldest beyond the limit *whether or not the node has taken
    /// it*, so this is how far the shell's taker thread may fall behind its readers
    /// (a descheduled process; the node's handling of a message does not hold it)
    /// before a sample is lost. The cache always holds the newest this-many samples: memory is this times
    /// the message size.
    pub reader_cache_samples: usize,
    /// Hand the inputs over in the replay's order ([`flow::StampMerge`]): latched
    /// inputs first, data inputs merged by stamp once every open one has a message
    /// waiting. Off: arrival order (what a recorder wants: its bag is ordered by
    /// stamp anyway, and it must not wait on its sparse topics).
    pub stamp_order: bool,
    /// With `stamp_order`, how long an open input may stay silent while others have
    /// messages waiting before they are handed out of stamp order (counted as the drop
    /// reason "stopped waiting for a silent input"; it is waited for again once it
    /// speaks).
    pub stamp_order_wait_ms: u64,
    /// Per output topic: how many matched subscribers it needs before the node
    /// publishes (or a source produces) anything; the larger of this and
    /// `wait_for_subscribers` counts.
    pub subscribers_wanted: BTreeMap<String, usize>,
    /// The most bytes of received samples the shell holds for the node (taken from
    /// the readers, not yet handed over; each charged its CDR body plus
    /// [`flow::BACKLOG_OVERHEAD_BYTES`]). Beyond it a new data sample is dropped and
    /// counted as "input backlog full on TOPIC" (see [`flow::InputBacklog`] for why the
    /// newest); latched samples are always kept. At least
    /// [`MIN_INPUT_BACKLOG_BYTES`].
    pub input_backlog_max_bytes: usize,
}

/// The smallest [`LiveOptions::input_backlog_max_bytes`]: one default event packet
/// (the driver's `packet_bytes` default is well below) and its neighbours must fit.
pub const MIN_INPUT_BACKLOG_BYTES: usize = 1 << 20;

/// The default [`LiveOptions::input_backlog_max_bytes`]: 256 MiB, a quarter of the
/// 1 GB a calm session's whole run may take (DESIGN.md §4); at the simulator's
/// default scene (1.6 MB/s per camera) a stage may fall behind by over a minute
/// of both cameras before it drops anything.
pub const DEFAULT_INPUT_BACKLOG_BYTES: usize = 256 << 20;

impl LiveOptions {
    /// Checks the options a user can set; `node` names the node in the error.
    pub fn validate(&self, node: &str) -> Result<(), RuntimeError> {
        if self.input_backlog_max_bytes < MIN_INPUT_BACKLOG_BYTES {
            return Err(RuntimeError::ParamOutOfRange {
                node: node.to_string(),
                name: "input_backlog_max_bytes".to_string(),
                value: self.input_backlog_max_bytes.to_string(),
                allowed: format!(">= {MIN_INPUT_BACKLOG_BYTES}"),
                unit: " bytes".to_string(),
            });
        }
        if self.ack_give_up_ms < self.ack_wait_ms {
            return Err(RuntimeError::ParamOutOfRange {
                node: node.to_string(),
                name: "ack_give_up_ms".to_string(),
                value: self.ack_give_up_ms.to_string(),
                allowed: format!(">= ack_wait_ms = {}", self.ack_wait_ms),
                unit: " ms".to_string(),
            });
        }
        if !(self.speed.is_finite() && self.speed >= 0.0) {
            return Err(RuntimeError::ParamOutOfRange {
                node: node.to_string(),
                name: "speed".to_string(),
                value: self.speed.to_string(),
                allowed: "finite and >= 0 (0: as fast as possible)".to_string(),
                unit: String::new(),
            });
        }
        Ok(())
    }
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            domain_id: 0,
            speed: 1.0,
            diagnostics_period_ms: 1000,
            // A quarter of the 4 MiB `net.core.rmem_max` of a default Linux: the
            // kernel charges roughly twice the payload per datagram, and other
            // writers may share the reader's socket.
            ack_budget_bytes: 1 << 20,
            // Measured: with 4 KiB messages and 256 in flight the RustDDS 0.15 reader
            // lost samples for good; 32 was lossless (see the report in BENCHMARKS.md).
            ack_budget_messages: 32,
            ack_wait_ms: 2000,
            // Two and a half ack waits: far beyond the acknowledgement delay of a live
            // reader on a loaded machine (its RustDDS thread acknowledges, not the
            // node), short beside a 50 s lease.
            ack_give_up_ms: 20_000,
            progress_lines: false,
            wait_for_subscribers: 0,
            wait_for_subscribers_timeout_ms: 30_000,
            exit_when_inputs_close: true,
            shutdown_flush_ms: 5000,
            // RustDDS's own default is 64, which a flat-out writer of 2 KiB messages
            // (thousands per second) overran within a scheduling hiccup of the reading
            // process on a loaded 2-core machine (measured: 3 to 30 of 200 lost); 256
            // covers 4× longer, and holds at most 256 MiB of 1 MiB event packets.
            reader_cache_samples: 256,
            stamp_order: true,
            // Far longer than a scheduling hiccup or a busy stage's one message, short
            // enough that a dead publisher does not hold a node for long.
            stamp_order_wait_ms: 5000,
            subscribers_wanted: BTreeMap::new(),
            input_backlog_max_bytes: DEFAULT_INPUT_BACKLOG_BYTES,
        }
    }
}

/// The resolved (namespace + remaps applied) names of a node's ports, in the order of
/// [`Node::inputs`], [`Node::outputs`] and [`Node::services`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ResolvedNames {
    /// Absolute input topic names.
    pub inputs: Vec<String>,
    /// Absolute output topic names.
    pub outputs: Vec<String>,
    /// Absolute service names.
    pub services: Vec<String>,
}

/// Why [`run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// A stop was requested (SIGINT/SIGTERM).
    Requested,
    /// Every input topic had publishers and all of them are gone.
    InputsClosed,
    /// The source node has nothing more to produce.
    Exhausted,
}

/// What a live run did.
#[derive(Debug, Clone)]
pub struct LiveSummary {
    /// Why it stopped.
    pub reason: StopReason,
    /// The final counters (as last published on `/beeline/diagnostics`).
    pub diagnostics: NodeDiagnostics,
    /// The most bytes the input backlog held at once (0 for a source).
    pub backlog_peak_bytes: usize,
    /// Per input topic: how many samples its writers had sent before the first this
    /// process got from each ([`SequenceGaps::before_first`]).
    pub before_first: Vec<(String, u64)>,
}

/// Registers SIGINT and SIGTERM to set the returned flag, which [`run`] polls.
pub fn install_stop_signals() -> Result<Arc<AtomicBool>, RuntimeError> {
    let stop = Arc::new(AtomicBool::new(false));
    for (signal, name) in [
        (signal_hook::consts::SIGINT, "SIGINT"),
        (signal_hook::consts::SIGTERM, "SIGTERM"),
    ] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).map_err(|source| {
            RuntimeError::LiveSignal {
                signal: name,
                reason: source.to_string(),
            }
        })?;
    }
    Ok(stop)
}

/// The DDS topic name of an absolute ROS 2 topic name (`/left/events` →
/// `rt/left/events`).
pub fn dds_topic_name(ros_topic: &str) -> String {
    format!("rt/{}", ros_topic.trim_start_matches('/'))
}

/// The QoS of a data topic, the same for writers and readers so that they match, and
/// compatible with ROS 2's reliable profiles of other vendors.
pub fn data_qos(durability: Durability) -> QosPolicies {
    data_qos_builder(durability).build()
}

/// [`data_qos`] for an input: the same, and RESOURCE_LIMITS max_samples of
/// `reader_cache_samples` for the topic cache of this process (see
/// [`LiveOptions::reader_cache_samples`]). Resource limits are not matched between
/// writers and readers, so this changes nothing for the peers.
pub fn input_qos(durability: Durability, reader_cache_samples: usize) -> QosPolicies {
    let samples = i32::try_from(reader_cache_samples.max(1)).unwrap_or(i32::MAX);
    data_qos_builder(durability)
        .resource_limits(policy::ResourceLimits {
            max_samples: samples,
            max_instances: 1,
            max_samples_per_instance: samples,
        })
        .build()
}

fn data_qos_builder(durability: Durability) -> QosPolicyBuilder {
    let reliable = policy::Reliability::Reliable {
        // The shell's own byte window keeps a writer far below RustDDS's sample
        // window; this only bounds a write when something is badly stuck.
        max_blocking_time: rustdds::Duration::from_secs(10),
    };
    let builder = QosPolicyBuilder::new().reliability(reliable);
    match durability {
        Durability::Volatile => builder
            .durability(policy::Durability::Volatile)
            .history(policy::History::KeepAll),
        Durability::TransientLocal => builder
            .durability(policy::Durability::TransientLocal)
            // Deep keep-last: a late subscriber gets every calibration message of
            // a small graph, and the writer's memory stays bounded.
            .history(policy::History::KeepLast {
                depth: LATCHED_DEPTH,
            }),
    }
}

/// How long a stopping node keeps its acknowledged writers alive so that readers can
/// take their last samples (a beeline shell takes them on its own thread, see
/// `InputTaker`, so this covers a descheduled process; other vendors' readers may
/// take later).
const WRITER_LINGER_MS: u64 = 500;

/// How long a stopping node leaves discovery to announce that its readers and writers
/// are gone (a few SEDP messages on the loopback or a LAN).
const LEAVE_ANNOUNCE_MS: u64 = 200;

/// How many messages a transient-local writer keeps for late subscribers.
pub const LATCHED_DEPTH: i32 = 100;

// ros2-client's service servers need `ros2_client::Message` types; these wrappers
// give our service types that trait without changing their CDR.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
struct StatusRequest(GetNodeStatusRequest);
impl ros2_client::Message for StatusRequest {}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
struct StatusResponse(GetNodeStatusResponse);
impl ros2_client::Message for StatusResponse {}

/// The counters behind `/beeline/diagnostics` and `get_status`.
#[derive(Debug, Default)]
struct Counters {
    inputs: Vec<(String, u64, SequenceGaps)>,
    outputs: Vec<(String, u64)>,
    drops: BTreeMap<String, u64>,
    latest_stamp_ns: i64,
}

impl Counters {
    fn topics(&self, only: &str) -> Vec<TopicCount> {
        let mut by_topic: BTreeMap<&str, TopicCount> = BTreeMap::new();
        for (topic, received, gaps) in &self.inputs {
            let entry = by_topic.entry(topic).or_insert_with(|| TopicCount {
                topic: topic.clone(),
                ..TopicCount::default()
            });
            entry.received += received;
            entry.lost += gaps.lost();
        }
        for (topic, published) in &self.outputs {
            let entry = by_topic.entry(topic).or_insert_with(|| TopicCount {
                topic: topic.clone(),
                ..TopicCount::default()
            });
            entry.published += published;
        }
        by_topic
            .into_values()
            .filter(|t| only.is_empty() || t.topic == only)
            .collect()
    }

    fn drops(&self) -> Vec<DropCount> {
        self.drops
            .iter()
            .map(|(reason, count)| DropCount {
                reason: reason.clone(),
                count: *count,
            })
            .collect()
    }

    fn count_drop(&mut self, reason: &str, count: u64) {
        *self.drops.entry(reason.to_string()).or_insert(0) += count;
    }

    fn saw_stamp(&mut self, stamp_ns: i64) {
        self.latest_stamp_ns = self.latest_stamp_ns.max(stamp_ns);
    }
}

/// Log lines: stderr (the launcher prefixes them with the node name) and `/rosout`.
struct Logger {
    node: String,
    rosout: ros2_client::NodeLoggingHandle,
}

impl Logger {
    fn log(&self, level: LogLevel, message: &str) {
        let tag = match level {
            LogLevel::Fatal | LogLevel::Error => "ERROR",
            LogLevel::Warn => "WARN",
            LogLevel::Info => "INFO",
            LogLevel::Debug => "DEBUG",
        };
        eprintln!("[{tag}] [{}] {message}", self.node);
        rosout!(self.rosout, level, "{}", message);
    }
}

struct OutputWriter {
    topic: String,
    writer: DataWriter<RawCdr, RawCdrAdapter>,
    window: AckWindow,
    /// Matched readers, from the writer's publication-matched statuses.
    matched: usize,
    /// Since a wait for acknowledgements was given up, until they all came again.
    stalled: bool,
}

impl OutputWriter {
    /// Reads the writer's pending status events; returns the matched reader count.
    fn refresh_matched(&mut self) -> usize {
        while let Some(status) = self.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = status {
                self.matched = usize::try_from(current.count()).unwrap_or(0);
            }
        }
        self.matched
    }
}

type InputDataReader = SimpleDataReader<RawCdr, RawCdrAdapter>;

struct InputReader {
    topic: String,
    dds_topic: String,
    had_publisher: bool,
    /// Whether discovery listed a publisher at the last check.
    present: bool,
    /// Whether the topic is transient-local (latched).
    latched: bool,
    /// Whether the message type starts with a `std_msgs/Header` (the stamp source).
    has_header: bool,
}

/// What the taker thread hands the shell's loop: a sample taken from input `port`
/// (with its receive time, for [`ArrivalQueue`]), or why one could not be taken.
enum Taken {
    Sample {
        received_ticks: u64,
        arrival: Arrival,
    },
    Undecodable {
        port: usize,
        reason: String,
    },
}

/// The thread that takes every input reader's samples as soon as they come, whatever
/// the node is doing.
///
/// Why a thread: RustDDS acknowledges a sample as soon as it is in the reader's topic
/// cache, and evicts the oldest beyond RESOURCE_LIMITS max_samples whether or not it
/// was taken; and a departed writer's untaken samples are forgotten. A loop that takes
/// only between two messages it hands the node therefore loses whatever the cache
/// cannot hold while one slow message is handled (stereo_depth in a debug build spends
/// seconds on one packet while its inputs come at thousands per second), and the
/// writer, acknowledged, never slows down. Taking on this thread keeps the cache nearly
/// empty; the samples wait in the shell instead, within the [`InputBacklog`] bound that
/// this thread applies before it passes a sample on.
struct InputTaker {
    stop: Arc<AtomicBool>,
    samples: std::sync::mpsc::Receiver<Taken>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl InputTaker {
    /// Takes `readers` (with, per port, whether it is latched) into `intake`.
    fn start(
        readers: Vec<(InputDataReader, bool)>,
        intake: Arc<Mutex<Intake>>,
        node: &str,
    ) -> Result<InputTaker, RuntimeError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (sender, samples) = std::sync::mpsc::channel();
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("input-taker".to_string())
            .spawn(move || take_until_stopped(&readers, &intake, &sender, &thread_stop))
            .map_err(|source| RuntimeError::LiveDds {
                node: node.to_string(),
                what: "input taker thread".to_string(),
                reason: source.to_string(),
            })?;
        Ok(InputTaker {
            stop,
            samples,
            thread: Some(thread),
        })
    }

    /// Stops the thread, which deletes the readers (the participant must still run).
    fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                eprintln!("[ERROR] input taker thread panicked");
            }
        }
    }
}

impl Drop for InputTaker {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The taker thread's loop (see [`InputTaker`]): every reader in turn, up to a batch
/// each so that one busy topic cannot starve the others, until `stop` is set or the
/// shell's end of the channel is gone. A sample the intake's backlog refuses is
/// dropped here (and counted there).
fn take_until_stopped(
    readers: &[(InputDataReader, bool)],
    intake: &Mutex<Intake>,
    sender: &std::sync::mpsc::Sender<Taken>,
    stop: &AtomicBool,
) {
    while !stop.load(Ordering::SeqCst) {
        let mut taken = 0;
        for (port, (reader, latched)) in readers.iter().enumerate() {
            reader.drain_read_notifications();
            for _ in 0..TAKE_BATCH {
                let item = match reader.try_take_one() {
                    Ok(Some(change)) => Taken::Sample {
                        received_ticks: change.receive_instant.to_ticks(),
                        arrival: Arrival {
                            port,
                            writer: guid_bytes(change.writer_guid),
                            sequence: i64::from(change.sequence_number),
                            message: change.sample,
                        },
                    },
                    Ok(None) => break,
                    Err(e) => Taken::Undecodable {
                        port,
                        reason: e.to_string(),
                    },
                };
                let undecodable = matches!(item, Taken::Undecodable { .. });
                if let Taken::Sample { arrival, .. } = &item {
                    let body_bytes = arrival.message.body.len();
                    let admitted = lock_intake(intake).take(
                        port,
                        arrival.writer,
                        arrival.sequence,
                        body_bytes,
                        *latched,
                    );
                    if !admitted {
                        taken += 1;
                        continue;
                    }
                }
                if sender.send(item).is_err() {
                    return;
                }
                taken += 1;
                if undecodable {
                    break;
                }
            }
        }
        if taken == 0 {
            std::thread::sleep(POLL_INTERVAL);
        }
    }
}

/// What the taker thread shares with the node loop: the bound on what waits for the
/// node, and every input's sequence accounting. Sequence numbers are observed here, at
/// the take, in each writer's order, so a sample dropped for the bound is counted once
/// (as a backlog drop) and not again as a gap in what reaches the node.
#[derive(Debug)]
struct Intake {
    backlog: InputBacklog,
    gaps: Vec<SequenceGaps>,
    /// Gaps not yet logged by the node loop: (port, missing, sequence, writer); at
    /// most [`GAP_REPORTS_KEPT`] (the counts are always complete).
    gap_reports: Vec<(usize, u64, i64, [u8; 16])>,
}

/// How many unlogged gap reports [`Intake`] keeps between two looks of the loop.
const GAP_REPORTS_KEPT: usize = 64;

impl Intake {
    fn new(max_bytes: usize, ports: usize) -> Self {
        Intake {
            backlog: InputBacklog::new(max_bytes, ports),
            gaps: vec![SequenceGaps::new(); ports],
            gap_reports: Vec::new(),
        }
    }

    /// A sample taken from input `port`: its sequence is accounted for, then the
    /// backlog takes it (true) or drops it (false).
    fn take(
        &mut self,
        port: usize,
        writer: [u8; 16],
        sequence: i64,
        body_bytes: usize,
        latched: bool,
    ) -> bool {
        if let Some(gaps) = self.gaps.get_mut(port) {
            if let SequenceStep::Gap { missing } = gaps.observe(writer, sequence) {
                if self.gap_reports.len() < GAP_REPORTS_KEPT {
                    self.gap_reports.push((port, missing, sequence, writer));
                }
            }
        }
        self.backlog.admit(port, body_bytes, latched)
    }
}

/// The intake behind its lock; a panic elsewhere while it was held leaves plain
/// counters, still usable.
fn lock_intake(intake: &Mutex<Intake>) -> std::sync::MutexGuard<'_, Intake> {
    intake
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// One received message, before it is handed to the node.
struct Arrival {
    port: usize,
    writer: [u8; 16],
    sequence: i64,
    message: RawCdr,
}

/// Everything the running node talks through.
struct Shell {
    participant: DomainParticipant,
    ros_node: ros2_client::Node,
    logger: Logger,
    node_name: String,
    inputs: Vec<InputReader>,
    /// The input readers, until [`Shell::drive_inputs`] hands them to the taker.
    readers: Vec<InputDataReader>,
    taker: Option<InputTaker>,
    /// What waits for the node and the sequence accounting, shared with the taker.
    intake: Arc<Mutex<Intake>>,
    outputs: Vec<OutputWriter>,
    diagnostics: DataWriter<RawCdr, RawCdrAdapter>,
    status_server: Server<StatusRequest, StatusResponse>,
    node_servers: Vec<(String, Server<OpaqueBody, OpaqueBody>)>,
    counters: Counters,
    options: LiveOptions,
}

/// Runs `node` live until `stop` is set, its inputs close or (for a source) it is
/// exhausted; then finishes it and flushes its outputs. Per-message problems are
/// logged and counted; only set-up failures (DDS, names) are errors.
pub fn run(
    mut node: Box<dyn Node>,
    config: &NodeConfig,
    names: &ResolvedNames,
    options: &LiveOptions,
    stop: &AtomicBool,
) -> Result<LiveSummary, RuntimeError> {
    let input_ports = node.inputs();
    let output_ports = node.outputs();
    let service_ports = node.services();
    check_name_count(config, "input", input_ports.len(), names.inputs.len())?;
    check_name_count(config, "output", output_ports.len(), names.outputs.len())?;
    check_name_count(config, "service", service_ports.len(), names.services.len())?;
    options.validate(&config.full_name())?;

    let mut shell = Shell::open(
        config,
        names,
        &input_ports,
        &output_ports,
        &service_ports,
        options,
    )?;
    let spinner_thread = shell.start_spinner()?;
    shell.logger.log(
        LogLevel::Info,
        &format!(
            "live on domain {}: inputs [{}], outputs [{}]",
            options.domain_id,
            names.inputs.join(", "),
            names.outputs.join(", ")
        ),
    );

    let result = if input_ports.is_empty() {
        shell.drive_source(node.as_mut(), stop)
    } else {
        shell.drive_inputs(node.as_mut(), stop)
    };
    let reason = match result {
        Ok(reason) => reason,
        Err(e) => {
            if let Some(mut taker) = shell.taker.take() {
                taker.stop();
            }
            shell.ros_node.stop_spinner();
            return Err(e);
        }
    };
    // No more input is handed to the node (it finishes below): stop taking, which
    // also deletes the readers while the participant runs.
    if let Some(mut taker) = shell.taker.take() {
        taker.stop();
    }

    let mut outbox = Outbox::new();
    if let Err(e) = node.finish(&mut outbox) {
        shell.count_node_error("finish", &e);
    }
    shell.publish_outbox(&mut outbox, None, stop);
    shell.flush();
    shell.print_progress();
    let diagnostics = shell.publish_diagnostics();
    let backlog_peak_bytes = lock_intake(&shell.intake).backlog.peak_bytes();
    shell.logger.log(
        LogLevel::Info,
        &format!(
            "stopped ({reason:?}): {}; input backlog peak {backlog_peak_bytes} bytes",
            describe_counts(&diagnostics.topics, &diagnostics.drops)
        ),
    );
    // Give the last diagnostics a chance to reach their readers.
    let _ = shell
        .diagnostics
        .wait_for_acknowledgments(Duration::from_millis(options.ack_wait_ms.min(500)));
    // Delete the data readers and writers while the participant still runs, and give
    // discovery a moment to announce it: otherwise the peers learn that this node's
    // writers are gone only when its participant lease expires (tens of seconds), and
    // a sink waiting for its inputs to close waits that long. But first linger: a
    // RustDDS reader forgets the samples of a departed writer that it has acknowledged
    // but not yet handed over, so readers get time to take what they hold.
    if !shell.outputs.is_empty() {
        std::thread::sleep(Duration::from_millis(WRITER_LINGER_MS));
    }
    shell.outputs.clear();
    shell.inputs.clear();
    std::thread::sleep(Duration::from_millis(LEAVE_ANNOUNCE_MS));
    shell.ros_node.stop_spinner();
    drop(spinner_thread);
    let before_first = shell
        .counters
        .inputs
        .iter()
        .map(|(topic, _, gaps)| (topic.clone(), gaps.before_first()))
        .collect();
    Ok(LiveSummary {
        reason,
        diagnostics,
        backlog_peak_bytes,
        before_first,
    })
}

fn check_name_count(
    config: &NodeConfig,
    kind: &'static str,
    ports: usize,
    names: usize,
) -> Result<(), RuntimeError> {
    if ports == names {
        Ok(())
    } else {
        Err(RuntimeError::LiveNameCount {
            node: config.full_name(),
            kind,
            ports,
            names,
        })
    }
}

fn describe_counts(topics: &[TopicCount], drops: &[DropCount]) -> String {
    let mut parts: Vec<String> = topics
        .iter()
        .map(|t| {
            format!(
                "{} received {} published {} lost {}",
                t.topic, t.received, t.published, t.lost
            )
        })
        .collect();
    parts.extend(
        drops
            .iter()
            .map(|d| format!("dropped {} ({})", d.count, d.reason)),
    );
    if parts.is_empty() {
        "nothing sent or received".to_string()
    } else {
        parts.join("; ")
    }
}

fn guid_bytes(guid: rustdds::GUID) -> [u8; 16] {
    let mut out = [0u8; 16];
    out[..12].copy_from_slice(guid.prefix.as_ref());
    out[12..15].copy_from_slice(&guid.entity_id.entity_key);
    out[15] = guid.entity_id.entity_kind.into();
    out
}

fn time_from_ns(stamp_ns: i64) -> Time {
    Time {
        sec: i32::try_from(stamp_ns.div_euclid(1_000_000_000)).unwrap_or(i32::MAX),
        nanosec: u32::try_from(stamp_ns.rem_euclid(1_000_000_000)).unwrap_or(0),
    }
}

impl Shell {
    fn open(
        config: &NodeConfig,
        names: &ResolvedNames,
        input_ports: &[Port],
        output_ports: &[Port],
        service_ports: &[crate::node::ServicePort],
        options: &LiveOptions,
    ) -> Result<Shell, RuntimeError> {
        let node_name = config.full_name();
        let dds = |what: String| {
            let node = node_name.clone();
            move |e: &dyn std::fmt::Display| RuntimeError::LiveDds {
                node,
                what,
                reason: e.to_string(),
            }
        };
        let context = Context::with_options(ContextOptions::new().domain_id(options.domain_id))
            .map_err(|e| dds(format!("DDS participant on domain {}", options.domain_id))(&e))?;
        let ros_name =
            NodeName::new(&config.namespace, &config.name).map_err(|e| RuntimeError::LiveName {
                node: node_name.clone(),
                name: format!("{}/{}", config.namespace, config.name),
                reason: e.to_string(),
            })?;
        let ros_node = context
            .new_node(ros_name, NodeOptions::new().enable_rosout(true))
            .map_err(|e| dds("ROS 2 node".to_string())(&e))?;
        let logger = Logger {
            node: node_name.clone(),
            rosout: ros_node.logging_handle(),
        };
        let participant = context.domain_participant();
        let publisher = participant
            .create_publisher(&QosPolicyBuilder::new().build())
            .map_err(|e| dds("DDS publisher".to_string())(&e))?;
        let subscriber = participant
            .create_subscriber(&QosPolicyBuilder::new().build())
            .map_err(|e| dds("DDS subscriber".to_string())(&e))?;

        let topic = |ros_topic: &str, port: &Port, qos: QosPolicies| {
            participant
                .create_topic(
                    dds_topic_name(ros_topic),
                    port.message.dds_type_name(),
                    &qos,
                    TopicKind::NoKey,
                )
                .map(|t| (t, qos))
                .map_err(|e| dds(format!("DDS topic {ros_topic}"))(&e))
        };

        let mut inputs = Vec::new();
        let mut readers = Vec::new();
        for (port, ros_topic) in input_ports.iter().zip(&names.inputs) {
            let qos = input_qos(port.durability, options.reader_cache_samples);
            let (dds_topic, qos) = topic(ros_topic, port, qos)?;
            let reader = subscriber
                .create_simple_datareader_no_key::<RawCdr, RawCdrAdapter>(&dds_topic, Some(qos))
                .map_err(|e| dds(format!("DDS reader on {ros_topic}"))(&e))?;
            readers.push(reader);
            inputs.push(InputReader {
                topic: ros_topic.clone(),
                dds_topic: dds_topic_name(ros_topic),
                had_publisher: false,
                present: false,
                latched: port.durability == Durability::TransientLocal,
                has_header: starts_with_header(port),
            });
        }
        let mut outputs = Vec::new();
        for (port, ros_topic) in output_ports.iter().zip(&names.outputs) {
            let (dds_topic, qos) = topic(ros_topic, port, data_qos(port.durability))?;
            let writer = publisher
                .create_datawriter_no_key::<RawCdr, RawCdrAdapter>(&dds_topic, Some(qos))
                .map_err(|e| dds(format!("DDS writer on {ros_topic}"))(&e))?;
            outputs.push(OutputWriter {
                topic: ros_topic.clone(),
                writer,
                window: AckWindow::new(options.ack_budget_bytes, options.ack_budget_messages),
                matched: 0,
                stalled: false,
            });
        }
        let diagnostics_port = Port::data::<NodeDiagnostics>(DIAGNOSTICS_TOPIC);
        let (diagnostics_topic, diagnostics_qos) = topic(
            DIAGNOSTICS_TOPIC,
            &diagnostics_port,
            data_qos(diagnostics_port.durability),
        )?;
        let diagnostics = publisher
            .create_datawriter_no_key::<RawCdr, RawCdrAdapter>(
                &diagnostics_topic,
                Some(diagnostics_qos),
            )
            .map_err(|e| dds(format!("DDS writer on {DIAGNOSTICS_TOPIC}"))(&e))?;

        let mut ros_node = ros_node;
        let service_qos = QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 10 });
        let service_name = |name: &str| {
            Name::parse(name).map_err(|e| RuntimeError::LiveName {
                node: node_name.clone(),
                name: name.to_string(),
                reason: e.to_string(),
            })
        };
        let status_name = format!("{}/get_status", node_name.trim_end_matches('/'));
        let status_server = ros_node
            .create_server::<StatusRequest, StatusResponse>(
                ServiceMapping::Enhanced,
                &service_name(&status_name)?,
                &ServiceTypeName::new("beeline_msgs", "GetNodeStatus"),
                service_qos.clone(),
                service_qos.clone(),
            )
            .map_err(|e| dds(format!("service {status_name}"))(&e))?;
        let mut node_servers = Vec::new();
        for (port, name) in service_ports.iter().zip(&names.services) {
            let mut parts = port.service_type.split('/');
            let (pkg, type_name) = match (parts.next(), parts.next(), parts.next()) {
                (Some(pkg), Some("srv"), Some(type_name)) => (pkg, type_name),
                _ => {
                    return Err(RuntimeError::LiveName {
                        node: node_name.clone(),
                        name: port.service_type.to_string(),
                        reason: "a service type must read pkg/srv/Name".to_string(),
                    })
                }
            };
            let server = ros_node
                .create_server::<OpaqueBody, OpaqueBody>(
                    ServiceMapping::Enhanced,
                    &service_name(name)?,
                    &ServiceTypeName::new(pkg, type_name),
                    service_qos.clone(),
                    service_qos.clone(),
                )
                .map_err(|e| dds(format!("service {name}"))(&e))?;
            node_servers.push((name.clone(), server));
        }

        let counters = Counters {
            inputs: names
                .inputs
                .iter()
                .map(|t| (t.clone(), 0, SequenceGaps::new()))
                .collect(),
            outputs: names.outputs.iter().map(|t| (t.clone(), 0)).collect(),
            ..Counters::default()
        };
        let intake = Intake::new(options.input_backlog_max_bytes, inputs.len());
        Ok(Shell {
            participant,
            ros_node,
            logger,
            node_name,
            inputs,
            readers,
            taker: None,
            intake: Arc::new(Mutex::new(intake)),
            outputs,
            diagnostics,
            status_server,
            node_servers,
            counters,
            options: options.clone(),
        })
    }

    /// Runs ros2-client's spinner (graph, parameter services) on its own thread.
    fn start_spinner(&mut self) -> Result<std::thread::JoinHandle<()>, RuntimeError> {
        let spinner = self.ros_node.spinner().map_err(|e| RuntimeError::LiveDds {
            node: self.node_name.clone(),
            what: "ROS 2 spinner".to_string(),
            reason: e.to_string(),
        })?;
        let node = self.node_name.clone();
        std::thread::Builder::new()
            .name("ros2-spinner".to_string())
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    eprintln!("[ERROR] [{node}] ROS 2 spinner stopped: {e}");
                }
            })
            .map_err(|source| RuntimeError::LiveDds {
                node: self.node_name.clone(),
                what: "spinner thread".to_string(),
                reason: source.to_string(),
            })
    }

    fn count_node_error(&mut self, context: &str, error: &crate::node::NodeError) {
        self.counters.count_drop(error.reason, 1);
        self.logger.log(
            LogLevel::Warn,
            &format!(
                "{context}: {error} (skipped, counted as \"{}\")",
                error.reason
            ),
        );
    }

    /// A source node: produce, pace, publish, until exhausted or stopped.
    fn drive_source(
        &mut self,
        node: &mut dyn Node,
        stop: &AtomicBool,
    ) -> Result<StopReason, RuntimeError> {
        self.wait_for_subscribers(stop)?;
        let mut pacer = Pacer::new(self.options.speed);
        let mut started: Option<Instant> = None;
        let mut next_diagnostics = Instant::now();
        loop {
            if stop.load(Ordering::SeqCst) {
                return Ok(StopReason::Requested);
            }
            self.serve_requests(node);
            if Instant::now() >= next_diagnostics {
                self.publish_diagnostics();
                next_diagnostics =
                    Instant::now() + Duration::from_millis(self.options.diagnostics_period_ms);
            }
            let mut outbox = Outbox::new();
            let production = match node.produce(&mut outbox) {
                Ok(p) => p,
                Err(e) => {
                    self.count_node_error("produce", &e);
                    Production::More
                }
            };
            let start = *started.get_or_insert_with(Instant::now);
            let pacing = Some((&mut pacer, start));
            if !self.publish_outbox(&mut outbox, pacing, stop) {
                return Ok(StopReason::Requested);
            }
            if production == Production::Exhausted {
                return Ok(StopReason::Exhausted);
            }
        }
    }

    /// The first output with fewer matched readers than wanted: (topic, matched,
    /// wanted); wanted is [`LiveOptions::wait_for_subscribers`], or more for a topic of
    /// [`LiveOptions::subscribers_wanted`].
    fn subscribers_short(&mut self) -> Option<(String, usize, usize)> {
        let global = self.options.wait_for_subscribers;
        let per_topic = &self.options.subscribers_wanted;
        self.outputs.iter_mut().find_map(|o| {
            let wanted = global.max(per_topic.get(&o.topic).copied().unwrap_or(0));
            let matched = o.refresh_matched();
            (matched < wanted).then(|| (o.topic.clone(), matched, wanted))
        })
    }

    fn no_subscribers(&self, (topic, matched, wanted): (String, usize, usize)) -> RuntimeError {
        RuntimeError::LiveNoSubscribers {
            node: self.node_name.clone(),
            topic,
            matched,
            wanted,
            waited_ms: self.options.wait_for_subscribers_timeout_ms,
        }
    }

    /// Waits until each output has its wanted matched readers (a source node, before
    /// it produces anything).
    fn wait_for_subscribers(&mut self, stop: &AtomicBool) -> Result<(), RuntimeError> {
        let deadline =
            Instant::now() + Duration::from_millis(self.options.wait_for_subscribers_timeout_ms);
        loop {
            match self.subscribers_short() {
                None => return Ok(()),
                Some(short) if Instant::now() >= deadline => return Err(self.no_subscribers(short)),
                Some(_) if stop.load(Ordering::SeqCst) => return Ok(()),
                Some(_) => std::thread::sleep(POLL_INTERVAL),
            }
        }
    }

    /// A node with inputs: one loop over all readers, messages in arrival order (or,
    /// with [`LiveOptions::stamp_order`], in the replay's order: [`StampMerge`]).
    ///
    /// RustDDS acknowledges a sample as soon as it is in the reader's cache, and that
    /// cache keeps only the newest RESOURCE_LIMITS max_samples samples (64 when unset)
    /// whether or not they were taken. So the readers are taken on their own thread
    /// (`InputTaker`, even while the node handles a message) into the shell's own
    /// [`ArrivalQueue`]: a node slower than the network then makes the queue grow (and
    /// says so) up to [`LiveOptions::input_backlog_max_bytes`], beyond which new data
    /// samples are dropped and counted per topic, instead of having unread samples
    /// evicted from under it uncounted.
    fn drive_inputs(
        &mut self,
        node: &mut dyn Node,
        stop: &AtomicBool,
    ) -> Result<StopReason, RuntimeError> {
        let readers = std::mem::take(&mut self.readers)
            .into_iter()
            .zip(self.inputs.iter().map(|i| i.latched))
            .collect();
        self.taker = Some(InputTaker::start(
            readers,
            Arc::clone(&self.intake),
            &self.node_name,
        )?);
        let warn_from_bytes =
            INPUT_BACKLOG_WARN_BYTES.min(self.options.input_backlog_max_bytes / 2);
        let mut next_diagnostics = Instant::now();
        let mut next_close_check = Instant::now();
        let mut pending: ArrivalQueue<(usize, [u8; 16]), Arrival> = ArrivalQueue::new();
        let mut merge = StampMerge::new(
            self.inputs
                .iter()
                .map(|i| (i.topic.clone(), i.latched))
                .collect(),
        );
        let mut waiting_since: Option<Instant> = None;
        let mut last_arrival = Instant::now();
        let mut backlog_warn_bytes = warn_from_bytes;
        let mut drops_logged = 0;
        let order_wait = Duration::from_millis(self.options.stamp_order_wait_ms);
        // Like a source, a node publishes nothing before its outputs have their wanted
        // readers (a volatile message sent earlier would never reach a late reader);
        // what arrives meanwhile is taken and waits in the shell.
        let mut gate_deadline = Some(
            Instant::now() + Duration::from_millis(self.options.wait_for_subscribers_timeout_ms),
        );
        loop {
            if stop.load(Ordering::SeqCst) {
                return Ok(StopReason::Requested);
            }
            self.serve_requests(node);
            let now = Instant::now();
            if now >= next_diagnostics {
                // Also while busy: a publisher that comes and goes while the node is
                // never idle must still count as having been there.
                self.inputs_closed();
                drops_logged = self.log_backlog_drops(drops_logged);
                self.print_progress();
                self.publish_diagnostics();
                next_diagnostics = now + Duration::from_millis(self.options.diagnostics_period_ms);
            }
            if self.take_arrivals(&mut pending) > 0 {
                last_arrival = now;
            }
            self.log_gaps();
            if self.options.stamp_order {
                while let Some(arrival) = pending.pop() {
                    let stamp_ns = self.arrival_stamp(&arrival);
                    merge.push(arrival.port, stamp_ns, arrival.message.body.len(), arrival);
                }
            }
            let (waiting_bytes, waiting) = {
                let intake = lock_intake(&self.intake);
                (intake.backlog.bytes(), intake.backlog.messages())
            };
            if waiting_bytes >= backlog_warn_bytes {
                self.logger.log(
                    LogLevel::Warn,
                    &format!(
                        "{waiting} message(s), {waiting_bytes} bytes wait for the node (at most \
                         {} before new data is dropped): it is slower than its inputs, or \
                         (stamp order) an input is silent",
                        self.options.input_backlog_max_bytes
                    ),
                );
                backlog_warn_bytes = backlog_warn_bytes.saturating_mul(2);
            } else if waiting_bytes < warn_from_bytes / 2 {
                backlog_warn_bytes = warn_from_bytes;
            }
            if let Some(deadline) = gate_deadline {
                match self.subscribers_short() {
                    None => gate_deadline = None,
                    Some(short) if now >= deadline => return Err(self.no_subscribers(short)),
                    Some(_) => {
                        std::thread::sleep(POLL_INTERVAL);
                        continue;
                    }
                }
            }
            let next = if self.options.stamp_order {
                match merge.pop(false) {
                    MergeStep::Next { item, .. } => {
                        waiting_since = None;
                        Some(item)
                    }
                    MergeStep::Waiting { port } => {
                        let since = *waiting_since.get_or_insert(now);
                        if now.duration_since(since) >= order_wait {
                            // Stop waiting for it until it speaks again.
                            merge.stop_waiting_for(port);
                            waiting_since = None;
                            self.counters
                                .count_drop("stopped waiting for a silent input", 1);
                            self.logger.log(
                                LogLevel::Warn,
                                &format!(
                                    "{} was silent for {} ms while other inputs had messages \
                                     waiting; they go on without it (out of stamp order)",
                                    self.inputs[port].topic,
                                    order_wait.as_millis()
                                ),
                            );
                        }
                        None
                    }
                    MergeStep::Empty => {
                        waiting_since = None;
                        None
                    }
                }
            } else {
                pending.pop()
            };
            let Some(arrival) = next else {
                if self.options.exit_when_inputs_close && now >= next_close_check {
                    next_close_check = now + CLOSE_CHECK_INTERVAL;
                    let closed = self.inputs_closed();
                    for (port, input) in self.inputs.iter().enumerate() {
                        merge.set_closed(port, input.had_publisher && !input.present);
                    }
                    // A quiet moment too: discovery can lag behind the data it
                    // announces, and no input is closed while samples still come.
                    let quiet = now.duration_since(last_arrival) >= INPUTS_CLOSED_QUIET;
                    if closed && quiet {
                        // Anything that arrived between the last take and the check,
                        // and whatever the merge still holds, in its order.
                        self.take_arrivals(&mut pending);
                        if pending.is_empty() && merge.is_empty() {
                            return Ok(StopReason::InputsClosed);
                        }
                        while let Some(arrival) = pending.pop() {
                            let stamp_ns = self.arrival_stamp(&arrival);
                            merge.push(arrival.port, stamp_ns, arrival.message.body.len(), arrival);
                        }
                        while let MergeStep::Next { item, .. } = merge.pop(true) {
                            self.handle_arrival(node, item, stop);
                        }
                        continue;
                    }
                }
                if pending.is_empty() {
                    std::thread::sleep(POLL_INTERVAL);
                }
                continue;
            };
            self.handle_arrival(node, arrival, stop);
        }
    }

    /// The stamp an arrival will be handed with: its header's, else the latest seen.
    fn arrival_stamp(&self, arrival: &Arrival) -> i64 {
        if self.inputs[arrival.port].has_header {
            let cdr = arrival.message.to_serialized();
            beeline_msgs_stamp_ns(&cdr).unwrap_or(self.counters.latest_stamp_ns)
        } else {
            self.counters.latest_stamp_ns
        }
    }

    /// Moves what the taker thread took (see [`InputTaker`]) into `pending`.
    fn take_arrivals(&mut self, pending: &mut ArrivalQueue<(usize, [u8; 16]), Arrival>) -> usize {
        let Some(taker) = self.taker.as_ref() else {
            return 0;
        };
        let mut taken = 0;
        while let Ok(item) = taker.samples.try_recv() {
            match item {
                Taken::Sample {
                    received_ticks,
                    arrival,
                } => {
                    // A sample proves a publisher, even one that came and went
                    // between two discovery checks.
                    if let Some(input) = self.inputs.get_mut(arrival.port) {
                        input.had_publisher = true;
                    }
                    taken += 1;
                    pending.push(
                        (arrival.port, arrival.writer),
                        received_ticks,
                        arrival.message.body.len(),
                        arrival,
                    );
                }
                Taken::Undecodable { port, reason } => {
                    self.counters.count_drop("undecodable sample", 1);
                    let topic = self.inputs.get(port).map_or("?", |i| i.topic.as_str());
                    self.logger.log(
                        LogLevel::Warn,
                        &format!("{topic}: could not take a sample: {reason}"),
                    );
                }
            }
        }
        taken
    }

    fn handle_arrival(&mut self, node: &mut dyn Node, arrival: Arrival, stop: &AtomicBool) {
        lock_intake(&self.intake)
            .backlog
            .release(arrival.message.body.len());
        let topic = self.inputs[arrival.port].topic.clone();
        self.counters.inputs[arrival.port].1 += 1;
        let cdr = arrival.message.to_serialized();
        // Messages without a header take the latest stamp seen, which keeps outputs
        // at or after their inputs.
        let stamp_ns = if self.inputs[arrival.port].has_header {
            beeline_msgs_stamp_ns(&cdr).unwrap_or(self.counters.latest_stamp_ns)
        } else {
            self.counters.latest_stamp_ns
        };
        self.counters.saw_stamp(stamp_ns);
        let mut outbox = Outbox::new();
        let input = Input {
            port: arrival.port,
            stamp_ns,
            cdr: &cdr,
        };
        if let Err(e) = node.on_input(input, &mut outbox) {
            self.count_node_error(&format!("{topic} at stamp {stamp_ns} ns"), &e);
        }
        self.publish_outbox(&mut outbox, None, stop);
    }

    /// Publishes what the node put in `outbox` and counts its drops; paced for
    /// sources. False when a stop request interrupted the pacing.
    fn publish_outbox(
        &mut self,
        outbox: &mut Outbox,
        mut pacing: Option<(&mut Pacer, Instant)>,
        stop: &AtomicBool,
    ) -> bool {
        for (reason, count) in outbox.take_drops() {
            self.counters.count_drop(reason, count);
        }
        for published in outbox.take_published() {
            if let Some((pacer, start)) = pacing.as_mut() {
                let mut wait = pacer.delay(published.stamp_ns, start.elapsed());
                while !wait.is_zero() {
                    if stop.load(Ordering::SeqCst) {
                        return false;
                    }
                    let step = wait.min(POLL_INTERVAL * 10);
                    std::thread::sleep(step);
                    wait = wait.saturating_sub(step);
                }
            }
            self.write(published, stop);
        }
        true
    }

    fn write(&mut self, published: Published, stop: &AtomicBool) {
        let Some(output) = self.outputs.get_mut(published.port) else {
            self.counters
                .count_drop("publish on unknown output port", 1);
            self.logger.log(
                LogLevel::Error,
                &format!(
                    "the node published on output port {} but has {} outputs (dropped)",
                    published.port,
                    self.outputs.len()
                ),
            );
            return;
        };
        let raw = match RawCdr::from_serialized(&published.cdr) {
            Ok(raw) => raw,
            Err(header) => {
                self.counters.count_drop("not little-endian CDR", 1);
                self.logger.log(
                    LogLevel::Error,
                    &format!(
                        "{}: message at stamp {} ns has encapsulation {header:02x?}, expected \
                         little-endian CDR 00 01 00 00 (dropped)",
                        output.topic, published.stamp_ns
                    ),
                );
                return;
            }
        };
        let bytes = published.cdr.len();
        if let Err(e) = output.writer.write(raw, None) {
            self.counters.count_drop("DDS write failed", 1);
            let topic = output.topic.clone();
            self.logger.log(
                LogLevel::Error,
                &format!("{topic}: write failed: {e} (dropped)"),
            );
            return;
        }
        self.counters.outputs[published.port].1 += 1;
        self.counters.saw_stamp(published.stamp_ns);
        if output.window.wrote(bytes) {
            self.wait_for_acknowledgments(published.port, stop);
        }
    }

    /// Blocks until every reader of output `port` acknowledged everything written,
    /// retrying (and saying so) while they are slow, unless a stop is requested or
    /// [`LiveOptions::ack_give_up_ms`] passed; after a give-up only looks (without
    /// waiting) until the readers have caught up again.
    fn wait_for_acknowledgments(&mut self, port: usize, stop: &AtomicBool) {
        if self.outputs[port].stalled {
            let output = &mut self.outputs[port];
            output.window.acknowledged();
            if let Ok(true) = output.writer.wait_for_acknowledgments(Duration::ZERO) {
                output.stalled = false;
                let message = format!(
                    "{}: every reader acknowledges again; waiting for them as before",
                    output.topic
                );
                self.logger.log(LogLevel::Info, &message);
            }
            return;
        }
        let wait = Duration::from_millis(self.options.ack_wait_ms);
        let give_up = Duration::from_millis(self.options.ack_give_up_ms);
        let started = Instant::now();
        loop {
            let output = &mut self.outputs[port];
            let left = give_up.saturating_sub(started.elapsed());
            match output.writer.wait_for_acknowledgments(wait.min(left)) {
                Ok(true) => {
                    output.window.acknowledged();
                    return;
                }
                Ok(false) if started.elapsed() >= give_up => {
                    output.window.acknowledged();
                    output.stalled = true;
                    let topic = output.topic.clone();
                    self.counters.count_drop(
                        &format!("gave up waiting for acknowledgements on {topic}"),
                        1,
                    );
                    self.logger.log(
                        LogLevel::Warn,
                        &format!(
                            "{topic}: a reader has acknowledged nothing for {} ms (dead, or \
                             cut off); writing on without waiting until all readers acknowledge \
                             again",
                            give_up.as_millis()
                        ),
                    );
                    return;
                }
                Ok(false) => {
                    let message = format!(
                        "{}: readers have not acknowledged {} bytes after {} ms; holding back",
                        output.topic,
                        output.window.unacknowledged_bytes(),
                        started.elapsed().as_millis()
                    );
                    self.logger.log(LogLevel::Warn, &message);
                    if stop.load(Ordering::SeqCst) {
                        return;
                    }
                }
                Err(e) => {
                    let message = format!("{}: waiting for acknowledgements: {e}", output.topic);
                    output.window.acknowledged();
                    self.logger.log(LogLevel::Error, &message);
                    return;
                }
            }
        }
    }

    /// Waits (bounded) for every output's readers to acknowledge everything.
    fn flush(&mut self) {
        let deadline = Instant::now() + Duration::from_millis(self.options.shutdown_flush_ms);
        for output in &mut self.outputs {
            let left = deadline.saturating_duration_since(Instant::now());
            match output.writer.wait_for_acknowledgments(left) {
                Ok(true) => output.window.acknowledged(),
                Ok(false) => self.logger.log(
                    LogLevel::Warn,
                    &format!(
                        "{}: shutting down with messages not acknowledged after {} ms",
                        output.topic, self.options.shutdown_flush_ms
                    ),
                ),
                Err(e) => self.logger.log(
                    LogLevel::Warn,
                    &format!("{}: flush at shutdown: {e}", output.topic),
                ),
            }
        }
    }

    /// True when every input had a publisher at some point and none is left.
    fn inputs_closed(&mut self) -> bool {
        let writers = self.participant.discovered_writers();
        // A writer the taker took from proves a publisher, even when the backlog
        // dropped all its samples (they never reach `take_arrivals`).
        let seen: Vec<bool> = lock_intake(&self.intake)
            .gaps
            .iter()
            .map(|g| g.writers() > 0)
            .collect();
        let mut all_closed = true;
        for (port, input) in self.inputs.iter_mut().enumerate() {
            let present = writers
                .iter()
                .any(|w| w.publication_topic_data.topic_name == input.dds_topic);
            input.had_publisher |= present || seen.get(port).copied().unwrap_or(false);
            input.present = present;
            all_closed &= input.had_publisher && !present;
        }
        all_closed
    }

    /// With [`LiveOptions::progress_lines`]: one `progress` line per input on stdout.
    fn print_progress(&mut self) {
        if !self.options.progress_lines {
            return;
        }
        self.sync_intake();
        let mut out = std::io::stdout().lock();
        for (topic, received, gaps) in &self.counters.inputs {
            // A closed stdout (the launcher gone) is no reason to stop the node.
            let _ = writeln!(
                out,
                "progress topic={topic} received={received} before_first={}",
                gaps.before_first()
            );
        }
        let _ = out.flush();
    }

    /// Logs the sequence gaps the taker saw since the last look.
    fn log_gaps(&mut self) {
        let reports = std::mem::take(&mut lock_intake(&self.intake).gap_reports);
        for (port, missing, sequence, writer) in reports {
            let topic = self.inputs.get(port).map_or("?", |i| i.topic.as_str());
            self.logger.log(
                LogLevel::Error,
                &format!(
                    "{topic}: {missing} message(s) lost before sequence number {sequence} of \
                     writer {:02x?}",
                    &writer[12..]
                ),
            );
        }
    }

    /// Copies the intake's counts into the counters: the backlog's drops (one reason
    /// per input topic) and the sequence accounting.
    fn sync_intake(&mut self) {
        let (dropped, gaps) = {
            let intake = lock_intake(&self.intake);
            (intake.backlog.dropped().to_vec(), intake.gaps.clone())
        };
        for (counted, gaps) in self.counters.inputs.iter_mut().zip(gaps) {
            counted.2 = gaps;
        }
        for (input, count) in self.inputs.iter().zip(dropped) {
            if count > 0 {
                self.counters
                    .drops
                    .insert(backlog_drop_reason(&input.topic), count);
            }
        }
    }

    /// Logs the samples the backlog dropped since `logged` were (a total); returns the
    /// new total.
    fn log_backlog_drops(&mut self, logged: u64) -> u64 {
        let (total, peak) = {
            let intake = lock_intake(&self.intake);
            (intake.backlog.dropped_total(), intake.backlog.peak_bytes())
        };
        if total > logged {
            self.logger.log(
                LogLevel::Warn,
                &format!(
                    "input backlog full ({} bytes, peak {peak}): {} new data sample(s) dropped, \
                     {total} in all (counted per topic as \"input backlog full on TOPIC\")",
                    self.options.input_backlog_max_bytes,
                    total - logged
                ),
            );
        }
        total
    }

    fn status(&self, only_topic: &str) -> GetNodeStatusResponse {
        GetNodeStatusResponse {
            node: self.node_name.clone(),
            topics: self.counters.topics(only_topic),
            drops: self.counters.drops(),
        }
    }

    fn serve_requests(&mut self, node: &mut dyn Node) {
        loop {
            match self.status_server.receive_request() {
                Ok(Some((id, StatusRequest(request)))) => {
                    self.sync_intake();
                    let response = StatusResponse(self.status(&request.topic));
                    if let Err(e) = self.status_server.send_response(id, response) {
                        self.logger
                            .log(LogLevel::Warn, &format!("get_status: reply failed: {e}"));
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.logger
                        .log(LogLevel::Warn, &format!("get_status: bad request: {e}"));
                    break;
                }
            }
        }
        for index in 0..self.node_servers.len() {
            let (name, server) = &self.node_servers[index];
            let request = match server.receive_request() {
                Ok(Some(request)) => request,
                Ok(None) => continue,
                Err(e) => {
                    let message = format!("{name}: bad request: {e}");
                    self.logger.log(LogLevel::Warn, &message);
                    continue;
                }
            };
            let (id, OpaqueBody(body)) = request;
            let mut cdr = beeline_msgs::CDR_LE_HEADER.to_vec();
            cdr.extend_from_slice(&body);
            match node.on_request(index, &cdr) {
                Ok(response) => {
                    let body = response
                        .get(raw::ENCAPSULATION_HEADER_LEN..)
                        .unwrap_or_default()
                        .to_vec();
                    let (name, server) = &self.node_servers[index];
                    if let Err(e) = server.send_response(id, OpaqueBody(body)) {
                        let message = format!("{name}: reply failed: {e}");
                        self.logger.log(LogLevel::Warn, &message);
                    }
                }
                Err(e) => {
                    let name = self.node_servers[index].0.clone();
                    self.count_node_error(&format!("service {name}"), &e);
                }
            }
        }
    }

    fn publish_diagnostics(&mut self) -> NodeDiagnostics {
        self.sync_intake();
        let diagnostics = NodeDiagnostics {
            header: Header {
                stamp: time_from_ns(self.counters.latest_stamp_ns),
                frame_id: String::new(),
            },
            node: self.node_name.clone(),
            topics: self.counters.topics(""),
            drops: self.counters.drops(),
        };
        let written = to_cdr(&diagnostics)
            .map_err(|e| e.to_string())
            .and_then(|cdr| RawCdr::from_serialized(&cdr).map_err(|h| format!("{h:02x?}")))
            .and_then(|raw| self.diagnostics.write(raw, None).map_err(|e| e.to_string()));
        if let Err(e) = written {
            self.logger.log(
                LogLevel::Warn,
                &format!("{DIAGNOSTICS_TOPIC}: could not publish: {e}"),
            );
        }
        diagnostics
    }
}

/// Asks the node `node_fqn` (e.g. `/left/marker_detector`) for its counters through
/// its `get_status` service on domain `domain_id`, an empty `topic` for all topics;
/// resends the request until an answer comes or `timeout` passes.
pub fn call_get_status(
    domain_id: u16,
    node_fqn: &str,
    topic: &str,
    timeout: Duration,
) -> Result<GetNodeStatusResponse, RuntimeError> {
    let service = format!("{}/get_status", node_fqn.trim_end_matches('/'));
    let dds = |what: &str, reason: String| RuntimeError::LiveDds {
        node: "get_status client".to_string(),
        what: what.to_string(),
        reason,
    };
    let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
        .map_err(|e| dds("DDS participant", e.to_string()))?;
    let name = NodeName::new("/", "beeline_status_client")
        .map_err(|e| dds("ROS 2 node name", e.to_string()))?;
    let mut client_node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| dds("ROS 2 node", e.to_string()))?;
    let qos =
        QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 10 });
    let service_name = Name::parse(&service).map_err(|e| RuntimeError::LiveName {
        node: node_fqn.to_string(),
        name: service.clone(),
        reason: e.to_string(),
    })?;
    let client = client_node
        .create_client::<StatusRequest, StatusResponse>(
            ServiceMapping::Enhanced,
            &service_name,
            &ServiceTypeName::new("beeline_msgs", "GetNodeStatus"),
            qos.clone(),
            qos,
        )
        .map_err(|e| dds("service client", e.to_string()))?;
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        let request = StatusRequest(GetNodeStatusRequest {
            topic: topic.to_string(),
        });
        let sent = client
            .send_request(request)
            .map_err(|e| dds("request", e.to_string()))?;
        let resend_at = Instant::now() + STATUS_RESEND_INTERVAL;
        while Instant::now() < resend_at.min(deadline) {
            match client.receive_response() {
                Ok(Some((id, StatusResponse(response)))) if id == sent => return Ok(response),
                Ok(_) => std::thread::sleep(POLL_INTERVAL * 10),
                Err(e) => return Err(dds("response", e.to_string())),
            }
        }
    }
    Err(RuntimeError::LiveNoAnswer {
        service,
        waited_ms: u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX),
    })
}

/// How often an unanswered `get_status` request is sent again (the server may not
/// have been discovered when the first one went out).
const STATUS_RESEND_INTERVAL: Duration = Duration::from_millis(500);

/// How long the loop sleeps when nothing arrived (the latency it adds, at most).
const POLL_INTERVAL: Duration = Duration::from_millis(1);
/// How long no sample may have come before the inputs count as closed (see
/// `drive_inputs`): discovery may announce a writer's departure, or list a new one,
/// later than its samples arrive.
const INPUTS_CLOSED_QUIET: Duration = Duration::from_millis(1000);
/// How often the loop asks discovery whether the inputs' publishers are gone.
const CLOSE_CHECK_INTERVAL: Duration = Duration::from_millis(200);
/// At most this many messages are taken from one reader before the next is looked at.
const TAKE_BATCH: usize = 64;
/// A node whose unhandled input exceeds this is logged as falling behind (and again at
/// every doubling): 64 × 1 MiB event packets.
const INPUT_BACKLOG_WARN_BYTES: usize = 64 << 20;

/// The drop reason under which samples refused by a full input backlog are counted.
pub fn backlog_drop_reason(topic: &str) -> String {
    format!("input backlog full on {topic}")
}

/// Whether the first field of the port's message type is a `std_msgs/Header`.
fn starts_with_header(port: &Port) -> bool {
    port.message
        .body()
        .lines()
        .map(|line| line.split('#').next().unwrap_or_default().trim())
        .find(|line| !line.is_empty())
        .is_some_and(|first| first.starts_with("std_msgs/Header ") || first.starts_with("Header "))
}

/// The stamp of a message whose first field is a `std_msgs/Header` (most of ours):
/// `int32 sec, uint32 nanosec` right after the encapsulation header.
fn beeline_msgs_stamp_ns(cdr: &[u8]) -> Option<i64> {
    let little_endian = match cdr.get(..2)? {
        [0x00, 0x01] => true,
        [0x00, 0x00] => false,
        _ => return None,
    };
    let word = |at: usize| -> Option<[u8; 4]> { cdr.get(at..at + 4)?.try_into().ok() };
    let (sec, nanosec) = (word(4)?, word(8)?);
    let (sec, nanosec) = if little_endian {
        (i32::from_le_bytes(sec), u32::from_le_bytes(nanosec))
    } else {
        (i32::from_be_bytes(sec), u32::from_be_bytes(nanosec))
    };
    Some(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (house rules)
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_the_ros2_conventions() {
        assert_eq!(dds_topic_name("/left/events"), "rt/left/events");
        assert_eq!(
            beeline_msgs::ros::EVENT_PACKET.dds_type_name(),
            "event_camera_msgs::msg::dds_::EventPacket_"
        );
    }

    #[test]
    fn the_stamp_is_read_from_the_header_of_a_message() {
        let packet = beeline_msgs::ros::EventPacket {
            header: Header {
                stamp: Time {
                    sec: 12,
                    nanosec: 345,
                },
                frame_id: "left".into(),
            },
            ..Default::default()
        };
        let cdr = to_cdr(&packet).unwrap();
        assert_eq!(beeline_msgs_stamp_ns(&cdr), Some(12_000_000_345));
        assert_eq!(beeline_msgs_stamp_ns(&cdr[..6]), None);
    }

    #[test]
    fn options_refuse_a_small_backlog_an_early_give_up_and_a_bad_speed() {
        let defaults = LiveOptions::default();
        assert!(defaults.validate("/n").is_ok());
        assert_eq!(
            defaults.input_backlog_max_bytes,
            DEFAULT_INPUT_BACKLOG_BYTES
        );
        let small = LiveOptions {
            input_backlog_max_bytes: MIN_INPUT_BACKLOG_BYTES - 1,
            ..LiveOptions::default()
        };
        let message = small.validate("/tracker").unwrap_err().to_string();
        assert!(
            message.contains("/tracker")
                && message.contains("input_backlog_max_bytes")
                && message.contains("1048575"),
            "{message}"
        );
        let at_minimum = LiveOptions {
            input_backlog_max_bytes: MIN_INPUT_BACKLOG_BYTES,
            ..LiveOptions::default()
        };
        assert!(at_minimum.validate("/n").is_ok());
        let impatient = LiveOptions {
            ack_give_up_ms: 1999,
            ack_wait_ms: 2000,
            ..LiveOptions::default()
        };
        let message = impatient.validate("/n").unwrap_err().to_string();
        assert!(
            message.contains("ack_give_up_ms") && message.contains("1999"),
            "{message}"
        );
        for speed in [f64::NAN, -1.0, f64::INFINITY] {
            let bad = LiveOptions {
                speed,
                ..LiveOptions::default()
            };
            let message = bad.validate("/n").unwrap_err().to_string();
            assert!(message.contains("speed"), "{message}");
        }
        assert_eq!(
            backlog_drop_reason("/left/events"),
            "input backlog full on /left/events"
        );
    }

    #[test]
    fn a_sample_dropped_for_the_backlog_is_not_also_counted_as_lost() {
        let writer = [7u8; 16];
        let charge = InputBacklog::charge(100);
        // Room for two 100-byte samples on one input.
        let mut intake = Intake::new(2 * charge, 1);
        assert!(intake.take(0, writer, 1, 100, false));
        assert!(intake.take(0, writer, 2, 100, false));
        assert!(!intake.take(0, writer, 3, 100, false), "full: dropped");
        intake.backlog.release(100);
        assert!(intake.take(0, writer, 4, 100, false));
        assert_eq!(intake.backlog.dropped(), &[1]);
        assert_eq!(intake.gaps[0].lost(), 0);
        assert!(intake.gap_reports.is_empty());
        // A real gap in the writer's sequence (5 and 6 never came) is lost.
        intake.backlog.release(100);
        assert!(intake.take(0, writer, 7, 100, false));
        assert_eq!(intake.gaps[0].lost(), 2);
        assert_eq!(intake.gap_reports, vec![(0, 2, 7, writer)]);
    }

    #[test]
    fn counters_merge_inputs_and_outputs_by_topic() {
        let mut counters = Counters {
            inputs: vec![("/a".into(), 3, SequenceGaps::new())],
            outputs: vec![("/b".into(), 2), ("/a".into(), 1)],
            ..Counters::default()
        };
        counters.inputs[0].2.observe([0; 16], 1);
        counters.inputs[0].2.observe([0; 16], 4);
        let topics = counters.topics("");
        assert_eq!(
            topics,
            vec![
                TopicCount {
                    topic: "/a".into(),
                    received: 3,
                    published: 1,
                    lost: 2
                },
                TopicCount {
                    topic: "/b".into(),
                    received: 0,
                    published: 2,
                    lost: 0
                },
            ]
        );
        assert_eq!(counters.topics("/b").len(), 1);
    }
}
