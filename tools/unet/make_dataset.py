"""Builds training tiles from simulated sessions.

python tools/unet/make_dataset.py --beeline BIN --out DATA.npz SESSION... 
Deterministic: tile sampling uses --seed.
"""

import argparse
from pathlib import Path

import numpy as np

from data import camera
from encoding import CHANNELS, Encoder

IGNORE = 255


def tiles_of_camera(t, x, y, p, lab, width, height, window_us, tile_px, min_tile_events, rng,
                    keep_insect, keep_other):
    t = np.maximum.accumulate(t)  # the node's time order (EVT3 may step back a few µs)
    enc = Encoder(width, height, window_us)
    k_all = t // window_us
    bounds = np.flatnonzero(np.diff(k_all)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(t)]])
    gx, gy = -(-width // tile_px), -(-height // tile_px)
    xs, ys = [], []
    for s, e in zip(starts, ends):
        k = int(k_all[s])
        frame = enc.window(k, t[s:e], x[s:e], y[s:e], p[s:e])
        pix = y[s:e].astype(np.int64) * width + x[s:e]
        votes = np.bincount(pix * 3 + lab[s:e], minlength=width * height * 3).reshape(-1, 3)
        plab = np.where(votes.sum(1) > 0, 2 - np.argmax(votes[:, ::-1], axis=1), IGNORE)
        plab = plab.astype(np.uint8).reshape(height, width)
        tile_id = (y[s:e] // tile_px) * gx + x[s:e] // tile_px
        ids, cnt = np.unique(tile_id, return_counts=True)
        for tid, c in zip(ids, cnt):
            if c < min_tile_events:
                continue
            ty, tx = divmod(int(tid), gx)
            x0, y0 = tx * tile_px, ty * tile_px
            inp = np.zeros((CHANNELS, tile_px, tile_px), dtype=np.float32)
            lt = np.full((tile_px, tile_px), IGNORE, dtype=np.uint8)
            x1, y1 = min(x0 + tile_px, width), min(y0 + tile_px, height)
            inp[:, : y1 - y0, : x1 - x0] = frame[:, y0:y1, x0:x1]
            lt[: y1 - y0, : x1 - x0] = plab[y0:y1, x0:x1]
            if rng.random() > (keep_insect if (lt == 2).any() else keep_other):
                continue
            xs.append(inp.astype(np.float16))
            ys.append(lt)
    return xs, ys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--beeline", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--scratch", default="/tmp")
    ap.add_argument("--window-ms", type=float, default=20.0)
    ap.add_argument("--tile-px", type=int, default=64)
    ap.add_argument("--min-tile-events", type=int, default=8)
    ap.add_argument("--keep-insect", type=float, default=0.25)
    ap.add_argument("--keep-other", type=float, default=0.08)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("sessions", nargs="+")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    xs, ys = [], []
    for s in a.sessions:
        for side in ("left", "right"):
            t, x, y, p, lab = camera(a.beeline, s, side, a.scratch)
            cx, cy = tiles_of_camera(t, x, y, p, lab, 1280, 720, int(a.window_ms * 1000),
                                     a.tile_px, a.min_tile_events, rng, a.keep_insect,
                                     a.keep_other)
            print(f"{Path(s).name} {side}: {len(cx)} tiles", flush=True)
            xs += cx
            ys += cy
    np.savez_compressed(a.out, x=np.stack(xs), y=np.stack(ys))


if __name__ == "__main__":
    main()
