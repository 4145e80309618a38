#!/usr/bin/env python3
"""The live graph under load: a session through `beeline launch
launch_yaml/live.launch.yaml` with the drivers at SPEED x real time, sampling the
resident memory (VmRSS of /proc/PID/status) of every node process every 0.5 s.

    tools/live_load.py BEELINE SESSION.yaml OUT_DIR [--speed 10] [--period-s 0.5]
                       [--arg name:=value ...]

Writes OUT_DIR/rss.tsv (seconds since start, pid, node, VmRSS kB), OUT_DIR/launch.out
and launch.err (the launcher's output), OUT_DIR/result (the launch's result files) and
prints Markdown tables: per node the peak and last RSS and its input backlog's peak
(the `summary backlog_peak_bytes` line); per topic what was published,
received and recorded; every drop and loss that run.json reports; the wall time.
Standard library only (no clock in the nodes; this script only watches them).
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path


def children(parent):
    """Pids of the live children of `parent` (from /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[1]) == parent:
            found.append(int(entry))
    return found


def node_name(pid):
    """The node's fully qualified name from its `__ns:=` and `__node:=` arguments."""
    try:
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    values = {}
    for arg in args:
        text = arg.decode(errors="replace")
        for key in ("__node:=", "__ns:="):
            if text.startswith(key):
                values[key] = text[len(key):]
    if "__node:=" not in values:
        return None
    ns = values.get("__ns:=", "/").rstrip("/")
    return f"{ns}/{values['__node:=']}"


def rss_kb(pid):
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


SUMMARY_TOPIC = re.compile(
    r"^\[(?P<node>[^\]]+)\] summary topic=(?P<topic>\S+) received=(?P<r>\d+) "
    r"published=(?P<p>\d+) lost=(?P<l>\d+)"
)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("beeline")
    parser.add_argument("session")
    parser.add_argument("out")
    parser.add_argument("--speed", default="10")
    parser.add_argument("--period-s", type=float, default=0.5)
    parser.add_argument("--launch", default="launch_yaml/live.launch.yaml")
    parser.add_argument("--arg", action="append", default=[],
                        help="a further launch argument name:=value (repeatable)")
    args = parser.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=False)
    result = out / "result"
    command = [
        args.beeline, "launch", args.launch,
        f"session:={args.session}", f"out:={result}", f"speed:={args.speed}",
        *args.arg,
    ]
    started = time.monotonic()
    with open(out / "launch.out", "w") as stdout, open(out / "launch.err", "w") as stderr:
        launch = subprocess.Popen(command, stdout=stdout, stderr=stderr)
        peak = defaultdict(int)
        last = {}
        with open(out / "rss.tsv", "w") as samples:
            samples.write("t_s\tpid\tnode\tvmrss_kb\n")
            while launch.poll() is None:
                now = time.monotonic() - started
                for pid in children(launch.pid):
                    name = node_name(pid)
                    kb = rss_kb(pid)
                    if name is None or kb is None:
                        continue
                    samples.write(f"{now:.2f}\t{pid}\t{name}\t{kb}\n")
                    peak[name] = max(peak[name], kb)
                    last[name] = kb
                samples.flush()
                time.sleep(args.period_s)
    wall_s = time.monotonic() - started

    launch_out = (out / "launch.out").read_text(errors="replace").splitlines()
    backlog = {}
    for line in launch_out:
        m = re.match(r"^\[(?P<node>[^\]]+)\] summary backlog_peak_bytes=(?P<b>\d+)", line)
        if m:
            backlog[m["node"]] = int(m["b"])
    print(f"launch exit status {launch.returncode}, wall {wall_s:.1f} s, "
          f"drivers at {args.speed}x real time {' '.join(args.arg)}\n")
    print("| node | peak RSS (MB) | RSS at its last sample (MB) | input backlog peak (MB) |")
    print("|---|---|---|---|")
    for name in sorted(peak, key=lambda n: -peak[n]):
        held = f"{backlog[name] / 1e6:.1f}" if name in backlog else "?"
        print(f"| {name} | {peak[name] / 1024:.0f} | {last[name] / 1024:.0f} | {held} |")

    # RSS over time of the four largest processes, one row per 5 s of the launch.
    series = defaultdict(dict)
    for row in (out / "rss.tsv").read_text().splitlines()[1:]:
        t, _, name, kb = row.split("\t")
        series[name][int(float(t) // 5) * 5] = int(kb)
    largest = sorted(peak, key=lambda n: -peak[n])[:4]
    print("\n| t (s) | " + " | ".join(f"{n} RSS (MB)" for n in largest) + " |")
    print("|---" * (len(largest) + 1) + "|")
    steps = sorted({t for n in largest for t in series[n]})
    for t in steps:
        cells = [f"{series[n][t] / 1024:.0f}" if t in series[n] else "" for n in largest]
        print(f"| {t} | " + " | ".join(cells) + " |")

    published = defaultdict(int)
    received = defaultdict(list)
    for line in launch_out:
        m = SUMMARY_TOPIC.match(line)
        if m:
            published[m["topic"]] += int(m["p"])
            if int(m["r"]) or int(m["l"]):
                received[m["topic"]].append(
                    (m["node"], int(m["r"]), int(m["l"])))
    print("\n| topic | published | received per subscriber (lost) |")
    print("|---|---|---|")
    for topic in sorted(published):
        per = ", ".join(f"{n} {r} ({lost})" for n, r, lost in received[topic])
        print(f"| {topic} | {published[topic]} | {per} |")

    run_json = result / "run.json"
    if run_json.exists():
        dropped = json.loads(run_json.read_text()).get("dropped", {})
        print("\n| node | drop or loss | count |")
        print("|---|---|---|")
        for node, reasons in sorted(dropped.items()):
            for reason, count in sorted(reasons.items()):
                print(f"| {node} | {reason} | {count} |")
        if not dropped:
            print("| (none) | | |")
    else:
        print(f"\nno {run_json}: the launch wrote no results", file=sys.stderr)
    return 0 if launch.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
