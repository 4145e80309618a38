#!/usr/bin/env bash
# Seeds the fuzz corpora (corpus/<target>/) from real files: a simulated session
# (`beeline sim --seed 1 --preset small --out SESSION`), a tiny bag made from it, and the
# launch and params files of this checkout. Usage: fuzz/seed.sh SESSION BEELINE_BINARY
set -euo pipefail
session=$1
beeline=$2
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
corpus=$here/corpus
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$corpus"/{camera_info_yaml,colmap_text,session_yaml,flowers_yaml,bag_metadata_yaml,mcap_bag,launch_yaml,params_yaml,cdr_messages,visits_service}

cp "$session/left.yaml" "$session/right.yaml" "$corpus/camera_info_yaml/"
cp "$session/session.yaml" "$corpus/session_yaml/"
sed 's#measurement: .*#measurement: {bag: meas_bag}#' "$session/session.yaml" > "$corpus/session_yaml/bag.yaml"
cp "$session/flowers.yaml" "$corpus/flowers_yaml/"
printf 'units: m\nflowers:\n- {id: 3, position: [0.5, -1.0, 0.25], species: clover}\n' > "$corpus/flowers_yaml/metres.yaml"
cp "$root"/launch_yaml/*.launch.yaml "$corpus/launch_yaml/"
cp "$root"/launch_yaml/params/*.yaml "$corpus/params_yaml/"

# COLMAP: the three files joined by NUL, cut to a consistent small model (the camera,
# the first two images without their observations, the first points without tracks).
python3 - "$session/sfm/sparse" "$corpus/colmap_text" <<'PY'
import sys, os
src, out = sys.argv[1], sys.argv[2]
cams = open(os.path.join(src, "cameras.txt")).read()
img_lines = [l for l in open(os.path.join(src, "images.txt")).read().splitlines() if not l.startswith("#")]
images = "".join(img_lines[2 * i] + "\n\n" for i in range(2))
pts = [l for l in open(os.path.join(src, "points3D.txt")).read().splitlines() if not l.startswith("#")]
points = "".join(" ".join(l.split()[:8]) + "\n" for l in pts[:5])
open(os.path.join(out, "small"), "w").write(cams + "\0" + images + "\0" + points)
open(os.path.join(out, "camera_only"), "w").write(cams + "\0\0")
PY

# A tiny bag: the RAW header and 3000 bytes of events of each camera.
python3 - "$session/meas/left.raw" "$scratch/tiny.raw" <<'PY'
import sys
b = open(sys.argv[1], "rb").read()
h = 0
while b[h:h + 1] == b"%":
    h = b.index(b"\n", h) + 1
open(sys.argv[2], "wb").write(b[:h + 3000])
PY
"$beeline" bag from-raw --left "$scratch/tiny.raw" --right "$scratch/tiny.raw" --out "$scratch/tinybag" > /dev/null
cp "$scratch/tinybag/tinybag_0.mcap" "$corpus/mcap_bag/tiny.mcap"
head -c 3000 "$scratch/tinybag/tinybag_0.mcap" > "$corpus/mcap_bag/cut.mcap"
cp "$scratch/tinybag/metadata.yaml" "$corpus/bag_metadata_yaml/"

# CDR: every message of the tiny bag, and hand-made service requests, each behind the
# type byte the targets read.
"$root/.venv/bin/python" - "$scratch/tinybag" "$corpus" <<'PY'
import sys, struct, os
from rosbags.rosbag2 import Reader
bag, corpus = sys.argv[1], sys.argv[2]
kinds = {"event_camera_msgs/msg/EventPacket": 0}
with Reader(bag) as reader:
    for i, (conn, _, raw) in enumerate(reader.messages()):
        if conn.msgtype in kinds and i < 4:
            open(os.path.join(corpus, "cdr_messages", f"events_{i}"), "wb").write(bytes([kinds[conn.msgtype]]) + bytes(raw))
def request(kind, flower, pos, traj, radius, window, a, b):
    body = struct.pack("<B3xI", kind, flower) + struct.pack("<3d", *pos)
    body += struct.pack("<I4x", traj) + struct.pack("<d?7x", radius, window) + struct.pack("<2d", a, b)
    return b"\x00\x01\x00\x00" + body
reqs = [request(0, 5, (0, 0, 0), 0, 0.0, False, 0, 0),
        request(1, 0, (1.0, 0.0, 0.0), 0, 0.2, True, 0.0, 2.0),
        request(2, 0, (0, 0, 0), 3, 0.0, False, 0, 0)]
for i, r in enumerate(reqs):
    open(os.path.join(corpus, "visits_service", f"request_{i}"), "wb").write(b"\x00" + r)
    open(os.path.join(corpus, "cdr_messages", f"request_{i}"), "wb").write(bytes([14]) + r)
open(os.path.join(corpus, "cdr_messages", "status"), "wb").write(bytes([15]) + b"\x00\x01\x00\x00" + struct.pack("<I", 14) + b"/left/events\x00\x00")
PY
find "$corpus" -type f | wc -l
