"""Losses of the three networks (DESIGN §4), in metres and degrees."""

from __future__ import annotations

import torch

from xview import geometry as G


def contrastive_loss(distance: torch.Tensor, label: torch.Tensor, margin: float) -> torch.Tensor:
    """Mean of ``l·d² + (1−l)·max(0, m − d)²`` (paper eq. 2); label 1 = matching pair."""
    label = label.to(distance.dtype)
    return (label * distance.pow(2) + (1 - label) * torch.clamp(margin - distance, min=0).pow(2)).mean()


def angle_l1(pred_deg: torch.Tensor, target_deg: torch.Tensor, wrapped: bool = True) -> torch.Tensor:
    """Per-sample ``|ψ̂ − ψ|`` degrees, the difference wrapped to [−180, 180) unless ``wrapped=False`` (the paper's plain L1)."""
    diff = pred_deg - target_deg
    return (G.wrap_deg(diff) if wrapped else diff).abs()
