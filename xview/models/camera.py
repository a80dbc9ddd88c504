"""The camera localization networks (DESIGN §4): the hybrid of the paper and the regression baseline.

Both take (UAV image, satellite image) and estimate the UAV pose relative to
the satellite image's centre: ``r̂ = (r̂_x, r̂_y, ẑ)`` metres (east, north, up)
and ``ψ̂, θ̂`` degrees. Regressed outputs are affine in metres/degrees of a
unit-scale network output (``*_scale``), so that they start near the middle of
their ranges; every loss and metric is in metres and degrees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn

from xview import geometry as G
from xview.errors import ConfigError, settings_from
from xview.models.backbone import AlexNetTrunk, load_pretrained
from xview.models.base import OutputRanges, XviewModule
from xview.models.losses import angle_l1
from xview.models.metrics import PairErrors


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, dropout: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(in_dim, h), nn.ReLU(inplace=True), nn.Dropout(dropout)]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def _first_linear(head: nn.Module) -> nn.Linear:
    return head[0] if isinstance(head, nn.Sequential) else head


class CameraModel(XviewModule):
    """What every camera network shares: metrics, steps, the TensorBoard pair grid, and the
    split into a UAV code, a satellite code and their decoding that geolocalization caches.

    Subclasses define ``forward(uav, sat) -> outputs``, :meth:`pose`, :meth:`loss`,
    :meth:`encode_uav`, :meth:`encode_sat` and :meth:`decode`.
    """

    monitor = ("val/horizontal_m_mean", "min")
    hparam_metrics = ("val/horizontal_m_mean", "val/vertical_m_mean", "val/error3d_m_mean", "val/heading_deg_mean", "val/tilt_deg_mean", "val/loss")

    def _init_metrics(self) -> None:
        self.val_errors, self.test_errors = PairErrors(), PairErrors()

    # -- geolocalization: the satellite code of a database crop does not depend on the UAV image --------
    def encode_uav(self, uav: torch.Tensor) -> dict[str, torch.Tensor]:
        """What the network computes from UAV images alone (B, 3, S, S): a dict of (B, …) tensors."""
        raise NotImplementedError

    def encode_sat(self, sat: torch.Tensor) -> dict[str, torch.Tensor]:
        """What the network computes from satellite images alone: a dict of (B, …) tensors, cached per crop."""
        raise NotImplementedError

    def decode(self, uav_code: dict[str, torch.Tensor], sat_code: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The outputs of ``forward`` from the two codes; a (1, …) UAV code broadcasts over (k, …) candidates."""
        raise NotImplementedError

    def pose(self, out: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(r̂ (B, 3) m, ψ̂ (B,) °, θ̂ (B,) °) from the network's outputs."""
        raise NotImplementedError

    def loss(self, out: dict[str, torch.Tensor], batch: dict) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    # -- steps ------------------------------------------------------------------
    def training_forward(self, batch: dict) -> dict[str, torch.Tensor]:
        """The outputs the training loss sees (a model may use the labels here, e.g. to align by the true heading)."""
        return self(batch["uav"], batch["sat"])

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        losses = self.loss(self.training_forward(batch), batch)
        n = len(batch["uav"])
        self.log("train/loss", losses["loss"], prog_bar=True, batch_size=n)
        self.log_dict({f"train/{k}": v for k, v in losses.items() if k != "loss"}, batch_size=n)
        return losses["loss"]

    def _eval_step(self, batch: dict, batch_idx: int, stage: str) -> dict[str, torch.Tensor]:
        out = self(batch["uav"], batch["sat"])
        losses = self.loss(out, batch)
        rel_hat, heading_hat, tilt_hat = self.pose(out)
        errors = self.val_errors if stage == "val" else self.test_errors
        errors.update(rel_hat, batch["rel"], heading_hat, batch["heading"], tilt_hat, batch["tilt"])
        self.log_dict({f"{stage}/{k}": v for k, v in losses.items()}, batch_size=len(batch["uav"]), sync_dist=True)
        if stage == "val" and batch_idx == 0 and not self.trainer.sanity_checking:
            self._log_pair_grid(batch, out, rel_hat)
        return out

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step(batch, batch_idx, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step(batch, batch_idx, "test")

    def _log_errors(self, errors: PairErrors, stage: str) -> None:
        if self.trainer.sanity_checking:  # a couple of batches: not worth a point on the curves
            errors.reset()
            return
        self.log_dict({f"{stage}/{k}": v for k, v in errors.compute().items()}, prog_bar=False)
        errors.reset()

    def on_validation_epoch_end(self) -> None:
        self._log_errors(self.val_errors, "val")

    def on_test_epoch_end(self) -> None:
        self._log_errors(self.test_errors, "test")

    def _log_pair_grid(self, batch: dict, out: dict, rel_hat: torch.Tensor) -> None:
        tb = self.tensorboard()
        if tb is None:
            return
        from xview.io.plots import pair_grid

        n = min(8, len(batch["uav"]))
        dm = getattr(self.trainer, "datamodule", None)
        side = dm.index.satellite["side_m"] if dm is not None and dm.index is not None else 346.41
        grid = pair_grid(
            batch["uav"][:n], batch["sat"][:n], batch["rel"][:n, :2], rel_hat[:n, :2].detach(), self.num_cells_for_grid(), getattr(dm, "loader", None), side
        )
        tb.add_image("val/pairs", grid, self.current_epoch, dataformats="HWC")

    def num_cells_for_grid(self) -> int | None:
        return None


class AlexNetCamera(CameraModel):
    """The paper's camera networks: Siamese AlexNet conv trunks (unshared), FC heads on their concatenated features."""

    def _init_trunks(self, pretrained: str | None, last_pool: bool, image_size: int, channels_last: bool) -> int:
        self.uav_trunk = AlexNetTrunk(last_pool)  # f_C
        self.sat_trunk = AlexNetTrunk(last_pool)  # f_D
        load_pretrained(self.uav_trunk, pretrained, f"{type(self).__name__} UAV trunk")
        load_pretrained(self.sat_trunk, pretrained, f"{type(self).__name__} satellite trunk")
        self.channels_last = channels_last
        self._init_metrics()
        return 2 * self.uav_trunk.out_dim(image_size)

    def features(self, uav: torch.Tensor, sat: torch.Tensor) -> torch.Tensor:
        """Concatenated trunk features (B, 2·D)."""
        return torch.cat([self.uav_trunk_features(uav), self.sat_trunk_features(sat)], 1)

    def uav_trunk_features(self, uav: torch.Tensor) -> torch.Tensor:
        return self.uav_trunk(self._layout(uav))

    def sat_trunk_features(self, sat: torch.Tensor) -> torch.Tensor:
        return self.sat_trunk(self._layout(sat))

    def _layout(self, x: torch.Tensor) -> torch.Tensor:
        return x.contiguous(memory_format=torch.channels_last) if self.channels_last else x

    # -- per model --------------------------------------------------------------
    def head_modules(self) -> dict[str, nn.Module]:
        """The heads on the concatenated features; each starts with a Linear layer."""
        raise NotImplementedError

    def outputs(self, raw: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Named outputs (metres, degrees, logits) from the heads' raw outputs."""
        raise NotImplementedError

    def heads(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.outputs({name: head(features).float() for name, head in self.head_modules().items()})

    # The first Linear of every head is W·[f_uav; f_sat] + b = W_uav·f_uav + (W_sat·f_sat + b):
    # geolocalization precomputes the satellite half once per database crop.
    def first_layer_part(self, features: torch.Tensor, side: str) -> dict[str, torch.Tensor]:
        """Each head's first-layer pre-activation from one branch's features (``side``: uav or sat; sat adds the bias)."""
        out = {}
        for name, head in self.head_modules().items():
            first = _first_linear(head)
            d = features.shape[1]
            w = first.weight[:, :d] if side == "uav" else first.weight[:, d:]
            out[name] = features @ w.T + (first.bias if side == "sat" else 0.0)
        return out

    def heads_from_parts(self, uav_part: dict[str, torch.Tensor], sat_part: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The heads' outputs from the two halves of their first layer (broadcast over candidates)."""
        raw = {}
        for name, head in self.head_modules().items():
            x = uav_part[name] + sat_part[name]
            raw[name] = (head[1:](x) if isinstance(head, nn.Sequential) else x).float()
        return self.outputs(raw)

    def _z_heading_tilt(self, raw: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, 3) unit-scale outputs → ẑ (m), ψ̂, θ̂ (°), affine around the middle of their ranges."""
        h = self.hparams
        return {"z": h.z_mean_m + h.z_scale_m * raw[:, 0], "heading": h.heading_scale_deg * raw[:, 1], "tilt": h.tilt_mean_deg + h.tilt_scale_deg * raw[:, 2]}

    def forward(self, uav: torch.Tensor, sat: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.heads(self.features(uav, sat))

    # The first Linear of every head is W·[f_uav; f_sat] + b = W_uav·f_uav + (W_sat·f_sat + b):
    # the codes are those two halves, and the satellite half is computed once per database crop.
    def encode_uav(self, uav: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.first_layer_part(self.uav_trunk_features(uav), "uav")

    def encode_sat(self, sat: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.first_layer_part(self.sat_trunk_features(sat), "sat")

    def decode(self, uav_code: dict[str, torch.Tensor], sat_code: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return self.heads_from_parts(uav_code, sat_code)


@dataclass(frozen=True)
class AlexNetCameraSettings(OutputRanges):
    """The keys both of the paper's camera networks have (``model=camera_hybrid`` and ``model=camera_regression``).

    Args:
        beta, gamma: loss weights of the heading and tilt L1 terms (paper: 1, 0.5).
        heading_loss: ``wrapped`` (DESIGN §4) or ``plain`` (the paper's L1).
        image_size: the input side (pixels), which fixes the trunks' feature size.
        channels_last: run the trunks in channels-last memory layout (a speed option).
        heading_scale_deg: the degrees of a unit heading output (the other ranges:
            :class:`~xview.models.base.OutputRanges`).
    """

    beta: float = 1.0
    gamma: float = 0.5
    heading_loss: str = "wrapped"
    image_size: int = 224
    channels_last: bool = False
    heading_scale_deg: float = 90.0

    def __post_init__(self) -> None:
        if self.heading_loss not in ("wrapped", "plain"):
            raise ConfigError(f"model.heading_loss={self.heading_loss!r}: use wrapped or plain")


@dataclass(frozen=True)
class CameraHybridSettings(AlexNetCameraSettings):
    """The paper's camera-hybrid keys (``model=camera_hybrid``), beside :class:`AlexNetCameraSettings`'.

    Args:
        alpha: the cell cross-entropy's loss weight (paper: 30).
        num_cells: n² cells over [−200, 200]² m (paper: 64); a perfect square ≥ 4.
        xy_estimate: ``argmax`` (paper) or ``expectation`` (probability-weighted cell centres).
        freeze_trunk_epochs: epochs training the heads alone before fine-tuning all.
        hidden, dropout: the heads' hidden layers and their dropout.
    """

    alpha: float = 30.0
    num_cells: int = 64
    xy_estimate: str = "argmax"
    freeze_trunk_epochs: int = 1
    hidden: Sequence[int] = (1024,)
    dropout: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        G.cells_per_side(self.num_cells)  # a clear error unless a perfect square >= 4
        if self.xy_estimate not in ("argmax", "expectation"):
            raise ConfigError(f"model.xy_estimate={self.xy_estimate!r}: use argmax or expectation")
        if self.freeze_trunk_epochs < 0:
            raise ConfigError(f"model.freeze_trunk_epochs={self.freeze_trunk_epochs}: must be >= 0")


@dataclass(frozen=True)
class CameraRegressionSettings(AlexNetCameraSettings):
    """The camera-regression keys (``model=camera_regression``): :class:`AlexNetCameraSettings`' and ``xy_scale_m``, the
    metres of a unit horizontal output."""

    xy_scale_m: float = 100.0


class CameraHybrid(AlexNetCamera):
    """The paper's camera-hybrid network: cell classification of (r_x, r_y), regression of (z, ψ, θ).

    Args:
        optimizer, scheduler: as every model's.
        pretrained: a file of AlexNet trunk weights (e.g. Places365), or None.
        settings: the model's keys (:class:`CameraHybridSettings`), as the config gives them.
    """

    def __init__(self, optimizer=None, scheduler=None, pretrained: str | None = None, **settings):
        super().__init__(optimizer, scheduler)
        s = self.settings = settings_from(CameraHybridSettings, settings, "model=camera_hybrid")
        self.save_hyperparameters({**asdict(s), "pretrained": pretrained})
        dim = self._init_trunks(pretrained, True, s.image_size, s.channels_last)
        self.cell_head = mlp(dim, s.hidden, s.num_cells, s.dropout)
        self.pose_head = mlp(dim, s.hidden, 3, s.dropout)
        self.register_buffer("cell_centres", torch.as_tensor(G.cell_centers(s.num_cells), dtype=torch.float32), persistent=False)

    def head_modules(self) -> dict[str, nn.Module]:
        return {"cell": self.cell_head, "pose": self.pose_head}

    def outputs(self, raw: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {"cell_logits": raw["cell"], **self._z_heading_tilt(raw["pose"])}

    def xy(self, cell_logits: torch.Tensor) -> torch.Tensor:
        """Horizontal estimate (B, 2) m: the arg-max cell centre, or the expectation over cells."""
        if self.hparams.xy_estimate == "argmax":
            return self.cell_centres[cell_logits.argmax(1)]
        return torch.softmax(cell_logits, 1) @ self.cell_centres

    def pose(self, out):
        rel = torch.cat([self.xy(out["cell_logits"]), out["z"][:, None]], 1)
        return rel, G.wrap_deg(out["heading"]), out["tilt"]

    def loss(self, out, batch):
        h = self.hparams
        cells = G.cell_index(batch["rel"][:, :2], h.num_cells)
        ce = nn.functional.cross_entropy(out["cell_logits"], cells)
        l_z = (out["z"] - batch["rel"][:, 2]).abs().mean()
        l_psi = angle_l1(out["heading"], batch["heading"], h.heading_loss == "wrapped").mean()
        l_th = (out["tilt"] - batch["tilt"]).abs().mean()
        total = h.alpha * ce + l_z + h.beta * l_psi + h.gamma * l_th  # paper eq. 6
        acc = (out["cell_logits"].argmax(1) == cells).float().mean()
        return {"loss": total, "ce": ce, "l1_z": l_z, "l1_heading": l_psi, "l1_tilt": l_th, "cell_acc": acc}

    def num_cells_for_grid(self) -> int | None:
        return self.hparams.num_cells

    def on_train_epoch_start(self) -> None:
        # Two-stage training (paper §III-B): heads first, then everything.
        trainable = self.current_epoch >= self.hparams.freeze_trunk_epochs
        for p in list(self.uav_trunk.parameters()) + list(self.sat_trunk.parameters()):
            p.requires_grad_(trainable)
        for m in (self.uav_trunk, self.sat_trunk):
            m.train(trainable)


class CameraRegression(AlexNetCamera):
    """The camera-regression baseline (Melekhov et al. 2017): conv trunks without the last max-pool, one FC layer to (r_x, r_y, r_z, ψ, θ).

    Loss: ``|r̂_xy − r_xy|₁ + |ẑ − z| + β·|ψ̂ − ψ| + γ·|θ̂ − θ|`` (metres, degrees), heading wrapped unless ``heading_loss=plain``.
    Its keys: :class:`CameraRegressionSettings`; ``pretrained`` as :class:`CameraHybrid`'s.
    """

    def __init__(self, optimizer=None, scheduler=None, pretrained: str | None = None, **settings):
        super().__init__(optimizer, scheduler)
        s = self.settings = settings_from(CameraRegressionSettings, settings, "model=camera_regression")
        self.save_hyperparameters({**asdict(s), "pretrained": pretrained})
        dim = self._init_trunks(pretrained, False, s.image_size, s.channels_last)
        self.fc = nn.Linear(dim, 5)

    def head_modules(self) -> dict[str, nn.Module]:
        return {"fc": self.fc}

    def outputs(self, raw: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {"rel_xy": self.hparams.xy_scale_m * raw["fc"][:, :2], **self._z_heading_tilt(raw["fc"][:, 2:])}

    def pose(self, out):
        return torch.cat([out["rel_xy"], out["z"][:, None]], 1), G.wrap_deg(out["heading"]), out["tilt"]

    def loss(self, out, batch):
        h = self.hparams
        l_xy = (out["rel_xy"] - batch["rel"][:, :2]).abs().sum(1).mean()
        l_z = (out["z"] - batch["rel"][:, 2]).abs().mean()
        l_psi = angle_l1(out["heading"], batch["heading"], h.heading_loss == "wrapped").mean()
        l_th = (out["tilt"] - batch["tilt"]).abs().mean()
        return {"loss": l_xy + l_z + h.beta * l_psi + h.gamma * l_th, "l1_xy": l_xy, "l1_z": l_z, "l1_heading": l_psi, "l1_tilt": l_th}
