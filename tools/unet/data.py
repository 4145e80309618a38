"""Reads a simulated session's measurement events and per-event truth classes."""

import subprocess
from pathlib import Path

import numpy as np

# truth classes of the simulator: 0 noise, 1 marker, 2 plant, 3 insect
# model classes: 0 noise, 1 plant (markers too: not insect), 2 insect
SIM_TO_MODEL = np.array([0, 1, 1, 2], dtype=np.uint8)


def read_labels(path):
    b = Path(path).read_bytes()
    assert b[:8] == b"BLLABEL2", path
    width = b[8]
    count = int.from_bytes(b[9:13], "little")
    pal = np.frombuffer(b[13 : 13 + 5 * count], dtype=np.uint8).reshape(count, 5)[:, 0]
    body = b[13 + 5 * count :]
    idx = np.frombuffer(body, dtype="<u1" if width == 1 else "<u2")
    return SIM_TO_MODEL[pal[idx]]


def read_events(beeline, raw, csv):
    subprocess.run([beeline, "events", "dump", str(raw), "--csv", str(csv)], check=True,
                   stdout=subprocess.DEVNULL)
    d = np.loadtxt(csv, delimiter=",", skiprows=1, dtype=np.int64)
    return d[:, 0], d[:, 1].astype(np.int32), d[:, 2].astype(np.int32), d[:, 3].astype(np.int8)


def camera(beeline, session, side, scratch):
    session = Path(session)
    t, x, y, p = read_events(beeline, session / "meas" / f"{side}.raw",
                             Path(scratch) / f"{session.name}_{side}.csv")
    lab = read_labels(session / "truth" / "labels" / f"meas_{side}.bin")
    assert len(lab) == len(t), (len(lab), len(t))
    return t, x, y, p, lab
