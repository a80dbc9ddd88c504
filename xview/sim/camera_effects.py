"""A flight camera that films as a real one does (``flight.camera.effects``; beyond the paper's clean frames).

A rendered frame is what an ideal pinhole sees at one instant. A real camera
differs in each step light takes through it, and each is a key here:

* **lens**: radial distortion (Brown's ``k1``, ``k2``), which the VO does not
  know of, and vignetting, a radial fall of brightness to the corners;
* **shutter**: motion blur, the mean of the views along the frame's own motion
  (translation and rotation) over the exposure time, each the frame warped by
  the ground plane's homography between the two poses;
* **exposure**: an auto-exposure whose gain follows the scene's brightness
  toward a target grey with a lag (a time constant);
* **sensor**: shot noise (variance proportional to the signal) and read noise;
* **encoder**: JPEG compression at a quality.

Every function is pure; :class:`CameraEffects` holds the settings and applies
them in the order light meets them. The defaults change nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import cv2
import numpy as np

from xview import geometry as G
from xview.errors import ConfigError


@dataclass(frozen=True)
class CameraEffects:
    """A flight camera's departures from the ideal pinhole (the defaults: none)."""

    exposure_s: float = 0.0  # shutter open this long, centred on the frame's time: motion blur (0: none)
    blur_samples: int = 8  # views averaged over the exposure
    vignetting: float = 0.0  # share of the brightness lost at the image corners (a quadratic fall with the radius)
    distortion: tuple[float, float] = (0.0, 0.0)  # radial distortion k1, k2 of the lens (normalised image coordinates)
    auto_exposure_s: float = 0.0  # time constant of the auto-exposure's gain (s); 0: a fixed exposure
    exposure_target: float = 118.0  # the mean grey the auto-exposure aims at
    shot_noise: float = 0.0  # photon noise: variance = this x the signal (grey levels)
    read_noise: float = 0.0  # read noise: sigma, grey levels
    jpeg_quality: int = 0  # 1-100: each frame JPEG-compressed at this quality; 0: lossless

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None, key: str = "flight.camera.effects") -> "CameraEffects":
        """From a config node; every bad value names ``key.<field>`` and what it must be."""
        if not cfg:
            return cls()
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise ConfigError(f"{key}: unknown keys {unknown}; the effects are {sorted(names)}")
        d, values = cls(), {}
        for name in names & set(cfg):
            v = cfg[name]
            try:
                v = tuple(float(x) for x in v) if name == "distortion" else (int(v) if name in ("blur_samples", "jpeg_quality") else float(v))
            except (TypeError, ValueError):
                raise ConfigError(f"{key}.{name}={v!r}: give {'[k1, k2]' if name == 'distortion' else 'a number'}") from None
            values[name] = v
        out = cls(**{**{f.name: getattr(d, f.name) for f in fields(cls)}, **values})
        checks = (
            ("exposure_s", out.exposure_s >= 0, ">= 0 seconds"), ("blur_samples", out.blur_samples >= 2, ">= 2 views"),
            ("vignetting", 0 <= out.vignetting < 1, "in [0, 1)"),
            ("distortion", len(out.distortion) == 2 and all(abs(k) < 1 for k in out.distortion), "[k1, k2], each in (-1, 1)"),
            ("auto_exposure_s", out.auto_exposure_s >= 0, ">= 0 seconds (0: a fixed exposure)"),
            ("exposure_target", 0 < out.exposure_target < 255, "a grey level in (0, 255)"),
            ("shot_noise", out.shot_noise >= 0, ">= 0"), ("read_noise", out.read_noise >= 0, ">= 0 grey levels"),
            ("jpeg_quality", 0 <= out.jpeg_quality <= 100, "0 (lossless) or a quality in 1-100"),
        )  # fmt: skip
        for name, ok, what in checks:
            if not ok:
                raise ConfigError(f"{key}.{name}={getattr(out, name)}: must be {what}")
        return out

    @property
    def active(self) -> bool:
        return self != CameraEffects()

    @property
    def noisy(self) -> bool:
        """Whether the sensor's noise is this camera's (else the renderer's own ``noise_std``)."""
        return self.shot_noise > 0 or self.read_noise > 0

    def film(self, frame: np.ndarray, k: np.ndarray, pose_at: Callable[[float], tuple[np.ndarray, float, float]], t: float, gain: float,
             rng: np.random.Generator, maps: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:  # fmt: skip
        """:meth:`exposed`, then through the encoder (JPEG at ``jpeg_quality``; none at 0): the frame as it is decoded."""
        out = self.exposed(frame, k, pose_at, t, gain, rng, maps)
        return jpeg(out, self.jpeg_quality) if self.jpeg_quality else out

    def exposed(self, frame: np.ndarray, k: np.ndarray, pose_at: Callable[[float], tuple[np.ndarray, float, float]], t: float, gain: float,
                rng: np.random.Generator, maps: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:  # fmt: skip
        """A rendered frame ((H, W, 3) uint8, the ideal pinhole at time ``t``) as this camera's sensor records it, before
        its encoder (:meth:`film`).

        ``pose_at(t)``: (position (3,) m, heading °, tilt °) at time ``t``; ``gain``: the auto-exposure's
        (:func:`exposure_gains`, 1 for a fixed exposure); ``maps``: :func:`distortion_maps` of ``k``
        (computed once a flight; made here where not given).
        """
        x = frame.astype(np.float32)
        if self.exposure_s > 0:
            x = motion_blur(x, k, pose_at, t, self.exposure_s, self.blur_samples)
        if any(self.distortion):
            maps = maps if maps is not None else distortion_maps(k, frame.shape[1], frame.shape[0], self.distortion)
            x = cv2.remap(x, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if self.vignetting > 0:
            x = x * vignette(frame.shape[1], frame.shape[0], self.vignetting)[..., None]
        x = x * gain
        if self.noisy:
            x = sensor_noise(x, self.shot_noise, self.read_noise, rng)
        return np.clip(x + 0.5, 0, 255).astype(np.uint8)


def motion_blur(
    frame: np.ndarray, k: np.ndarray, pose_at: Callable[[float], tuple[np.ndarray, float, float]], t: float, exposure_s: float, samples: int
) -> np.ndarray:
    """The mean of ``samples`` views over the exposure ``[t − e/2, t + e/2]``: the frame (float, (H, W, 3)) warped by the
    ground plane's homography from its pose at ``t`` to the pose at each instant (the frame's own motion, translation and rotation)."""
    h, w = frame.shape[:2]
    position, heading, tilt = pose_at(t)
    here = G.homography_ground_to_image(np.asarray(position, float), G.rotation_wc(heading, tilt), k)
    acc = np.zeros_like(frame, dtype=np.float32)
    for dt in (np.arange(samples) + 0.5) / samples * exposure_s - exposure_s / 2:
        p, psi, theta = pose_at(t + dt)
        there = G.homography_ground_to_image(np.asarray(p, float), G.rotation_wc(psi, theta), k)
        acc += cv2.warpPerspective(frame, there @ np.linalg.inv(here), (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return acc / samples


def blur_length_px(k: np.ndarray, pose_at: Callable[[float], tuple[np.ndarray, float, float]], t: float, exposure_s: float, pixel: Sequence[float]) -> float:
    """How far the ground seen at ``pixel`` moves across the image over the exposure: the length of its blur streak, pixels."""
    ends = []
    for dt in (-exposure_s / 2, exposure_s / 2):
        p, psi, theta = pose_at(t + dt)
        ends.append(G.homography_ground_to_image(np.asarray(p, float), G.rotation_wc(psi, theta), k))
    p0, psi0, theta0 = pose_at(t)
    ground = np.linalg.inv(G.homography_ground_to_image(np.asarray(p0, float), G.rotation_wc(psi0, theta0), k)) @ np.array([pixel[0], pixel[1], 1.0])
    a, b = (h @ ground for h in ends)
    return float(np.linalg.norm(a[:2] / a[2] - b[:2] / b[2]))


def vignette(width: int, height: int, strength: float) -> np.ndarray:
    """(H, W) float32 gains: 1 at the centre, 1 − ``strength`` at the corners, falling with the squared radius."""
    u, v = np.meshgrid(np.arange(width) - (width - 1) / 2, np.arange(height) - (height - 1) / 2)
    r2 = (u * u + v * v) / ((width - 1) ** 2 / 4 + (height - 1) ** 2 / 4)
    return (1.0 - strength * r2).astype(np.float32)


def distort_points(points: np.ndarray, k: np.ndarray, distortion: Sequence[float]) -> np.ndarray:
    """(N, 2) ideal pixels → where the lens puts them: ``x_d = x·(1 + k1·r² + k2·r⁴)`` in normalised coordinates (Brown)."""
    k1, k2 = distortion
    n = (np.asarray(points, float) - k[:2, 2]) / np.array([k[0, 0], k[1, 1]])
    r2 = (n * n).sum(1, keepdims=True)
    return n * (1 + k1 * r2 + k2 * r2 * r2) * np.array([k[0, 0], k[1, 1]]) + k[:2, 2]


def undistort_points(points: np.ndarray, k: np.ndarray, distortion: Sequence[float], iterations: int = 60) -> np.ndarray:
    """(N, 2) distorted pixels → the ideal pixels the lens took them from: :func:`distort_points` inverted by fixed-point
    iteration ``x ← x_d / (1 + k1·r² + k2·r⁴)``, which converges for the mild distortions of a survey lens."""
    k1, k2 = distortion
    f = np.array([k[0, 0], k[1, 1]])
    nd = (np.asarray(points, float) - k[:2, 2]) / f
    n = nd.copy()
    for _ in range(iterations):
        r2 = (n * n).sum(1, keepdims=True)
        n = nd / (1 + k1 * r2 + k2 * r2 * r2)
    return n * f + k[:2, 2]


def distortion_maps(k: np.ndarray, width: int, height: int, distortion: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps (H, W) float32 of a distorted frame: for each of its pixels, the ideal pixel the lens took it from."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    ideal = undistort_points(np.stack([u.ravel(), v.ravel()], -1), k, distortion)
    return ideal[:, 0].reshape(height, width).astype(np.float32), ideal[:, 1].reshape(height, width).astype(np.float32)


def undistortion_maps(k: np.ndarray, width: int, height: int, distortion: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps (H, W) float32 that undo the lens: for each ideal pixel, where the lens put it in the distorted frame
    (:func:`distort_points`'s model is OpenCV's radial one, so OpenCV's own undistortion map is it)."""
    coefficients = np.array([distortion[0], distortion[1], 0.0, 0.0, 0.0])  # k1, k2, no tangential terms, no k3
    return cv2.initUndistortRectifyMap(k, coefficients, None, k, (width, height), cv2.CV_32FC1)


def exposure_gains(means: np.ndarray, rate_hz: float, time_constant_s: float, target: float) -> np.ndarray:
    """(N,) gains of an auto-exposure: each frame's gain moves from the last one toward ``target / mean`` by
    ``1 − exp(−dt / τ)``, so it follows the scene's brightness with a lag of about ``τ``; the first frame's is exact."""
    means = np.maximum(np.asarray(means, float), 1.0)
    gains = np.empty(len(means))
    step = 1.0 - math.exp(-1.0 / (rate_hz * time_constant_s))
    gains[0] = target / means[0]
    for i in range(1, len(means)):
        gains[i] = gains[i - 1] + step * (target / means[i] - gains[i - 1])
    return gains


def sensor_noise(signal: np.ndarray, shot: float, read: float, rng: np.random.Generator) -> np.ndarray:
    """``signal`` (float grey levels) plus Gaussian noise of variance ``shot·signal + read²`` (photon and read noise)."""
    sigma = np.sqrt(shot * np.maximum(signal, 0.0) + read * read).astype(np.float32)
    return signal + sigma * rng.standard_normal(signal.shape, dtype=np.float32)


def jpeg_bytes(image: np.ndarray, quality: int) -> bytes:
    """An RGB uint8 image as a JPEG file at ``quality``: what a camera's encoder delivers, and a flight stores."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("cv2.imencode failed to write a JPEG")
    return buf.tobytes()


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """An RGB uint8 image through JPEG at ``quality`` and back (the pixels :func:`jpeg_bytes`'s file decodes to)."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg_bytes(image, quality), np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
