//! `beeline node` (run one node live over DDS) and `beeline launch` (one `beeline
//! node` child process per node of a launch file).

use anyhow::{anyhow, bail, Context as _};
use beeline_runtime::launch::{parse_ros_args, resolve_topic, LaunchPlan, NodeSpec};
use beeline_runtime::live::{self, LiveOptions, ResolvedNames};
use beeline_runtime::node::{Durability, NodeConfig, NodeRegistry};
use beeline_runtime::params::ParamValue;
use beeline_runtime::replay::ReplayReport;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The largest domain id ROS 2 accepts (ports must stay below 65535).
const MAX_DOMAIN_ID: u16 = 232;

/// `beeline node PKG EXEC [shell options] [--ros-args ...]`
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Package of the node (e.g. beeline_runtime).
    pub pkg: String,
    /// Executable name within the package (e.g. probe_source).
    pub exec: String,
    /// Source nodes publish at this multiple of the real time of their stamps; 0 is as
    /// fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The node publishes (a source: starts) only when each output has this many
    /// matched subscribers.
    #[arg(long, default_value_t = 0)]
    pub wait_for_subscribers: usize,
    /// `TOPIC=N`: output TOPIC needs N matched subscribers before the node publishes
    /// (repeatable; the launcher gives each node its launch's subscriber counts).
    #[arg(long = "wait-for", value_name = "TOPIC=N")]
    pub wait_for: Vec<String>,
    /// Fail when the subscribers have not come after this long.
    #[arg(long, default_value_t = 30_000)]
    pub wait_for_subscribers_timeout_ms: u64,
    /// Bytes a writer may send before it waits for its readers' acknowledgements.
    #[arg(long, default_value_t = LiveOptions::default().ack_budget_bytes)]
    pub ack_budget_bytes: usize,
    /// Messages a writer may send before it waits for acknowledgements.
    #[arg(long, default_value_t = LiveOptions::default().ack_budget_messages)]
    pub ack_budget_messages: usize,
    /// Period of /beeline/diagnostics.
    #[arg(long, default_value_t = LiveOptions::default().diagnostics_period_ms)]
    pub diagnostics_period_ms: u64,
    /// Keep running when the publishers of every input are gone (default: finish).
    #[arg(long)]
    pub keep_running: bool,
    /// Hand inputs to the node as they arrive, not in the replay's stamp order
    /// (latched inputs first, data inputs merged by stamp); for recorders.
    #[arg(long)]
    pub arrival_order: bool,
    /// `--ros-args -p name:=value -r from:=to --params-file F ...`
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub ros_args: Vec<String>,
}

/// `beeline launch FILE.launch.yaml [name:=value ...]`
#[derive(Debug, Clone, clap::Args)]
pub struct LaunchArgs {
    /// The launch file (ROS 2 YAML launch format).
    pub file: PathBuf,
    /// Launch arguments, `name:=value`.
    pub args: Vec<String>,
    /// How long nodes get to finish after SIGINT/SIGTERM before they are killed.
    #[arg(long, default_value_t = 10_000)]
    pub stop_timeout_ms: u64,
}

/// The DDS domain from `ROS_DOMAIN_ID` (0 when unset), as ROS 2 reads it.
pub fn domain_id_from_env() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(text) if text.trim().is_empty() => Ok(0),
        Ok(text) => match text.trim().parse::<u16>() {
            Ok(id) if id <= MAX_DOMAIN_ID => Ok(id),
            _ => bail!("ROS_DOMAIN_ID={text:?} is not a domain id (expected 0..={MAX_DOMAIN_ID})"),
        },
    }
}

