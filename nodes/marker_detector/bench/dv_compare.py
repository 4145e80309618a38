"""Density-filter benchmark, the dv-processing side (BENCHMARKS.md, "Marker detector").

Writes three event sets (seeded, identical on every run) into DIR as raw little-endian
columns (t.i64, x.u16, y.u16, p.u8) for `cargo bench -p marker_detector --bench
density_filter -- DIR`, and times dv-processing's BackgroundActivityNoiseFilter on the
same events (the filter alone: EventStores are built before the clock starts).

usage: python dv_compare.py DIR [--generate-only | --dv-only | --serve]

--serve is how the Rust bench interleaves both sides in one run: the EventStores are
built once, "ready" is printed, then every stdin line naming a set runs the filter once
on it and prints
    ok NAME EVENTS KEPT WALL_S THREAD_CPU_S PROCESS_CPU_S
(WALL_S: perf_counter; THREAD_CPU_S: time.thread_time, the core time of the thread that
runs the filter; PROCESS_CPU_S: time.process_time, all threads), or "skip REASON" at
start-up when dv-processing is missing.
"""
import sys
import time
from pathlib import Path

import numpy as np

WIDTH, HEIGHT = 1280, 720


def uniform_noise(rng, n=10_000_000, duration_us=10_000_000):
    t = np.sort(rng.integers(0, duration_us, n, dtype=np.int64))
    x = rng.integers(0, WIDTH, n, dtype=np.uint16)
    y = rng.integers(0, HEIGHT, n, dtype=np.uint16)
    p = rng.integers(0, 2, n, dtype=np.uint8)
    return t, x, y, p


def meadow(rng, n=8_500_000, duration_us=10_000_000):
    """Swaying stem edges (85 %) and background activity (15 %)."""
    n_edges = int(n * 0.85)
    stems = 300
    x0 = rng.uniform(20, WIDTH - 20, stems)
    y0 = rng.uniform(0, HEIGHT - 200, stems)
    length = rng.uniform(60, 200, stems)
    amp = rng.uniform(3, 25, stems)
    omega = rng.uniform(2, 12, stems)
    phase = rng.uniform(0, 2 * np.pi, stems)
    s = rng.integers(0, stems, n_edges)
    t = rng.integers(0, duration_us, n_edges).astype(np.int64)
    u = rng.uniform(0, 1, n_edges)
    ts = t * 1e-6
    # Sway grows along the stem (fixed at its base).
    xs = x0[s] + amp[s] * u * np.sin(omega[s] * ts + phase[s]) + rng.normal(0, 0.7, n_edges)
    ys = y0[s] + length[s] * (1 - u)
    vel = np.cos(omega[s] * ts + phase[s])
    pe = (vel > 0).astype(np.uint8)
    n_noise = n - n_edges
    tn = rng.integers(0, duration_us, n_noise).astype(np.int64)
    xn = rng.uniform(0, WIDTH, n_noise)
    yn = rng.uniform(0, HEIGHT, n_noise)
    pn = rng.integers(0, 2, n_noise).astype(np.uint8)
    t = np.concatenate([t, tn])
    x = np.clip(np.concatenate([xs, xn]), 0, WIDTH - 1).astype(np.uint16)
    y = np.clip(np.concatenate([ys, yn]), 0, HEIGHT - 1).astype(np.uint16)
    p = np.concatenate([pe, pn])
    order = np.argsort(t, kind="stable")
    return t[order], x[order], y[order], p[order]


