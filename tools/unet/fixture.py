"""Writes the Rust tests' fixture for a trained model (run after train.py).

python tools/unet/fixture.py --weights MODEL.onnx.pt --out nodes/segmentation/tests/data
Synthetic events (seeded) on a 128 x 96 sensor over three 20 ms windows: a disc flying
across, a bar swinging in place, uniform noise. Writes
- unet_v1_events.csv: t_us,x,y,p,class (class as PyTorch gives it; -1 where the two best
  logits are closer than MARGIN, which the test skips);
- unet_v1_tile_input.f32, unet_v1_tile_logits.f32: tile (0, 0) of window 2, the encoder's
  input (5 x 64 x 64) and PyTorch's logits (3 x 64 x 64), float32 little-endian.
"""

import argparse
from pathlib import Path

import numpy as np
import torch

from encoding import Encoder
from model import UNet

WIDTH, HEIGHT, WINDOW_US, TILE, MIN_TILE_EVENTS = 128, 96, 20_000, 64, 8
MARGIN = 1e-3  # logits closer than this may swap order between PyTorch and tract


def synthetic_events(rng):
    ev = []
    for t in range(0, 60_000, 100):
        # disc of radius 3 px at 800 px/s
        cx, cy = 10 + 0.0008 * t, 30 + 0.0003 * t
        for _ in range(2):
            a, r = rng.uniform(0, 2 * np.pi), 3 * np.sqrt(rng.uniform())
            ev.append((t, int(cx + r * np.cos(a)), int(cy + r * np.sin(a)), int(rng.integers(2))))
        # vertical bar 3 x 40 px swinging +-6 px at 2 Hz
        bx = 90 + 6 * np.sin(2 * np.pi * 2 * t / 1e6)
        ev.append((t, int(bx + rng.uniform(0, 3)), int(rng.uniform(40, 80)), int(rng.integers(2))))
        if rng.random() < 0.5:
            ev.append((t, int(rng.integers(WIDTH)), int(rng.integers(HEIGHT)), int(rng.integers(2))))
    ev = np.array(sorted(ev), dtype=np.int64)
    keep = (ev[:, 1] >= 0) & (ev[:, 1] < WIDTH) & (ev[:, 2] >= 0) & (ev[:, 2] < HEIGHT)
    return ev[keep]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=3)
    a = ap.parse_args()
    model = UNet()
    model.load_state_dict(torch.load(a.weights))
    model.eval()
    ev = synthetic_events(np.random.default_rng(a.seed))
    t, x, y, p = ev[:, 0], ev[:, 1], ev[:, 2], ev[:, 3]
    enc = Encoder(WIDTH, HEIGHT, WINDOW_US)
    classes = np.zeros(len(t), dtype=np.int64)
    gx = -(-WIDTH // TILE)
    for k in range(3):
        sel = np.flatnonzero(t // WINDOW_US == k)
        frame = enc.window(k, t[sel], x[sel], y[sel], p[sel])
        tid = (y[sel] // TILE) * gx + x[sel] // TILE
        for tile_id in np.unique(tid):
            here = sel[tid == tile_id]
            if len(here) < MIN_TILE_EVENTS:
                continue
            ty, tx = divmod(int(tile_id), gx)
            inp = np.zeros((5, TILE, TILE), dtype=np.float32)
            y0, x0 = ty * TILE, tx * TILE
            y1, x1 = min(y0 + TILE, HEIGHT), min(x0 + TILE, WIDTH)
            inp[:, : y1 - y0, : x1 - x0] = frame[:, y0:y1, x0:x1]
            with torch.no_grad():
                logits = model(torch.from_numpy(inp)[None])[0].numpy()
            if k == 2 and tile_id == 0:
                out = Path(a.out)
                out.mkdir(parents=True, exist_ok=True)
                inp.astype("<f4").tofile(out / "unet_v1_tile_input.f32")
                logits.astype("<f4").tofile(out / "unet_v1_tile_logits.f32")
            for i in here:
                l = logits[:, y[i] - y0, x[i] - x0]
                s = np.sort(l)
                classes[i] = -1 if s[-1] - s[-2] < MARGIN else int(np.argmax(l))
    rows = np.column_stack([t, x, y, p, classes])
    np.savetxt(Path(a.out) / "unet_v1_events.csv", rows, fmt="%d", delimiter=",",
               header="t_us,x,y,p,class", comments="")
    print(f"{len(t)} events, classes {np.bincount(classes + 1, minlength=4)} (ambiguous, noise, plant, insect)")


if __name__ == "__main__":
    main()
