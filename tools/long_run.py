#!/usr/bin/env python3
"""The long-run benchmark of issue 12: `beeline run` over sessions of growing length.

Usage: tools/long_run.py BEELINE OUT_DIR SESSION_DIR...

For each session (a `beeline sim` output, e.g. 150, 300 and 600 s of the same scene) it
counts the measurement events of both cameras (`beeline events info`), runs
`beeline run SESSION/session.yaml --out OUT_DIR/NAME` and samples the process's VmRSS
every 0.5 s, and takes the CPU time (user + sys) of the run from the kernel. It writes
OUT_DIR/long_run.json, OUT_DIR/rss_NAME.txt ("seconds MB" lines) and two SVG figures,
OUT_DIR/long_run_rss.svg (RSS over the run, one line per session) and
OUT_DIR/long_run_time.svg (wall and CPU time against measurement events), and prints a
Markdown table (BENCHMARKS.md, "Long run"). Peak RSS is the kernel's high-water mark (VmHWM) read at the
last sample. Plain Python, no plotting library.
"""
import json
import os
import re
import resource
import subprocess
import sys
import time

PERIOD_S = 0.5
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]


def events_of(beeline, raw):
    out = subprocess.run([beeline, "events", "info", raw], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"{beeline} events info {raw} failed: {out.stderr.strip()}")
    match = re.search(r"^events:\s+(\d+)", out.stdout, re.MULTILINE)
    if not match:
        raise SystemExit(f"no event count in the output of events info {raw}")
    return int(match.group(1))


def run_sampled(command, rss_file):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.time()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    samples, peak_mb = [], 0.0
    while process.poll() is None:
        try:
            with open(f"/proc/{process.pid}/status") as status:
                for line in status:
                    if line.startswith("VmRSS"):
                        samples.append((time.time() - started, int(line.split()[1]) / 1024))
                    elif line.startswith("VmHWM"):
                        peak_mb = max(peak_mb, int(line.split()[1]) / 1024)
        except OSError:
            pass
        time.sleep(PERIOD_S)
    wall = time.time() - started
    stderr = process.stderr.read().decode(errors="replace") if process.stderr else ""
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open(rss_file, "w") as f:
        for t, mb in samples:
            f.write(f"{t:.1f} {mb:.1f}\n")
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({process.returncode}):\n{stderr[-2000:]}")
    return wall, cpu, samples, peak_mb


def svg_lines(path, title, x_label, y_label, series, points_only=False):
    """series: [(label, [(x, y), ...])]; a plain SVG line (or point) chart."""
    width, height, left, bottom, top, right = 640, 400, 70, 50, 40, 160
    xs = [x for _, pts in series for x, _ in pts] or [0.0, 1.0]
    ys = [y for _, pts in series for _, y in pts] or [0.0, 1.0]
    x_max, y_max = max(xs) * 1.05 or 1.0, max(ys) * 1.1 or 1.0
    sx = lambda x: left + (width - left - right) * x / x_max
    sy = lambda y: height - bottom - (height - top - bottom) * y / y_max
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'font-family="sans-serif" font-size="12">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{width / 2}" y="20" text-anchor="middle" font-size="14">{title}</text>',
        f'<line x1="{left}" y1="{sy(0)}" x2="{width - right}" y2="{sy(0)}" stroke="black"/>',
        f'<line x1="{left}" y1="{sy(0)}" x2="{left}" y2="{top}" stroke="black"/>',
        f'<text x="{(left + width - right) / 2}" y="{height - 10}" text-anchor="middle">{x_label}</text>',
        f'<text x="15" y="{(top + height - bottom) / 2}" text-anchor="middle" '
        f'transform="rotate(-90 15 {(top + height - bottom) / 2})">{y_label}</text>',
    ]
    for k in range(6):
        xv, yv = x_max / 1.05 * k / 5, y_max / 1.1 * k / 5
        parts.append(f'<text x="{sx(xv)}" y="{sy(0) + 15}" text-anchor="middle">{xv:.3g}</text>')
        parts.append(f'<text x="{left - 5}" y="{sy(yv) + 4}" text-anchor="end">{yv:.3g}</text>')
        parts.append(f'<line x1="{left}" y1="{sy(yv)}" x2="{width - right}" y2="{sy(yv)}" stroke="#ddd"/>')
    for i, (label, pts) in enumerate(series):
        colour = COLOURS[i % len(COLOURS)]
        if points_only:
            for x, y in pts:
                parts.append(f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="4" fill="{colour}"/>')
            if len(pts) >= 2:
                line = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in pts)
                parts.append(f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-dasharray="4 3"/>')
        else:
            line = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in pts)
            parts.append(f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="1.5"/>')
        ly = top + 15 + 18 * i
        parts.append(f'<line x1="{width - right + 10}" y1="{ly}" x2="{width - right + 30}" y2="{ly}" stroke="{colour}" stroke-width="2"/>')
        parts.append(f'<text x="{width - right + 35}" y="{ly + 4}">{label}</text>')
    parts.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(parts) + "\n")


