"""Cross-view geolocalization (DESIGN §5): networks + satellite database → one pose estimate.

The satellite branches' outputs do not depend on the UAV image, so each
database crop goes through them once, the first time a correction needs it
(the scene features, and the camera network's satellite code: the satellite
half of the heads' first layer, or the polar feature map). A correction then
runs the UAV branches once, and only the decoding for the k candidates;
:meth:`Geolocalizer.correct_naive` runs the k pairs through the full
networks, as the paper did, for checks and the benchmark.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
import torch

from xview import geometry as G
from xview.data.datasets import ImageLoader
from xview.errors import ConfigError, DataError, DataNotFoundError, whole_number
from xview.geoloc_math import LOOK_POINTS, GeolocEstimate, nearest_satellites, scene_only_pose, softmin_weights, weighted_pose
from xview.io import read_csv, read_image, read_json
from xview.models.camera import CameraModel
from xview.models.scene import SceneModel

log = logging.getLogger(__name__)

VARIANTS = ("vo", "vo_scene", "vo_matcher", "vo_regression", "vo_hybrid", "vo_oracle")

#: How a flight frame is brought to the networks' camera resolution (``geoloc.view_interpolation``): ``area``
#: averages the frame's pixels over each network pixel (cv2.INTER_AREA); ``linear`` takes one bilinear sample
#: at each network pixel's centre (cv2.INTER_LINEAR), which the networks read like the renders they learned on
#: (``python -m xview.evaluation.view_check``: the area view reads higher and less tilted).
VIEW_INTERPOLATIONS = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}


def _flight_file(flight_dir: Path, name: str, what: str, hint: str) -> Path:
    """``flight_dir / name``, or an error naming the folder, the file and what to do."""
    path = flight_dir / name
    if not path.exists():
        raise DataNotFoundError(f"{flight_dir} has no {what} ({name}); {hint}")
    return path


@dataclass(frozen=True)
class SatelliteDatabase:
    """Georeferenced satellite crops: centres (M, 2) metres in the world frame, and their image files."""

    folder: Path
    centres: np.ndarray
    paths: list[Path]

    @classmethod
    def load(cls, flight_dir: str | Path) -> "SatelliteDatabase":
        flight_dir = Path(flight_dir)
        csv_path = _flight_file(flight_dir, "satdb.csv", "satellite database", "generate the flight with `python -m xview.sim.flight`")
        rows = read_csv(csv_path)
        if not rows:
            raise DataError(f"{csv_path} lists no satellite images")
        paths = [flight_dir / r["sat_image"] for r in rows]
        missing = [p for p in paths if not p.exists()]
        if missing:
            raise DataNotFoundError(f"{csv_path}: {len(missing)} satellite image(s) missing, e.g. {missing[0]}; regenerate the flight (it resumes)")
        return cls(flight_dir, np.array([[float(r["sat_x"]), float(r["sat_y"])] for r in rows]), paths)

    def __len__(self) -> int:
        return len(self.paths)


def field_of_view_crop(frame: np.ndarray, frame_hfov_deg: float, hfov_deg: float, aspect: float) -> np.ndarray:
    """The centre of a frame (H, W, 3) with the horizontal field of view ``hfov_deg`` and width/height ``aspect``.

    A flight camera films at its own resolution (and may see wider); the
    networks learned on pairs of the dataset camera, so they get the part of
    the frame with that camera's field of view and aspect (then resized to
    their input): the geometry they learned still holds.
    """
    h, w = frame.shape[:2]
    f = 0.5 * w / math.tan(math.radians(frame_hfov_deg) / 2)
    crop_w = 2.0 * f * math.tan(math.radians(hfov_deg) / 2)
    crop_h = crop_w / aspect
    if crop_w > w + 1e-6 or crop_h > h + 1e-6:
        raise ConfigError(f"a {frame_hfov_deg}° frame of {w}x{h} px does not contain the networks' field of view ({hfov_deg}°, aspect {aspect:.3f}); widen flight.camera")
    cw, ch = int(round(crop_w)), int(round(crop_h))
    x0, y0 = (w - cw) // 2, (h - ch) // 2
    return frame if (cw, ch) == (w, h) else np.ascontiguousarray(frame[y0 : y0 + ch, x0 : x0 + cw])


def network_view(frame: np.ndarray, frame_camera: dict, network_camera: dict, interpolation: str = "area") -> np.ndarray:
    """What the networks see of a flight frame (H, W, 3): their training camera's field of view and aspect
    (:func:`field_of_view_crop`), at that camera's resolution.

    The networks learned on views rendered at their own resolution; a flight
    camera films finer, and how its frame comes down to that resolution changes
    what the networks read from it (docs/TRAINING.md, "The flight's network
    view"): ``area`` averages the frame's pixels over each network pixel,
    ``linear`` takes a bilinear sample at each network pixel's centre.
    """
    n = network_camera
    flag = view_interpolation_flag(interpolation)
    view = field_of_view_crop(frame, float(frame_camera["hfov_deg"]), float(n["hfov_deg"]), n["width_px"] / n["height_px"])
    size = (int(n["width_px"]), int(n["height_px"]))
    return view if view.shape[1::-1] == size else cv2.resize(view, size, interpolation=flag)


def view_interpolation_flag(interpolation: str) -> int:
    """The cv2 flag of a ``geoloc.view_interpolation``, or a ConfigError naming the key."""
    if interpolation not in VIEW_INTERPOLATIONS:
        raise ConfigError(f"geoloc.view_interpolation={interpolation!r}: use one of {list(VIEW_INTERPOLATIONS)}")
    return VIEW_INTERPOLATIONS[interpolation]


def checked_search_passes(passes: Any, crops: str) -> int:
    """``geoloc.search_passes`` (None: 1), or a ConfigError naming the key: a whole number ≥ 1, above 1 only with ``crops=map``."""
    passes = whole_number("geoloc.search_passes", 1 if passes is None else passes, "1: one pass")
    if passes > 1 and crops != "map":
        raise ConfigError(f"geoloc.search_passes={passes} re-centres crops cut from the map: it needs geoloc.crops=map")
    return passes


@dataclass(frozen=True)
class SatelliteMap:
    """The flight region's map as one georeferenced north-up image (``satmap.png``, ``satmap.json``).

    Beyond the paper, whose database is a grid of crops: a user with an
    orthophoto of the region can cut a crop centred anywhere, e.g. on the
    filter's predicted look point (``geoloc.crops=map``).
    """

    path: Path
    image: np.ndarray  # (H, W, 3) uint8 RGB
    x_left: float  # world x of the left edge, metres
    y_top: float  # world y of the top edge, metres
    m_per_px: float

    @classmethod
    def load(cls, flight_dir: str | Path) -> "SatelliteMap":
        flight_dir = Path(flight_dir)
        meta_path = _flight_file(flight_dir, "satmap.json", "satellite map", "geoloc.crops=map needs it; run `python -m xview.sim.flight` with the flight's config again: it resumes and adds the map")
        meta = read_json(meta_path)
        image = read_image(flight_dir / meta["image"])
        if image.shape[:2] != (int(meta["height_px"]), int(meta["width_px"])):
            raise DataError(f"{flight_dir / meta['image']} is {image.shape[1]}×{image.shape[0]} px but {meta_path} says {meta['width_px']}×{meta['height_px']}; regenerate the map (delete both files and rerun `python -m xview.sim.flight`)")
        return cls(flight_dir / meta["image"], image, float(meta["x_left"]), float(meta["y_top"]), float(meta["m_per_px"]))

    def contains(self, centre_xy: np.ndarray, side_m: float) -> bool:
        """Whether a crop of side ``side_m`` centred on ``centre_xy`` lies inside the map."""
        h, w = self.image.shape[:2]
        x, y, half = float(centre_xy[0]), float(centre_xy[1]), side_m / 2.0 - 1e-6  # a micrometre of slack: a clamped centre is inside
        return self.x_left <= x - half and x + half <= self.x_left + w * self.m_per_px and self.y_top - h * self.m_per_px <= y - half and y + half <= self.y_top

    def clamp(self, centre_xy: np.ndarray, side_m: float) -> np.ndarray:
        """The nearest centre whose crop of side ``side_m`` lies inside the map."""
        h, w = self.image.shape[:2]
        half = side_m / 2.0
        x = min(max(float(centre_xy[0]), self.x_left + half), self.x_left + w * self.m_per_px - half)
        y = min(max(float(centre_xy[1]), self.y_top - h * self.m_per_px + half), self.y_top - half)
        return np.array([x, y])

    def crop(self, centre_xy: np.ndarray, side_m: float, size_px: int) -> np.ndarray:
        """The north-up crop (size_px, size_px, 3) uint8 of side ``side_m`` centred on ``centre_xy`` (bilinear)."""
        if not self.contains(centre_xy, side_m):
            raise DataError(f"a {side_m:g} m crop at ({centre_xy[0]:.0f}, {centre_xy[1]:.0f}) m leaves the satellite map {self.path}")
        s = side_m / size_px / self.m_per_px  # map pixels per crop pixel
        # crop pixel (j, i) has its centre at x_left' + (j + 0.5)·step; map pixel centres sit at x_left + (c + 0.5)·m_per_px
        c0 = (float(centre_xy[0]) - side_m / 2.0 - self.x_left) / self.m_per_px + 0.5 * s - 0.5
        r0 = (self.y_top - float(centre_xy[1]) - side_m / 2.0) / self.m_per_px + 0.5 * s - 0.5
        affine = np.array([[s, 0.0, c0], [0.0, s, r0]])
        return cv2.warpAffine(self.image, affine, (size_px, size_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def ring_centres(centre_xy: np.ndarray, k: int, radius_m: float | Sequence[float]) -> np.ndarray:
    """(1 + (k − 1)·R, 2) crop centres: ``centre_xy`` first, then k − 1 evenly on each of the R circles of ``radius_m`` about it (starting north)."""
    centre_xy = np.asarray(centre_xy, dtype=np.float64)[:2]
    ang = 2.0 * math.pi * np.arange(k - 1) / max(k - 1, 1)
    unit = np.column_stack([np.sin(ang), np.cos(ang)])
    return np.vstack([centre_xy[None], *(centre_xy + float(r) * unit for r in np.atleast_1d(radius_m))])


class SurfaceHeight:
    """How high above the ground the surfaces lie that a look-point search finds (``geoloc.surface_height_m``; beyond the paper).

    The scene network matches a UAV image to the satellite crop that shows what the image's centre shows. At a tilt θ
    the optical axis meets a roof or a crown h above the ground h·tanθ short of the flat-ground look point
    ``g(p, ψ, θ)`` (DESIGN §2), and the crops that look nearest lie short of ``g`` along the heading by about the mean
    height of the surfaces about it times tanθ (docs/TRAINING.md, fourteenth round). A number: that height (m) everywhere;
    ``dsm``: the mean of the flight world's height map (``dsm_m``) in a square of ``window_m`` about the point; 0 or null: flat ground (the paper).
    """

    def __init__(self, height_m: float = 0.0, dsm: np.ndarray | None = None, gsd_m: float = 1.0, x0_m: float = 0.0, y0_m: float = 0.0, window_m: float = 60.0):
        if dsm is None:
            self.checked(height_m, None)
        else:
            self.checked("dsm", window_m)
        self.height_m, self.dsm, self.gsd_m, self.x0_m, self.y0_m, self.window_m = float(height_m), dsm, float(gsd_m), float(x0_m), float(y0_m), float(window_m)

    @staticmethod
    def checked(value: Any, window_m: Any) -> tuple[float | str | None, float | None]:
        """``geoloc.surface_height_m`` and ``geoloc.surface_window_m`` checked, before anything loads: (None: flat ground, a height >= 0 m,
        ``"dsm"`` or ``"dem"``; the window in metres where a raster is read, else None), or a ConfigError naming the key."""
        if value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0):
            return None, None
        if value in ("dsm", "dem"):
            window = 60.0 if window_m is None else window_m
            if isinstance(window, bool) or not isinstance(window, (int, float)) or not (math.isfinite(window) and window > 0):
                raise ConfigError(f"geoloc.surface_window_m={window_m!r}: must be > 0 metres (the side of the square the height map is averaged over)")
            return str(value), float(window)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"geoloc.surface_height_m={value!r}: give a height >= 0 metres, dem (a DEM as a user has one: geoloc.dem, by default the flight's "
                              "dem.tif), dsm (the flight world's true height map) or null (flat ground)")
        return float(value), None

    @staticmethod
    def check_use(value: Any, look_point_from: str) -> None:
        """A surface moves a search's look point (``geoloc.look_point_from=centres``), not the networks' own, which learned
        flat-ground labels: a ConfigError naming both keys otherwise (``value``: ``geoloc.surface_height_m``, None for flat ground)."""
        if value is not None and look_point_from != "centres":
            raise ConfigError(f"geoloc.surface_height_m={value} moves a search's look point (geoloc.look_point_from=centres), not the networks' own (look_point_from={look_point_from}), which learned flat-ground labels: set look_point_from=centres or surface_height_m=null")

    @classmethod
    def from_config(cls, value: Any, window_m: Any, flight_dir: Path, dem: str | Path | None = None) -> "SurfaceHeight | None":
        """``geoloc.surface_height_m`` (null, a number, ``dem`` or ``dsm``), ``geoloc.surface_window_m`` and ``geoloc.dem``
        (the DEM's GeoTIFF; None: the flight's own ``dem.tif``); None for flat ground."""
        value, window_m = cls.checked(value, window_m)
        if value is None:
            return None
        if value == "dem":
            from xview.sim.orthophoto import read_dem

            heights, gsd, x0, y0 = read_dem(Path(dem) if dem else flight_dir / "dem.tif")
            return cls(0.0, heights, gsd, x0, y0, window_m)
        if value == "dsm":
            from xview.sim.world import World

            meta = read_json(_flight_file(flight_dir, "flight.json", "flight metadata", "generate the flight with `python -m xview.sim.flight`"))
            if not meta.get("world"):
                raise DataError(f"{flight_dir / 'flight.json'} names no world, so geoloc.surface_height_m=dsm has no height map; give a height in metres instead")
            world_json = (flight_dir / meta["world"]).resolve()
            dsm, world = World.load_dsm(world_json)
            if dsm is None:
                log.warning("geoloc.surface_height_m=dsm: %s has no height map (dsm_image), so the search takes flat ground; give the surfaces' height in metres instead (e.g. geoloc.surface_height_m=5)", world_json)
                return cls(0.0)
            return cls(0.0, dsm, float(world["gsd_m"]), float(world["x0_m"]), float(world["y0_m"]), window_m)
        return cls(value)

    def __call__(self, xy: np.ndarray) -> float:
        """The surfaces' height (m) about the ground point ``xy`` (2,)."""
        if self.dsm is None:
            return self.height_m
        h, w = self.dsm.shape
        half = self.window_m / 2.0 / self.gsd_m
        col, row = (float(xy[0]) - self.x0_m) / self.gsd_m, (self.y0_m - float(xy[1])) / self.gsd_m
        c0, c1 = max(0, int(math.floor(col - half))), min(w, int(math.ceil(col + half)))
        r0, r1 = max(0, int(math.floor(row - half))), min(h, int(math.ceil(row + half)))
        return float(self.dsm[r0:r1, c0:c1].mean()) if c1 > c0 and r1 > r0 else 0.0  # off the map: flat ground


def surface_shift(state: np.ndarray, height_m: float) -> np.ndarray:
    """(2,) metres: how much nearer the camera the optical axis of ``state`` (x, y, z, ψ, θ, …) meets a surface
    ``height_m`` above the ground than the ground itself: ``h·tanθ`` along the heading, so that the surface point is
    ``g(state) − shift`` (h kept below the camera)."""
    state = np.asarray(state, dtype=np.float64)
    h = max(0.0, min(float(height_m), 0.95 * float(state[2])))  # between the ground and the camera whatever the map or the prediction says
    return -G.relative_position(np.float64(h), state[3], state[4])[:2]  # the camera h lower meets the ground that much nearer


MATCHERS = (None, "sift")


@dataclass(frozen=True)
class MatcherSettings:
    """``geoloc.matcher`` and its keys (beyond the paper): the classical pose on a correction's best crops."""

    kind: str | None = None  # null: off (the paper); sift: OpenCV SIFT + ratio test + RANSAC homography
    crops: int = 3  # how many of the candidates, best scene distance first, the matcher tries
    min_inliers: int = 15  # a pose is taken from at least this many RANSAC inliers ...
    max_error_px: float = 1.5  # ... whose RMS transfer error is at most this (satellite px)
    sigma: tuple[float, float, float, float] = (3.0, 3.0, 5.0, 2.0)  # its σ: horizontal m, vertical m, heading °, tilt °

    @classmethod
    def from_config(cls, geoloc: dict) -> "MatcherSettings":
        kind = geoloc.get("matcher")
        if kind not in MATCHERS:
            raise ConfigError(f"geoloc.matcher={kind!r}: use null (the networks alone, the paper) or sift")
        d = cls()
        crops = whole_number("geoloc.matcher_crops", geoloc.get("matcher_crops", d.crops), "the best crops the matcher tries, e.g. 3")
        inliers = whole_number("geoloc.matcher_min_inliers", geoloc.get("matcher_min_inliers", d.min_inliers), "a homography needs 4; e.g. 15", minimum=4)
        error = float(geoloc.get("matcher_max_error_px", d.max_error_px))
        sigma = tuple(float(v) for v in geoloc.get("matcher_sigma", d.sigma))
        if not error > 0 or len(sigma) != 4 or not all(v > 0 for v in sigma):
            raise ConfigError(f"geoloc.matcher_max_error_px={error}, geoloc.matcher_sigma={list(sigma)}: give an error > 0 px and four σ > 0 (horizontal m, vertical m, heading °, tilt °)")
        return cls(kind, crops, inliers, error, sigma)  # type: ignore[arg-type]


class CropMatcher:
    """The classical pose (SIFT + RANSAC, :class:`~xview.evaluation.baselines.ClassicalMatcher`) of a frame on a correction's best crops.

    The crops are tried in order of the scene network's distance; the pose of
    the one with the most inliers that passes the thresholds is the
    correction, with the covariance ``geoloc.matcher_sigma`` claims. Features
    of database crops are computed once per crop.
    """

    def __init__(self, settings: MatcherSettings, network_camera: dict, satellite: dict):
        from xview.evaluation.baselines import CameraGeometry, ClassicalMatcher

        k = G.intrinsics(float(network_camera["hfov_deg"]), int(network_camera["width_px"]), int(network_camera["height_px"]))
        geo = CameraGeometry(k, float(satellite["side_m"]), int(satellite["size_px"]))
        self.settings = settings
        self.matcher = ClassicalMatcher(geo, min_inliers=settings.min_inliers, max_error_px=settings.max_error_px)
        self._features: dict[int, tuple] = {}
        s = settings.sigma
        self.covariance = np.diag([s[0] ** 2, s[0] ** 2, s[1] ** 2, s[2] ** 2, s[3] ** 2])

    def crop_features(self, key: int | None, image) -> tuple:
        """Features of a crop: ``image`` (an array, or a callable giving one), cached under ``key`` (a database index; None: not cached)."""
        if key is not None and key in self._features:
            return self._features[key]
        f = self.matcher.features(image() if callable(image) else image)
        if key is not None:
            self._features[key] = f
        return f

    def estimate(self, uav_rgb: np.ndarray, centres: np.ndarray, d: np.ndarray, crops: Sequence, keys: Sequence[int | None] | None = None) -> GeolocEstimate | None:
        """The matcher's pose among the ``settings.crops`` best crops (lowest ``d``), or None where none passes.

        ``uav_rgb``: the frame's network view (the dataset camera); ``centres`` (k, 2) m and ``crops`` the candidates.
        """
        fu = self.matcher.features(uav_rgb)
        best, best_inliers = None, -1
        for j in np.argsort(d)[: self.settings.crops]:
            m = self.matcher.match(fu, self.crop_features(None if keys is None else keys[j], crops[j]))
            got = self.matcher.accept(m)
            if got is not None and m.inliers > best_inliers:
                best, best_inliers = (centres[j], *got), m.inliers
        if best is None:
            return None
        centre, rel, heading, tilt = best
        position = np.array([centre[0] + rel[0], centre[1] + rel[1], rel[2]])
        return GeolocEstimate(
            position, float(heading), float(tilt), self.covariance.copy(), np.ones(5, bool),
            look_point=G.ground_point(position, heading, tilt), look_point_covariance=self.covariance[:2, :2].copy(), source="matcher",
        )  # fmt: skip


CROPS = ("grid", "map")
RING_M = 15.0  #: geoloc.ring_m's default: half the cpu_ hybrid's training jitter (data.sat_jitter_m = 30 m)
#: How a correction weighs its candidates: paper eq. 3's 1/d, or a softmin of the standardised distances (beyond the paper).
WEIGHTS = ("inverse", "softmin")


class Geolocalizer:
    """One correction from a UAV image and a position prior (DESIGN §5).

    Args:
        scene: scene network (distances and the 1/d weights); required.
        camera: camera_hybrid or camera_regression network; None for the scene-only variant.
        loaders: image loaders (size, normalisation) of each network's training data.
        k: candidates per correction (paper: 9).
        max_offset_m: camera variants only (beyond the paper; None = the
            paper): of the k candidates, only those centred within this many
            metres of the search centre, the nearest always. A camera network
            trained on crops at most ``data.sat_jitter_m`` off their look point
            knows nothing of the grid's farther crops (the paper's 3×3 block of
            a 50 m grid reaches 100 m); the scene-only variant keeps all k.
        crops: camera variants only. ``grid``: the database's crops (the
            paper). ``map`` (beyond the paper): k crops cut from ``sat_map``,
            one centred on the search centre and k − 1 on each circle of
            ``ring_m`` about it (one radius or several), each of the database crops' side and size
            (``satellite``: {side_m, size_px}). The scene-only variant always
            uses the grid: its estimate is the crops' weighted centre.
        weights: camera variants: ``inverse`` (paper eq. 3: ``1/d_i``) or
            ``softmin`` (beyond the paper: :func:`~xview.geoloc_math.softmin_weights`
            with ``softmin_tau``): the scene network's distance tells a crop
            centred on the look point from one a few metres off far better than
            ``1/d`` weighs it. The scene-only variant keeps the paper's.
        look_point_from: camera variants: where each candidate's look point
            comes from (:func:`~xview.geoloc_math.weighted_pose`): ``network``
            or ``centres``.
        look_point_min_variance: camera variants: (2,) floors of the look
            point's covariance (m², x and y; None: those of x and y in
            ``min_variance``), for ``fusion.position=look_point``.
        view_interpolation: how each frame comes down to the networks'
            resolution (:func:`network_view`): ``linear`` or ``area``; both
            networks see the same view.
        search_passes: ``crops=map`` only (beyond the paper; 1: one pass):
            each pass after the first cuts its crops about the look point of
            the pass before, so a look point beyond the outer ring is followed
            instead of lost; the last pass gives the estimate.
        surface: camera variants with ``look_point_from="centres"`` (beyond the
            paper; None: flat ground): the height of the surfaces the search
            finds (:class:`SurfaceHeight`). The search is cut about where the
            predicted optical axis meets them, and the look point it finds is
            moved ahead by ``h·tanθ`` to the ground, where the filter's
            ``g(p, ψ, θ)`` lies (:meth:`correct_at`).
        matcher: beyond the paper (None: off): the classical pose on the
            candidates the scene network ranks best (:class:`CropMatcher`),
            taken where it passes its thresholds; the networks' estimate
            elsewhere. Without a camera network (the ``vo_matcher`` variant)
            the crops lie about the predicted look point, and a correction
            with no match is none.
    """

    def __init__(self, db: SatelliteDatabase, scene: SceneModel, scene_loader: ImageLoader, camera: CameraModel | None = None, camera_loader: ImageLoader | None = None, *, k: int = 9, min_variance=None, max_offset_m: float | None = None, frame_camera: dict | None = None, network_camera: dict | None = None, crops: str = "grid", sat_map: SatelliteMap | None = None, ring_m: float | Sequence[float] = RING_M, satellite: dict | None = None, look_point_min_variance=None, weights: str = "inverse", softmin_tau: float = 0.3, look_point_from: str = "network", view_interpolation: str = "area", search_passes: int | None = 1, surface: SurfaceHeight | None = None, matcher: CropMatcher | None = None):
        if not 1 <= k <= len(db):
            raise ConfigError(f"geoloc.k={k}: must be in [1, {len(db)}], the size of the satellite database in {db.folder}")
        if crops not in CROPS:
            raise ConfigError(f"geoloc.crops={crops!r}: use one of {CROPS}")
        if crops == "map" and camera is not None:
            if sat_map is None or satellite is None:
                raise ConfigError("geoloc.crops=map needs the flight's satellite map (satmap.json) and its crops' side and size (flight.json 'satellite')")
            rings = np.atleast_1d(np.asarray(ring_m, dtype=np.float64))
            if k > 1 and not (rings.size and np.all(rings > 0)):
                raise ConfigError(f"geoloc.ring_m={ring_m}: must be > 0 metres (one radius or a list) when geoloc.k > 1")
            if max_offset_m is not None:
                raise ConfigError(f"geoloc.max_offset_m={max_offset_m} selects among the grid's crops; with geoloc.crops=map every crop is cut within geoloc.ring_m of the look point: set one or the other")
            if abs(sat_map.m_per_px - float(satellite["side_m"]) / int(satellite["size_px"])) > 1e-6 * sat_map.m_per_px:
                raise DataError(f"{sat_map.path} has {sat_map.m_per_px:g} m per pixel but the flight's crops {float(satellite['side_m']) / int(satellite['size_px']):g}; regenerate the map (delete satmap.png and satmap.json, rerun `python -m xview.sim.flight`)")
        self.search_passes = checked_search_passes(search_passes, crops)
        if camera is not None:
            SurfaceHeight.check_use(None if surface is None else (surface.height_m if surface.dsm is None else "dsm"), look_point_from)
        self.surface = surface if camera is not None else None  # the scene-only variant's estimate is a camera position, not a look point
        if weights not in WEIGHTS:
            raise ConfigError(f"geoloc.weights={weights!r}: use one of {WEIGHTS}")
        if weights == "softmin" and not softmin_tau > 0:
            raise ConfigError(f"geoloc.softmin_tau={softmin_tau}: must be > 0")
        if look_point_from not in LOOK_POINTS:
            raise ConfigError(f"geoloc.look_point_from={look_point_from!r}: use one of {LOOK_POINTS}")
        view_interpolation_flag(view_interpolation)  # fails before the flight, not at its first correction
        self.view_interpolation = view_interpolation
        self.weights, self.softmin_tau, self.look_point_from = weights, float(softmin_tau), look_point_from
        self.crops, self.sat_map, self.ring_m, self.satellite = crops, sat_map, ring_m, satellite
        self.frame_camera, self.network_camera = frame_camera, network_camera
        self.db, self.scene, self.camera, self.k = db, scene.eval(), camera.eval() if camera is not None else None, k
        self.scene_loader, self.camera_loader = scene_loader, camera_loader or scene_loader
        self.min_variance = min_variance
        if look_point_min_variance is not None and (np.ndim(look_point_min_variance) != 1 or len(look_point_min_variance) != 2 or not all(float(v) > 0 for v in look_point_min_variance)):
            raise ConfigError(f"geoloc.look_point_min_variance={look_point_min_variance}: give two variances > 0 (m², x and y), e.g. [36, 36], or null (the floors of x and y)")
        self.look_point_min_variance = look_point_min_variance
        self._look_floor = {} if look_point_min_variance is None else {"look_point_min_variance": tuple(float(v) for v in look_point_min_variance)}
        if max_offset_m is not None and not max_offset_m > 0:
            raise ConfigError(f"geoloc.max_offset_m={max_offset_m}: must be > 0 metres, or null (all k candidates, the paper)")
        self.max_offset_m = max_offset_m
        self.matcher = matcher
        self._scene_codes: dict[int, torch.Tensor] = {}
        self._camera_codes: dict[int, dict[str, torch.Tensor]] = {}

    # -- satellite codes, once per crop ---------------------------------------------
    @torch.no_grad()
    def _codes(self, idx: np.ndarray) -> tuple[torch.Tensor, dict[str, torch.Tensor] | None]:
        """The scene features (k, …) and camera codes {name: (k, …)} of database crops ``idx``, computed on first use."""
        new = [int(i) for i in idx if int(i) not in self._scene_codes]
        if new:
            scene = self.scene.sat_features(torch.stack([self.scene_loader(self.db.paths[i]) for i in new]))
            for j, i in enumerate(new):
                self._scene_codes[i] = scene[j]
            if self.camera is not None:
                code = self.camera.encode_sat(torch.stack([self.camera_loader(self.db.paths[i]) for i in new]))
                for j, i in enumerate(new):
                    self._camera_codes[i] = {n: v[j] for n, v in code.items()}
        scene = torch.stack([self._scene_codes[int(i)] for i in idx])
        if self.camera is None:
            return scene, None
        return scene, {n: torch.stack([self._camera_codes[int(i)][n] for i in idx]) for n in self._camera_codes[int(idx[0])]}

    def search_centre(self, state: np.ndarray) -> np.ndarray:
        """Where to look for the k crops (DESIGN §5): the predicted look point ``g(p, ψ, θ)`` for the camera
        variants, whose networks were trained on crops centred there; the predicted position ``p`` for the
        scene-only variant (the paper's "near the predicted pose").

        Args:
            state: (≥ 5,) the filter's (x, y, z, ψ, θ, …): metres, world frame; degrees.
        """
        state = np.asarray(state, dtype=np.float64)
        if self.camera is None and self.matcher is None:
            return state[:2].copy()
        g, shift = self._ground_and_shift(state)
        return g if shift is None else g - shift

    def _ground_and_shift(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The predicted look point g of ``state`` and, with a ``surface``, how much nearer the camera its axis meets
        the surfaces there (:func:`surface_shift`, the height read at g); None on flat ground."""
        g = G.ground_point(state[:3], state[3], state[4])
        return g, None if self.surface is None else surface_shift(state, self.surface(g))

    @torch.no_grad()
    def correct_at(self, uav_rgb: np.ndarray, state: np.ndarray) -> GeolocEstimate | None:
        """One correction from the filter's predicted ``state`` (x, y, z, ψ, θ, …): :meth:`correct` about its
        :meth:`search_centre`; with a ``surface``, the look point found by the networks' search is moved back to the
        ground, ``h·tanθ`` ahead along the predicted heading, by the shift the search centre took (a matcher's pose
        is on the ground already)."""
        state = np.asarray(state, dtype=np.float64)
        if self.camera is None:
            return self.correct(uav_rgb, self.search_centre(state))
        g, shift = self._ground_and_shift(state)
        if shift is None:
            return self.correct(uav_rgb, g)
        estimate = self.correct(uav_rgb, g - shift)
        return estimate if estimate.look_point is None or estimate.source == "matcher" else replace(estimate, look_point=estimate.look_point + shift)

    def network_view(self, frame: np.ndarray) -> np.ndarray:
        """What the networks see of a flight frame (:func:`network_view`, ``geoloc.view_interpolation``)."""
        if self.frame_camera is None or self.network_camera is None:
            return frame
        return network_view(frame, self.frame_camera, self.network_camera, self.view_interpolation)

    @property
    def encoded_crops(self) -> int:
        """How many database crops have been through the satellite branches so far."""
        return len(self._scene_codes)

    # -- one correction ------------------------------------------------------------
    def candidates(self, prior_xy: np.ndarray) -> np.ndarray:
        """Indices of the database crops a correction uses: the k nearest to ``prior_xy``, nearest first, within ``max_offset_m`` (camera variants)."""
        prior_xy = np.asarray(prior_xy, float)[:2]
        idx = nearest_satellites(self.db.centres, prior_xy, self.k)
        if self.camera is None or self.max_offset_m is None:
            return idx
        near = np.linalg.norm(self.db.centres[idx] - prior_xy, axis=1) <= self.max_offset_m
        near[0] = True
        return idx[near]

    @property
    def uses_map(self) -> bool:
        """Whether the corrections cut their crops from the satellite map (``geoloc.crops=map``, camera variants)."""
        return self.crops == "map" and self.camera is not None

    def map_centres(self, prior_xy: np.ndarray) -> np.ndarray:
        """Centres (1 + (k − 1)·rings, 2) of the crops cut from the map: ``prior_xy`` and k − 1 on each ring about it (:func:`ring_centres`), each kept inside the map."""
        side = float(self.satellite["side_m"])
        return np.array([self.sat_map.clamp(c, side) for c in ring_centres(prior_xy, self.k, self.ring_m)])

    def _map_crops(self, centres: np.ndarray) -> list[np.ndarray]:
        return [self.sat_map.crop(c, float(self.satellite["side_m"]), int(self.satellite["size_px"])) for c in centres]

    @torch.no_grad()
    def correct(self, uav_rgb: np.ndarray, prior_xy: np.ndarray) -> GeolocEstimate:
        """The weighted pose of the k candidate crops about ``prior_xy`` (database crops: satellite codes computed once per crop)."""
        uav_rgb = self.network_view(uav_rgb)
        f_uav = self.scene.uav_features(self.scene_loader.tensor(uav_rgb)[None])
        if not self.uses_map:
            idx = self.candidates(prior_xy)
            centres = self.db.centres[idx]
            sat_scene, sat_camera = self._codes(idx)
            d = self.scene.distance(f_uav, sat_scene).numpy()
            if self.matcher is not None:
                matched = self.matcher.estimate(uav_rgb, centres, d, [lambda i=int(i): read_image(self.db.paths[i]) for i in idx], [int(i) for i in idx])
                if matched is not None or self.camera is None:
                    return matched
            if self.camera is None:
                return scene_only_pose(centres, d, **self._floor())
            out = self.camera.decode(self.camera.encode_uav(self.camera_loader.tensor(uav_rgb)[None]), sat_camera)
            return self._estimate(centres, d, out)
        code_uav = self.camera.encode_uav(self.camera_loader.tensor(uav_rgb)[None])
        for _ in range(self.search_passes):  # each pass about the look point of the one before
            centres = self.map_centres(prior_xy)
            crops = self._map_crops(centres)
            sat_scene = self.scene.sat_features(torch.stack([self.scene_loader.tensor(c) for c in crops]))
            sat_camera = self.camera.encode_sat(torch.stack([self.camera_loader.tensor(c) for c in crops]))
            d = self.scene.distance(f_uav, sat_scene).numpy()
            estimate = self._estimate(centres, d, self.camera.decode(code_uav, sat_camera))
            prior_xy = estimate.look_point
        if self.matcher is not None:
            matched = self.matcher.estimate(uav_rgb, centres, d, crops)
            if matched is not None:
                return matched
        return estimate

    @torch.no_grad()
    def correct_naive(self, uav_rgb: np.ndarray, prior_xy: np.ndarray) -> GeolocEstimate:
        """The same correction with every pair through both full networks (the paper's way)."""
        uav_rgb = self.network_view(uav_rgb)
        if self.uses_map:
            for _ in range(self.search_passes - 1):  # the passes before the last, as correct() runs them
                centres = self.map_centres(prior_xy)
                prior_xy = self._naive_estimate(uav_rgb, centres, self._map_crops(centres)).look_point
            centres = self.map_centres(prior_xy)
            crops = self._map_crops(centres)
        else:
            idx = self.candidates(prior_xy)
            centres = self.db.centres[idx]
            crops = [read_image(self.db.paths[i]) for i in idx]
        return self._naive_estimate(uav_rgb, centres, crops)

    def _naive_estimate(self, uav_rgb: np.ndarray, centres: np.ndarray, crops: list[np.ndarray]) -> GeolocEstimate:
        """:meth:`correct_naive` on given crops: every pair through both full networks."""
        sats = torch.stack([self.scene_loader.tensor(c) for c in crops])
        uav = self.scene_loader.tensor(uav_rgb)[None].expand(len(crops), -1, -1, -1)
        d = self.scene(uav, sats).numpy()
        if self.camera is None:
            return scene_only_pose(centres, d, **self._floor())
        sats_c = torch.stack([self.camera_loader.tensor(c) for c in crops])
        uav_c = self.camera_loader.tensor(uav_rgb)[None].expand(len(crops), -1, -1, -1)
        return self._estimate(centres, d, self.camera(uav_c, sats_c))

    def _estimate(self, centres: np.ndarray, d: np.ndarray, out: dict) -> GeolocEstimate:
        rel, heading, tilt = (t.double().numpy() for t in self.camera.pose(out))
        w = softmin_weights(d, self.softmin_tau) if self.weights == "softmin" else None
        return weighted_pose(centres, rel, heading, tilt, d, **self._floor(), **self._look_floor, weights=w, look_point_from=self.look_point_from)

    def _floor(self) -> dict:
        return {} if self.min_variance is None else {"min_variance": tuple(self.min_variance)}


@dataclass(frozen=True)
class RelocalizeSettings:
    """``fusion.relocalize`` (beyond the paper; None: off): when the filter says it is lost, and how it finds itself again."""

    candidates: int = 10  # the database crops the scene network ranks best over the whole database, verified by the camera network
    agree_m: float = 60.0  # the estimates whose look points lie within this of the best-ranked one's are pooled
    lost_chi2: float = 30.0  # a correction whose squared Mahalanobis innovation exceeds this is a strike ...
    lost_after: int = 3  # ... and this many strikes in a row say the filter is lost
    lost_sigma_m: float = 50.0  # so does a horizontal sigma of the filter past this (the search radius of a correction)
    reset_sigma: tuple[float, ...] = (15.0, 15.0, 10.0, 10.0, 5.0, 5.0)  # the filter's sigma after a re-localization: x, y, z m; heading, tilt, roll deg

    @classmethod
    def from_config(cls, cfg: Any) -> "RelocalizeSettings | None":
        if not cfg:
            return None
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"fusion.relocalize: unknown keys {unknown}; its keys are {sorted(known)}")
        d = cls()
        out = cls(
            candidates=whole_number("fusion.relocalize.candidates", cfg.get("candidates", d.candidates), "the best crops the camera network verifies"),
            agree_m=float(cfg.get("agree_m", d.agree_m)), lost_chi2=float(cfg.get("lost_chi2", d.lost_chi2)),
            lost_after=whole_number("fusion.relocalize.lost_after", cfg.get("lost_after", d.lost_after), "strikes in a row"),
            lost_sigma_m=float(cfg.get("lost_sigma_m", d.lost_sigma_m)), reset_sigma=tuple(float(v) for v in cfg.get("reset_sigma", d.reset_sigma)),
        )  # fmt: skip
        if not (out.agree_m > 0 and out.lost_chi2 > 0 and out.lost_sigma_m > 0) or len(out.reset_sigma) != 6 or not all(v > 0 for v in out.reset_sigma):
            raise ConfigError(f"fusion.relocalize={dict(cfg)}: agree_m, lost_chi2 and lost_sigma_m must be > 0, reset_sigma six sigmas > 0 (x, y, z m; heading, tilt, roll deg)")
        return out


class Relocalizer:
    """Wide-area re-localization (beyond the paper): where the filter is lost, the scene network ranks every crop of
    the database against the frame, the camera network estimates the pose on the ``candidates`` best, and the
    estimates whose look points agree with the best-ranked one's (``agree_m``) are pooled into a pose the filter
    restarts from. The database's scene codes are computed once, on the first call.
    """

    def __init__(self, geolocalizer: Geolocalizer, settings: RelocalizeSettings):
        if geolocalizer.camera is None:
            raise ConfigError("fusion.relocalize needs a camera network to verify the scene network's candidates: a vo_hybrid or vo_regression variant")
        self.g, self.settings = geolocalizer, settings

    @torch.no_grad()
    def __call__(self, uav_rgb: np.ndarray) -> GeolocEstimate:
        g = self.g
        view = g.network_view(uav_rgb)
        everything = np.arange(len(g.db))
        scene_codes, _ = g._codes(everything)
        d = g.scene.distance(g.scene.uav_features(g.scene_loader.tensor(view)[None]), scene_codes).numpy()
        best = np.argsort(d)[: min(self.settings.candidates, len(d))]
        _, camera_codes = g._codes(best)
        out = g.camera.decode(g.camera.encode_uav(g.camera_loader.tensor(view)[None]), camera_codes)
        rel, heading, tilt = (t.double().numpy() for t in g.camera.pose(out))
        centres = g.db.centres[best]
        looks = centres + G.look_point_offset(rel, heading, tilt)
        agree = np.linalg.norm(looks - looks[0], axis=1) <= self.settings.agree_m
        return weighted_pose(centres[agree], rel[agree], heading[agree], tilt[agree], d[best][agree], **g._floor())
