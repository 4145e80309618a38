#!/usr/bin/env python3
"""Runs a command and samples its resident memory (VmRSS) every 0.5 s.

Usage: tools/rss_sample.py OUT.txt COMMAND [ARGS...]
Writes "seconds MB" lines to OUT.txt and prints the wall time, the exit status and the
RSS at each tenth of the run (BENCHMARKS.md, "Whole pipeline on the default 60 s scene").
Only the process itself is sampled, not its children.
"""
import subprocess
import sys
import time

PERIOD_S = 0.5


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    out, command = sys.argv[1], sys.argv[2:]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started = time.time()
    samples = []
    while process.poll() is None:
        try:
            with open(f"/proc/{process.pid}/status") as status:
                for line in status:
                    if line.startswith("VmRSS"):
                        samples.append((time.time() - started, int(line.split()[1]) // 1024))
        except OSError:
            pass  # the process ended between poll() and open()
        time.sleep(PERIOD_S)
    wall_s = time.time() - started
    with open(out, "w") as f:
        for t, mb in samples:
            f.write(f"{t:.1f} {mb}\n")
    if not samples:
        print(f"wall {wall_s:.1f} s, exit {process.returncode}; no sample (it ended within {PERIOD_S} s)")
        return process.returncode
    n = len(samples)
    deciles = [samples[min(n - 1, n * k // 10)][1] for k in range(10)] + [samples[-1][1]]
    print(f"wall {wall_s:.1f} s, exit {process.returncode}; RSS MB at each tenth of the run: "
          + " ".join(str(mb) for mb in deciles))
    return process.returncode


if __name__ == "__main__":
    sys.exit(main())
