//! What the live tests (live_dds, live_cyclone, live_launch) share: running inside a
//! private network namespace, starting node processes with a time bound, and reading
//! the `summary` lines that `beeline node` prints. Included with `#[path]`; not a test
//! target of its own.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)
#![allow(dead_code)] // each test uses a part

use std::io::Read;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Set in the environment of the copy of the test that runs inside the namespace.
pub const IN_NETNS: &str = "BEELINE_TEST_IN_NETNS";

/// The first argument that makes a test binary run as a beeline node process.
pub const AS_NODE: &str = "--as-beeline-node";

/// Runs this binary again inside a fresh network namespace with a multicast loopback
/// (the host's loopback has no multicast flag, and tests must not see other DDS
/// traffic). `test` names the test in the skip message.
pub fn reexec_in_netns(test: &str, args: &[String]) -> ExitCode {
    let setup = "ip link set lo up && ip link set lo multicast on && \
                 ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"";
    let status = Command::new("unshare")
        .arg("-n")
        .arg("sh")
        .arg("-c")
        .arg(setup)
        .args(args)
        .env(IN_NETNS, "1")
        .status();
    match status {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        Ok(s) if s.code() == Some(1) => ExitCode::FAILURE,
        Ok(s) => {
            let can_unshare = Command::new("unshare")
                .args(["-n", "true"])
                .status()
                .is_ok_and(|s| s.success());
            if can_unshare {
                eprintln!("{test} failed: {s}");
                ExitCode::FAILURE
            } else {
                skip_loudly(
                    test,
                    "cannot create a network namespace (`unshare -n` needs root)",
                )
            }
        }
        Err(e) => skip_loudly(test, &format!("cannot run unshare: {e}")),
    }
}

fn skip_loudly(test: &str, why: &str) -> ExitCode {
    eprintln!("\n**********************************************************************");
    eprintln!("*** SKIPPED {test}: {why}");
    eprintln!("*** These tests need a private network namespace; CI runs them as root.");
    eprintln!("**********************************************************************\n");
    ExitCode::SUCCESS
}

/// A named test scenario: Ok, or what went wrong.
pub type Scenario<'a> = (&'a str, fn() -> Result<(), String>);

/// Runs the named scenarios in order, prints `test NAME ... ok|FAILED` for each, and
/// fails when one failed.
pub fn run_scenarios(scenarios: &[Scenario]) -> ExitCode {
    let mut failed = 0;
    for (name, scenario) in scenarios {
        let started = Instant::now();
        match scenario() {
            Ok(()) => println!(
                "test {name} ... ok ({:.1} s)",
                started.elapsed().as_secs_f64()
            ),
            Err(e) => {
                println!("test {name} ... FAILED\n{e}");
                failed += 1;
            }
        }
    }
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// A child process with its output collected (by threads, so a chatty child never
/// blocks on a full pipe); killed when dropped.
pub struct TestProcess {
    pub name: String,
    child: Option<Child>,
    output: Option<(OutputReader, OutputReader)>,
}

type OutputReader = std::thread::JoinHandle<String>;

fn collect(from: Option<impl Read + Send + 'static>) -> OutputReader {
    std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut from) = from {
            let mut bytes = Vec::new();
            let _ = from.read_to_end(&mut bytes);
            text = String::from_utf8_lossy(&bytes).into_owned();
        }
        text
    })
}

impl TestProcess {
    /// Starts `command` with piped stdout/stderr; `name` labels messages.
    pub fn spawn(name: &str, mut command: Command) -> Result<TestProcess, String> {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start {name}: {e}"))?;
        let output = (collect(child.stdout.take()), collect(child.stderr.take()));
        Ok(TestProcess {
            name: name.to_string(),
            child: Some(child),
            output: Some(output),
        })
    }

    /// A node process: this test binary again, as `beeline node PKG EXEC ARGS`.
    pub fn node(pkg_exec: &str, args: &[&str]) -> Result<TestProcess, String> {
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let (pkg, exec) = pkg_exec.split_once('/').ok_or("pkg/exec")?;
        let mut command = Command::new(exe);
        command.arg(AS_NODE).arg(pkg).arg(exec).args(args);
        TestProcess::spawn(pkg_exec, command)
    }

