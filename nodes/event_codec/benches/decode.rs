//! Decode throughput, one core, side by side with the peer decoders in one run.
//!
//! Run: `BENCH_MEADOW_RAW=SESSION/meas/left.raw cargo bench -p event_codec --bench decode`.
//! Reads ../shared/data (BEELINE_DATA_DIR overrides). Knobs: BENCH_ROUNDS (default 7),
//! BENCH_MIN_EVENTS (looped EVT3 sample size, default 100 M), BENCH_MEADOW_RAW (an EVT 3.0 .raw
//! written by `beeline sim`; without it the sim meadow rows are skipped with a message),
//! BENCH_SIM_MIN_EVENTS (looped sim stream size, default 10 M), BEELINE_PYTHON (interpreter
//! with expelliarmus / evlib; default ../../.venv/bin/python), BENCH_PROFILE=
//! looped3|sim|synth|evt2 (build only that stream, decode it 3x with event_codec only and stop,
//! for `valgrind --tool=callgrind`).
//!
//! Streams:
//! - the EVT 3.0 sample looped with TIME_HIGH shifted so time keeps increasing (≥100 M events,
//!   one wrap past 2^24 µs);
//! - the simulated meadow: a `beeline sim` recording (BENCH_MEADOW_RAW) looped the same way to
//!   ≥10 M events. It is not made here: the simulator takes about a minute of CPU for a few
//!   seconds of the default preset, and would make this crate's dev builds depend on it;
//! - a synthetic meadow made here with `Evt3Encoder` (kept as an extra row): sparse background
//!   noise plus insect-like blobs crossing a 1280x720 sensor for 18 s (past one wrap);
//! - the EVT 2.0 sample looped 20x the same way, also written to a temporary .raw file;
//! - the two samples as they are, for evlib (too slow for the looped streams).
//!
//! Every round runs every decoder once (short ones several times back to back, divided), in the
//! same order, so the load of this shared machine hits them alike; the table gives the median
//! and the best of the rounds in wall time, and the median in CPU time (time on the core, which
//! other jobs disturb less); each ratio is the median of the per-round ratios. Python peers time
//! only their decode call, after a warm-up call (benches/peers.py). Before timing, event_codec and the `evt3` crate
//! must agree on every event of every EVT 3.0 stream, and event_codec must give back the
//! synthetic meadow's events.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // a benchmark binary

use event_codec::{
    EventColumns, Evt2Decoder, Evt3Decoder, Evt3Encoder, Geometry, RawHeader, TriggerColumns,
};
use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Bytes handed to a decoder per call, as a driver reading a file or a message would.
const CHUNK_BYTES: usize = 1 << 20;
/// Passes over the EVT 2.0 sample in its looped stream (10.8 M events).
const EVT2_LOOPS: usize = 20;

