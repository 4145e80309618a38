//! Live = replay: the small simulated session (`beeline sim --preset small --seed 1`)
//! through `beeline launch launch_yaml/live.launch.yaml` (every stage its own process
//! over DDS, drivers at SPEED × real time, a recorder of every topic) gives the same
//! trajectories.csv and visits.csv as `beeline run` (the in-process replay).
//!
//! Why equality can hold at all: the live shell hands each node its inputs in the
//! replay's order (latched inputs first, data inputs merged by stamp once every open
//! input has a message waiting; `LiveOptions::stamp_order`), so every stage sees the
//! same messages in the same order as in the replay. What the test allows is only the
//! CSV's printing: see `CSV_TOLERANCE`. It also checks that nothing was lost or handled
//! out of order (run.json's `dropped`), and that rosbags reads the recorder's bag with
//! the same counts as our reader.
//!
//! A `harness = false` test like live_launch: it re-executes itself in a private
//! network namespace (multicast loopback), then runs the real `beeline` binary. The
//! simulated session and the replay's results are cached under the target directory,
//! keyed by the binary (live_support; live_faults and live_hosts share them).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![forbid(unsafe_code)]

#[path = "live_support.rs"]
mod live_support;

use live_support::{beeline, compare_csv, csv_rows, run_checked, tail, TestProcess, IN_NETNS};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Duration;

/// Drivers publish at this multiple of real time: the session's 6 s of calibration
/// (which runs beside the 4 s measurement) then takes 1.5 s, and the 16 processes on
/// CI's 2 cores still keep up (the shell waits for acknowledgements, so a slow reader
/// slows its writer down instead of losing messages).
const SPEED: &str = "4";
/// Bound on the live run (measured: well under a minute on 2 busy cores).
const LIVE_TIMEOUT: Duration = Duration::from_secs(240);
/// trajectories.csv and visits.csv print 6 decimals; the same computation on the same
/// inputs prints the same digits, so this only allows a last-digit rounding flip
/// (1e-6) from a different summation order, with margin for the float parse.
const CSV_TOLERANCE: f64 = 1.5e-6;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if std::env::var_os(IN_NETNS).is_none() {
        return live_support::reexec_in_netns("live_pipeline", &args);
    }
    live_support::run_scenarios(&[("live_equals_replay", live_equals_replay)])
}

/// Messages per topic of `bag` as rosbags reads it (`None` without the test Python).
fn rosbags_counts(bag: &Path) -> Result<Option<String>, String> {
    let python = std::env::var_os("BEELINE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    let script = "import sys\n\
                  from rosbags.rosbag2 import Reader\n\
                  with Reader(sys.argv[1]) as r:\n\
                  \x20   for c in sorted(r.connections, key=lambda c: c.topic):\n\
                  \x20       print(c.topic, c.msgcount)\n";
    let output = Command::new(&python).args(["-c", script]).arg(bag).output();
    match output {
        Ok(o) if o.status.success() => Ok(Some(String::from_utf8_lossy(&o.stdout).into_owned())),
        Ok(o) => Err(format!(
            "rosbags could not read {}: {}",
            bag.display(),
            String::from_utf8_lossy(&o.stderr)
        )),
        Err(_) if std::env::var("BEELINE_ALLOW_MISSING_PY").as_deref() == Ok("1") => Ok(None),
        Err(e) => Err(format!(
            "cannot run {} (set up the test Python, or BEELINE_ALLOW_MISSING_PY=1): {e}",
            python.display()
        )),
    }
}

/// Messages per topic of `bag` as `beeline bag info` lists them, in the same layout.
fn our_counts(bag: &Path) -> Result<String, String> {
    let mut info = beeline();
    info.args(["bag", "info"]).arg(bag);
    let text = run_checked("beeline bag info", info)?;
    let mut lines: Vec<String> = text
        .lines()
        .filter(|l| l.starts_with('/'))
        .filter_map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            Some(format!("{} {}", fields.first()?, fields.get(2)?))
        })
        .collect();
    lines.sort();
    Ok(lines.iter().map(|l| format!("{l}\n")).collect())
}

fn live_equals_replay() -> Result<(), String> {
    let session = live_support::cached_small_session()?;
    let replay = live_support::cached_small_replay()?;
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let live = dir.path().join("live");

    let launch_file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_yaml/live.launch.yaml");
    let mut command = beeline();
    command
        .arg("launch")
        .arg(&launch_file)
        .arg(format!("session:={}", session.display()))
        .arg(format!("out:={}", live.display()))
        .arg(format!("speed:={SPEED}"));
    let (ok, out, err) = TestProcess::spawn("beeline launch", command)?.wait(LIVE_TIMEOUT)?;
    let context = || {
        format!(
            "--- stdout (tail)\n{}\n--- stderr (tail)\n{}",
            tail(&out, 60),
            tail(&err, 60)
        )
    };
    if !ok {
        return Err(format!("the live launch failed\n{}", context()));
    }
    compare_csv(&live, &replay, "trajectories.csv", 1, CSV_TOLERANCE)
        .map_err(|e| format!("{e}\n{}", context()))?;
    compare_csv(&live, &replay, "visits.csv", 2, CSV_TOLERANCE)
        .map_err(|e| format!("{e}\n{}", context()))?;
    let trajectories = csv_rows(&replay.join("trajectories.csv"), 1)?;
    if trajectories.is_empty() {
        return Err("the replay found no trajectory: nothing was compared".to_string());
    }

    // Nothing lost between the processes, nothing handled out of stamp order.
    let run_json = std::fs::read_to_string(live.join("run.json")).map_err(|e| e.to_string())?;
    for bad in [
        "messages lost on",
        "stopped waiting for a silent input",
        "input backlog full on",
        "gave up waiting for acknowledgements",
    ] {
        if run_json.contains(bad) {
            return Err(format!("live run.json reports \"{bad}\":\n{run_json}"));
        }
    }

    // The recorder's bag: rosbags and our reader agree on every topic's count.
    let recording = live.join("recording");
    let ours = our_counts(&recording)?;
    if let Some(theirs) = rosbags_counts(&recording)? {
        if theirs != ours {
            return Err(format!(
                "rosbags counts differ from ours\n--- rosbags\n{theirs}--- beeline\n{ours}"
            ));
        }
    }
    Ok(())
}
