"""The small U-Net of the learned segmentation backend (model v1)."""

import torch
from torch import nn

from encoding import CHANNELS

CLASSES = 3  # 0 noise, 1 plant, 2 insect


def block(cin, cout, stride=1):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1), nn.ReLU())


class UNet(nn.Module):
    """Half-resolution encoder (3 levels) and decoder, a full-resolution 3x3 branch.

    About 7.5 M multiply-adds per 64 x 64 tile.
    """

    def __init__(self):
        super().__init__()
        self.enc0 = nn.Sequential(block(CHANNELS, 8, stride=2), block(8, 8))
        self.enc1 = nn.Sequential(nn.MaxPool2d(2), block(8, 16), block(16, 16))
        self.enc2 = nn.Sequential(nn.MaxPool2d(2), block(16, 32), block(32, 32))
        self.dec1 = block(32 + 16, 16)
        self.dec0 = block(16 + 8, 8)
        self.full = block(CHANNELS, 4)
        self.head = nn.Sequential(nn.Conv2d(8 + 4, 8, 1), nn.ReLU(), nn.Conv2d(8, CLASSES, 1))
        self.up = nn.Upsample(scale_factor=2, mode="nearest")

    def forward(self, x):
        e0 = self.enc0(x)
        e1 = self.enc1(e0)
        e2 = self.enc2(e1)
        d1 = self.dec1(torch.cat([self.up(e2), e1], 1))
        d0 = self.dec0(torch.cat([self.up(d1), e0], 1))
        return self.head(torch.cat([self.up(d0), self.full(x)], 1))
