"""xview's rotation-aware scene network (beyond the paper; ``model=scene_polar``).

The paper's scene network (:class:`~xview.models.scene.SceneModel`) compares
global AlexNet features of a UAV image, whose heading is arbitrary, with a
north-up satellite crop; it must learn rotation invariance from data, and from
random initialisation on a CPU budget it stays on the contrastive plateau
(ROC-AUC 0.5). Here each image becomes an angular descriptor of its polar
feature map (:mod:`xview.models.polar`), and the similarity of a pair is the
best circular correlation over every rotation, so rotation costs nothing to
learn. ``d = 1 − similarity`` (in [0, 2]) keeps the paper's distance
interface (weights ``1/d`` in geolocalization, DESIGN §5).

Objectives: ``infonce`` (every other satellite crop of the batch, the hard
same-city non-matching ones included, is a negative) or ``contrastive`` (the
paper's eq. 2 on ``d``). ``pretrained`` may name a ``camera_polar_hybrid`` or
``scene_polar`` checkpoint whose polar trunks start this network.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.nn.functional as F

from xview.errors import ConfigError, DataError, DataNotFoundError, settings_from
from xview.models.base import checkpoint_dict
from xview.models.losses import contrastive_loss
from xview.models.polar import (
    PolarHeadingHead,
    PolarTrunkSettings,
    angular_descriptor,
    angular_spectrum,
    circular_correlation,
    correlation_of_spectra,
    pairwise_circular_correlation,
)
from xview.models.scene import SceneModel

log = logging.getLogger(__name__)

OBJECTIVES = ("infonce", "contrastive")


@dataclass(frozen=True)
class ScenePolarSettings(PolarTrunkSettings):
    """The keys of ``model=scene_polar`` (conf/model/scene_polar.yaml), checked as they are built: the polar trunks'
    (:class:`~xview.models.polar.PolarTrunkSettings`, as ``camera_polar_hybrid``'s), the ``objective`` (``infonce`` or
    ``contrastive``), InfoNCE's similarity scale ``temperature`` and the contrastive ``margin`` on d."""

    objective: str = "infonce"
    temperature: float = 20.0
    margin: float = 0.5

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ConfigError(f"model.objective={self.objective!r}: use one of {OBJECTIVES}")
        if self.temperature <= 0 or self.margin <= 0:
            raise ConfigError(f"model.temperature={self.temperature}, model.margin={self.margin}: both must be > 0")


class ScenePolar(SceneModel):
    """Polar descriptors; similarity = the best circular correlation; ``d = 1 − similarity``.

    Args:
        optimizer, scheduler: as every model's.
        pretrained: a camera_polar_hybrid / scene_polar checkpoint whose trunks start this network, or None.
        settings: the model's keys (:class:`ScenePolarSettings`), as the config gives them.
    """

    def __init__(self, optimizer=None, scheduler=None, pretrained: str | None = None, **settings):
        super(SceneModel, self).__init__(optimizer, scheduler)  # the base module, not SceneModel's AlexNet branches
        s = self.settings = settings_from(ScenePolarSettings, settings, "model=scene_polar")
        self.save_hyperparameters({**asdict(s), "pretrained": pretrained})
        self.trunks = s.heading_head()
        if pretrained:
            load_polar_trunks(self.trunks, pretrained)
        self._init_metrics()

    def uav_features(self, uav: torch.Tensor) -> torch.Tensor:
        """(B, D, A) unit-norm angular descriptors."""
        return angular_descriptor(self.trunks.uav_trunk(uav))

    def sat_features(self, sat: torch.Tensor) -> torch.Tensor:
        return angular_descriptor(self.trunks.sat_trunk(sat))

    @staticmethod
    def distance(f_uav: torch.Tensor, f_sat: torch.Tensor) -> torch.Tensor:
        """``1 − max_s corr(s)`` (B,); a (1, D, A) UAV descriptor broadcasts over (k, D, A)."""
        return 1.0 - circular_correlation(f_uav, f_sat).amax(-1)

    def index_codes(self, f_sat: torch.Tensor) -> torch.Tensor:
        """An index keeps its crops' angular spectra (:func:`angular_spectrum`), which :meth:`distance` would compute anew
        at every re-localization: half its cost over a map's 12 096 crops."""
        return angular_spectrum(f_sat)

    def index_distance(self, f_uav: torch.Tensor, indexed: torch.Tensor, chunk: int = 512) -> torch.Tensor:
        """:meth:`distance` to every crop of an index (:meth:`index_codes`), bit for bit (each crop's product and sums are
        the same), ``chunk`` crops at a time so that the product stays in the cache (a third of the cost again)."""
        fu, a = angular_spectrum(f_uav), f_uav.shape[-1]
        return torch.cat([1.0 - correlation_of_spectra(fu, indexed[i : i + chunk], a).amax(-1) for i in range(0, len(indexed), chunk)])

    def pairwise_distance(self, f_uav: torch.Tensor, f_sat: torch.Tensor) -> torch.Tensor:
        return 1.0 - pairwise_circular_correlation(f_uav, f_sat).amax(-1)

    def objective(self, f_uav, f_sat, d, label):
        if self.hparams.objective == "contrastive":
            return contrastive_loss(d, label, self.hparams.margin)
        # InfoNCE: UAV i against every satellite crop of the batch (B matching, B hard non-matching).
        similarity = 1.0 - self.pairwise_distance(f_uav, f_sat)  # (B, 2B)
        return F.cross_entropy(self.hparams.temperature * similarity, torch.arange(len(f_uav), device=similarity.device))


def load_polar_trunks(head: PolarHeadingHead, path: str | Path) -> None:
    """Start ``head``'s trunks from a camera_polar_hybrid or scene_polar checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"model.pretrained={path}: checkpoint not found; give a camera_polar_hybrid or scene_polar checkpoint, or null")
    blob = checkpoint_dict(path)
    state = blob.get("state_dict", {})
    prefix = next((p for p in ("heading_head.", "trunks.") if any(k.startswith(p) for k in state)), None)
    if prefix is None:
        raise DataError(
            f"model.pretrained={path} holds no polar trunks ({blob.get('xview_model', 'not an xview checkpoint')}); "
            "give a camera_polar_hybrid or scene_polar checkpoint"
        )
    own = head.state_dict()
    theirs = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
    shapes = [k for k in own if k in theirs and theirs[k].shape != own[k].shape]
    missing = [k for k in own if k not in theirs]
    if shapes or missing:
        raise DataError(
            f"model.pretrained={path}: its polar trunks differ from this model's (missing {missing[:3]}, shapes {shapes[:3]}); "
            "use the same angles, radii and widths"
        )
    head.load_state_dict({k: theirs[k] for k in own})
    log.info("scene_polar: trunks from %s (%s)", path, blob.get("xview_model"))
