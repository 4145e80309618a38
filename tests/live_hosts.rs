//! Across hosts: the live graph split over two network namespaces joined by a veth pair,
//! as a robot (the drivers) and a workstation (everything else) on one link. The test
//! makes the namespaces itself (`ip netns`, a veth pair, an address on each end, a
//! multicast route for DDS discovery), runs
//! `beeline launch launch_yaml/live.launch.yaml ... --only '*/event_driver'` in one and
//! the same launch with `--skip '*/event_driver'` (every other stage and the recorder)
//! in the other, and checks that the results equal the replay's (`beeline run` on the
//! small seed-1 session), as live_pipeline does on one host.
//!
//! Needs root and `ip` (CI runs as root); anywhere else it says loudly why it is
//! skipped. A `harness = false` test like the other live tests.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![forbid(unsafe_code)]

#[path = "live_support.rs"]
mod live_support;

use live_support::{beeline, tail, TestProcess, LIVE_SPEED, LIVE_TIMEOUT};
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};

fn main() -> ExitCode {
    if let Some(why) = cannot_make_namespaces() {
        eprintln!("\n**********************************************************************");
        eprintln!("*** SKIPPED live_hosts: {why}");
        eprintln!("*** It makes two network namespaces and a veth pair; CI runs it as root.");
        eprintln!("**********************************************************************\n");
        return ExitCode::SUCCESS;
    }
    live_support::run_scenarios(&[(
        "drivers_on_one_host_the_rest_on_another_equal_the_replay",
        drivers_on_one_host_the_rest_on_another_equal_the_replay,
    )])
}

/// Why this test cannot run here (not root, no `ip`), if so.
fn cannot_make_namespaces() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let uid = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().next().map(str::to_string));
    if uid.as_deref() != Some("0") {
        return Some(format!(
            "not root (uid {})",
            uid.unwrap_or_else(|| "unknown".into())
        ));
    }
    let ip = Command::new("ip")
        .arg("-V")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    match ip {
        Ok(s) if s.success() => None,
        Ok(s) => Some(format!("`ip -V` failed ({s})")),
        Err(e) => Some(format!("cannot run `ip` (iproute2): {e}")),
    }
}

/// Two network namespaces joined by a veth pair; deleted (with the pair) when dropped.
struct TwoHosts {
    robot: String,
    workstation: String,
}

impl TwoHosts {
    fn new() -> Result<TwoHosts, String> {
        let id = std::process::id();
        let hosts = TwoHosts {
            robot: format!("beeline_robot_{id}"),
            workstation: format!("beeline_ws_{id}"),
        };
        // Interface names are at most 15 bytes.
        let (robot_if, ws_if) = (format!("blr{id}"), format!("blw{id}"));
        let (r, w) = (hosts.robot.as_str(), hosts.workstation.as_str());
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", r],
            vec!["netns", "add", w],
            vec![
                "link", "add", &robot_if, "type", "veth", "peer", "name", &ws_if,
            ],
            vec!["link", "set", &robot_if, "netns", r],
            vec!["link", "set", &ws_if, "netns", w],
            vec!["-n", r, "addr", "add", "10.231.0.1/24", "dev", &robot_if],
            vec!["-n", w, "addr", "add", "10.231.0.2/24", "dev", &ws_if],
            vec!["-n", r, "link", "set", "lo", "up"],
            vec!["-n", w, "link", "set", "lo", "up"],
            vec!["-n", r, "link", "set", &robot_if, "up", "multicast", "on"],
            vec!["-n", w, "link", "set", &ws_if, "up", "multicast", "on"],
            // DDS discovery (SPDP) goes to 239.255.0.1: route multicast over the link.
            vec!["-n", r, "route", "add", "224.0.0.0/4", "dev", &robot_if],
            vec!["-n", w, "route", "add", "224.0.0.0/4", "dev", &ws_if],
        ];
        for step in steps {
            let output = Command::new("ip")
                .args(&step)
                .output()
                .map_err(|e| format!("ip {}: {e}", step.join(" ")))?;
            if !output.status.success() {
                return Err(format!(
                    "ip {} failed: {}",
                    step.join(" "),
                    String::from_utf8_lossy(&output.stderr)
                ));
            }
        }
        Ok(hosts)
    }

    /// `beeline ARGS` inside namespace `host`.
    fn beeline_in(host: &str) -> Command {
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", host])
            .arg(env!("CARGO_BIN_EXE_beeline"))
            .env_remove("ROS_DOMAIN_ID");
        command
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        for host in [&self.robot, &self.workstation] {
            let _ = Command::new("ip")
                .args(["netns", "del", host])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }
}

