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
    /// A writer whose readers have acknowledged nothing for this long (a killed reader
    /// stays matched until its lease expires) writes on without waiting.
    #[arg(long, default_value_t = LiveOptions::default().ack_give_up_ms)]
    pub ack_give_up_ms: u64,
    /// Print `progress topic=T received=N before_first=M` lines on stdout at every
    /// diagnostics period (the launcher asks for them).
    #[arg(long)]
    pub progress: bool,
    /// The most bytes of received samples held for the node before new data samples are
    /// dropped (counted per topic as "input backlog full on TOPIC"); at least 1 MiB.
    #[arg(long, default_value_t = LiveOptions::default().input_backlog_max_bytes)]
    pub input_backlog_max_bytes: usize,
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
    /// Start this node (fully qualified, e.g. `/tracker`) again when it dies (killed
    /// by a signal or a non-zero exit) instead of stopping the launch; repeatable.
    /// Each restart is reported (stderr and run.json's `dropped`).
    #[arg(long, value_name = "NODE")]
    pub respawn: Vec<String>,
    /// How many times one `--respawn` node is started again before its death stops
    /// the launch as usual.
    #[arg(long, default_value_t = 3)]
    pub respawn_limit: u32,
    /// Start only the nodes whose fully qualified name matches PATTERN (`*` matches any
    /// run of characters, e.g. `*/event_driver`); repeatable. The graph is still
    /// wired from the whole file (subscriber counts, the recorder's topics), so the
    /// other nodes can run on another host: one launch per host, same file.
    #[arg(long, value_name = "PATTERN")]
    pub only: Vec<String>,
    /// Do not start the nodes whose fully qualified name matches PATTERN; repeatable.
    #[arg(long, value_name = "PATTERN")]
    pub skip: Vec<String>,
}

/// Whether `name` matches `pattern`, where `*` stands for any run of characters
/// (none included) and everything else for itself.
pub fn glob_matches(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    let [first, middle @ .., last] = parts.as_slice() else {
        return pattern == name;
    };
    let Some(mut rest) = name.strip_prefix(first) else {
        return false;
    };
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    rest.ends_with(last)
}

/// Whether the launch starts node `name` under `--only` / `--skip`.
fn selected(args: &LaunchArgs, name: &str) -> bool {
    let included = args.only.is_empty() || args.only.iter().any(|p| glob_matches(p, name));
    included && !args.skip.iter().any(|p| glob_matches(p, name))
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
        ack_give_up_ms: args.ack_give_up_ms,
        progress_lines: args.progress,
        wait_for_subscribers: args.wait_for_subscribers,
        wait_for_subscribers_timeout_ms: args.wait_for_subscribers_timeout_ms,
        exit_when_inputs_close: !args.keep_running,
        stamp_order: !args.arrival_order,
        input_backlog_max_bytes: args.input_backlog_max_bytes,
        ..LiveOptions::default()
    };
    options.validate(&config.full_name())?;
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
    writeln!(
        out,
        "summary backlog_peak_bytes={} backlog_max_bytes={}",
        summary.backlog_peak_bytes, options.input_backlog_max_bytes
    )?;
    for (topic, count) in &summary.before_first {
        writeln!(out, "summary before_first topic={topic} n={count}")?;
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
    /// The nodes as started (with what the launcher added; `--only`/`--skip` applied).
    pub specs: Vec<NodeSpec>,
    /// The nodes' drops and lost messages from their `summary` lines (run.json's
    /// `dropped`: node → reason → count).
    pub report: ReplayReport,
    /// Whether it ended on SIGINT/SIGTERM rather than by the graph finishing.
    pub requested: bool,
}

/// A `--respawn` node that died and was started again: the gap in its work.
#[derive(Debug, Clone, PartialEq)]
pub struct Restart {
    /// The node's fully qualified name.
    pub node: String,
    /// 1 for its first restart.
    pub number: u32,
    /// How it died (`signal: 9 (SIGKILL)`, `exit status: 3`).
    pub how: String,
    /// Seconds from the launch's start to when the launcher saw it dead.
    pub down_at_s: f64,
    /// ... and to when its next process was started.
    pub restarted_at_s: f64,
    /// Per input topic: messages on it that no incarnation handled across this gap,
    /// at most (see [`missed_across`]).
    pub missed: Vec<(String, u64)>,
}

/// One node process's input counts, from its `progress` lines (or, at its clean end,
/// the last of them): topic → (handled, sent before its first).
pub type InputProgress = BTreeMap<String, (u64, u64)>;

