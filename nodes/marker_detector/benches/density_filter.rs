//! Density-filter throughput, one core, side by side with dv-processing in one run.
//!
//! usage: cargo bench -p marker_detector --bench density_filter -- DIR
//!
//! DIR holds the event sets written by bench/dv_compare.py. Knobs: BENCH_ROUNDS (default
//! 7), BEELINE_PYTHON (interpreter with dv-processing; default ../../.venv/bin/python).
//!
//! The dv side runs in one long-lived `dv_compare.py --serve` process that builds its
//! EventStores once, before any clock starts, and times one filter run per request. Every
//! round runs both sides once on every set, back to back (which side goes first alternates
//! between rounds), so the load of this shared machine hits them alike. The table gives
//! the median and best wall time and the median CPU time (time on the core: this thread's
//! scheduler account for ours, `time.thread_time` for the Python thread that runs dv's
//! filter); each ratio is the median of the per-round ratios. Before timing, our filter
//! must agree event by event with the straightforward reference rule on a prefix of
//! every set.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // a benchmark binary

use marker_detector::core::{DensityFilter, ReferenceDensityFilter};
use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const WIDTH: u16 = 1280;
const HEIGHT: u16 = 720;
/// The node's defaults: ≥ 6 neighbour events within 0.5 ms.
const WINDOW_US: u32 = 500;
const MIN_NEIGHBOURS: u32 = 6;
/// Events cross-checked against the straightforward reference rule (its cost grows with
/// each pixel's history, so the whole sets would take minutes).
const CHECKED_EVENTS: usize = 300_000;
const SETS: [&str; 3] = ["uniform_noise", "meadow", "markers"];

fn read<T: Copy>(path: &Path, size: usize, from: fn(&[u8]) -> T) -> Vec<T> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes.chunks_exact(size).map(from).collect()
}

/// CPU time this thread has run, from the scheduler's nanosecond account (Linux); unlike
/// wall time it does not grow while other jobs of a busy machine hold the core.
fn thread_cpu() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "n/a".to_string())
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        (values[m - 1] + values[m]) / 2.0
    }
}

