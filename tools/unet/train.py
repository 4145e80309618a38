"""Trains the U-Net on tiles from make_dataset.py and exports it to ONNX.

python tools/unet/train.py --data DATA.npz --out nodes/segmentation/models/unet_v1.onnx
Deterministic for a given --seed and --threads (one thread by default).
"""

import argparse
import time

import numpy as np
import torch
from torch import nn

from encoding import CHANNELS
from make_dataset import IGNORE
from model import CLASSES, UNet


def scores(pred, lab):
    m = lab != IGNORE
    p, l = pred[m], lab[m]
    tp = ((p == 2) & (l == 2)).sum()
    prec = tp / max((p == 2).sum(), 1)
    rec = tp / max((l == 2).sum(), 1)
    return prec, rec, 2 * prec * rec / max(prec + rec, 1e-9), (p == l).mean()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=2500)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--insect-weight", type=float, default=1.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    torch.set_num_threads(a.threads)
    rng = np.random.default_rng(a.seed)
    parts = [np.load(p) for p in a.data]
    x = np.concatenate([d["x"] for d in parts])
    y = np.concatenate([d["y"] for d in parts])
    order = rng.permutation(len(x))
    n_val = len(x) // 10
    val, tr = order[:n_val], order[n_val:]
    print(f"{len(tr)} training tiles, {n_val} validation tiles", flush=True)
    model = UNet()
    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=a.lr, total_steps=a.steps)
    loss_fn = nn.CrossEntropyLoss(weight=torch.tensor([1.0, 1.0, a.insect_weight]),
                                  ignore_index=IGNORE)
    start = time.process_time()
    for step in range(a.steps):
        idx = tr[rng.integers(0, len(tr), a.batch)]
        xb = torch.from_numpy(x[idx].astype(np.float32))
        yb = torch.from_numpy(y[idx].astype(np.int64))
        if rng.random() < 0.5:  # mirror left-right: flight and sway have no preferred side
            xb, yb = xb.flip(-1), yb.flip(-1)
        loss = loss_fn(model(xb), yb)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 250 == 0 or step == a.steps - 1:
            print(f"step {step} loss {loss.item():.4f} cpu {time.process_time() - start:.0f} s",
                  flush=True)
    model.eval()
    preds = []
    with torch.no_grad():
        for i in range(0, n_val, 256):
            xb = torch.from_numpy(x[val[i:i + 256]].astype(np.float32))
            preds.append(model(xb).argmax(1).numpy())
    p, r, f, acc = scores(np.concatenate(preds), y[val])
    print(f"validation pixels: insect P {p:.3f} R {r:.3f} F1 {f:.3f}, accuracy {acc:.3f}")
    torch.save(model.state_dict(), a.out + ".pt")
    tile = x.shape[-1]
    dummy = torch.zeros(1, CHANNELS, tile, tile)
    torch.onnx.export(model, dummy, a.out, input_names=["tiles"], output_names=["logits"],
                      opset_version=13, dynamo=False)
    print(f"wrote {a.out} ({CLASSES} classes, input 1x{CHANNELS}x{tile}x{tile})")


if __name__ == "__main__":
    main()
