"""The scipy.spatial.cKDTree side of the flower_visits query benchmark.

Reads the points and query centres the Rust bench wrote (little-endian f64 triples),
builds a cKDTree and answers the same single radius queries one at a time; prints one
JSON line with the build time, the per-query times' median, the mean CPU time of the
thread per query and the neighbour count.
"""
import json
import sys
import time

import numpy as np
from scipy.spatial import cKDTree


def main():
    points_path, centres_path, radius_m = sys.argv[1], sys.argv[2], float(sys.argv[3])
    points = np.fromfile(points_path, dtype="<f8").reshape(-1, 3)
    centres = np.fromfile(centres_path, dtype="<f8").reshape(-1, 3)
    start = time.perf_counter()
    tree = cKDTree(points)
    build_s = time.perf_counter() - start
    times = []
    neighbours = 0
    cpu_start = time.thread_time()
    for centre in centres:
        start = time.perf_counter()
        hits = tree.query_ball_point(centre, radius_m)
        times.append(time.perf_counter() - start)
        neighbours += len(hits)
    cpu_s = time.thread_time() - cpu_start
    print(json.dumps({
        "build_s": build_s,
        "median_query_us": float(np.median(times)) * 1e6,
        "mean_query_cpu_us": cpu_s / len(centres) * 1e6,
        "mean_neighbours": neighbours / len(centres),
    }))


if __name__ == "__main__":
    main()