/// Runs one node live until its inputs close, it is exhausted, or SIGINT/SIGTERM.
/// Prints the final counters on stdout, one `summary` line per topic and drop reason.
pub fn run_node(args: &NodeArgs, registry: &NodeRegistry) -> anyhow::Result<()> {
    let ros = parse_ros_args(&args.ros_args)?;
    if let Some(extra) = ros.user_args.first() {
        bail!(
            "beeline node {}/{}: unexpected argument {extra:?} (node settings go after --ros-args)",
            args.pkg,
            args.exec
        );
    }
    let name = ros.node_name.clone().unwrap_or_else(|| args.exec.clone());
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".to_string());
    let mut config = NodeConfig {
        name,
        namespace,
        params: Default::default(),
    };
    let read_file = |p: &std::path::Path| std::fs::read_to_string(p);
    config.params = ros.node_params(&config.full_name(), &read_file)?;
    let node = registry.build(&args.pkg, &args.exec, &config)?;

    let resolve = |topic: &str| resolve_topic(topic, &config.namespace, &config.name, &ros.remaps);
    let names = ResolvedNames {
        inputs: node
            .inputs()
            .iter()
            .map(|p| resolve(p.topic))
            .collect::<Result<_, _>>()?,
        outputs: node
            .outputs()
            .iter()
            .map(|p| resolve(p.topic))
            .collect::<Result<_, _>>()?,
        services: node
            .services()
            .iter()
            .map(|s| resolve(s.name))
            .collect::<Result<_, _>>()?,
    };
    let mut subscribers_wanted = BTreeMap::new();
    for entry in &args.wait_for {
        let parsed = entry
            .split_once('=')
            .and_then(|(topic, n)| Some((topic.to_string(), n.parse::<usize>().ok()?)));
        let Some((topic, wanted)) = parsed else {
            bail!("--wait-for {entry:?} must read TOPIC=N (N a count of subscribers)");
        };
        subscribers_wanted.insert(topic, wanted);
    }
    let options = LiveOptions {
        domain_id: domain_id_from_env()?,
        subscribers_wanted,
        speed: args.speed,
        diagnostics_period_ms: args.diagnostics_period_ms,
        ack_budget_bytes: args.ack_budget_bytes,
        ack_budget_messages: args.ack_budget_messages,
        wait_for_subscribers: args.wait_for_subscribers,
        wait_for_subscribers_timeout_ms: args.wait_for_subscribers_timeout_ms,
        exit_when_inputs_close: !args.keep_running,
        stamp_order: !args.arrival_order,
        ..LiveOptions::default()
    };
    if !(options.speed.is_finite() && options.speed >= 0.0) {
        bail!(
            "--speed {} must be a finite number ≥ 0 (0: as fast as possible)",
            options.speed
        );
    }
    let stop = live::install_stop_signals()?;
    let summary = live::run(node, &config, &names, &options, &stop)?;
    let mut out = std::io::stdout().lock();
    let d = &summary.diagnostics;
    writeln!(out, "summary node={} reason={:?}", d.node, summary.reason)?;
    for t in &d.topics {
        writeln!(
            out,
            "summary topic={} received={} published={} lost={}",
            t.topic, t.received, t.published, t.lost
        )?;
    }
    for drop in &d.drops {
        writeln!(out, "summary drop={:?} count={}", drop.reason, drop.count)?;
    }
    out.flush()?;
    Ok(())
}

/// The `name:=value` launch arguments of the command line.
pub fn parse_launch_args(args: &LaunchArgs) -> anyhow::Result<Vec<(String, String)>> {
    args.args
        .iter()
        .map(|a| {
            a.split_once(":=")
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| anyhow!("launch argument {a:?} must read name:=value"))
        })
        .collect()
}

/// What a launch that ended without error did.
#[derive(Debug)]
pub struct LaunchRun {
    /// The nodes as started (with what the launcher added).
    pub specs: Vec<NodeSpec>,
    /// The nodes' drops and lost messages from their `summary` lines (run.json's
    /// `dropped`: node → reason → count).
    pub report: ReplayReport,
    /// Whether it ended on SIGINT/SIGTERM rather than by the graph finishing.
    pub requested: bool,
}

