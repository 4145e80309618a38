//! Live = replay: the small simulated session (`beeline sim --preset small --seed 1`)
//! through `beeline launch launch_yaml/live.launch.yaml` (every stage its own process
//! over DDS, drivers at LIVE_SPEED × real time, a recorder of every topic) gives the same
//! trajectories.csv and visits.csv as `beeline run` (the in-process replay).
//!
//! Why equality can hold at all: the live shell hands each node its inputs in the
//! replay's order (latched inputs first, data inputs merged by stamp once every open
//! input has a message waiting; `LiveOptions::stamp_order`), so every stage sees the
//! same messages in the same order as in the replay. What the test allows is only the
//! CSV's printing: see `live_support::CSV_TOLERANCE`. It also checks that nothing was lost or handled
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

use live_support::{beeline, run_checked, tail, TestProcess, IN_NETNS, LIVE_SPEED, LIVE_TIMEOUT};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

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
        .arg(format!("speed:={LIVE_SPEED}"));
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
    // Nothing lost between the processes, nothing handled out of stamp order.
    live_support::expect_replay_results(&live, &replay, &context)?;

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
