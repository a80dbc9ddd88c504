"""Pair errors (DESIGN §7) as one torchmetrics Metric, used by validation and by evaluate.py.

The metric keeps every sample's errors, so means, medians and recall at
thresholds come from one place, and evaluate.py can dump them per pair.
"""

from __future__ import annotations

import torch
from torchmetrics import Metric

from xview import geometry as G

ERROR_NAMES = ("horizontal_m", "vertical_m", "error3d_m", "heading_deg", "tilt_deg")
#: Every error the metric keeps: Table I's, the look point's (beyond the paper: what a look-point correction measures, xview.fusion.kalman),
#: and the signed altitude and tilt errors, whose means are the biases a filter cannot average away (a flight's are in corrections.csv).
METRIC_NAMES = (*ERROR_NAMES, "look_point_m", "vertical_bias_m", "tilt_bias_deg")
RECALL_THRESHOLDS_M = (25.0, 50.0)


def pair_errors(
    rel_hat: torch.Tensor, rel: torch.Tensor, heading_hat: torch.Tensor, heading: torch.Tensor, tilt_hat: torch.Tensor, tilt: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Per-sample errors: horizontal ``‖r̂_xy − r_xy‖``, vertical ``|ẑ − z|``, 3D ``‖r̂ − r‖`` (m), heading ``|wrap(ψ̂ − ψ)|``, tilt ``|θ̂ − θ|`` (°),
    the look point's ``‖ĝ − g‖`` (m; :func:`xview.geometry.look_point_offset` of the estimate and of the label), and the signed
    ``ẑ − z`` (m) and ``θ̂ − θ`` (°), whose means are the estimates' biases."""
    d = rel_hat - rel
    return {
        "horizontal_m": torch.linalg.vector_norm(d[:, :2], dim=1),
        "vertical_m": d[:, 2].abs(),
        "error3d_m": torch.linalg.vector_norm(d, dim=1),
        "heading_deg": G.angle_diff_deg(heading_hat, heading).abs(),
        "tilt_deg": (tilt_hat - tilt).abs(),
        "look_point_m": torch.linalg.vector_norm(G.look_point_offset(rel_hat, heading_hat, tilt_hat) - G.look_point_offset(rel, heading, tilt), dim=1),
        "vertical_bias_m": d[:, 2],
        "tilt_bias_deg": tilt_hat - tilt,
    }


class PairErrors(Metric):
    """Accumulates per-sample pair errors; ``compute`` gives means, medians and recalls."""

    full_state_update = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in METRIC_NAMES:
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(self, rel_hat, rel, heading_hat, heading, tilt_hat, tilt) -> None:
        for name, value in pair_errors(rel_hat.float(), rel.float(), heading_hat.float(), heading.float(), tilt_hat.float(), tilt.float()).items():
            getattr(self, name).append(value.detach())

    def samples(self) -> dict[str, torch.Tensor]:
        """Every sample's errors, concatenated (after a distributed gather)."""
        out = {}
        for name in METRIC_NAMES:
            value = getattr(self, name)
            out[name] = torch.cat(value) if isinstance(value, list) and value else (value if isinstance(value, torch.Tensor) else torch.zeros(0))
        return out

    def compute(self) -> dict[str, torch.Tensor]:
        s = self.samples()
        out = {}
        for name, v in s.items():
            out[f"{name}_mean"] = v.mean() if v.numel() else torch.tensor(float("nan"))
            out[f"{name}_median"] = v.median() if v.numel() else torch.tensor(float("nan"))
        for t in RECALL_THRESHOLDS_M:
            h = s["horizontal_m"]
            out[f"recall_{t:.0f}m"] = (h <= t).float().mean() if h.numel() else torch.tensor(float("nan"))
        return out
