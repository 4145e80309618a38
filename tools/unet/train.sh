#!/usr/bin/env bash
# Rebuilds nodes/segmentation/models/unet_v1.onnx and its test fixture from scratch:
# simulated training sessions (small preset; seeds 11-13 default wind, 15-16 strong wind;
# seeds 1-5 are held out for the evaluation), tiles, training, export.
# Usage: tools/unet/train.sh BEELINE_BINARY WORK_DIR   (run from the repository root)
# Needs a venv with torch, onnx, numpy (see README.md); VENV defaults to /tmp/unet/venv.
set -euo pipefail
beeline="$1"
work="$2"
py="${VENV:-/tmp/unet/venv}/bin/python"
here="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "$work"
for s in 11 12 13; do
  [ -d "$work/s$s" ] || nice -n 10 "$beeline" sim --seed "$s" --preset small --out "$work/s$s"
done
for s in 15 16; do
  [ -d "$work/s$s" ] || nice -n 10 "$beeline" sim --seed "$s" --preset small --wind strong --out "$work/s$s"
done
ds() { nice -n 10 "$py" "$here/make_dataset.py" --beeline "$beeline" --scratch "$work" "$@"; }
ds --seed 7 --out "$work/train_s11.npz" "$work/s11"
ds --seed 12 --out "$work/train_s12.npz" "$work/s12"
ds --seed 13 --out "$work/train_s13.npz" "$work/s13"
ds --seed 8 --out "$work/train_strong.npz" "$work/s15" "$work/s16"
nice -n 10 "$py" "$here/train.py" --steps 3000 --seed 1 --out "$work/unet_v1.onnx" \
  --data "$work/train_s11.npz" "$work/train_s12.npz" "$work/train_s13.npz" "$work/train_strong.npz"
cp "$work/unet_v1.onnx" nodes/segmentation/models/unet_v1.onnx
nice -n 10 "$py" "$here/fixture.py" --weights "$work/unet_v1.onnx.pt" --out nodes/segmentation/tests/data