fn python() -> Option<PathBuf> {
    let path = std::env::var("BEELINE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    path.exists().then_some(path)
}

struct Set {
    name: &'static str,
    t: Vec<i64>,
    x: Vec<u16>,
    y: Vec<u16>,
}

/// Times of one (set, filter) pair over the rounds.
#[derive(Default)]
struct Row {
    kept: usize,
    wall: Vec<f64>,
    cpu: Vec<f64>,
}

/// The dv-processing side: a `dv_compare.py --serve` process.
struct Dv {
    child: std::process::Child,
    stdin: Option<std::process::ChildStdin>,
    lines: std::io::Lines<BufReader<std::process::ChildStdout>>,
}

impl Dv {
    fn start(python: &Path, dir: &str) -> Result<Dv, String> {
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bench/dv_compare.py");
        let mut child = Command::new(python)
            .arg(&script)
            .arg(dir)
            .arg("--serve")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", python.display()))?;
        let stdin = child.stdin.take().ok_or("no stdin")?;
        let stdout = child.stdout.take().ok_or("no stdout")?;
        let mut lines = BufReader::new(stdout).lines();
        match lines.next() {
            Some(Ok(line)) if line == "ready" => Ok(Dv {
                child,
                stdin: Some(stdin),
                lines,
            }),
            other => Err(format!("dv_compare.py --serve: {other:?}")),
        }
    }

    /// One filter run on `set`: (events, kept, wall s, thread CPU s, process CPU s).
    fn run(&mut self, set: &str) -> (usize, usize, f64, f64, f64) {
        let stdin = self.stdin.as_mut().expect("dv side closed");
        writeln!(stdin, "{set}").unwrap();
        stdin.flush().unwrap();
        let line = self.lines.next().expect("dv side ended").unwrap();
        let f: Vec<&str> = line.split_whitespace().collect();
        assert!(
            f.len() == 7 && f[0] == "ok" && f[1] == set,
            "dv side: {line}"
        );
        (
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
            f[4].parse().unwrap(),
            f[5].parse().unwrap(),
            f[6].parse().unwrap(),
        )
    }
}

impl Drop for Dv {
    fn drop(&mut self) {
        // Closing stdin ends the server's loop.
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}

/// One run of our filter on a set: (kept, wall s, CPU s). The filter's arrays are
/// allocated and touched before the clock starts, as dv's are in its constructor.
fn ours(set: &Set, kept: &mut Vec<u32>) -> (usize, f64, Option<f64>) {
    kept.clear();
    let mut f = DensityFilter::new(WIDTH, HEIGHT, WINDOW_US, MIN_NEIGHBOURS);
    f.clear();
    let (start, cpu) = (Instant::now(), thread_cpu());
    f.filter_batch(&set.t, &set.x, &set.y, kept);
    black_box(&kept);
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu
        .zip(thread_cpu())
        .map(|(before, after)| (after - before).as_secs_f64());
    (kept.len(), wall, cpu)
}

fn main() {
    let dir = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .expect("usage: density_filter DIR (written by bench/dv_compare.py)");
    let rounds: usize = std::env::var("BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7);
    let sets: Vec<Set> = SETS
        .iter()
        .map(|&name| {
            let d = Path::new(&dir).join(name);
            Set {
                name,
                t: read(&d.join("t.i64"), 8, |b| {
                    i64::from_le_bytes(b.try_into().unwrap())
                }),
                x: read(&d.join("x.u16"), 2, |b| {
                    u16::from_le_bytes(b.try_into().unwrap())
                }),
                y: read(&d.join("y.u16"), 2, |b| {
                    u16::from_le_bytes(b.try_into().unwrap())
                }),
            }
        })
        .collect();

    // Same decisions as the obvious implementation on a prefix of every set.
    for s in &sets {
        let mut reference = ReferenceDensityFilter::new(WIDTH, HEIGHT, WINDOW_US, MIN_NEIGHBOURS);
        let mut fast = DensityFilter::new(WIDTH, HEIGHT, WINDOW_US, MIN_NEIGHBOURS);
        let n = CHECKED_EVENTS.min(s.t.len());
        let mismatches = (0..n)
            .filter(|&i| {
                reference.keep(s.t[i], s.x[i], s.y[i]) != fast.keep(s.t[i], s.x[i], s.y[i])
            })
            .count();
        assert_eq!(
            mismatches, 0,
            "{}: fast and reference filters disagree",
            s.name
        );
        println!(
            "{}: {} events, first {n} cross-checked against the reference rule",
            s.name,
            s.t.len()
        );
    }

    println!("load average before: {}", load_average());
    let mut dv = match python() {
        None => {
            println!(
                "DV-PROCESSING SKIPPED: no interpreter (set BEELINE_PYTHON or create ../../.venv)"
            );
            None
        }
        Some(python) => {
            println!("building dv EventStores (not timed) ...");
            match Dv::start(&python, &dir) {
                Ok(dv) => Some(dv),
                Err(reason) => {
                    println!("DV-PROCESSING SKIPPED: {reason}");
                    None
                }
            }
        }
    };
    println!(
        "load average at the start of the rounds: {}",
        load_average()
    );

    let mut our_rows: Vec<Row> = sets.iter().map(|_| Row::default()).collect();
    let mut dv_rows: Vec<Row> = sets.iter().map(|_| Row::default()).collect();
    let mut process_cpu_excess = 0.0_f64;
    let mut kept = Vec::with_capacity(sets.iter().map(|s| s.t.len()).max().unwrap_or(0));
    for round in 0..rounds {
        for (i, s) in sets.iter().enumerate() {
            for side in 0..2 {
                // Alternate which side goes first, so neither always follows the other.
                if (side + round) % 2 == 0 {
                    let (n, wall, cpu) = ours(s, &mut kept);
                    let row = &mut our_rows[i];
                    row.kept = n;
                    row.wall.push(wall);
                    row.cpu.extend(cpu);
                } else if let Some(dv) = dv.as_mut() {
                    let (events, n, wall, thread, process) = dv.run(s.name);
                    assert_eq!(events, s.t.len(), "{}: dv has another event count", s.name);
                    let row = &mut dv_rows[i];
                    row.kept = n;
                    row.wall.push(wall);
                    row.cpu.push(thread);
                    process_cpu_excess = process_cpu_excess.max(process / thread - 1.0);
                }
            }
        }
        println!(
            "round {}/{rounds} done, load average {}",
            round + 1,
            load_average()
        );
    }
    drop(dv);

    println!(
        "\n{rounds} rounds. Wall: elapsed time; CPU: time on the core (ours: this thread's \
         schedstat; dv: time.thread_time of the thread running the filter; its process_time \
         was at most {:.1} % more). Mev/s from medians.\n",
        process_cpu_excess * 100.0
    );
    println!(
        "| events | filter | count | kept | wall median ms | wall best ms | CPU median ms | Mev/s wall | Mev/s CPU |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for (i, s) in sets.iter().enumerate() {
        for (label, row) in [
            ("ours (>= 6 within 0.5 ms)", &our_rows[i]),
            (
                "dv-processing BackgroundActivityNoiseFilter (>= 1 within 2 ms)",
                &dv_rows[i],
            ),
        ] {
            if row.wall.is_empty() {
                continue;
            }
            let n = s.t.len() as f64;
            let best = row.wall.iter().copied().fold(f64::INFINITY, f64::min);
            let wall = median(&mut row.wall.clone());
            let (cpu_ms, cpu_rate) = if row.cpu.is_empty() {
                ("n/a".to_string(), "n/a".to_string())
            } else {
                let m = median(&mut row.cpu.clone());
                (format!("{:.1}", m * 1e3), format!("{:.1}", n / m / 1e6))
            };
            println!(
                "| {} | {label} | {} | {} | {:.1} | {:.1} | {cpu_ms} | {:.1} | {cpu_rate} |",
                s.name,
                s.t.len(),
                row.kept,
                wall * 1e3,
                best * 1e3,
                n / wall / 1e6,
            );
        }
    }
    println!(
        "\nspeed ratio ours / dv-processing: median of the per-round ratios (range), wall | CPU"
    );
    for (i, s) in sets.iter().enumerate() {
        if dv_rows[i].wall.is_empty() {
            println!("- {}: dv-processing not measured", s.name);
            continue;
        }
        let wall = ratio_summary(&our_rows[i].wall, &dv_rows[i].wall);
        let cpu = ratio_summary(&our_rows[i].cpu, &dv_rows[i].cpu);
        println!("- {}: {wall} | {cpu}", s.name);
    }
    println!("load average after: {}", load_average());
}

/// "median (min..max)" of the per-round ratios dv time / our time.
fn ratio_summary(ours: &[f64], dv: &[f64]) -> String {
    let mut ratios: Vec<f64> = ours.iter().zip(dv).map(|(o, d)| d / o).collect();
    if ratios.is_empty() {
        return "n/a".to_string();
    }
    let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ratios.iter().copied().fold(0.0, f64::max);
    format!("{:.2}x ({lo:.2}x..{hi:.2}x)", median(&mut ratios))
}
