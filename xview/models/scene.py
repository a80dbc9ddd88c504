"""Scene localization network (paper §III-A, DESIGN §4).

Two unshared AlexNet branches (trunk + two 4096 FC layers): f_A for UAV
images, f_B for satellite images; ``d = ‖f_A(I_U) − f_B(I_S)‖₂``; trained with
the contrastive loss of margin m on batches of half matching, half
non-matching pairs.
"""

from __future__ import annotations

from typing import Any

import torch
from torchmetrics.classification import BinaryAUROC

from xview.errors import ConfigError
from xview.models.backbone import AlexNetFeatures, load_pretrained
from xview.models.base import XviewModule
from xview.models.losses import contrastive_loss


class SceneModel(XviewModule):
    pair_mode = "scene"
    monitor = ("val/auroc", "max")
    hparam_metrics = ("val/auroc", "val/loss", "val/d_match", "val/d_non_match")

    def __init__(self, optimizer=None, scheduler=None, margin: float = 100.0, pretrained: str | None = None, dropout: float = 0.5, channels_last: bool = False):
        super().__init__(optimizer, scheduler)
        if margin <= 0:
            raise ConfigError(f"model.margin={margin}: must be > 0")
        self.save_hyperparameters(ignore=["optimizer", "scheduler"])
        self.uav_branch = AlexNetFeatures(dropout)  # f_A
        self.sat_branch = AlexNetFeatures(dropout)  # f_B
        load_pretrained(self.uav_branch, pretrained, "scene UAV branch")
        load_pretrained(self.sat_branch, pretrained, "scene satellite branch")
        if channels_last:
            self.to(memory_format=torch.channels_last)
        self._init_metrics()

    def _init_metrics(self) -> None:
        self.val_auroc = BinaryAUROC()
        self.test_auroc = BinaryAUROC()
        self._dist: dict[str, list[torch.Tensor]] = {"match": [], "non_match": []}

    # -- the network ------------------------------------------------------------
    def uav_features(self, uav: torch.Tensor) -> torch.Tensor:
        return self.uav_branch(self._layout(uav))

    def sat_features(self, sat: torch.Tensor) -> torch.Tensor:
        return self.sat_branch(self._layout(sat))

    @staticmethod
    def distance(f_uav: torch.Tensor, f_sat: torch.Tensor) -> torch.Tensor:
        """Distances (B,) of feature pairs; a (1, …) UAV feature broadcasts over (k, …) satellite features."""
        return torch.linalg.vector_norm(f_uav.float() - f_sat.float(), dim=-1)

    def index_codes(self, f_sat: torch.Tensor) -> Any:
        """Satellite features (n, …) as an index keeps them for :meth:`index_distance` (a map's crops, ranked at every
        re-localization): here as they are."""
        return f_sat

    def index_distance(self, f_uav: torch.Tensor, indexed: Any) -> torch.Tensor:
        """:meth:`distance` of one UAV feature (1, …) to every crop of an index (:meth:`index_codes`), (n,): the same numbers."""
        return self.distance(f_uav, indexed)

    def pairwise_distance(self, f_uav: torch.Tensor, f_sat: torch.Tensor) -> torch.Tensor:
        """(N, M) distances of every UAV feature to every satellite feature (retrieval)."""
        return torch.cdist(f_uav.float(), f_sat.float())

    def forward(self, uav: torch.Tensor, sat: torch.Tensor) -> torch.Tensor:
        """Feature distances (B,) of UAV/satellite image pairs."""
        return self.distance(self.uav_features(uav), self.sat_features(sat))

    def _layout(self, x: torch.Tensor) -> torch.Tensor:
        return x.contiguous(memory_format=torch.channels_last) if self.hparams.channels_last else x

    # -- steps ------------------------------------------------------------------
    def _step(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The loss, and the distances (2B,) of the B matching then the B non-matching pairs with their labels."""
        f_uav = self.uav_features(batch["uav"])
        f_sat = self.sat_features(torch.cat([batch["sat"], batch["sat_neg"]]))
        d = self.distance(torch.cat([f_uav, f_uav]), f_sat)
        label = torch.cat([torch.ones(len(f_uav)), torch.zeros(len(f_uav))]).to(d.device)
        return self.objective(f_uav, f_sat, d, label), d, label

    def objective(self, f_uav: torch.Tensor, f_sat: torch.Tensor, d: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
        """The paper's contrastive loss on the pair distances (eq. 2)."""
        return contrastive_loss(d, label, self.hparams.margin)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss, d, label = self._step(batch)
        n = len(batch["uav"])
        self.log("train/loss", loss, prog_bar=True, batch_size=n)
        self.log_dict({"train/d_match": d[label == 1].mean(), "train/d_non_match": d[label == 0].mean()}, batch_size=n)
        return loss

    def _eval_step(self, batch: dict, stage: str) -> None:
        loss, d, label = self._step(batch)
        auroc = self.val_auroc if stage == "val" else self.test_auroc
        auroc.update(-d, label.long())  # smaller distance = more likely a match
        n = len(batch["uav"])
        self.log(f"{stage}/loss", loss, prog_bar=stage == "val", batch_size=n, sync_dist=True)
        self.log(f"{stage}/auroc", auroc, batch_size=n)
        self.log_dict({f"{stage}/d_match": d[label == 1].mean(), f"{stage}/d_non_match": d[label == 0].mean()}, batch_size=n, sync_dist=True)
        self._dist["match"].append(d[label == 1].detach().cpu())
        self._dist["non_match"].append(d[label == 0].detach().cpu())

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def _log_distances(self, stage: str) -> None:
        """Histograms of matching vs non-matching distances (the paper's Fig. 6)."""
        if not self._dist["match"]:
            return
        match, non = torch.cat(self._dist["match"]), torch.cat(self._dist["non_match"])
        self._dist = {"match": [], "non_match": []}
        tb = self.tensorboard()
        if tb is None or self.trainer.sanity_checking:
            return
        from xview.io.plots import distance_histogram_figure

        tb.add_histogram(f"{stage}/distance_match", match, self.current_epoch)
        tb.add_histogram(f"{stage}/distance_non_match", non, self.current_epoch)
        tb.add_figure(
            f"{stage}/distance_histograms", distance_histogram_figure(match.numpy(), non.numpy(), f"{stage}, epoch {self.current_epoch}"), self.current_epoch
        )

    def on_validation_epoch_end(self) -> None:
        self._log_distances("val")

    def on_test_epoch_end(self) -> None:
        self._log_distances("test")
