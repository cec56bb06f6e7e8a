"""The seam segmenter: a small U-Net (PyTorch), exported to ONNX for ``pipeline.methods.learned``."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["SeamUNet", "count_parameters"]


def _block(cin: int, cout: int, convs: int = 2) -> nn.Sequential:
    # 3x3 convolutions with batch norm: the classic U-Net stage (two of them).
    layers = []
    for k in range(convs):
        layers += [nn.Conv2d(cin if k == 0 else cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout),
                   nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class SeamUNet(nn.Module):
    """U-Net with ``len(widths)`` stages (``len(widths) - 1`` halvings); one logit per pixel (gap or not).

    Input sides must be multiples of ``2 ** (len(widths) - 1)``. The
    full-resolution stages have one convolution, not two: they cost as much
    as all the others together, and the seam's context comes from below.
    """

    def __init__(self, widths: tuple[int, ...] = (8, 16, 32, 64, 128)):
        super().__init__()
        self.widths = tuple(widths)
        self.down = nn.ModuleList()
        cin = 3
        for k, w in enumerate(widths):
            self.down.append(_block(cin, w, 1 if k == 0 else 2))
            cin = w
        self.pool = nn.MaxPool2d(2)
        self.up = nn.ModuleList()
        self.merge = nn.ModuleList()
        for w_low, w in zip(widths[::-1][:-1], widths[::-1][1:]):
            self.up.append(nn.ConvTranspose2d(w_low, w, 2, stride=2))
            self.merge.append(_block(2 * w, w, 1 if w == widths[0] else 2))
        self.head = nn.Conv2d(widths[0], 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for k, block in enumerate(self.down):
            x = block(x if k == 0 else self.pool(x))
            skips.append(x)
        x = skips.pop()
        for up, merge in zip(self.up, self.merge):
            x = merge(torch.cat([up(x), skips.pop()], dim=1))
        return self.head(x)


def count_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))
