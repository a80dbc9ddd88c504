"""xview's rotation-aware camera network (beyond the paper; ``model=camera_polar_hybrid``).

The paper's hybrid (:class:`~xview.models.camera.CameraHybrid`) regresses the
heading from concatenated global AlexNet features; from random initialisation
on a CPU budget it stays at chance (90°), and the horizontal position, which
follows the heading (``|Δr| ≈ z·tanθ·|Δψ|``, DESIGN §2), stays at the
predict-the-centre floor. This network keeps the hybrid's split into a
classification and regressions, but makes each follow the geometry:

1. **Heading**, classified over ``A`` angle bins by circular correlation of
   polar feature maps (:class:`~xview.models.polar.PolarHeadingHead`).
2. **Altitude, tilt and the horizontal offset**, regressed from the two
   feature maps with the satellite one rotated into the UAV's frame by that
   heading (:class:`~xview.models.polar.AlignedPoseHead`). The offset is
   regressed in the UAV frame (forward, right) and turned into east/north by
   ψ̂ (``xy_estimate=regressed``); it includes any centre jitter of the crop.
   ``xy_estimate=geometric`` instead uses ``−ẑ·tanθ̂`` along ψ̂ (centred crops only);
   ``xy_estimate=residual`` adds the regressed offset to it (the crop's jitter).
3. **Tilt**, with ``tilt_head=uav``, from the UAV image alone by a small
   Cartesian CNN (:class:`~xview.models.tilt.UavTiltNet`): the tilt is a
   property of the view, whose cues the polar resampling bends. The pose
   head is then given that tilt (detached) as an input beside the maps.

Training aligns by the true heading's bin plus a random ±``align_noise_bins``,
so that the pose head learns to tolerate the small errors of the predicted
heading it is given at evaluation.

:class:`CameraPolarRegression` (``model=camera_polar_regression``) fills the
paper's regression role with the same trunks: every output is regressed, the
heading too (``heading_objective=regress``: the circular mean of the
correlation's softmax over all bins, trained on its wrapped L1 error in
degrees), where the hybrid classifies it. It is the paper's comparison
(classification beside regression, §IV-A) on the rotation-aware network.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from xview import geometry as G
from xview.errors import ConfigError, settings_from
from xview.models.base import OutputRanges
from xview.models.camera import CameraModel
from xview.models.polar import (
    AlignedPoseHead,
    PolarTrunkSettings,
    align,
    from_uav_frame,
    heading_bin,
    heading_from_logits,
    interval_expectation,
    interval_targets,
    soft_cross_entropy,
    to_uav_frame,
)
from xview.models.tilt import UavTiltNet

log = logging.getLogger(__name__)

XY_ESTIMATES = ("regressed", "geometric", "residual")
TILT_HEADS = ("pose", "uav", "uav_pair")
HEADING_OBJECTIVES = ("classify", "regress")


def soft_heading(logits: torch.Tensor) -> torch.Tensor:
    """ψ̂ (B,) degrees in [−180, 180): the circular mean of the softmax over all ``A`` bins (differentiable)."""
    p = torch.softmax(logits.float(), -1)
    angle = torch.arange(logits.shape[-1], device=logits.device, dtype=torch.float32) * (2.0 * math.pi / logits.shape[-1])
    return torch.rad2deg(torch.atan2((p * torch.sin(angle)).sum(-1), (p * torch.cos(angle)).sum(-1)))


def behind_look_point(z: torch.Tensor, tilt_deg: torch.Tensor) -> torch.Tensor:
    """(forward, right) metres (B, 2) of the camera from its look point: ``(−z·tanθ, 0)`` (DESIGN §2), θ clamped to [0, 89]°."""
    reach = z * torch.tan(tilt_deg.clamp(0.0, 89.0) * (math.pi / 180.0))
    return torch.stack([-reach, torch.zeros_like(reach)], -1)


@dataclass(frozen=True)
class CameraPolarSettings(PolarTrunkSettings, OutputRanges):
    """The keys of model=camera_polar_hybrid (conf/model/camera_polar_hybrid.yaml), checked as they are built.

    Keys:
        angles, radii, log_radius, min_radius, max_radius, supersample, widths,
            radial_strides: the polar views and trunks (:mod:`xview.models.polar`).
        pose_widths, pose_hidden, pose_angle_pool: the aligned pose head.
        pose_keep_radius: the pose head's MLP takes each radial position of its
            convolved maps, not their mean over the radius (beyond the recipes).
        scale_shifts: radial shifts each side of the two maps' scale correlation
            fed to the pose head (0 = off, the first recipes; beyond the paper).
        scale_offset: the bin that window is centred on (0: equal scales; negative:
            the UAV image shows the ground larger than the satellite crop).
        fine_scale_layer, fine_scale_shifts, fine_scale_offset: the same radial
            correlation on the maps after trunk layer ``fine_scale_layer``
            (0-based), finer along the radius than the output's, over
            ±``fine_scale_shifts`` of that layer's bins centred ``fine_scale_offset``
            off equal scales (None or 0 shifts = off, the recipes; beyond the paper).
        heading_weight, z_weight, tilt_weight, xy_weight: loss weights of the
            heading term (the cross-entropy, or per degree of wrapped L1 error
            when regressed) and of the L1 errors in metres and degrees.
        heading_objective: ``classify`` (cross-entropy over the bins, ψ̂ their
            refined arg-max) or ``regress`` (ψ̂ the softmax's circular mean, L1).
        tilt_head: ``pose`` (θ regressed by the pose head, the recipes up to v5)
            or ``uav`` (θ from the UAV image alone, :class:`~xview.models.tilt.UavTiltNet`
            with ``tilt_widths`` stages and ``tilt_hidden`` units, trained on the
            same L1 term, and given to the pose head; beyond the paper), or
            ``uav_pair`` (that θ plus the pose head's correction from the pair: the
            scale of the UAV image against the crop ahead and behind; the same
            weights as ``uav``, so either starts from the other).
        freeze_tilt_net: keep the UAV-only tilt network as ``model.pretrained`` left it
            (no gradient, its BatchNorm statistics fixed): with ``uav_pair`` a fit on
            other imagery then trains only the pair's correction of θ̂ (beyond the paper;
            an ablation of the mixed stage, docs/notebook/training.md).
        tilt_bins: 0 regresses θ (the recipes); ``N >= 2`` classifies it over
            ``N`` equal bins of [tilt_mean − tilt_scale, tilt_mean + tilt_scale]
            (cross-entropy on the two nearest bins, ``tilt_ce_weight``), θ̂ the
            softmax's mean of the centres, which keeps its L1 term.
        align_noise_bins: training alignment = true heading bin ± a uniform draw of this many bins.
        xy_estimate: ``regressed`` (UAV-frame offset, rotated by ψ̂), ``geometric``
            (``−ẑ·tanθ̂`` along ψ̂; centred crops only) or ``residual`` (``−ẑ·tanθ̂``
            forward plus the regressed offset, which then only has the crop's jitter to learn;
            the offset's L1 term reaches ẑ and θ̂ through that product too).
    """

    pose_widths: Sequence[int] = (128, 128)
    pose_hidden: int = 256
    pose_angle_pool: int = 4
    pose_keep_radius: bool = False
    scale_shifts: int = 0
    scale_offset: int = 0
    fine_scale_layer: int | None = None
    fine_scale_shifts: int = 0
    fine_scale_offset: int = 0
    heading_weight: float = 1.0
    z_weight: float = 0.1
    tilt_weight: float = 0.5
    xy_weight: float = 0.05
    align_noise_bins: int = 1
    xy_estimate: str = "regressed"
    heading_objective: str = "classify"
    tilt_head: str = "pose"
    tilt_widths: Sequence[int] = (24, 48, 64, 96, 128)
    tilt_hidden: int = 128
    tilt_bins: int = 0
    tilt_ce_weight: float = 1.0
    freeze_tilt_net: bool = False
    xy_scale_m: float = 100.0

    def __post_init__(self) -> None:
        if self.xy_estimate not in XY_ESTIMATES:
            raise ConfigError(f"model.xy_estimate={self.xy_estimate!r}: use one of {XY_ESTIMATES}")
        if self.heading_objective not in HEADING_OBJECTIVES:
            raise ConfigError(f"model.heading_objective={self.heading_objective!r}: use one of {HEADING_OBJECTIVES}")
        if self.tilt_head not in TILT_HEADS:
            raise ConfigError(f"model.tilt_head={self.tilt_head!r}: use one of {TILT_HEADS}")
        if self.tilt_head != "pose" and self.tilt_bins:
            raise ConfigError(
                f"model.tilt_head=uav with model.tilt_bins={self.tilt_bins}: the UAV-only tilt is regressed; set model.tilt_bins=0 or model.tilt_head=pose"
            )
        if self.freeze_tilt_net and self.tilt_head == "pose":
            raise ConfigError("model.freeze_tilt_net=true with model.tilt_head=pose: there is no UAV-only tilt network to keep; use tilt_head=uav or uav_pair")
        if self.tilt_bins < 0 or self.tilt_bins == 1:
            raise ConfigError(f"model.tilt_bins={self.tilt_bins}: 0 (regress the tilt) or >= 2 bins")
        if self.align_noise_bins < 0:
            raise ConfigError(f"model.align_noise_bins={self.align_noise_bins}: must be >= 0")

    @classmethod
    def from_kwargs(cls, kwargs: dict, model: str = "camera_polar_hybrid") -> "CameraPolarSettings":
        """From the model's config keys; a key it does not have is a ConfigError that names it and the keys it has."""
        return settings_from(cls, kwargs, f"model={model}")


class CameraPolarHybrid(CameraModel):
    """Polar heading classification + pose regression in the heading-aligned frame.

    Args:
        optimizer, scheduler: as every model's (:class:`~xview.models.camera.CameraModel`).
        pretrained: a ``camera_polar_hybrid`` or ``camera_polar_regression``
            checkpoint whose weights start this network (every tensor of the same
            name and shape; the architecture must match), e.g. a fit on the
            procedural cities before one on the real tiles; None: random init.
        settings: the model's keys (:class:`CameraPolarSettings`), as the config gives them.
    """

    def __init__(self, optimizer=None, scheduler=None, pretrained: str | None = None, **settings):
        super().__init__(optimizer, scheduler)
        s = CameraPolarSettings.from_kwargs(settings, "camera_polar_regression" if isinstance(self, CameraPolarRegression) else "camera_polar_hybrid")
        self.settings = s
        self.save_hyperparameters({**asdict(s), "pretrained": pretrained})
        self.heading_head = s.heading_head()
        trunk = self.heading_head.uav_trunk
        if (s.fine_scale_layer is None) != (s.fine_scale_shifts == 0):
            raise ConfigError(
                f"model.fine_scale_layer={s.fine_scale_layer} with model.fine_scale_shifts={s.fine_scale_shifts}: "
                "set both (a trunk layer and shifts > 0) or neither"
            )
        self.fine_layer = None if s.fine_scale_layer is None else trunk.check_layer(s.fine_scale_layer)
        if self.fine_layer is not None:
            if self.fine_layer == len(trunk.layers) - 1:
                raise ConfigError(
                    f"model.fine_scale_layer={s.fine_scale_layer} is the trunk's last layer, whose maps model.scale_shifts correlates already; "
                    f"use an earlier one (0..{len(trunk.layers) - 2})"
                )
            r = trunk.radial_size(self.fine_layer)
            if s.fine_scale_shifts + abs(s.fine_scale_offset) >= r:
                raise ConfigError(
                    f"model.fine_scale_shifts={s.fine_scale_shifts} with model.fine_scale_offset={s.fine_scale_offset}: "
                    f"the window reaches past the {r} radial bins of layer {self.fine_layer}'s maps; keep shifts + |offset| < {r}"
                )
        self.tilt_net = UavTiltNet(s.tilt_widths, s.tilt_hidden) if s.tilt_head != "pose" else None
        self.pose_head = AlignedPoseHead(
            2 * trunk.out_channels,
            s.angles,
            s.pose_widths,
            s.pose_angle_pool,
            s.pose_hidden,
            s.scale_shifts,
            s.scale_offset,
            s.tilt_bins,
            trunk.radial_size() if s.pose_keep_radius else None,
            s.fine_scale_shifts,
            s.fine_scale_offset,
            cond=1 if self.tilt_net is not None else 0,
        )
        self._init_metrics()
        if pretrained:
            load_camera_weights(self, pretrained)
        if s.freeze_tilt_net:
            self.tilt_net.requires_grad_(False)

    def on_fit_start(self) -> None:
        # A checkpoint loaded to evaluate has its own weights (pretrained None); a fit must start from the weights it keeps.
        if self.settings.freeze_tilt_net and not self.hparams.pretrained:
            raise ConfigError("model.freeze_tilt_net=true keeps the tilt network model.pretrained gives: set model.pretrained=<a camera_polar checkpoint>")

    def train(self, mode: bool = True):
        """As every module's; a kept tilt network (``freeze_tilt_net``) stays in eval mode, its BatchNorm statistics fixed."""
        super().train(mode)
        if self.settings.freeze_tilt_net:
            self.tilt_net.eval()
        return self

    # -- codes and decoding (geolocalization caches the satellite map per crop) -------
    def encode_uav(self, uav: torch.Tensor) -> dict[str, torch.Tensor]:
        code = self._encode(self.heading_head.uav_trunk, uav)
        if self.tilt_net is not None:  # unit-scale θ̂ (B,): the view's own
            code["tilt"] = self.tilt_net(uav)
        return code

    def encode_sat(self, sat: torch.Tensor) -> dict[str, torch.Tensor]:
        return self._encode(self.heading_head.sat_trunk, sat)

    def _encode(self, trunk, images: torch.Tensor) -> dict[str, torch.Tensor]:
        """The trunk's output map, and with ``fine_scale_layer`` the earlier layer's map (``fine``)."""
        if self.fine_layer is None:
            return {"map": trunk(images)}
        out, fine = trunk.forward_with(images, self.fine_layer)
        return {"map": out, "fine": fine}

    def decode(
        self, uav_code: dict[str, torch.Tensor], sat_code: dict[str, torch.Tensor], align_heading: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """Heading logits and estimate, then the pose head on the maps aligned by ``align_heading`` (default: the estimate)."""
        u, v = uav_code["map"], sat_code["map"]
        logits = self.heading_head.logits(u, v).float()
        heading = soft_heading(logits) if self.regresses_heading else heading_from_logits(logits)
        shift = heading_bin(heading if align_heading is None else align_heading, self.hparams.angles)
        fine = (uav_code["fine"], align(sat_code["fine"], shift)) if self.fine_layer is not None else (None, None)
        tilt_unit = uav_code["tilt"].expand(len(v)) if self.tilt_net is not None else None
        raw = self.pose_head(u, align(v, shift), *fine, cond=None if tilt_unit is None else tilt_unit.detach()[:, None])
        h = self.hparams
        out = {"heading_logits": logits, "heading": heading, "z": h.z_mean_m + h.z_scale_m * raw[:, 0], "rel_fr": h.xy_scale_m * raw[:, 2:4]}
        if tilt_unit is not None:  # the UAV-only tilt; with uav_pair the pose head's raw[:, 1] corrects it from the pair, else it is unused
            out["tilt"] = h.tilt_mean_deg + h.tilt_scale_deg * (uav_code["tilt"].expand(len(v)) + (raw[:, 1] if h.tilt_head == "uav_pair" else 0.0))
        elif h.tilt_bins:  # classified: raw[:, 1] is unused
            out["tilt_logits"] = raw[:, 4:]
            out["tilt"] = interval_expectation(raw[:, 4:], *self.tilt_interval)
        else:
            out["tilt"] = h.tilt_mean_deg + h.tilt_scale_deg * raw[:, 1]
        if h.xy_estimate == "residual":  # the camera behind the crop's centre, plus the crop's offset
            out["rel_fr"] = out["rel_fr"] + behind_look_point(out["z"], out["tilt"])
        return out

    @property
    def tilt_interval(self) -> tuple[float, float]:
        """The tilt range [lo, hi] degrees that ``tilt_bins`` divide."""
        h = self.hparams
        return h.tilt_mean_deg - h.tilt_scale_deg, h.tilt_mean_deg + h.tilt_scale_deg

    def forward(self, uav: torch.Tensor, sat: torch.Tensor, align_heading: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        return self.decode(self.encode_uav(uav), self.encode_sat(sat), align_heading)

    def training_forward(self, batch: dict) -> dict[str, torch.Tensor]:
        noise = self.hparams.align_noise_bins
        heading = batch["heading"]
        if noise > 0:
            bins = torch.randint(-noise, noise + 1, heading.shape, device=heading.device)
            heading = heading + bins * (360.0 / self.hparams.angles)
        return self(batch["uav"], batch["sat"], align_heading=heading)

    # -- estimates and loss -------------------------------------------------------------
    @property
    def regresses_heading(self) -> bool:
        """Whether ψ̂ is regressed (the softmax's circular mean, L1) rather than classified (``model.heading_objective``)."""
        return self.hparams.heading_objective == "regress"

    def pose(self, out):
        if self.hparams.xy_estimate in ("regressed", "residual"):  # residual: rel_fr holds the sum already (decode)
            rel_fr = out["rel_fr"]
        else:  # the camera lies behind its look point, the crop's centre
            rel_fr = behind_look_point(out["z"], out["tilt"])
        rel = torch.cat([from_uav_frame(rel_fr, out["heading"]), out["z"][:, None]], 1)
        return rel, out["heading"], out["tilt"]

    def loss(self, out, batch):
        h = self.hparams
        if self.regresses_heading:
            l_psi, psi_name = G.angle_diff_deg(out["heading"], batch["heading"]).abs().mean(), "heading_l1"
        else:
            l_psi, psi_name = self.heading_head.loss(out["heading_logits"], batch["heading"]), "heading_ce"
        l_z = (out["z"] - batch["rel"][:, 2]).abs().mean()
        l_th = (out["tilt"] - batch["tilt"]).abs().mean()
        l_xy = (out["rel_fr"] - to_uav_frame(batch["rel"][:, :2], batch["heading"])).abs().sum(1).mean()
        total = h.heading_weight * l_psi + h.z_weight * l_z + h.tilt_weight * l_th + h.xy_weight * l_xy
        acc = (out["heading_logits"].argmax(1) == heading_bin(batch["heading"], h.angles)).float().mean()
        terms = {psi_name: l_psi, "l1_z": l_z, "l1_tilt": l_th, "l1_xy": l_xy, "heading_bin_acc": acc}
        if "tilt_logits" in out:
            target = interval_targets(batch["tilt"], *self.tilt_interval, out["tilt_logits"].shape[-1])
            terms["tilt_ce"] = l_ce = soft_cross_entropy(out["tilt_logits"], target)
            total = total + h.tilt_ce_weight * l_ce
        return {"loss": total, **terms}


class CameraPolarRegression(CameraPolarHybrid):
    """The regression role on the rotation-aware trunks: the heading regressed as well (``heading_objective=regress``).

    Same arguments as :class:`CameraPolarHybrid`; ``heading_weight`` is then
    per degree of wrapped heading error.
    """

    def __init__(self, *args, heading_objective: str = "regress", **kwargs):
        if heading_objective != "regress":
            raise ConfigError(
                f"model.heading_objective={heading_objective!r}: camera_polar_regression regresses the heading; use model=camera_polar_hybrid to classify it"
            )
        super().__init__(*args, heading_objective=heading_objective, **kwargs)


def load_camera_weights(model: CameraPolarHybrid, path: str | Path) -> None:
    """Start ``model`` from the weights of a camera_polar_hybrid or camera_polar_regression checkpoint (``model.pretrained``).

    Every tensor must be there with the same shape: the same architecture, fitted on other data (the two models
    share theirs, so a regression may start from a hybrid). The optimiser and the schedule start afresh.
    """
    from xview.errors import DataError, DataNotFoundError
    from xview.models.base import checkpoint_dict

    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"model.pretrained={path}: checkpoint not found; give a camera_polar_hybrid or camera_polar_regression checkpoint, or null")
    blob = checkpoint_dict(path)
    if blob.get("xview_model") not in ("CameraPolarHybrid", "CameraPolarRegression"):
        raise DataError(
            f"model.pretrained={path} holds a {blob.get('xview_model') or 'non-xview'} checkpoint; "
            "give a camera_polar_hybrid or camera_polar_regression checkpoint"
        )
    own, theirs = model.state_dict(), blob.get("state_dict", {})
    missing = [k for k in own if k not in theirs]
    shapes = [k for k in own if k in theirs and theirs[k].shape != own[k].shape]
    if missing or shapes:
        raise DataError(
            f"model.pretrained={path}: its network differs from this one (missing {missing[:3]}, other shapes {shapes[:3]}); "
            "use the same model keys it was trained with"
        )
    model.load_state_dict({k: theirs[k] for k in own})
    log.info("%s: weights from %s", type(model).__name__, path)
