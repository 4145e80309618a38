"""Event-window encoding of the learned segmentation backend (model v1).

The Rust node (nodes/segmentation/src/learned.rs) computes the same tensor; the test
fixture written by export.py holds both sides to each other. Contract (all times in µs):

- window k holds the events with floor(t / window_us) == k; a = k * window_us;
- per pixel, 5 channels (float32):
  0. min(ON events in the window, 4) / 4
  1. min(OFF events in the window, 4) / 4
  2. (t_last - a + 1) / window_us for the pixel's last event in the window, else 0
  3. exp(-(a - t_prev) / TAU_SHORT_US) for the pixel's last event before the window, else 0
  4. min(L, 32) / 32, L = leaky count of the pixel's events before the window,
     L_k = L_{k-1} * DECAY^(k - k_last) + n (n events in window k_last),
     DECAY = exp(-window_us / TAU_LONG_US)
- tiles: tile_px x tile_px squares on a grid from (0, 0); pixels outside the sensor are 0.
"""

import numpy as np

CHANNELS = 5
TAU_SHORT_US = 50_000.0
TAU_LONG_US = 1_000_000.0
COUNT_CAP = 4.0
LEAK_CAP = 32.0


class Encoder:
    """Keeps the per-pixel history across windows of one camera."""

    def __init__(self, width, height, window_us):
        self.w, self.h, self.window_us = width, height, window_us
        self.t_prev = np.full(width * height, np.iinfo(np.int64).min, dtype=np.int64)
        self.leak = np.zeros(width * height, dtype=np.float32)
        self.leak_k = np.zeros(width * height, dtype=np.int64)
        self.decay = np.float32(np.exp(-window_us / TAU_LONG_US))

    def window(self, k, t, x, y, p):
        """Full-sensor channels (5, h, w) of window k from its events, then updates history."""
        a = k * self.window_us
        n = self.w * self.h
        pix = y.astype(np.int64) * self.w + x.astype(np.int64)
        on = np.bincount(pix[p == 1], minlength=n).astype(np.float32)
        off = np.bincount(pix[p == 0], minlength=n).astype(np.float32)
        last = np.full(n, -1, dtype=np.int64)
        np.maximum.at(last, pix, t - a)
        frame = np.zeros((CHANNELS, n), dtype=np.float32)
        frame[0] = np.minimum(on, COUNT_CAP) / np.float32(COUNT_CAP)
        frame[1] = np.minimum(off, COUNT_CAP) / np.float32(COUNT_CAP)
        has = last >= 0
        frame[2][has] = ((last[has] + 1).astype(np.float64) / self.window_us).astype(np.float32)
        seen = self.t_prev != np.iinfo(np.int64).min
        age = (a - self.t_prev[seen]).astype(np.float64)
        frame[3][seen] = np.exp(-age / TAU_SHORT_US).astype(np.float32)
        lk = self.leak * np.power(self.decay, (k - self.leak_k).astype(np.float32))
        frame[4] = np.minimum(lk, np.float32(LEAK_CAP)) / np.float32(LEAK_CAP)
        # history update with this window's events
        cnt = on + off
        upd = cnt > 0
        self.leak[upd] = lk[upd] + cnt[upd]
        self.leak_k[upd] = k
        self.t_prev[has] = last[has] + a
        return frame.reshape(CHANNELS, self.h, self.w)


def leak_scalar(leak, decay, dk):
    """One pixel's leaky count after dk windows (the formula of Encoder, for checks)."""
    return np.float32(leak) * np.power(np.float32(decay), np.float32(dk))
