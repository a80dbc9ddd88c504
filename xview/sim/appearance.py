"""The UAV view's own appearance: how a photograph of a place differs from the map of it.

A real UAV photo and the satellite image of the same ground differ in date,
season, sun and sensor. A real world has one raster, so its UAV views would
otherwise show the map's very pixels, and a network could match pixel
identity instead of geometry. :class:`Appearance` gives each view a look of
its own, drawn per view:

* colour: white balance (per-channel gains), a cross-channel grade, gamma,
  contrast and saturation;
* atmosphere and optics: haze (air light mixed in) and blur;
* light: shadows lifted or deepened (a tone curve on the dark end), and a
  low-frequency light field (cloud shadows, uneven sun) multiplying the view.

It changes pixels only: a view's geometry and labels are those of the same
pose without it. ``dataset.appearance`` applies it to the generated UAV views
(the appearance gap of a real pair); ``data.photometric`` applies it to the
training UAV images at every access (an augmentation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import cv2
import numpy as np

from xview.errors import ConfigError

#: Haze colour (air light), RGB in [0, 1]: a bluish light grey.
_AIR_LIGHT = np.array([0.80, 0.84, 0.90], np.float32)


@dataclass(frozen=True)
class Appearance:
    """Ranges of the per-view appearance draws; the defaults change nothing.

    Ranges are ``(low, high)``, drawn uniformly (gamma log-uniformly); the
    four spreads (white balance, grade, shadow, light field) are drawn in ``±s``.
    """

    white_balance: float = 0.0  # per-channel gain spread: R, G, B gains each in 1 ± this
    grade: float = 0.0  # cross-channel mixing: the off-diagonal entries of a 3 x 3 colour matrix in ± this
    gamma: tuple[float, float] = (1.0, 1.0)  # exponent on [0, 1] intensities (log-uniform)
    contrast: tuple[float, float] = (1.0, 1.0)  # gain about the view's mean grey
    saturation: tuple[float, float] = (1.0, 1.0)  # 0 = grey, 1 = unchanged
    haze: tuple[float, float] = (0.0, 0.0)  # share of air light mixed in
    blur_px: tuple[float, float] = (0.0, 0.0)  # Gaussian sigma, pixels of the view
    shadow: float = 0.0  # dark end lifted (+) or deepened (−) by up to this share of its distance to mid-grey
    light_field: float = 0.0  # amplitude of a smooth multiplicative light field (1 ± this at its extremes)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None, key: str) -> "Appearance":
        """From a config node (``dataset.appearance``, ``data.photometric``); every bad value names ``key.<field>``."""
        if not cfg:
            return cls()
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise ConfigError(f"{key}: unknown keys {unknown}; the appearance keys are {sorted(names)}")
        values: dict[str, Any] = {}
        for name in names & set(cfg):
            v = cfg[name]
            if name in ("white_balance", "grade", "shadow", "light_field"):
                v = _number(v, f"{key}.{name}")
                if not 0 <= v < 1:
                    raise ConfigError(f"{key}.{name}={v}: must lie in [0, 1)")
            else:
                v = _range(v, f"{key}.{name}")
                low_ok = {"gamma": v[0] > 0, "contrast": v[0] > 0, "saturation": v[0] >= 0, "haze": v[0] >= 0 and v[1] < 1, "blur_px": v[0] >= 0}[name]
                if not low_ok:
                    raise ConfigError(f"{key}.{name}={list(v)}: out of range (gamma, contrast > 0; saturation, blur_px >= 0; haze in [0, 1))")
            values[name] = v
        return cls(**values)

    @property
    def active(self) -> bool:
        return self != Appearance()

    def apply(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The view ``rgb`` ((H, W, 3) uint8) with a look drawn from ``rng``; the same array when nothing is active."""
        if not self.active:
            return rgb
        x = rgb.astype(np.float32) / 255.0
        gains = 1.0 + rng.uniform(-self.white_balance, self.white_balance, 3) if self.white_balance else np.ones(3)
        mix = np.diag(gains) + (rng.uniform(-self.grade, self.grade, (3, 3)) * (1 - np.eye(3)) if self.grade else 0.0)
        x = np.clip(x @ mix.T.astype(np.float32), 0.0, 1.0)
        gamma = math.exp(rng.uniform(math.log(self.gamma[0]), math.log(self.gamma[1])))
        x = x**gamma
        if self.shadow:
            s = rng.uniform(-self.shadow, self.shadow)
            dark = np.clip(1.0 - x / 0.5, 0.0, 1.0) ** 2  # 1 at black, 0 from mid-grey up
            x = x + s * dark * (0.5 - x)
        grey = x.mean(-1, keepdims=True)
        x = grey + rng.uniform(*self.saturation) * (x - grey)
        x = grey.mean() + rng.uniform(*self.contrast) * (x - grey.mean())
        if self.light_field:
            x = x * _light_field(x.shape[:2], self.light_field, rng)[..., None]
        haze = rng.uniform(*self.haze)
        x = (1.0 - haze) * x + haze * _AIR_LIGHT
        sigma = rng.uniform(*self.blur_px)
        if sigma > 0.05:
            x = cv2.GaussianBlur(x, (0, 0), sigma)
        return np.clip(x * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _light_field(shape: tuple[int, int], amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 gains in 1 ± ``amplitude``: a random 4 x 4 field, smoothly upsampled."""
    coarse = rng.uniform(-1.0, 1.0, (4, 4)).astype(np.float32)
    field = cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    return 1.0 + amplitude * np.clip(field, -1.0, 1.0)


def _number(v: Any, key: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={v!r}: give a number") from None


def _range(v: Any, key: str) -> tuple[float, float]:
    if isinstance(v, (int, float)):
        return (float(v), float(v))
    try:
        lo, hi = (float(a) for a in v)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={v!r}: give [low, high]") from None
    if lo > hi:
        raise ConfigError(f"{key}={[lo, hi]}: low must not exceed high")
    return (lo, hi)
