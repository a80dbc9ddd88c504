"""AlexNet (Krizhevsky et al. 2012, torchvision layout) and the Places365 loader.

Module names follow torchvision's AlexNet (``features.N``, ``classifier.N``)
so that the public ``alexnet_places365.pth.tar`` (a dict with ``state_dict``,
keys possibly prefixed ``module.``) loads directly; its 365-way classifier
(``classifier.6``) is dropped.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from torch import nn

from xview.errors import DataError, DataNotFoundError

log = logging.getLogger(__name__)

TRUNK_DIM = 256 * 6 * 6  # 9216
FEATURE_DIM = 4096


def _features(last_pool: bool) -> nn.Sequential:
    layers = [
        nn.Conv2d(3, 64, 11, stride=4, padding=2), nn.ReLU(inplace=True), nn.MaxPool2d(3, 2),
        nn.Conv2d(64, 192, 5, padding=2), nn.ReLU(inplace=True), nn.MaxPool2d(3, 2),
        nn.Conv2d(192, 384, 3, padding=1), nn.ReLU(inplace=True),
        nn.Conv2d(384, 256, 3, padding=1), nn.ReLU(inplace=True),
        nn.Conv2d(256, 256, 3, padding=1), nn.ReLU(inplace=True),
    ]  # fmt: skip
    if last_pool:
        layers.append(nn.MaxPool2d(3, 2))
    return nn.Sequential(*layers)


class AlexNetTrunk(nn.Module):
    """The convolutional layers: (B, 3, S, S) → (B, 9216) at any S ≥ 64 (adaptive 6×6 pool).

    ``last_pool=False`` drops the final max-pool and the adaptive pool
    (Melekhov et al.'s trunk): the output is the flattened conv5 map, whose
    size depends on S (see :meth:`out_dim`).
    """

    def __init__(self, last_pool: bool = True):
        super().__init__()
        self.features = _features(last_pool)
        self.avgpool = nn.AdaptiveAvgPool2d((6, 6)) if last_pool else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.flatten(self.avgpool(self.features(x)), 1)

    def out_dim(self, image_size: int) -> int:
        with torch.no_grad():
            return int(self.forward(torch.zeros(1, 3, image_size, image_size)).shape[1])


class AlexNetFeatures(nn.Module):
    """Trunk + the two 4096-unit FC layers, no classifier: (B, 3, S, S) → (B, 4096)."""

    def __init__(self, dropout: float = 0.5):
        super().__init__()
        self.features = _features(True)
        self.avgpool = nn.AdaptiveAvgPool2d((6, 6))
        self.classifier = nn.Sequential(
            nn.Dropout(dropout), nn.Linear(TRUNK_DIM, FEATURE_DIM), nn.ReLU(inplace=True),
            nn.Dropout(dropout), nn.Linear(FEATURE_DIM, FEATURE_DIM), nn.ReLU(inplace=True),
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.classifier(torch.flatten(self.avgpool(self.features(x)), 1))


def load_pretrained(module: nn.Module, path: str | Path | None, what: str = "backbone") -> None:
    """Load Places365 AlexNet weights (or a plain state dict of the same layout) into ``module``.

    Keys the module lacks (the 365-way ``classifier.6``, or the FC layers for a
    conv-only trunk) are dropped; every key the module has must be present
    with its shape, else a ValueError names the missing, unexpected or
    mis-shaped keys. ``path=None`` keeps the random initialisation (logged).
    """
    if path is None:
        log.info("%s: random initialisation (model.pretrained=null)", what)
        return
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(
            f"model.pretrained={path}: file not found; give the path of alexnet_places365.pth.tar (or a state dict of the same layout), or null for random init"
        )
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a file that is not a checkpoint
        raise DataError(f"model.pretrained={path}: not a readable torch checkpoint ({e})") from e
    state = blob.get("state_dict", blob) if isinstance(blob, dict) else None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise DataError(f"model.pretrained={path}: expected a state dict (or a dict with 'state_dict') of AlexNet tensors")
    state = {k.removeprefix("module."): v for k, v in state.items()}
    own = module.state_dict()
    missing = sorted(k for k in own if k not in state)
    unexpected = sorted(k for k in state if k not in own and not k.startswith("classifier."))
    shapes = sorted(f"{k}: {tuple(state[k].shape)} vs {tuple(own[k].shape)}" for k in own if k in state and state[k].shape != own[k].shape)
    if missing or unexpected or shapes:
        raise DataError(
            f"model.pretrained={path} does not match the AlexNet {what}: "
            + "; ".join(
                p
                for p in (
                    f"missing keys {missing}" if missing else "",
                    f"unexpected keys {unexpected}" if unexpected else "",
                    f"shape mismatch {shapes}" if shapes else "",
                )
                if p
            )
        )
    module.load_state_dict({k: state[k] for k in own})
    log.info("%s: loaded %d tensors from %s", what, len(own), path)
