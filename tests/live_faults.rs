//! Faults of the live graph. So far: a real stage (the tracker) that fails at start-up on
//! a bad parameter stops the whole launch promptly, with the stage's own error naming
//! the parameter and the value, and leaves no node running; a killed recorder is covered
//! by the recorder's unit test (the bag reads up to its last flush). Killing and
//! restarting a middle stage mid-run is not written yet (see the README, "Live graph").
//!
//! A `harness = false` test like live_launch: it re-executes itself in a private network
//! namespace (multicast loopback), then runs the real `beeline` binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![forbid(unsafe_code)]

#[path = "live_support.rs"]
mod live_support;

use live_support::{processes_with_arg, TestProcess, IN_NETNS};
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
    live_support::run_scenarios(&[(
        "a_stage_with_a_bad_parameter_stops_the_launch",
        a_stage_with_a_bad_parameter_stops_the_launch,
    )])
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