def markers(rng, duration_us=30_000_000, noise_hz_per_px=0.05):
    """Four blinking LED ring markers (the table's periods and ring delays) + sparse
    background activity: dense bursts, where the density rule keeps events."""
    periods_ms = [537, 667, 883, 1103]
    delays_ms = [55, 70, 85, 100]
    rings = [(24, 40.0), (16, 30.0), (12, 22.0), (7, 12.0)]  # (LEDs, radius px)
    centres = [(250, 200), (950, 220), (300, 520), (1000, 500)]
    blob = [(dx, dy) for dx in range(-1, 2) for dy in range(-1, 2)]
    ts, xs, ys, ps = [], [], [], []
    for (cx, cy), period_ms, delay_ms in zip(centres, periods_ms, delays_ms):
        phase_us = rng.uniform(0, period_ms * 1000)
        for k, (leds, radius) in enumerate(rings):
            angles = np.arange(leds) * 2 * np.pi / leds
            px = np.array([round(cx + radius * np.cos(a)) + dx for a in angles for dx, _ in blob])
            py = np.array([round(cy + radius * np.sin(a)) + dy for a in angles for _, dy in blob])
            on = phase_us + k * delay_ms * 1000 + np.arange(0, duration_us, period_ms * 1000)
            for switch, polarity in [(on, 1), (on + period_ms * 500, 0)]:
                switch = switch[switch < duration_us]
                # 4 events per pixel and switch, spread over a few hundred microseconds.
                reps = 4
                t = np.repeat(switch, px.size * reps) + rng.exponential(150, switch.size * px.size * reps)
                ts.append(t.astype(np.int64))
                xs.append(np.tile(np.repeat(px, reps), switch.size))
                ys.append(np.tile(np.repeat(py, reps), switch.size))
                ps.append(np.full(t.size, polarity, dtype=np.uint8))
    n_noise = int(noise_hz_per_px * WIDTH * HEIGHT * duration_us / 1e6)
    ts.append(rng.integers(0, duration_us, n_noise).astype(np.int64))
    xs.append(rng.integers(0, WIDTH, n_noise))
    ys.append(rng.integers(0, HEIGHT, n_noise))
    ps.append(rng.integers(0, 2, n_noise).astype(np.uint8))
    t = np.concatenate(ts)
    keep = t < duration_us
    order = np.argsort(t[keep], kind="stable")
    cols = [np.concatenate(c)[keep][order] for c in (ts, xs, ys, ps)]
    return cols[0], cols[1].astype(np.uint16), cols[2].astype(np.uint16), cols[3]


def write(directory, name, cols):
    d = directory / name
    d.mkdir(parents=True, exist_ok=True)
    for col, suffix in zip(cols, ["t.i64", "x.u16", "y.u16", "p.u8"]):
        col.tofile(d / suffix)


def read(directory, name):
    d = directory / name
    return (
        np.fromfile(d / "t.i64", dtype="<i8"),
        np.fromfile(d / "x.u16", dtype="<u2"),
        np.fromfile(d / "y.u16", dtype="<u2"),
        np.fromfile(d / "p.u8", dtype="u1"),
    )


def dv_store(cols):
    import dv_processing as dv

    t, x, y, p = cols
    store = dv.EventStore()
    for i in range(len(t)):
        store.push_back(int(t[i]), int(x[i]), int(y[i]), bool(p[i]))
    return store


def dv_run(store):
    """One filter run on a built store: (kept, wall s, thread CPU s, process CPU s)."""
    import datetime

    import dv_processing as dv

    f = dv.noise.BackgroundActivityNoiseFilter(
        (WIDTH, HEIGHT), backgroundActivityDuration=datetime.timedelta(microseconds=2000)
    )
    start, thread, process = time.perf_counter(), time.thread_time(), time.process_time()
    f.accept(store)
    out = f.generateEvents()
    wall = time.perf_counter() - start
    thread, process = time.thread_time() - thread, time.process_time() - process
    return out.size(), wall, thread, process


def dv_time(cols, runs=3):
    store = dv_store(cols)
    best = min(dv_run(store)[1] for _ in range(runs))
    return len(cols[0]) / best / 1e6, dv_run(store)[0]


def serve(directory, names):
    try:
        stores = {name: dv_store(read(directory, name)) for name in names}
    except Exception as error:  # a missing package is reported to the bench, not fatal
        print("skip " + f"{type(error).__name__}: {error}".replace("\n", " "), flush=True)
        return
    print("ready", flush=True)
    for line in sys.stdin:
        name = line.strip()
        if name not in stores:
            print(f"error unknown set {name!r} (known: {sorted(stores)})", flush=True)
            continue
        kept, wall, thread, process = dv_run(stores[name])
        print(f"ok {name} {stores[name].size()} {kept} {wall:.6f} {thread:.6f} {process:.6f}", flush=True)


def main():
    directory = Path(sys.argv[1])
    mode = sys.argv[2] if len(sys.argv) > 2 else ""
    sets = {"uniform_noise": uniform_noise, "meadow": meadow, "markers": markers}
    if mode == "--serve":
        serve(directory, list(sets))
        return
    if mode != "--dv-only":
        for seed, (name, make) in enumerate(sets.items()):
            write(directory, name, make(np.random.default_rng(1000 + seed)))
    if mode == "--generate-only":
        return
    for name in sets:
        cols = read(directory, name)
        mev_s, kept = dv_time(cols)
        print(f"dv-processing BackgroundActivityNoiseFilter | {name} | {len(cols[0])} | {mev_s:.1f} Mev/s | kept {kept}")


if __name__ == "__main__":
    main()