    /// The process id, while it has not been waited for.
    pub fn id(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Waits for the exit (killing it after `timeout`); returns (success, stdout,
    /// stderr).
    pub fn wait(&mut self, timeout: Duration) -> Result<(bool, String, String), String> {
        let mut child = self.child.take().ok_or("already waited")?;
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
                break Some(status);
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // The readers end when the pipes close: at the exit of the child and of any
        // grandchild that inherited them.
        let (stdout, stderr) = match self.output.take() {
            Some((out, err)) => (
                out.join().unwrap_or_default(),
                err.join().unwrap_or_default(),
            ),
            None => (String::new(), String::new()),
        };
        match status {
            Some(status) => Ok((status.success(), stdout, stderr)),
            None => Err(format!(
                "{} did not exit within {} s (killed)\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
                self.name,
                timeout.as_secs()
            )),
        }
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) {
        if let Some(child) = &self.child {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(child.id().to_string())
                .status();
        }
    }
}

impl Drop for TestProcess {
    fn drop(&mut self) {
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The value of `key=` on the `summary topic=...` line for `topic` (a line may carry a
/// launcher's `[node] ` prefix).
pub fn summary_count(stdout: &str, topic: &str, key: &str) -> Option<u64> {
    let start = format!("summary topic={topic} ");
    let line = stdout
        .lines()
        .map(strip_node_prefix)
        .find(|l| l.starts_with(&start))?;
    line.split_whitespace()
        .find_map(|field| field.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.parse().ok())
}

/// The `summary drop=` lines.
pub fn summary_drops(stdout: &str) -> Vec<&str> {
    stdout
        .lines()
        .map(strip_node_prefix)
        .filter(|l| l.starts_with("summary drop="))
        .collect()
}

fn strip_node_prefix(line: &str) -> &str {
    match line
        .strip_prefix('[')
        .and_then(|rest| rest.split_once("] "))
    {
        Some((_, rest)) => rest,
        None => line,
    }
}

/// The ids of the live children of process `parent` (from /proc; zombies excluded).
pub fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            process_state(*pid).is_some_and(|(state, ppid)| ppid == parent && state != 'Z')
        })
        .collect()
}

/// Whether process `pid` exists and is not a zombie.
pub fn is_alive(pid: u32) -> bool {
    process_state(pid).is_some_and(|(state, _)| state != 'Z')
}

/// (state, parent id) of a process, from /proc/PID/stat.
fn process_state(pid: u32) -> Option<(char, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid ...": comm may hold spaces, so split after the last ')'.
    let rest = stat.rsplit_once(')')?.1;
    let mut fields = rest.split_whitespace();
    let state = fields.next()?.chars().next()?;
    let ppid = fields.next()?.parse().ok()?;
    Some((state, ppid))
}

/// The live processes whose command line has an argument equal to `arg`.
pub fn processes_with_arg(arg: &str) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| is_alive(*pid))
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|line| line.split(|b| *b == 0).any(|a| a == arg.as_bytes()))
        })
        .collect()
}

/// The `beeline` binary under test, without the caller's `ROS_DOMAIN_ID`.
pub fn beeline() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_beeline"));
    command.env_remove("ROS_DOMAIN_ID");
    command
}

/// A directory under the target directory keyed by this build of the binary: what
/// is kept there (a simulated session, a replay's results) is made once per build.
fn build_cache(name: &str) -> Result<std::path::PathBuf, String> {
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_beeline"));
    let meta = std::fs::metadata(&exe).map_err(|e| format!("{}: {e}", exe.display()))?;
    let built = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_secs());
    Ok(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("{name}_{}_{built}", meta.len())))
}

