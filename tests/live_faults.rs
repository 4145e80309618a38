//! Faults of the live graph:
//! - a real stage (the tracker) that fails at start-up on a bad parameter stops the
//!   whole launch promptly, with the stage's own error naming the parameter and the
//!   value, and leaves no node running;
//! - the tracker killed (SIGKILL) mid-run on the small simulated session is started
//!   again by the launcher (`--respawn /tracker`): the launch finishes by itself, the
//!   restarted tracker handles the rest of /insect_points, upstream went on (the
//!   recorder has every message stereo_depth published), and the restart with its
//!   missed-message count is in the launcher's stderr and run.json;
//! - a recorder killed mid-run (SIGKILL) leaves a bag that `beeline bag info` reads up
//!   to its last flush, and the launch stops with the recorder's death.
//!
//! A `harness = false` test like live_launch: it re-executes itself in a private network
//! namespace (multicast loopback), then runs the real `beeline` binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![forbid(unsafe_code)]

#[path = "live_support.rs"]
mod live_support;

use live_support::{
    beeline, cached_small_session, children_of, processes_with_arg, summary_count, tail,
    TestProcess, IN_NETNS,
};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

/// Bound on the launch: a failure that hangs shows as this timeout.
const LAUNCH_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the failing start-up may take to stop the launch: the tracker fails while
/// reading its parameters (milliseconds), the launcher polls every 50 ms and stops the
/// other node within its shutdown flush; 20 s leaves room for a loaded CI machine.
const FAILURE_STOP_LIMIT: Duration = Duration::from_secs(20);

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if std::env::var_os(IN_NETNS).is_none() {
        return live_support::reexec_in_netns("live_faults", &args);
    }
    live_support::run_scenarios(&[
        (
            "a_stage_with_a_bad_parameter_stops_the_launch",
            a_stage_with_a_bad_parameter_stops_the_launch,
        ),
        (
            "a_killed_recorder_leaves_a_bag_read_to_its_last_flush",
            a_killed_recorder_leaves_a_bag_read_to_its_last_flush,
        ),
        (
            "a_killed_tracker_is_restarted_and_the_gap_reported",
            a_killed_tracker_is_restarted_and_the_gap_reported,
        ),
    ])
}

/// Bound on the live run of the small session (live_pipeline measured ~50 s on 2
/// busy cores in a debug build; the killed tracker's writers stay in discovery until
/// its lease expires, up to 50 s more, which the nodes after it wait out).
const SESSION_LAUNCH_TIMEOUT: Duration = Duration::from_secs(300);
/// How long the tracker may take to get its first /insect_points: the whole
/// calibration and the first stereo window go first.
const FIRST_POINTS_TIMEOUT: Duration = Duration::from_secs(180);
/// Drivers at this multiple of real time, as in live_pipeline.
const SPEED: &str = "4";

/// The node process `node` (its `__node:=` argument) started by launcher `launcher`.
fn node_process(launcher: u32, node: &str) -> Option<u32> {
    let named = processes_with_arg(&format!("__node:={node}"));
    children_of(launcher)
        .into_iter()
        .find(|pid| named.contains(pid))
}

