"""What the three networks share: optimiser/scheduler from config, checkpoint identity, hparams logging."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import torch

from xview.errors import ConfigError, DataError, DataNotFoundError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OutputRanges:
    """The keys every camera network shares: the affine maps from unit-scale outputs to metres and degrees
    (ẑ = ``z_mean_m`` + ``z_scale_m``·out, θ̂ = ``tilt_mean_deg`` + ``tilt_scale_deg``·out), so that the outputs start
    near the middle of their ranges."""

    z_mean_m: float = 150.0
    z_scale_m: float = 50.0
    tilt_mean_deg: float = 22.5
    tilt_scale_deg: float = 22.5


class XviewModule(L.LightningModule):
    """Base LightningModule.

    Args:
        optimizer: a partial optimiser (``_partial_: true`` config) taking ``params``.
        scheduler: a partial LR scheduler taking ``optimizer``, stepped per epoch; or None.
    """

    #: Which pairs the data module must serve: ``camera`` or ``scene``.
    pair_mode = "camera"
    #: The metric a sweep optimises and checkpoints monitor, and its direction.
    monitor = ("val/loss", "min")
    #: Validation scalars shown beside the hparams in TensorBoard.
    hparam_metrics: tuple[str, ...] = ("val/loss",)

    def __init__(self, optimizer: Callable[..., torch.optim.Optimizer] | None = None, scheduler: Callable[..., Any] | None = None):
        super().__init__()
        self._optimizer_factory = optimizer
        self._scheduler_factory = scheduler

    def configure_optimizers(self):
        if self._optimizer_factory is None:
            raise ConfigError(f"{type(self).__name__} was built without an optimizer (model.optimizer); it can evaluate but not train")
        opt = _configured("model.optimizer", self._optimizer_factory, params=list(self.parameters()))
        if self._scheduler_factory is None:
            return opt
        return {"optimizer": opt, "lr_scheduler": {"scheduler": _configured("model.scheduler", self._scheduler_factory, optimizer=opt), "interval": "epoch"}}

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["xview_model"] = type(self).__name__
        # evaluate.py runs at the same precision, so that its numbers are the validation's.
        checkpoint["xview_precision"] = str(self.trainer.precision) if self._trainer is not None else "32-true"

    def on_train_start(self) -> None:
        # hparams linked to the validation metrics they led to (TensorBoard HPARAMS tab
        # joins them by tag name).
        for logger in self.loggers:
            if isinstance(logger, L.pytorch.loggers.TensorBoardLogger):
                params = {**self.hparams, "optimizer": _describe(self._optimizer_factory), "scheduler": _describe(self._scheduler_factory)}
                logger.log_hyperparams(params, {tag: float("nan") for tag in self.hparam_metrics})

    def tensorboard(self):
        """The TensorBoard SummaryWriter, or None when no TensorBoard logger is attached."""
        for logger in self.loggers:
            if isinstance(logger, L.pytorch.loggers.TensorBoardLogger):
                return logger.experiment
        return None


def checkpoint_dict(path: str | Path) -> dict[str, Any]:
    """A checkpoint's top-level dict with its tensors memory-mapped, not read: its marks and hyper-parameters
    (``xview_model``, ``datamodule_hyper_parameters``, ``xview_precision``) cost little even for the paper's 456 MB scene network.

    torch's legacy (non-zip) format cannot be memory-mapped, and is read whole; an unreadable file raises torch's error.
    """
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False, mmap=True)
    except RuntimeError:
        blob = torch.load(path, map_location="cpu", weights_only=False)
    return blob if isinstance(blob, dict) else {}


def load_checkpoint(path: str | Path, cls: type[XviewModule] | tuple[type[XviewModule], ...], slot: str = "ckpt_path") -> XviewModule:
    """Load a model checkpoint of one of the classes ``cls``, refusing any other (naming both)."""
    classes = cls if isinstance(cls, tuple) else (cls,)
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"{slot}={path}: checkpoint not found")
    blob = checkpoint_dict(path)
    found = blob.get("xview_model")
    match = next((c for c in classes if c.__name__ == found), None)
    if match is None:
        wanted = " or ".join(c.__name__ for c in classes)
        models = " or ".join(f"model={_config_name(c)}" for c in classes)
        raise DataError(f"{slot}={path} holds a {found or 'non-xview'} checkpoint, not a {wanted}; give a checkpoint trained with {models}")
    # The checkpoint's weights replace any initialisation: its model.pretrained file (Places365, or the trunks a
    # scene_polar started from) is neither read nor needed, so it may have moved since.
    init = {"pretrained": None} if "pretrained" in (blob.get("hyper_parameters") or {}) else {}
    return match.load_from_checkpoint(path, map_location="cpu", weights_only=False, **init)  # our own checkpoint: its class was checked above


def _configured(key: str, factory: Callable[..., Any], **kwargs: Any) -> Any:
    """Call a partial from the config; a value torch refuses (lr < 0, an unknown keyword) names the config key."""
    try:
        return factory(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{key} ({_describe(factory)}): {e}") from e


def _describe(factory: Any) -> str:
    """``AdamW(lr=0.0001, weight_decay=0.0001)`` for a partial optimiser or scheduler."""
    if factory is None:
        return "none"
    func = getattr(factory, "func", factory)
    kw = ", ".join(f"{k}={v}" for k, v in sorted(getattr(factory, "keywords", {}).items()))
    return f"{getattr(func, '__name__', str(func))}({kw})"


def _config_name(cls: type) -> str:
    names = {
        "SceneModel": "scene",
        "ScenePolar": "scene_polar",
        "CameraHybrid": "camera_hybrid",
        "CameraRegression": "camera_regression",
        "CameraPolarHybrid": "camera_polar_hybrid",
        "CameraPolarRegression": "camera_polar_regression",
    }
    return names.get(cls.__name__, cls.__name__)
