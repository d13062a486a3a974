"""2-D BEV backbone (PointPillars / SECOND's ``BaseBEVBackbone``) shared by the pillar detectors.

Three stages of 3x3 conv-BN-ReLU, each starting with a stride-2 conv (strides 2, 4, 8 from
the canvas), then each stage is brought back to stride 2 (1x1 conv, transposed convs with
kernel = stride 2 and 4) and concatenated: ``3 * upsample_channels`` maps at half the
canvas resolution feed the head.

BatchNorm momentum is PyTorch's 0.1, not OpenPCDet's 0.01: with CPU-sized training runs
(hundreds of steps) running statistics at 0.01 lag far behind the weights.
"""

from __future__ import annotations

import torch
from torch import nn


def conv_bn_relu(c_in: int, c_out: int, stride: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
            nn.BatchNorm2d(c_out, eps=1e-3, momentum=0.1), nn.ReLU()]


class BEVBackbone(nn.Module):
    def __init__(self, c_in: int, channels: tuple[int, int, int], layers: tuple[int, int, int], upsample: int):
        super().__init__()
        self.stages = nn.ModuleList()
        self.ups = nn.ModuleList()
        prev = c_in
        for i, (c, n) in enumerate(zip(channels, layers)):
            mods = conv_bn_relu(prev, c, stride=2)
            for _ in range(n):
                mods += conv_bn_relu(c, c)
            self.stages.append(nn.Sequential(*mods))
            k = 2 ** i  # stage i runs at stride 2^(i+1); back to stride 2
            if k == 1:
                up = nn.Conv2d(c, upsample, 1, bias=False)
            else:
                up = nn.ConvTranspose2d(c, upsample, k, stride=k, bias=False)
            self.ups.append(nn.Sequential(up, nn.BatchNorm2d(upsample, eps=1e-3, momentum=0.1), nn.ReLU()))
            prev = c
        self.out_channels = 3 * upsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        outs = []
        for stage, up in zip(self.stages, self.ups):
            x = stage(x)
            outs.append(up(x))
        return torch.cat(outs, dim=1)