def main():
    if len(sys.argv) < 4:
        print(__doc__, file=sys.stderr)
        return 2
    beeline, out_dir, sessions = sys.argv[1], sys.argv[2], sys.argv[3:]
    os.makedirs(out_dir, exist_ok=True)
    rows = []
    for session in sessions:
        name = os.path.basename(os.path.normpath(session))
        events = sum(
            events_of(beeline, os.path.join(session, "meas", f"{camera}.raw"))
            for camera in ("left", "right")
        )
        result = os.path.join(out_dir, name)
        if os.path.exists(result):
            raise SystemExit(f"{result} exists: give an empty OUT_DIR")
        wall, cpu, samples, peak = run_sampled(
            [beeline, "run", os.path.join(session, "session.yaml"), "--out", result],
            os.path.join(out_dir, f"rss_{name}.txt"),
        )
        tenths = [samples[min(len(samples) - 1, len(samples) * k // 10)][1] for k in range(1, 11)]
        rows.append({"session": name, "events": events, "wall_s": wall, "cpu_s": cpu,
                     "peak_rss_mb": peak, "rss_at_tenths_mb": tenths,
                     "rss_samples": samples})
        print(f"{name}: {events} events, {wall:.1f} s wall, {cpu:.1f} s CPU, peak {peak:.0f} MB",
              file=sys.stderr)
    with open(os.path.join(out_dir, "long_run.json"), "w") as f:
        json.dump([{k: v for k, v in r.items() if k != "rss_samples"} for r in rows], f, indent=2)
    svg_lines(os.path.join(out_dir, "long_run_rss.svg"), "beeline run: resident memory over the run",
              "seconds since start", "VmRSS (MB)",
              [(r["session"], r["rss_samples"]) for r in rows])
    svg_lines(os.path.join(out_dir, "long_run_time.svg"), "beeline run: time against events",
              "measurement events, both cameras (millions)", "seconds",
              [("wall", [(r["events"] / 1e6, r["wall_s"]) for r in rows]),
               ("CPU (user + sys)", [(r["events"] / 1e6, r["cpu_s"]) for r in rows])],
              points_only=True)
    base = rows[0]
    print("| session | measurement events | wall | CPU | CPU per Mev | peak RSS | RSS at 10 % … 100 % of the run (MB) |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['session']} | {r['events'] / 1e6:.1f} M ({r['events'] / base['events']:.2f}×) "
              f"| {r['wall_s']:.1f} s | {r['cpu_s']:.1f} s | {r['cpu_s'] / (r['events'] / 1e6):.2f} s "
              f"| {r['peak_rss_mb']:.0f} MB | {' '.join(f'{m:.0f}' for m in r['rss_at_tenths_mb'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
