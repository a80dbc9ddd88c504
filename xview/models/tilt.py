"""The tilt from the UAV image alone: a small Cartesian CNN (beyond the paper; ``model.tilt_head=uav``).

The tilt is a property of the UAV view, not of the pair: the camera looks
``θ`` from nadir, so the ground's scale changes from the image's bottom edge
to its top, building facades show on the side facing away from nadir and
the verticals converge on the nadir point, ``f·tanθ`` below the image centre
(DESIGN §2: tilt rotates about the camera's x axis, so all of it lies along the
image's vertical). The UAV image is never rotated by the augmentation (only
the satellite crop is), so these cues stay where a plain convolutional
network, with the image's rows and columns kept, can learn them.

The polar trunks resample the image about its centre, which bends those
straight lines and spreads the vertical axis over the angle bins; from them
the pose head's tilt stays at 4–5° on the cpu val set. With this network
beside them the batch-8 fit's tilt is 2.7° against 4.8° (docs/notebook/training.md, sixth round).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from xview.errors import ConfigError


def _conv_bn_relu(c_in: int, c_out: int, stride: int) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]


class UavTiltNet(nn.Module):
    """(B, 3, S, S) UAV images → (B,) unit-scale tilt (θ = mean + scale·output).

    Each of ``widths`` is a stage of two 3×3 convolutions (the first of stride
    2) with BatchNorm and ReLU; the last map is averaged into a
    ``pool``×``pool`` grid, which keeps where in the image (top or bottom)
    each feature lies, then an MLP of ``hidden`` units.
    """

    def __init__(self, widths: Sequence[int] = (24, 48, 64, 96, 128), hidden: int = 128, pool: int = 2):
        super().__init__()
        try:
            widths = [int(w) for w in widths]
        except (TypeError, ValueError):
            widths = []
        if not widths or min(widths) < 1:
            raise ConfigError(f"model.tilt_widths={widths or 'that value'}: a list of positive channel counts, one per stage, e.g. [24, 48, 64, 96, 128]")
        if hidden < 1:
            raise ConfigError(f"model.tilt_hidden={hidden}: the MLP's units, must be >= 1")
        if pool < 1:
            raise ValueError(f"pool={pool}: the side of the pooled grid, must be >= 1")
        layers: list[nn.Module] = []
        c = 3
        for w in widths:
            layers += _conv_bn_relu(c, w, 2) + _conv_bn_relu(w, w, 1)
            c = w
        self.features = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(pool), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(c * pool * pool, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 1))

    def forward(self, uav: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(uav))[:, 0].float()