/// Runs `fill` into a fresh partial directory and renames it to `cache`; a test
/// process that lost the race keeps the winner's (the same) contents.
fn fill_cache(
    cache: &std::path::Path,
    fill: impl FnOnce(&std::path::Path) -> Result<(), String>,
) -> Result<(), String> {
    let partial = cache.with_extension(format!("partial{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&partial);
    fill(&partial)?;
    if std::fs::rename(&partial, cache).is_err() {
        let _ = std::fs::remove_dir_all(&partial);
    }
    remove_older_builds(cache);
    Ok(())
}

/// Deletes the caches of the same name made for earlier builds (`NAME_LEN_TIME`
/// beside `cache`), so the target directory does not grow by a session per build.
fn remove_older_builds(cache: &std::path::Path) {
    let (Some(parent), Some(file)) = (cache.parent(), cache.file_name().and_then(|f| f.to_str()))
    else {
        return;
    };
    // NAME_LEN_TIME: the name is everything before the last two fields.
    let mut fields = file.rsplitn(3, '_');
    let (Some(_), Some(_), Some(name)) = (fields.next(), fields.next(), fields.next()) else {
        return;
    };
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let other = entry.file_name();
        let Some(other) = other.to_str() else {
            continue;
        };
        let older = other != file
            && other.strip_prefix(name).is_some_and(|rest| {
                let mut parts = rest.trim_start_matches('_').split('_');
                let digits = |p: Option<&str>| {
                    p.is_some_and(|p| p.chars().all(|c| c.is_ascii_digit()) && !p.is_empty())
                };
                rest.starts_with('_')
                    && digits(parts.next())
                    && digits(parts.next())
                    && parts.next().is_none()
            });
        if older {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Runs `command` to success; its stdout, or an error with both outputs.
pub fn run_checked(what: &str, mut command: Command) -> Result<String, String> {
    let output = command.output().map_err(|e| format!("{what}: {e}"))?;
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    if output.status.success() {
        Ok(stdout)
    } else {
        Err(format!(
            "{what} failed ({})\n--- stdout\n{stdout}\n--- stderr\n{}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        ))
    }
}

/// The small seed-1 session (`beeline sim --seed 1 --preset small`), simulated once
/// per build of the binary (the same cache as live_pipeline's).
pub fn cached_small_session() -> Result<std::path::PathBuf, String> {
    let cache = build_cache("live_pipeline_small_seed1")?;
    let yaml = cache.join("session.yaml");
    if !yaml.exists() {
        fill_cache(&cache, |dir| {
            let mut sim = beeline();
            sim.args(["sim", "--seed", "1", "--preset", "small", "--out"])
                .arg(dir);
            run_checked("beeline sim", sim).map(|_| ())
        })?;
    }
    Ok(yaml)
}

/// `beeline run` of [`cached_small_session`], once per build of the binary (a replay
/// is deterministic: byte-identical for the same binary and session).
pub fn cached_small_replay() -> Result<std::path::PathBuf, String> {
    let session = cached_small_session()?;
    let cache = build_cache("live_small_seed1_replay")?;
    if !cache.join("trajectories.csv").exists() {
        fill_cache(&cache, |dir| {
            let mut run = beeline();
            run.arg("run").arg(&session).arg("--out").arg(dir);
            run_checked("beeline run", run).map(|_| ())
        })?;
    }
    Ok(cache)
}

/// One row of a result CSV: its id columns and its numeric columns.
pub type CsvRow = (Vec<String>, Vec<f64>);

/// The rows of a result CSV, comments and header skipped.
pub fn csv_rows(path: &std::path::Path, id_columns: usize) -> Result<Vec<CsvRow>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let split = id_columns.min(fields.len());
        let ids = fields[..split].iter().map(|s| s.to_string()).collect();
        let values = fields[split..]
            .iter()
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|e| format!("{}: {v:?}: {e}", path.display()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        rows.push((ids, values));
    }
    Ok(rows)
}

/// Drivers publish at this multiple of real time in the live tests that compare with the
/// replay: the small session's 6 s of calibration (beside its 4 s measurement) then take
/// 1.5 s, and the 16 processes on CI's 2 cores still keep up (the shell waits for
/// acknowledgements, so a slow reader slows its writer down instead of losing messages).
pub const LIVE_SPEED: &str = "4";
/// Bound on one live launch of the small session (measured: well under a minute on 2
/// busy cores in a debug build).
pub const LIVE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(240);
/// trajectories.csv and visits.csv print 6 decimals; the same computation on the same
/// inputs prints the same digits, so this only allows a last-digit rounding flip (1e-6)
/// from a different summation order, with margin for the float parse.
pub const CSV_TOLERANCE: f64 = 1.5e-6;

/// The live run in `live` gave the replay's results: trajectories.csv and visits.csv
/// equal `replay`'s within [`CSV_TOLERANCE`] (and the replay found a trajectory, so
/// something was compared), and run.json reports nothing lost between the processes,
/// nothing handled out of stamp order, no backlog drop and no writer that gave up on
/// its readers. `context` is appended to a failure (the launch's output).
pub fn expect_replay_results(
    live: &std::path::Path,
    replay: &std::path::Path,
    context: &dyn Fn() -> String,
) -> Result<(), String> {
    compare_csv(live, replay, "trajectories.csv", 1, CSV_TOLERANCE)
        .map_err(|e| format!("{e}\n{}", context()))?;
    compare_csv(live, replay, "visits.csv", 2, CSV_TOLERANCE)
        .map_err(|e| format!("{e}\n{}", context()))?;
    if csv_rows(&replay.join("trajectories.csv"), 1)?.is_empty() {
        return Err("the replay found no trajectory: nothing was compared".to_string());
    }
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
    Ok(())
}

/// The first difference between result CSV `name` in `live` and in `replay` beyond
/// `tolerance`, if any (same rows, same ids, values within `tolerance`).
pub fn compare_csv(
    live: &std::path::Path,
    replay: &std::path::Path,
    name: &str,
    id_columns: usize,
    tolerance: f64,
) -> Result<(), String> {
    let a = csv_rows(&live.join(name), id_columns)?;
    let b = csv_rows(&replay.join(name), id_columns)?;
    if a.len() != b.len() {
        return Err(format!(
            "{name}: live has {} rows, replay {}",
            a.len(),
            b.len()
        ));
    }
    for (row, ((ids_a, va), (ids_b, vb))) in a.iter().zip(&b).enumerate() {
        if ids_a != ids_b || va.len() != vb.len() {
            return Err(format!(
                "{name} row {row}: live {ids_a:?} {va:?}, replay {ids_b:?} {vb:?}"
            ));
        }
        if let Some((x, y)) = va
            .iter()
            .zip(vb)
            .find(|(x, y)| (**x - **y).abs() > tolerance)
        {
            return Err(format!(
                "{name} row {row} ({ids_a:?}): live {x} vs replay {y}, beyond {tolerance}"
            ));
        }
    }
    Ok(())
}

/// The last `lines` lines of `text`.
pub fn tail(text: &str, lines: usize) -> String {
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}