/// The messages of each input topic that neither the process before a restart nor the
/// one after it handled: the later one's first sample from each writer came after
/// `before_first` samples of that writer, of which the earlier one's own
/// `before_first` came before it started and it handled `handled`. The earlier one
/// was killed, so its count is its last progress line (at most one diagnostics period
/// old): this over-counts by what it handled in that period, never under-counts.
pub fn missed_across(earlier: &InputProgress, later: &InputProgress) -> Vec<(String, u64)> {
    later
        .iter()
        .map(|(topic, (_, later_before))| {
            let (handled, earlier_before) = earlier.get(topic).copied().unwrap_or((0, 0));
            let missed = later_before
                .saturating_sub(earlier_before)
                .saturating_sub(handled);
            (topic.clone(), missed)
        })
        .collect()
}

/// Starts every node of the launch file as a `beeline node` child process, prefixes
/// their output lines with the node name, forwards SIGINT/SIGTERM, and stops all of
/// them with an error as soon as one fails.
///
/// What the launcher adds to the file's nodes (see the README, "Live graph"; the
/// `session:=` expansion is `live_session`'s, in the beeline binary):
/// - a declared `speed` argument is passed to every node as `--speed` (sources pace
///   their stamps at speed × real time; other nodes ignore it), and a declared
///   `input_backlog_max_bytes` as `--input-backlog-max-bytes` and `ack_give_up_ms` as
///   `--ack-give-up-ms`.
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
    let declared = |name: &str| {
        plan.args
            .iter()
            .rev()
            .find(|a| a.name == name)
            .map(|a| a.value.clone())
    };
    let speed = declared("speed");
    for name in &args.respawn {
        if !plan.nodes.iter().any(|s| &s.fully_qualified_name() == name) {
            bail!(
                "--respawn {name}: the launch has no such node; its nodes: {}",
                plan.nodes
                    .iter()
                    .map(NodeSpec::fully_qualified_name)
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let backlog = declared("input_backlog_max_bytes").filter(|v| !v.trim().is_empty());
    let ack_give_up = declared("ack_give_up_ms").filter(|v| !v.trim().is_empty());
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
        if let Some(bytes) = backlog
            .as_ref()
            .filter(|_| !has(spec, "--input-backlog-max-bytes"))
        {
            shell.extend(["--input-backlog-max-bytes".to_string(), bytes.clone()]);
        }
        if let Some(ms) = ack_give_up
            .as_ref()
            .filter(|_| !has(spec, "--ack-give-up-ms"))
        {
            shell.extend(["--ack-give-up-ms".to_string(), ms.clone()]);
        }
        if is_recorder(spec) && !has(spec, "--arrival-order") {
            shell.push("--arrival-order".to_string());
        }
        if !has(spec, "--progress") {
            shell.push("--progress".to_string());
        }
        if !has(spec, "--wait-for-subscribers") {
            for (topic, wanted) in wiring.subscribers_wanted(index) {
                shell.push(format!("--wait-for={topic}={wanted}"));
            }
        }
        shell.append(&mut spec.args);
        spec.args = shell;
    }
    specs.retain(|spec| selected(args, &spec.fully_qualified_name()));
    if specs.is_empty() {
        bail!(
            "--only {:?} --skip {:?} leave no node of {} to start",
            args.only,
            args.skip,
            args.file.display()
        );
    }

    let stop = live::install_stop_signals()?;
    let exe = std::env::current_exe().context("cannot find the beeline executable")?;
    let summaries = SummaryLines::default();
    let mut children: Vec<LaunchedNode> = Vec::new();
    let started = Instant::now();
    for spec in &specs {
        match LaunchedNode::spawn(&exe, spec, &summaries) {
            Ok(mut child) => {
                if args.respawn.contains(&child.name) {
                    child.respawns_left = args.respawn_limit;
                }
                children.push(child);
            }
            Err(e) => {
                stop_all(&mut children, Duration::from_millis(args.stop_timeout_ms));
                return Err(e);
            }
        }
    }
    let mut deaths = Vec::new();
    let outcome = supervise(&mut children, &stop, &exe, &summaries, started, &mut deaths);
    let requested = stop.load(Ordering::SeqCst);
    stop_all(&mut children, Duration::from_millis(args.stop_timeout_ms));
    outcome?;
    let mut report = summaries.report();
    for restart in &summaries.restarts(&deaths) {
        let what = format!(
            "restart {}: {} at {:.1} s, started again at {:.1} s (launch time)",
            restart.number, restart.how, restart.down_at_s, restart.restarted_at_s
        );
        eprintln!("[{}] {what}", restart.node);
        let dropped = report.dropped.entry(restart.node.clone()).or_default();
        dropped.insert(what, 1);
        for (topic, missed) in &restart.missed {
            eprintln!(
                "[{}] restart {}: at most {missed} message(s) on {topic} handled by neither process",
                restart.node, restart.number
            );
            dropped.insert(
                format!(
                    "restart {}: messages missed on {topic} (at most)",
                    restart.number
                ),
                *missed,
            );
        }
    }
    Ok(LaunchRun {
        specs,
        report,
        requested,
    })
}

/// A node death the launcher answered with a restart (see [`Restart`]).
#[derive(Debug, Clone)]
struct Death {
    node: String,
    /// The incarnation that died (0: the first process).
    incarnation: u32,
    how: String,
    down_at_s: f64,
    restarted_at_s: f64,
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
    /// The latest `progress` counts per (node, incarnation).
    progress: Arc<Mutex<BTreeMap<(String, u32), InputProgress>>>,
}

impl SummaryLines {
    /// Keeps a `summary` line (true: relay it) or a `progress` line (false: not
    /// relayed, they come every diagnostics period from every node).
    fn push(&self, node: &str, incarnation: u32, line: &str) -> bool {
        if let Some(rest) = line.strip_prefix("progress ") {
            let field = |key: &str| {
                rest.split_whitespace()
                    .find_map(|f| f.strip_prefix(key))
                    .map(str::to_string)
            };
            let number = |key: &str| field(key).and_then(|v| v.parse::<u64>().ok());
            if let (Some(topic), Some(handled), Some(before)) = (
                field("topic="),
                number("received="),
                number("before_first="),
            ) {
                if let Ok(mut progress) = self.progress.lock() {
                    progress
                        .entry((node.to_string(), incarnation))
                        .or_default()
                        .insert(topic, (handled, before));
                }
            }
            return false;
        }
        if line.starts_with("summary ") {
            if let Ok(mut lines) = self.lines.lock() {
                lines.push((node.to_string(), line.to_string()));
            }
        }
        true
    }

    /// The gaps of the restarted nodes, from their processes' progress counts.
    fn restarts(&self, deaths: &[Death]) -> Vec<Restart> {
        let progress = self.progress.lock().map(|p| p.clone()).unwrap_or_default();
        let counts = |node: &str, incarnation: u32| {
            progress
                .get(&(node.to_string(), incarnation))
                .cloned()
                .unwrap_or_default()
        };
        deaths
            .iter()
            .map(|d| Restart {
                node: d.node.clone(),
                number: d.incarnation + 1,
                how: d.how.clone(),
                down_at_s: d.down_at_s,
                restarted_at_s: d.restarted_at_s,
                missed: missed_across(
                    &counts(&d.node, d.incarnation),
                    &counts(&d.node, d.incarnation + 1),
                ),
            })
            .collect()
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
    spec: NodeSpec,
    child: Child,
    status: Option<ExitStatus>,
    relays: Vec<std::thread::JoinHandle<()>>,
    /// 0 for the first process, +1 per restart.
    incarnation: u32,
    /// Restarts left (0: a death stops the launch).
    respawns_left: u32,
}

impl LaunchedNode {
    fn spawn(
        exe: &std::path::Path,
        spec: &NodeSpec,
        summaries: &SummaryLines,
    ) -> anyhow::Result<LaunchedNode> {
        let (child, relays) = Self::start(exe, spec, summaries, 0)?;
        Ok(LaunchedNode {
            name: spec.fully_qualified_name(),
            spec: spec.clone(),
            child,
            status: None,
            relays,
            incarnation: 0,
            respawns_left: 0,
        })
    }

    /// Starts the node's next process after it died.
    fn respawn(&mut self, exe: &std::path::Path, summaries: &SummaryLines) -> anyhow::Result<()> {
        let incarnation = self.incarnation + 1;
        let (child, mut relays) = Self::start(exe, &self.spec, summaries, incarnation)?;
        self.child = child;
        self.status = None;
        self.relays.append(&mut relays);
        self.incarnation = incarnation;
        self.respawns_left = self.respawns_left.saturating_sub(1);
        Ok(())
    }

    fn start(
        exe: &std::path::Path,
        spec: &NodeSpec,
        summaries: &SummaryLines,
        incarnation: u32,
    ) -> anyhow::Result<(Child, Vec<std::thread::JoinHandle<()>>)> {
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
            relays.push(relay(
                stdout,
                name.clone(),
                Some((summaries.clone(), incarnation)),
            ));
        }
        if let Some(stderr) = child.stderr.take() {
            relays.push(relay(stderr, name.clone(), None));
        }
        Ok((child, relays))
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
/// whose `summary` and `progress` lines are also collected, the latter not copied) or
/// stderr, each line prefixed `[node] `.
fn relay(
    from: impl Read + Send + 'static,
    node: String,
    summaries: Option<(SummaryLines, u32)>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(from).lines() {
            let Ok(line) = line else { break };
            match &summaries {
                Some((summaries, incarnation)) => {
                    if summaries.push(&node, *incarnation, &line) {
                        println!("[{node}] {line}");
                    }
                }
                None => eprintln!("[{node}] {line}"),
            }
        }
    })
}

/// Waits until every node exited (Ok when all succeeded), one failed (its error), or a
/// signal came (Ok: a requested stop). A failed node with restarts left is started
/// again instead (and its death added to `deaths`).
fn supervise(
    children: &mut [LaunchedNode],
    stop: &std::sync::atomic::AtomicBool,
    exe: &std::path::Path,
    summaries: &SummaryLines,
    started: Instant,
    deaths: &mut Vec<Death>,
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
                Some(status) if child.respawns_left > 0 => {
                    let down_at_s = started.elapsed().as_secs_f64();
                    eprintln!(
                        "[{}] died ({status}); starting it again ({} restart(s) left after this)",
                        child.name,
                        child.respawns_left - 1
                    );
                    let incarnation = child.incarnation;
                    child.respawn(exe, summaries)?;
                    deaths.push(Death {
                        node: child.name.clone(),
                        incarnation,
                        how: format!("died ({status})"),
                        down_at_s,
                        restarted_at_s: started.elapsed().as_secs_f64(),
                    });
                    running += 1;
                }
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
// tests may unwrap (house rules)
// The live tests compile this file into harness = false targets, which leave the
// #[test] functions out and the import unused.
#[allow(unused_imports)]
mod tests {
    use super::*;

    #[test]
    fn missed_messages_are_what_neither_process_handled() {
        // The first process handled 40 of /insect_points (its last progress line) and
        // had all of the writer's samples from the start; the second one's first
        // sample was the writer's 61st: 20 came while it was down.
        let earlier = InputProgress::from([("/insect_points".to_string(), (40, 0))]);
        let later = InputProgress::from([
            ("/insect_points".to_string(), (100, 60)),
            // A latched topic: its history came again (first sample 1), none missed.
            ("/tf_static".to_string(), (1, 0)),
        ]);
        assert_eq!(
            missed_across(&earlier, &later),
            vec![
                ("/insect_points".to_string(), 20),
                ("/tf_static".to_string(), 0)
            ]
        );
        // A second restart: the middle process had started after 60 samples and
        // handled 100; the third one's first sample was the writer's 201st.
        let third = InputProgress::from([("/insect_points".to_string(), (5, 200))]);
        assert_eq!(
            missed_across(&later, &third),
            vec![("/insect_points".to_string(), 40)]
        );
    }

    #[test]
    fn node_patterns_match_with_stars() {
        assert!(glob_matches(
            "*/event_driver",
            "/calibration/left/event_driver"
        ));
        assert!(glob_matches("*/event_driver", "/left/event_driver"));
        assert!(!glob_matches("*/event_driver", "/left/event_driver_2"));
        assert!(glob_matches("/tracker", "/tracker"));
        assert!(!glob_matches("/tracker", "/tracker2"));
        assert!(glob_matches("/calibration/*", "/calibration/markers_3d"));
        assert!(glob_matches("*left*", "/calibration/left/segmentation"));
        assert!(!glob_matches("*left*", "/right/segmentation"));
        assert!(glob_matches("*", "/anything"));
        // The two ends may not overlap: "/a*a" needs two a's.
        assert!(!glob_matches("/a*a", "/a"));
        assert!(glob_matches("/a*a", "/aa"));
    }

    #[test]
    fn progress_lines_are_kept_per_process_and_not_relayed() {
        let lines = SummaryLines::default();
        assert!(!lines.push(
            "/tracker",
            0,
            "progress topic=/insect_points received=7 before_first=0"
        ));
        assert!(!lines.push(
            "/tracker",
            1,
            "progress topic=/insect_points received=3 before_first=12"
        ));
        assert!(lines.push("/tracker", 1, "summary drop=\"x\" count=2"));
        let deaths = [Death {
            node: "/tracker".to_string(),
            incarnation: 0,
            how: "died (signal: 9)".to_string(),
            down_at_s: 1.0,
            restarted_at_s: 1.5,
        }];
        let restarts = lines.restarts(&deaths);
        assert_eq!(restarts.len(), 1);
        assert_eq!(restarts[0].number, 1);
        assert_eq!(restarts[0].missed, vec![("/insect_points".to_string(), 5)]);
        assert_eq!(lines.report().dropped["/tracker"]["x"], 2);
    }
}