fn drivers_on_one_host_the_rest_on_another_equal_the_replay() -> Result<(), String> {
    let replay = live_support::cached_small_replay()?;
    let session = live_support::cached_small_session()?;
    let hosts = TwoHosts::new()?;
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let live = dir.path().join("live");
    let robot_out = dir.path().join("robot");
    let launch_file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_yaml/live.launch.yaml");
    let launch = |host: &str, out: &PathBuf, select: [&str; 2]| {
        let mut command = TwoHosts::beeline_in(host);
        command
            .arg("launch")
            .arg(&launch_file)
            .arg(format!("session:={}", session.display()))
            .arg(format!("out:={}", out.display()))
            .arg(format!("speed:={LIVE_SPEED}"))
            .args(select);
        command
    };
    // The workstation first: the drivers wait for their subscribers (--wait-for), which
    // only match once discovery has crossed the link.
    let mut workstation = TestProcess::spawn(
        "workstation launch",
        launch(&hosts.workstation, &live, ["--skip", "*/event_driver"]),
    )?;
    let mut robot = TestProcess::spawn(
        "robot launch",
        launch(&hosts.robot, &robot_out, ["--only", "*/event_driver"]),
    )?;
    let robot_result = robot.wait(LIVE_TIMEOUT);
    let (ws_ok, ws_out, ws_err) = workstation.wait(LIVE_TIMEOUT)?;
    let (robot_ok, robot_stdout, robot_err) = robot_result?;
    let context = || {
        format!(
            "--- robot stderr (tail)\n{}\n--- workstation stdout (tail)\n{}\n--- workstation stderr (tail)\n{}",
            tail(&robot_err, 30),
            tail(&ws_out, 40),
            tail(&ws_err, 60)
        )
    };
    if !(robot_ok && ws_ok) {
        return Err(format!(
            "a launch failed (robot ok {robot_ok}, workstation ok {ws_ok})\n{}",
            context()
        ));
    }
    // Only the four drivers ran on the robot, and they published.
    let robot_nodes: Vec<&str> = robot_stdout
        .lines()
        .filter_map(|l| l.strip_prefix('['))
        .filter_map(|l| l.split_once("] summary node=").map(|(n, _)| n))
        .collect();
    if robot_nodes.len() != 4 || !robot_nodes.iter().all(|n| n.ends_with("/event_driver")) {
        return Err(format!(
            "the robot ran {robot_nodes:?}, expected the four event drivers\n{}",
            context()
        ));
    }
    live_support::expect_replay_results(&live, &replay, &context)?;
    // The recorder (on the workstation) got every driver packet over the link: as many
    // /left/events as the replay's bag.
    let counts = |dir: &std::path::Path| -> Result<Option<u64>, String> {
        let mut info = beeline();
        info.args(["bag", "info"]).arg(dir);
        let text = live_support::run_checked("beeline bag info", info)?;
        Ok(text
            .lines()
            .find(|l| l.starts_with("/left/events "))
            .and_then(|l| l.split_whitespace().nth(2)?.parse().ok()))
    };
    let (live_events, replay_events) = (
        counts(&live.join("recording"))?,
        counts(&replay.join("bag"))?,
    );
    if live_events.is_none() || live_events != replay_events {
        return Err(format!(
            "/left/events: the workstation recorded {live_events:?}, the replay has {replay_events:?}"
        ));
    }
    Ok(())
}