fn kill_9(pid: u32) -> Result<(), String> {
    let status = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .map_err(|e| format!("kill: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("kill -KILL {pid} failed: {status}"))
    }
}

/// The stdout lines the launcher relayed from `node` (e.g. `/tracker`), unprefixed.
fn node_lines(out: &str, node: &str) -> String {
    let prefix = format!("[{node}] ");
    out.lines()
        .filter_map(|l| l.strip_prefix(&prefix))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Messages per topic of `bag`, from `beeline bag info`.
fn bag_counts(bag: &Path) -> Result<std::collections::BTreeMap<String, u64>, String> {
    let output = beeline()
        .args(["bag", "info"])
        .arg(bag)
        .output()
        .map_err(|e| format!("beeline bag info: {e}"))?;
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    if !output.status.success() {
        return Err(format!(
            "beeline bag info {} failed: {}\n{text}",
            bag.display(),
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    Ok(text
        .lines()
        .filter(|l| l.starts_with('/'))
        .filter_map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            Some((fields.first()?.to_string(), fields.get(2)?.parse().ok()?))
        })
        .collect())
}

fn a_killed_tracker_is_restarted_and_the_gap_reported() -> Result<(), String> {
    let session = cached_small_session()?;
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let out_dir = dir.path().join("live");
    let launch_file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_yaml/live.launch.yaml");
    let mut command = beeline();
    command
        .arg("launch")
        .arg(&launch_file)
        .arg(format!("session:={}", session.display()))
        .arg(format!("out:={}", out_dir.display()))
        .arg(format!("speed:={SPEED}"))
        // Writers give up on the killed tracker after 5 s instead of the default 20 s,
        // to keep the test short; a live reader is never starved that long here (the
        // tracker is idle between its few /insect_points).
        .arg("ack_give_up_ms:=5000")
        .args(["--respawn", "/tracker"]);
    let started = Instant::now();
    let mut launch = TestProcess::spawn("beeline launch", command)?;
    let launcher = launch.id().ok_or("no launcher process")?;

    // Kill the tracker once it has handled its first /insect_points (of 5 in this
    // session): mid-run, with stereo_depth still producing.
    let deadline = Instant::now() + FIRST_POINTS_TIMEOUT;
    let handled_at_kill = loop {
        if Instant::now() >= deadline {
            let (_, out, err) = launch.wait(Duration::from_secs(1)).unwrap_or_default();
            return Err(format!(
                "the tracker handled no /insect_points within {} s\n--- stdout\n{}\n--- stderr\n{}",
                FIRST_POINTS_TIMEOUT.as_secs(),
                tail(&out, 80),
                tail(&err, 80)
            ));
        }
        let status = beeline_runtime::live::call_get_status(
            0,
            "/tracker",
            "/insect_points",
            Duration::from_secs(2),
        );
        let handled = status
            .ok()
            .and_then(|s| s.topics.first().map(|t| t.received))
            .unwrap_or(0);
        if handled >= 1 {
            break handled;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let stereo_running_at_kill = node_process(launcher, "stereo_depth").is_some();
    let tracker = node_process(launcher, "tracker").ok_or("no tracker process to kill")?;
    kill_9(tracker)?;
    let killed_at = Instant::now();

    let (ok, out, err) = launch.wait(SESSION_LAUNCH_TIMEOUT)?;
    let context = || {
        format!(
            "--- stdout (tail)\n{}\n--- stderr (tail)\n{}",
            tail(&out, 80),
            tail(&err, 80)
        )
    };
    if !ok {
        return Err(format!(
            "the launch failed after the tracker was killed\n{}",
            context()
        ));
    }
    if !stereo_running_at_kill {
        return Err(format!(
            "stereo_depth had already finished when the tracker was killed (not mid-run)\n{}",
            context()
        ));
    }
    // The launcher said it restarted the tracker, and how many messages it missed.
    let restart_line = err
        .lines()
        .find(|l| l.starts_with("[/tracker] restart 1: died (") && l.contains("signal: 9"));
    let missed_line = err.lines().find(|l| {
        l.starts_with("[/tracker] restart 1: at most ")
            && l.ends_with("on /insect_points handled by neither process")
    });
    let (Some(_), Some(missed_line)) = (restart_line, missed_line) else {
        return Err(format!(
            "no restart report for /tracker on the launcher's stderr\n{}",
            context()
        ));
    };
    let missed: u64 = missed_line
        .trim_start_matches("[/tracker] restart 1: at most ")
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| format!("unreadable count in {missed_line:?}"))?;
    // The restarted tracker handled the rest; the recorder kept everything stereo_depth
    // published (upstream did not stand still behind the dead reader).
    let tracker_lines = node_lines(&out, "/tracker");
    let stereo_lines = node_lines(&out, "/stereo_depth");
    let handled_after = summary_count(&tracker_lines, "/insect_points", "received");
    let published = summary_count(&stereo_lines, "/insect_points", "published");
    let recorded = bag_counts(&out_dir.join("recording"))?
        .get("/insect_points")
        .copied();
    let (Some(handled_after), Some(published)) = (handled_after, published) else {
        return Err(format!(
            "no summary of the restarted tracker or of stereo_depth\n{}",
            context()
        ));
    };
    if handled_after == 0 || recorded != Some(published) {
        return Err(format!(
            "restarted tracker handled {handled_after}, stereo_depth published {published}, \
             the recorder has {recorded:?}\n{}",
            context()
        ));
    }
    // The restarted tracker's first sample came after `before_first` of them, and it
    // lost none after that; the missed count is what came before it minus what the
    // first tracker's last progress line had handled (which may be older than the
    // kill, so it over-counts): at most `before_first`.
    let before_first = tracker_lines
        .lines()
        .find_map(|l| l.strip_prefix("summary before_first topic=/insect_points n="))
        .and_then(|n| n.parse::<u64>().ok())
        .ok_or_else(|| format!("no before_first of the restarted tracker\n{}", context()))?;
    if before_first + handled_after != published || missed > before_first {
        return Err(format!(
            "restarted tracker: first sample after {before_first}, handled {handled_after}, \
             of {published} published; reported missed {missed}\n{}",
            context()
        ));
    }
    // What happened, for the test log (the timings vary with the machine's load).
    println!(
        "  tracker killed after {handled_at_kill} of {published} /insect_points at {:.1} s; \
         the launch ended {:.1} s later; the restarted tracker started after \
         {before_first} and handled {handled_after}; at most {missed} missed",
        killed_at.duration_since(started).as_secs_f64(),
        killed_at.elapsed().as_secs_f64()
    );
    let run_json = std::fs::read_to_string(out_dir.join("run.json")).map_err(|e| e.to_string())?;
    for reported in [
        "restart 1: died (",
        "restart 1: messages missed on /insect_points (at most)",
    ] {
        if !run_json.contains(reported) {
            return Err(format!("run.json lacks \"{reported}\":\n{run_json}"));
        }
    }
    Ok(())
}

fn a_killed_recorder_leaves_a_bag_read_to_its_last_flush() -> Result<(), String> {
    let suffix = std::process::id();
    let (source, recorder) = (format!("source_{suffix}"), format!("recorder_{suffix}"));
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let bag = dir.path().join("recording");
    // Packets 1 ms of stamps apart at real time until stopped (count 0), a flush every
    // 100 ms of stamps.
    let text = format!(
        "launch:\n\
         - node:\n    pkg: beeline_runtime\n    exec: probe_source\n    name: {source}\n    \
         param:\n    - {{name: count, value: 0}}\n    - {{name: payload_bytes, value: 256}}\n\
         - node:\n    pkg: beeline_runtime\n    exec: recorder\n    name: {recorder}\n    \
         param:\n    - {{name: bag_dir, value: \"{}\"}}\n    - {{name: flush_period_ms, value: 100.0}}\n",
        bag.display()
    );
    let file = dir.path().join("record.launch.yaml");
    std::fs::write(&file, text).map_err(|e| e.to_string())?;
    let mut command = beeline();
    command.arg("launch").arg(&file);
    let mut launch = TestProcess::spawn("beeline launch", command)?;
    let launcher = launch.id().ok_or("no launcher process")?;
    // Kill it once a flush has happened (metadata.yaml is rewritten at each).
    let deadline = Instant::now() + LAUNCH_TIMEOUT;
    let flushed = |bag: &Path| {
        bag_counts(bag)
            .ok()
            .and_then(|c| c.get("/events").copied())
            .unwrap_or(0)
    };
    while flushed(&bag) == 0 {
        if Instant::now() >= deadline {
            return Err("the recorder flushed nothing in time".to_string());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let pid = node_process(launcher, &recorder).ok_or("no recorder process to kill")?;
    kill_9(pid)?;
    let (ok, out, err) = launch.wait(LAUNCH_TIMEOUT)?;
    let context = || {
        format!(
            "--- stdout\n{}\n--- stderr\n{}",
            tail(&out, 80),
            tail(&err, 80)
        )
    };
    if ok {
        return Err(format!(
            "the launch succeeded although its recorder was killed\n{}",
            context()
        ));
    }
    if !err.contains(&format!("node /{recorder} failed")) {
        return Err(format!(
            "the launcher did not name the dead recorder\n{}",
            context()
        ));
    }
    // The killed recording reads, up to its last flush: some of the packets, not more
    // than the source published (it was stopped by the launcher after the death).
    let recorded = flushed(&bag);
    let published = summary_count(
        &node_lines(&out, &format!("/{source}")),
        "/events",
        "published",
    );
    match published {
        Some(published) if recorded > 0 && recorded <= published => Ok(()),
        _ => Err(format!(
            "the killed recording reads {recorded} packets, the source published {published:?}\n{}",
            context()
        )),
    }
}

fn a_stage_with_a_bad_parameter_stops_the_launch() -> Result<(), String> {
    let suffix = std::process::id();
    let (tracker, sink) = (format!("tracker_{suffix}"), format!("sink_{suffix}"));
    // The sink alone would run for ever: nobody publishes its input.
    let text = format!(
        "launch:\n\
         - node: {{pkg: beeline_runtime, exec: probe_sink, name: {sink}}}\n\
         - node:\n    pkg: tracker\n    exec: tracker\n    name: {tracker}\n    param:\n    \
         - {{name: gap_ms, value: -5.0}}\n"
    );
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let file = dir.path().join("bad_stage.launch.yaml");
    std::fs::write(&file, text).map_err(|e| e.to_string())?;
    let mut command = Command::new(env!("CARGO_BIN_EXE_beeline"));
    command.arg("launch").arg(&file).env_remove("ROS_DOMAIN_ID");
    let started = Instant::now();
    let (ok, out, err) = TestProcess::spawn("beeline launch", command)?.wait(LAUNCH_TIMEOUT)?;
    let took = started.elapsed();
    let context = || format!("--- stdout\n{out}\n--- stderr\n{err}");
    if ok {
        return Err(format!(
            "the launch succeeded with gap_ms = -5\n{}",
            context()
        ));
    }
    if took > FAILURE_STOP_LIMIT {
        return Err(format!(
            "the launch took {:.1} s to stop, limit {} s\n{}",
            took.as_secs_f64(),
            FAILURE_STOP_LIMIT.as_secs(),
            context()
        ));
    }
    let stage_error = err.lines().any(|l| {
        l.starts_with(&format!("[/{tracker}] ")) && l.contains("gap_ms") && l.contains("-5")
    });
    let verdict = err.contains(&format!("node /{tracker} failed"));
    if !stage_error || !verdict {
        return Err(format!(
            "expected the tracker's error naming gap_ms = -5 and the launcher saying it failed\n{}",
            context()
        ));
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let left: Vec<u32> = [&tracker, &sink]
            .iter()
            .flat_map(|n| processes_with_arg(&format!("__node:={n}")))
            .collect();
        if left.is_empty() {
            return Ok(());
        }
        if Instant::now() >= deadline {
            return Err(format!("node processes left running: {left:?}"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