fn data_dir() -> PathBuf {
    std::env::var("BEELINE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// The file's bytes, its parsed header and the offset of its body.
fn load(path: &Path) -> (Vec<u8>, RawHeader, usize) {
    let bytes =
        std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let (header, offset) = RawHeader::parse(&bytes).unwrap();
    (bytes, header, offset)
}

/// The EVT 3.0 body repeated `loops` times, each copy shifted later by the sample's span
/// (rounded up to whole TIME_HIGH units), so the result is one monotonic stream.
fn loop_evt3(body: &[u8], loops: usize) -> Vec<u8> {
    let words: Vec<u16> = body
        .chunks_exact(2)
        .map(|w| u16::from_le_bytes([w[0], w[1]]))
        .collect();
    let highs = words.iter().filter(|w| *w >> 12 == 0x8).map(|w| w & 0xFFF);
    let span_high = u32::from(highs.clone().max().unwrap() - highs.min().unwrap()) + 1;
    let mut out = Vec::with_capacity(body.len() * loops);
    for k in 0..loops {
        let shift = (k as u32 * span_high) & 0xFFF;
        for &w in &words {
            let w = if w >> 12 == 0x8 {
                0x8000 | ((u32::from(w & 0xFFF) + shift) & 0xFFF) as u16
            } else {
                w
            };
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    out
}

/// The EVT 2.0 body repeated `loops` times with TIME_HIGH (28 bits) shifted by the sample's span.
fn loop_evt2(body: &[u8], loops: usize) -> Vec<u8> {
    let words: Vec<u32> = body
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .collect();
    let highs = words
        .iter()
        .filter(|w| *w >> 28 == 0x8)
        .map(|w| w & 0x0FFF_FFFF);
    let span_high = highs.clone().max().unwrap() - highs.min().unwrap() + 1;
    let mut out = Vec::with_capacity(body.len() * loops);
    for k in 0..loops as u32 {
        for &w in &words {
            let w = if w >> 28 == 0x8 {
                0x8000_0000 | ((w & 0x0FFF_FFFF) + k * span_high) & 0x0FFF_FFFF
            } else {
                w
            };
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    out
}

/// splitmix64: a small seeded generator for the synthetic stream.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A meadow-like EVT 3.0 recording: uniform background noise (sensor noise, swaying grass) and
/// a few insects (blobs of 5..13 px radius) on Lissajous paths whose leading edge fires ON and
/// trailing edge OFF events in short horizontal runs, all pixels of one blob readout at one time.
fn synth_meadow(geometry: Geometry) -> EventColumns {
    /// Recording length: past one 2^24 µs wrap of the EVT 3.0 clock.
    const DURATION_US: i64 = 18_000_000;
    /// One readout of every insect per step.
    const STEP_US: i64 = 100;
    /// Background events per second over the whole sensor.
    const NOISE_EV_PER_S: u64 = 150_000;
    const INSECTS: usize = 6;
    /// Edge runs fired per insect per step.
    const RUNS_PER_STEP: usize = 3;
    let (w, h) = (f64::from(geometry.width), f64::from(geometry.height));
    let mut rng = Rng(0x6D65_6164_6F77);
    let insects: Vec<[f64; 5]> = (0..INSECTS)
        .map(|_| {
            [
                0.05 + 0.3 * rng.unit(),            // x frequency, Hz
                0.05 + 0.3 * rng.unit(),            // y frequency, Hz
                std::f64::consts::TAU * rng.unit(), // x phase
                std::f64::consts::TAU * rng.unit(), // y phase
                5.0 + 8.0 * rng.unit(),             // radius, px
            ]
        })
        .collect();
    let noise_per_step = NOISE_EV_PER_S * STEP_US as u64 / 1_000_000;
    let mut out = EventColumns::default();
    let mut step: Vec<(i64, u16, u16, u8)> = Vec::new();
    let mut t0 = 0i64;
    while t0 < DURATION_US {
        step.clear();
        for _ in 0..noise_per_step {
            let t = t0 + rng.below(STEP_US as u64) as i64;
            let x = rng.below(u64::from(geometry.width)) as u16;
            let y = rng.below(u64::from(geometry.height)) as u16;
            step.push((t, x, y, rng.below(2) as u8));
        }
        let s = t0 as f64 * 1e-6;
        for (k, [fx, fy, px, py, r]) in insects.iter().enumerate() {
            let t = t0 + (k as i64 * 7) % STEP_US;
            let arg_x = std::f64::consts::TAU * fx * s + px;
            let arg_y = std::f64::consts::TAU * fy * s + py;
            let (cx, cy) = (
                w / 2.0 + 0.45 * w * arg_x.sin(),
                h / 2.0 + 0.45 * h * arg_y.sin(),
            );
            let (vx, vy) = (fx * arg_x.cos(), fy * arg_y.cos());
            for _ in 0..RUNS_PER_STEP {
                let a = std::f64::consts::TAU * rng.unit();
                let (ex, ey) = (cx + r * a.cos(), cy + r * a.sin());
                let p = u8::from(a.cos() * vx + a.sin() * vy > 0.0);
                let len = 1 + rng.below(4) as i64;
                for dx in 0..len {
                    let (x, y) = (ex as i64 + dx, ey as i64);
                    if (0..i64::from(geometry.width)).contains(&x)
                        && (0..i64::from(geometry.height)).contains(&y)
                    {
                        step.push((t, x as u16, y as u16, p));
                    }
                }
            }
        }
        step.sort_by_key(|e| e.0);
        for &(t, x, y, p) in &step {
            out.push(t, x, y, p);
        }
        t0 += STEP_US;
    }
    out
}

/// The EVT 3.0 sample looped to at least `min_events` events: (passes, stream).
fn looped_sample(body: &[u8], geometry: Option<Geometry>, min_events: u64) -> (usize, Vec<u8>) {
    let per_pass = ours_evt3(body, geometry);
    let loops = min_events.div_ceil(per_pass.max(1)) as usize;
    (loops, loop_evt3(body, loops))
}

/// The synthetic meadow encoded with `Evt3Encoder`, checked to decode back to its events.
fn synth_stream(geometry: Geometry) -> Vec<u8> {
    let events = synth_meadow(geometry);
    let mut bytes = Vec::new();
    Evt3Encoder::new()
        .encode(&events, &TriggerColumns::default(), &mut bytes)
        .unwrap();
    let mut back = EventColumns::default();
    Evt3Decoder::new(Some(geometry)).decode(&bytes, &mut back, &mut TriggerColumns::default());
    assert!(
        back == events,
        "the synthetic meadow does not decode to its events"
    );
    bytes
}

/// Order-sensitive digest of decoded columns, to check two decoders agree.
fn digest(acc: &mut u64, t: i64, x: u16, y: u16, p: u8) {
    *acc = acc.rotate_left(5)
        ^ (t as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (u64::from(x) << 32 | u64::from(y) << 8 | u64::from(p));
}

/// Checks event_codec and the evt3 crate decode `stream` to the same events; returns the count.
fn check_against_evt3(stream: &[u8], geometry: Option<Geometry>, label: &str) -> u64 {
    let (mut a, mut b) = (0u64, 0u64);
    let mut d = Evt3Decoder::new(geometry);
    let mut pd = evt3::Evt3Decoder::new();
    let mut ev = EventColumns::default();
    let mut sink = evt3::ColumnarEventSink::with_cd_capacity(0);
    let mut n = 0u64;
    for chunk in stream.chunks(CHUNK_BYTES) {
        ev.clear();
        sink.clear();
        d.decode(chunk, &mut ev, &mut TriggerColumns::default());
        pd.decode_bytes_into(chunk, &mut sink);
        assert_eq!(
            ev.len(),
            sink.cd.len(),
            "{label}: event counts of a chunk differ"
        );
        for i in 0..ev.len() {
            digest(&mut a, ev.t_us[i], ev.x[i], ev.y[i], ev.p[i]);
            digest(
                &mut b,
                sink.cd.timestamp[i] as i64,
                sink.cd.x[i],
                sink.cd.y[i],
                sink.cd.polarity[i],
            );
        }
        n += ev.len() as u64;
    }
    assert_eq!(a, b, "{label}: event_codec and evt3 decode differently");
    println!(
        "{label}: {} bytes, {n} events, stats {:?}; event_codec == evt3 on every event",
        stream.len(),
        d.stats()
    );
    n
}

fn ours_evt3(stream: &[u8], geometry: Option<Geometry>) -> u64 {
    let mut d = Evt3Decoder::new(geometry);
    let mut ev = EventColumns::with_capacity(CHUNK_BYTES * 2);
    let mut tr = TriggerColumns::default();
    let mut n = 0u64;
    for chunk in stream.chunks(CHUNK_BYTES) {
        ev.clear();
        d.decode(chunk, &mut ev, &mut tr);
        n += ev.len() as u64;
    }
    n
}

fn peer_evt3(stream: &[u8]) -> u64 {
    let mut d = evt3::Evt3Decoder::new();
    let mut sink = evt3::ColumnarEventSink::with_cd_capacity(CHUNK_BYTES * 2);
    let mut n = 0u64;
    for chunk in stream.chunks(CHUNK_BYTES) {
        sink.clear();
        d.decode_bytes_into(chunk, &mut sink);
        n += sink.cd.len() as u64;
    }
    n
}

fn ours_evt2(body: &[u8], geometry: Option<Geometry>) -> u64 {
    let mut d = Evt2Decoder::new(geometry);
    let mut ev = EventColumns::with_capacity(CHUNK_BYTES / 4);
    let mut tr = TriggerColumns::default();
    let mut n = 0u64;
    for chunk in body.chunks(CHUNK_BYTES) {
        ev.clear();
        d.decode(chunk, &mut ev, &mut tr);
        n += ev.len() as u64;
    }
    n
}

/// What a driver does: open the file, parse the header from the first chunk, then read and
/// decode 1 MiB chunks into reused columns.
fn ours_file(path: &Path) -> u64 {
    let mut file = std::fs::File::open(path).unwrap();
    let mut buf = vec![0u8; CHUNK_BYTES];
    let mut got = file.read(&mut buf).unwrap();
    let (header, offset) = RawHeader::parse(&buf[..got]).unwrap();
    let mut ev = EventColumns::with_capacity(CHUNK_BYTES);
    let mut tr = TriggerColumns::default();
    let mut n = 0u64;
    let mut start = offset;
    match header.format {
        event_codec::EventFormat::Evt3 => {
            let mut d = Evt3Decoder::new(header.geometry);
            while got > 0 {
                ev.clear();
                d.decode(&buf[start..got], &mut ev, &mut tr);
                n += ev.len() as u64;
                got = file.read(&mut buf).unwrap();
                start = 0;
            }
        }
        event_codec::EventFormat::Evt2 => {
            let mut d = Evt2Decoder::new(header.geometry);
            while got > 0 {
                ev.clear();
                d.decode(&buf[start..got], &mut ev, &mut tr);
                n += ev.len() as u64;
                got = file.read(&mut buf).unwrap();
                start = 0;
            }
        }
    }
    n
}

fn sum_words(stream: &[u8]) -> u64 {
    let mut s = 0u64;
    for chunk in stream.chunks(CHUNK_BYTES) {
        for w in chunk.chunks_exact(2) {
            s = s.wrapping_add(u64::from(u16::from_le_bytes([w[0], w[1]])));
        }
    }
    black_box(s)
}

/// One measured (stream, decoder) pair: its times over the rounds.
struct Row {
    stream: String,
    decoder: String,
    input: &'static str,
    events: u64,
    bytes: usize,
    /// Wall-clock time of each round.
    times: Vec<Duration>,
    /// CPU time of each round (this thread / the peer's process), when the OS reports it.
    cpu: Vec<Duration>,
}

/// CPU time this thread has run, from the scheduler's nanosecond account (Linux); unlike wall
/// time it does not grow while other jobs of a busy machine hold the core.
fn thread_cpu() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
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

fn main() {
    let rounds: usize = std::env::var("BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7);
    let min_events: u64 = std::env::var("BENCH_MIN_EVENTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000_000);
    let sim_min_events: u64 = std::env::var("BENCH_SIM_MIN_EVENTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000_000);
    let dir = data_dir();
    let evt3_path = dir.join("evt3_sample.raw");
    let evt2_path = dir.join("evt2_sample.raw");
    let (raw3, h3, off3) = load(&evt3_path);
    let (raw2, h2, off2) = load(&evt2_path);
    let (body3, body2) = (&raw3[off3..], &raw2[off2..]);

    let sim_path = std::env::var("BENCH_MEADOW_RAW").ok();
    let synth_geometry = Geometry::new(1280, 720).unwrap();

    if let Ok(only) = std::env::var("BENCH_PROFILE") {
        // For callgrind: build one stream, decode it 3x with event_codec only, then stop.
        let (stream, geometry) = match only.as_str() {
            "looped3" => (looped_sample(body3, h3.geometry, min_events).1, h3.geometry),
            "sim" => {
                let path = sim_path.expect("BENCH_PROFILE=sim needs BENCH_MEADOW_RAW");
                let (bytes, header, offset) = load(Path::new(&path));
                let per_pass = ours_evt3(&bytes[offset..], header.geometry);
                let loops = sim_min_events.div_ceil(per_pass.max(1)) as usize;
                (loop_evt3(&bytes[offset..], loops), header.geometry)
            }
            "synth" => (synth_stream(synth_geometry), Some(synth_geometry)),
            "evt2" => {
                let looped2 = loop_evt2(body2, EVT2_LOOPS);
                for _ in 0..3 {
                    black_box(ours_evt2(&looped2, h2.geometry));
                }
                return;
            }
            other => panic!("BENCH_PROFILE={other}: expected looped3, sim, synth or evt2"),
        };
        // BENCH_PROFILE_REPS > 3 also prints each pass's CPU time, for quick A/B runs.
        let reps: usize = std::env::var("BENCH_PROFILE_REPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3);
        let mut cpu_ms = Vec::new();
        for _ in 0..reps {
            let before = thread_cpu();
            black_box(ours_evt3(&stream, geometry));
            if let (Some(a), Some(b)) = (before, thread_cpu()) {
                cpu_ms.push((b - a).as_secs_f64() * 1e3);
            }
        }
        if reps > 3 && !cpu_ms.is_empty() {
            let best = cpu_ms.iter().copied().fold(f64::INFINITY, f64::min);
            let med = median(&mut cpu_ms);
            println!("{only}: CPU ms per pass, median {med:.1}, best {best:.1}");
        }
        return;
    }

    let (loops, looped3) = looped_sample(body3, h3.geometry, min_events);
    let looped3_events = check_against_evt3(&looped3, h3.geometry, "EVT3 looped sample");

    let sim = match &sim_path {
        Some(path) => {
            let (bytes, header, offset) = load(Path::new(path));
            let body = &bytes[offset..];
            let per_pass = ours_evt3(body, header.geometry);
            let loops = sim_min_events.div_ceil(per_pass.max(1)) as usize;
            let stream = loop_evt3(body, loops);
            let name = format!("EVT3 sim meadow looped {loops}x");
            println!("{name}: {path} ({per_pass} events per pass)");
            let events = check_against_evt3(&stream, header.geometry, &name);
            Some((name, stream, header.geometry, events))
        }
        None => {
            println!(
                "SIM MEADOW SKIPPED: BENCH_MEADOW_RAW is not set. Write a session with \
                 `target/release/beeline sim --seed 1 --duration 5 --out DIR` and set \
                 BENCH_MEADOW_RAW=DIR/meas/left.raw to measure the simulator's stream."
            );
            None
        }
    };
    let synth = synth_stream(synth_geometry);
    let synth_name = "EVT3 synthetic meadow";
    let synth_events = check_against_evt3(&synth, Some(synth_geometry), synth_name);

    let looped2 = loop_evt2(body2, EVT2_LOOPS);
    let looped2_events = ours_evt2(&looped2, h2.geometry);
    let tmp = std::env::temp_dir().join(format!("event_codec_bench_{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let looped2_path = tmp.join("evt2_looped.raw");
    let mut file2 = raw2[..off2].to_vec();
    file2.extend_from_slice(&looped2);
    std::fs::write(&looped2_path, &file2).unwrap();
    assert_eq!(ours_file(&looped2_path), looped2_events);
    println!(
        "EVT2 looped sample: {} bytes, {looped2_events} events, written to {}",
        looped2.len(),
        looped2_path.display()
    );

    let mut rows: Vec<Row> = Vec::new();
    let mut row = |stream: &str, decoder: &str, input: &'static str, bytes: usize| -> usize {
        rows.push(Row {
            stream: stream.to_string(),
            decoder: decoder.to_string(),
            input,
            events: 0,
            bytes,
            times: Vec::new(),
            cpu: Vec::new(),
        });
        rows.len() - 1
    };
    let looped3_name = format!("EVT3 sample looped {loops}x");
    let looped2_name = format!("EVT2 sample looped {EVT2_LOOPS}x");
    let r_l3_ours = row(&looped3_name, "event_codec", "memory", looped3.len());
    let r_l3_peer = row(&looped3_name, "evt3 0.4.1 (crate)", "memory", looped3.len());
    let r_l3_sum = row(
        &looped3_name,
        "ceiling: read + sum u16 words",
        "memory",
        looped3.len(),
    );
    let r_sim = sim.as_ref().map(|(name, stream, _, _)| {
        (
            row(name, "event_codec", "memory", stream.len()),
            row(name, "evt3 0.4.1 (crate)", "memory", stream.len()),
        )
    });
    let r_syn_ours = row(synth_name, "event_codec", "memory", synth.len());
    let r_syn_peer = row(synth_name, "evt3 0.4.1 (crate)", "memory", synth.len());
    let r_l2_ours = row(&looped2_name, "event_codec", "memory", looped2.len());
    let r_l2_file = row(&looped2_name, "event_codec", "file", file2.len());
    let r_l2_exp = row(&looped2_name, "expelliarmus (Python)", "file", file2.len());
    let r_s2_ours = row("EVT2 sample", "event_codec", "file", raw2.len());
    let r_s2_evlib = row("EVT2 sample", "evlib (Python)", "file", raw2.len());
    let r_s3_ours = row("EVT3 sample", "event_codec", "file", raw3.len());
    let r_s3_evlib = row("EVT3 sample", "evlib (Python)", "file", raw3.len());

    let python = python();
    if python.is_none() {
        println!("PYTHON PEERS SKIPPED: no interpreter (set BEELINE_PYTHON or create ../../.venv)");
    }
    let peers_script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/peers.py");
    let peer_jobs = [
        ("expelliarmus-evt2", looped2_path.clone(), r_l2_exp),
        ("evlib", evt2_path.clone(), r_s2_evlib),
        ("evlib", evt3_path.clone(), r_s3_evlib),
    ];
    let mut skipped: BTreeMap<String, String> = BTreeMap::new();

    for round in 0..rounds {
        // `reps` back-to-back runs per measurement (time divided by reps) keep each CPU-time
        // reading well above the scheduler's accounting granularity (a tick, ≤4 ms).
        let mut time = |r: usize, reps: u32, f: &mut dyn FnMut() -> u64| {
            let (start, cpu) = (Instant::now(), thread_cpu());
            let mut n = 0;
            for _ in 0..reps {
                n = black_box(f());
            }
            let elapsed = start.elapsed();
            rows[r].events = n;
            rows[r].times.push(elapsed / reps);
            if let (Some(before), Some(after)) = (cpu, thread_cpu()) {
                rows[r].cpu.push((after - before) / reps);
            }
        };
        time(r_l3_ours, 1, &mut || ours_evt3(&looped3, h3.geometry));
        time(r_l3_peer, 1, &mut || peer_evt3(&looped3));
        time(r_l3_sum, 8, &mut || {
            sum_words(&looped3);
            looped3_events
        });
        if let (Some((_, stream, geometry, _)), Some((ours, peer))) = (&sim, r_sim) {
            time(ours, 2, &mut || ours_evt3(stream, *geometry));
            time(peer, 2, &mut || peer_evt3(stream));
        }
        time(r_syn_ours, 4, &mut || {
            ours_evt3(&synth, Some(synth_geometry))
        });
        time(r_syn_peer, 4, &mut || peer_evt3(&synth));
        time(r_l2_ours, 8, &mut || ours_evt2(&looped2, h2.geometry));
        time(r_l2_file, 8, &mut || ours_file(&looped2_path));
        time(r_s2_ours, 100, &mut || ours_file(&evt2_path));
        time(r_s3_ours, 200, &mut || ours_file(&evt3_path));
        if let Some(python) = &python {
            let mut cmd = Command::new(python);
            cmd.arg(&peers_script);
            for (name, path, _) in &peer_jobs {
                cmd.arg(format!("{name}:{}", path.display()));
            }
            let out = cmd.output().expect("cannot start the Python peers");
            let text = String::from_utf8_lossy(&out.stdout);
            for line in text.lines() {
                let fields: Vec<&str> = line.splitn(6, ' ').collect();
                let job = peer_jobs.iter().find(|(name, path, _)| {
                    fields.get(1) == Some(name) && fields.get(2) == Some(&path.to_str().unwrap())
                });
                match (fields.first(), job) {
                    (Some(&"ok"), Some((_, _, r))) => {
                        let events: u64 = fields[3].parse().unwrap();
                        let wall: f64 = fields[4].parse().unwrap();
                        let cpu: f64 = fields[5].parse().unwrap();
                        rows[*r].events = events;
                        rows[*r].times.push(Duration::from_secs_f64(wall));
                        rows[*r].cpu.push(Duration::from_secs_f64(cpu));
                    }
                    (Some(&"skip"), Some((name, _, _))) => {
                        skipped.insert(format!("{name} {}", fields[2]), line.to_string());
                    }
                    _ => println!("unexpected line from peers.py: {line}"),
                }
            }
        }
        println!("round {}/{rounds} done", round + 1);
    }
    std::fs::remove_dir_all(&tmp).ok();
    for reason in skipped.values() {
        println!("PEER SKIPPED: {reason}");
    }

    // Peers must have decoded as many events as we did from the same file.
    for (ours, peer) in [
        (r_l2_file, r_l2_exp),
        (r_s2_ours, r_s2_evlib),
        (r_s3_ours, r_s3_evlib),
    ] {
        if !rows[peer].times.is_empty() && rows[peer].events != rows[ours].events {
            println!(
                "WARNING: {} gives {} events on {}, event_codec {}",
                rows[peer].decoder, rows[peer].events, rows[peer].stream, rows[ours].events
            );
        }
    }
    if let (Some((_, _, _, events)), Some((ours, _))) = (&sim, r_sim) {
        assert_eq!(rows[ours].events, *events);
    }
    assert_eq!(rows[r_syn_ours].events, synth_events);

    println!(
        "\n{rounds} rounds. Wall: elapsed time; CPU: time on the core (this thread, or the \
         peer's process), which a busy shared machine disturbs less. Mev/s from medians.\n"
    );
    println!(
        "| stream | decoder | input | events | MB | wall median ms | wall best ms | CPU median ms \
         | Mev/s wall | Mev/s CPU |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows.iter().filter(|r| !r.times.is_empty()) {
        let mut secs: Vec<f64> = r.times.iter().map(Duration::as_secs_f64).collect();
        let best = secs.iter().copied().fold(f64::INFINITY, f64::min);
        let med = median(&mut secs);
        let mut cpu: Vec<f64> = r.cpu.iter().map(Duration::as_secs_f64).collect();
        let (cpu_ms, cpu_rate) = if cpu.is_empty() {
            ("n/a".to_string(), "n/a".to_string())
        } else {
            let m = median(&mut cpu);
            (
                format!("{:.1}", m * 1e3),
                format!("{:.0}", r.events as f64 / m / 1e6),
            )
        };
        println!(
            "| {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {cpu_ms} | {:.0} | {cpu_rate} |",
            r.stream,
            r.decoder,
            r.input,
            r.events,
            r.bytes as f64 / 1e6,
            med * 1e3,
            best * 1e3,
            r.events as f64 / med / 1e6,
        );
    }
    println!(
        "\nspeed ratios, event_codec / peer: median of the per-round ratios (range), wall | CPU"
    );
    if r_sim.is_none() {
        println!("- EVT3 sim meadow vs evt3 crate: not measured (BENCH_MEADOW_RAW not set)");
    }
    let sim_pair = r_sim.map(|(ours, peer)| ("EVT3 sim meadow vs evt3 crate", ours, peer));
    for (label, ours, peer) in [
        Some(("EVT3 looped sample vs evt3 crate", r_l3_ours, r_l3_peer)),
        sim_pair,
        Some((
            "EVT3 synthetic meadow vs evt3 crate",
            r_syn_ours,
            r_syn_peer,
        )),
        Some(("EVT2 looped file vs expelliarmus", r_l2_file, r_l2_exp)),
        Some(("EVT2 sample file vs evlib", r_s2_ours, r_s2_evlib)),
        Some(("EVT3 sample file vs evlib", r_s3_ours, r_s3_evlib)),
    ]
    .into_iter()
    .flatten()
    {
        if rows[peer].times.is_empty() {
            println!("- {label}: peer not measured");
            continue;
        }
        let wall = ratio_summary(&rows[ours].times, &rows[peer].times);
        let cpu = ratio_summary(&rows[ours].cpu, &rows[peer].cpu);
        println!("- {label}: {wall} | {cpu}");
    }
}

/// "median (min..max)" of the per-round ratios peer time / our time.
fn ratio_summary(ours: &[Duration], peer: &[Duration]) -> String {
    let mut ratios: Vec<f64> = ours
        .iter()
        .zip(peer)
        .map(|(o, p)| p.as_secs_f64() / o.as_secs_f64())
        .collect();
    if ratios.is_empty() {
        return "n/a".to_string();
    }
    let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ratios.iter().copied().fold(0.0, f64::max);
    format!("{:.2}x ({lo:.2}x..{hi:.2}x)", median(&mut ratios))
}