/// Starts every node of the launch file as a `beeline node` child process, prefixes
/// their output lines with the node name, forwards SIGINT/SIGTERM, and stops all of
/// them with an error as soon as one fails.
///
/// What the launcher adds to the file's nodes (see the README, "Live graph"; the
/// `session:=` expansion is `live_session`'s, in the beeline binary):
/// - a declared `speed` argument is passed to every node as `--speed` (sources pace
///   their stamps at speed × real time; other nodes ignore it).
/// - a node publishes (a source: starts) only once each of its outputs has as many
///   matched subscribers as the launch has subscribers of it (`--wait-for`), so that
///   no reader that starts late misses a message.
/// - a recorder node without `topics` records every topic of the other nodes, and
///   gets `--arrival-order`.
pub fn launch(
    args: &LaunchArgs,
    launch_args: &[(String, String)],
    registry: &NodeRegistry,
) -> anyhow::Result<LaunchRun> {
    let env = |name: &str| std::env::var(name).ok();
    let plan = LaunchPlan::load(&args.file, launch_args, &env)?;
    let known = registry.executables();
    for spec in &plan.nodes {
        if !known.contains(&(spec.pkg.clone(), spec.exec.clone())) {
            bail!(
                "{}: node {} names {}/{}, which is not a beeline executable; known: {}",
                spec.origin,
                spec.fully_qualified_name(),
                spec.pkg,
                spec.exec,
                known
                    .iter()
                    .map(|(p, e)| format!("{p}/{e}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let speed = plan
        .args
        .iter()
        .rev()
        .find(|a| a.name == "speed")
        .map(|a| a.value.clone());
    let wiring = graph_wiring(&plan, registry);
    let mut specs = plan.nodes.clone();
    for (index, spec) in specs.iter_mut().enumerate() {
        if is_recorder(spec) && spec.params.get("topics").is_none() {
            fill_recorder_topics(spec, &wiring);
        }
        let has = |spec: &NodeSpec, flag: &str| spec.args.iter().any(|a| a == flag);
        let mut shell = Vec::new();
        if let Some(speed) = speed.as_ref().filter(|_| !has(spec, "--speed")) {
            shell.extend(["--speed".to_string(), speed.clone()]);
        }
        if is_recorder(spec) && !has(spec, "--arrival-order") {
            shell.push("--arrival-order".to_string());
        }
        if !has(spec, "--wait-for-subscribers") {
            for (topic, wanted) in wiring.subscribers_wanted(index) {
                shell.push(format!("--wait-for={topic}={wanted}"));
            }
        }
        shell.append(&mut spec.args);
        spec.args = shell;
    }

    let stop = live::install_stop_signals()?;
    let exe = std::env::current_exe().context("cannot find the beeline executable")?;
    let summaries = SummaryLines::default();
    let mut children: Vec<LaunchedNode> = Vec::new();
    for spec in &specs {
        match LaunchedNode::spawn(&exe, spec, &summaries) {
            Ok(child) => children.push(child),
            Err(e) => {
                stop_all(&mut children, Duration::from_millis(args.stop_timeout_ms));
                return Err(e);
            }
        }
    }
    let outcome = supervise(&mut children, &stop);
    let requested = stop.load(Ordering::SeqCst);
    stop_all(&mut children, Duration::from_millis(args.stop_timeout_ms));
    outcome?;
    Ok(LaunchRun {
        specs,
        report: summaries.report(),
        requested,
    })
}

/// Whether `spec` is a `beeline_runtime/recorder`.
pub fn is_recorder(spec: &NodeSpec) -> bool {
    spec.pkg == live::recorder::RECORDER_PACKAGE && spec.exec == live::recorder::RECORDER_EXEC
}

/// The topics of a launch's nodes, as far as the launcher can build them.
#[derive(Debug, Default)]
struct Wiring {
    /// Per node of the plan: its resolved output topics (None: not built here).
    outputs: Vec<Option<Vec<String>>>,
    /// Topic → (type name, latched).
    types: BTreeMap<String, (String, bool)>,
    /// Topic → subscribers among the launch's nodes (a recorder without `topics`
    /// subscribes to every topic).
    subscribers: BTreeMap<String, usize>,
}

impl Wiring {
    /// (output topic, subscribers in the launch) of node `index`, for the topics
    /// someone in the launch listens to.
    fn subscribers_wanted(&self, index: usize) -> Vec<(String, usize)> {
        let Some(Some(outputs)) = self.outputs.get(index) else {
            return Vec::new();
        };
        outputs
            .iter()
            .filter_map(|t| Some((t.clone(), self.subscribers.get(t).copied()?)))
            .filter(|(_, wanted)| *wanted > 0)
            .collect()
    }
}

/// Builds every node of `plan` (as its own process will) to learn its topics. A node
/// that fails to build is left out here: its own process then fails at start-up with
/// that error and stops the launch.
fn graph_wiring(plan: &LaunchPlan, registry: &NodeRegistry) -> Wiring {
    let mut wiring = Wiring::default();
    let mut recorders_of_all = 0;
    for spec in &plan.nodes {
        if is_recorder(spec) && spec.params.get("topics").is_none() {
            recorders_of_all += 1;
            wiring.outputs.push(None);
            continue;
        }
        let config = NodeConfig {
            name: spec.name.clone(),
            namespace: spec.namespace.clone(),
            params: spec.params.clone(),
        };
        let Ok(node) = registry.build(&spec.pkg, &spec.exec, &config) else {
            wiring.outputs.push(None);
            continue;
        };
        let resolve =
            |topic: &str| resolve_topic(topic, &spec.namespace, &spec.name, &spec.remaps).ok();
        let mut outputs = Vec::new();
        for port in node.outputs() {
            if let Some(topic) = resolve(port.topic) {
                let latched = port.durability == Durability::TransientLocal;
                wiring
                    .types
                    .insert(topic.clone(), (port.message.type_name.to_string(), latched));
                outputs.push(topic);
            }
        }
        for port in node.inputs() {
            if let Some(topic) = resolve(port.topic) {
                *wiring.subscribers.entry(topic).or_insert(0) += 1;
            }
        }
        wiring.outputs.push(Some(outputs));
    }
    for topic in wiring.types.keys() {
        *wiring.subscribers.entry(topic.clone()).or_insert(0) += recorders_of_all;
    }
    wiring
}

/// Gives a recorder without `topics` every published topic of the launch.
fn fill_recorder_topics(spec: &mut NodeSpec, wiring: &Wiring) {
    let topics: Vec<String> = wiring.types.keys().cloned().collect();
    let types: Vec<String> = wiring.types.values().map(|(t, _)| t.clone()).collect();
    let latched: Vec<String> = wiring
        .types
        .iter()
        .filter(|(_, (_, latched))| *latched)
        .map(|(topic, _)| topic.clone())
        .collect();
    spec.params
        .insert("topics", ParamValue::StringArray(topics));
    spec.params.insert("types", ParamValue::StringArray(types));
    spec.params
        .insert("latched_topics", ParamValue::StringArray(latched));
}

/// The `summary` lines the nodes printed, collected by the output relays.
#[derive(Debug, Default, Clone)]
struct SummaryLines {
    lines: Arc<Mutex<Vec<(String, String)>>>,
}

impl SummaryLines {
    fn push(&self, node: &str, line: &str) {
        if line.starts_with("summary ") {
            if let Ok(mut lines) = self.lines.lock() {
                lines.push((node.to_string(), line.to_string()));
            }
        }
    }

    /// The nodes' drops, and every sequence gap a node saw on an input, as run.json
    /// reports them (`dropped`: node → reason → count).
    fn report(&self) -> ReplayReport {
        let mut report = ReplayReport::default();
        let lines = self.lines.lock().map(|l| l.clone()).unwrap_or_default();
        for (node, line) in lines {
            let field = |key: &str| {
                line.split_whitespace()
                    .find_map(|f| f.strip_prefix(key))
                    .map(str::to_string)
            };
            let count = field("count=").and_then(|c| c.parse::<u64>().ok());
            if let (Some(rest), Some(count)) = (line.strip_prefix("summary drop="), count) {
                let reason = rest
                    .rsplit_once(" count=")
                    .map_or(rest, |(r, _)| r)
                    .trim_matches('"')
                    .to_string();
                *report
                    .dropped
                    .entry(node.clone())
                    .or_default()
                    .entry(reason)
                    .or_insert(0) += count;
            }
            let lost = field("lost=").and_then(|c| c.parse::<u64>().ok());
            if let (Some(topic), Some(lost)) = (field("topic="), lost) {
                if lost > 0 {
                    *report
                        .dropped
                        .entry(node.clone())
                        .or_default()
                        .entry(format!("messages lost on {topic}"))
                        .or_insert(0) += lost;
                }
            }
        }
        report
    }
}

struct LaunchedNode {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
    relays: Vec<std::thread::JoinHandle<()>>,
}

impl LaunchedNode {
    fn spawn(
        exe: &std::path::Path,
        spec: &NodeSpec,
        summaries: &SummaryLines,
    ) -> anyhow::Result<LaunchedNode> {
        let name = spec.fully_qualified_name();
        let mut command = Command::new(exe);
        command
            .arg("node")
            .arg(&spec.pkg)
            .arg(&spec.exec)
            .args(&spec.args)
            .args(spec.to_ros_args())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = command
            .spawn()
            .with_context(|| format!("cannot start node {name} ({})", exe.display()))?;
        let mut relays = Vec::new();
        if let Some(stdout) = child.stdout.take() {
            relays.push(relay(stdout, name.clone(), Some(summaries.clone())));
        }
        if let Some(stderr) = child.stderr.take() {
            relays.push(relay(stderr, name.clone(), None));
        }
        Ok(LaunchedNode {
            name,
            child,
            status: None,
            relays,
        })
    }

    fn poll(&mut self) -> anyhow::Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .with_context(|| format!("cannot watch node {}", self.name))?;
        }
        Ok(self.status)
    }

    /// Sends SIGTERM (the child's shell finishes and flushes the node).
    fn terminate(&mut self) {
        if self.status.is_none() {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(self.child.id().to_string())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }
}

/// Copies `from` line by line to our stdout (with `summaries`: the node's stdout,
/// whose `summary` lines are also collected) or stderr, each line prefixed `[node] `.
fn relay(
    from: impl Read + Send + 'static,
    node: String,
    summaries: Option<SummaryLines>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(from).lines() {
            let Ok(line) = line else { break };
            match &summaries {
                Some(summaries) => {
                    summaries.push(&node, &line);
                    println!("[{node}] {line}");
                }
                None => eprintln!("[{node}] {line}"),
            }
        }
    })
}

/// Waits until every node exited (Ok when all succeeded), one failed (its error), or a
/// signal came (Ok: a requested stop).
fn supervise(
    children: &mut [LaunchedNode],
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    loop {
        if stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        let mut running = 0;
        for child in children.iter_mut() {
            match child.poll()? {
                None => running += 1,
                Some(status) if status.success() => {}
                Some(status) => bail!("node {} failed ({status}); stopping the launch", child.name),
            }
        }
        if running == 0 {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// SIGTERM to every running child, then SIGKILL to those still running after
/// `timeout`; waits for all of them and their output relays.
fn stop_all(children: &mut [LaunchedNode], timeout: Duration) {
    for child in children.iter_mut() {
        child.terminate();
    }
    let deadline = Instant::now() + timeout;
    for child in children.iter_mut() {
        while child.poll().ok().flatten().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if child.status.is_none() {
            eprintln!(
                "[{}] did not stop within {} ms; killed",
                child.name,
                timeout.as_millis()
            );
            let _ = child.child.kill();
            child.status = child.child.wait().ok();
        }
        for relay in child.relays.drain(..) {
            let _ = relay.join();
        }
    }
}
