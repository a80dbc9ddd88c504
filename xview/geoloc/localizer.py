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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from xview import geometry as G
from xview.data.datasets import ImageLoader
from xview.data.views import network_view, view_interpolation_flag
from xview.errors import ConfigError, DataError, refuse_unknown_keys, whole_number
from xview.geoloc.calibration import NetworkBias
from xview.geoloc.database import SatelliteDatabase, SatelliteMap, ring_centres
from xview.geoloc.estimate import (
    LOOK_POINTS,
    GeolocEstimate,
    nearest_satellites,
    scene_only_pose,
    scene_search_pose,
    softmin_weights,
    weighted_pose,
)
from xview.geoloc.matcher import CropMatcher
from xview.geoloc.surface import SurfaceHeight, surface_shift
from xview.io import read_image
from xview.models.camera import CameraModel
from xview.models.scene import SceneModel

log = logging.getLogger(__name__)

VARIANTS = ("vo", "vo_scene", "vo_matcher", "vo_regression", "vo_hybrid", "vo_oracle")


def checked_search_passes(passes: Any, crops: str) -> int:
    """``geoloc.search_passes`` (None: 1), or a ConfigError naming the key: a whole number ≥ 1, above 1 only with ``crops=map``."""
    passes = whole_number("geoloc.search_passes", 1 if passes is None else passes, "1: one pass")
    if passes > 1 and crops != "map":
        raise ConfigError(f"geoloc.search_passes={passes} re-centres crops cut from the map: it needs geoloc.crops=map")
    return passes


CROPS = ("grid", "map")


RING_M = 15.0  #: geoloc.ring_m's default: half the cpu_ hybrid's training jitter (data.sat_jitter_m = 30 m)


#: What the scene-only variant (vo_scene) estimates: ``paper``, the camera position from the k database crops nearest the
#: predicted position (1/d); ``search`` (beyond the paper), the look point from the crops a camera variant's search cuts
#: about the predicted look point, weighed as it weighs them.
SCENE_ONLY = ("paper", "search")


#: How a correction weighs its candidates: paper eq. 3's 1/d, or a softmin of the standardised distances (beyond the paper).
WEIGHTS = ("inverse", "softmin")


def config_value(cfg: Mapping[str, Any], name: str, default):
    """``cfg[name]``, or ``default`` where absent or null (a config written before the key existed)."""
    value = cfg.get(name)
    return default if value is None else value


def ring_m(geoloc_cfg: Mapping[str, Any]) -> float | list[float]:
    """``geoloc.ring_m`` (one radius or a list), its default where absent or null."""
    value = geoloc_cfg.get("ring_m")
    if value is None:
        return RING_M
    return float(value) if np.ndim(value) == 0 else [float(v) for v in value]


#: Every key of the ``geoloc`` config group (conf/flight.yaml): :func:`check_geoloc_keys` refuses any other.
GEOLOC_KEYS = frozenset(
    {
        "k", "min_variance", "max_offset_m", "crops", "ring_m", "weights", "softmin_tau", "look_point_from", "view_interpolation",
        "search_passes", "look_point_min_variance", "surface_height_m", "surface_window_m", "dem", "matcher", "matcher_crops",
        "matcher_min_inliers", "matcher_max_error_px", "matcher_confirm_min_inliers", "matcher_confirm_heading_deg", "matcher_confirm_m",
        "matcher_max_roll_deg", "matcher_sigma", "scene_only", "network_min_variance", "network_bias",
    }
)  # fmt: skip


def check_geoloc_keys(geoloc: Mapping[str, Any]) -> None:
    """A key of ``geoloc`` that the group does not have is a ConfigError naming it (a misspelt key would run without it)."""
    refuse_unknown_keys("geoloc", geoloc, GEOLOC_KEYS, "conf/flight.yaml")


@dataclass(frozen=True)
class LocalizerSettings:
    """The ``geoloc`` keys of one correction (the geoloc group of conf/flight.yaml; :class:`Geolocalizer` says what each does)."""

    k: int = 9
    min_variance: Sequence[float] | None = None
    max_offset_m: float | None = None
    crops: str = "grid"
    ring_m: float | Sequence[float] = RING_M
    look_point_min_variance: Sequence[float] | None = None
    weights: str = "inverse"
    softmin_tau: float = 0.3
    look_point_from: str = "network"
    view_interpolation: str = "area"
    search_passes: int | None = 1
    scene_only: str = "paper"

    def scene_searches(self, has_camera: bool, has_matcher: bool) -> bool:
        """Whether a variant searches as the scene-only one does with ``scene_only=search``: no camera network, no matcher."""
        return not has_camera and not has_matcher and self.scene_only == "search"

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "LocalizerSettings":
        """From a ``geoloc`` config node; a key absent or null keeps its default (a config written before the key existed),
        except those whose null means something (min_variance, max_offset_m, look_point_min_variance, search_passes)."""
        key = lambda name, default: config_value(cfg, name, default)  # noqa: E731
        return cls(
            k=int(cfg["k"]),
            min_variance=cfg.get("min_variance"),
            max_offset_m=cfg.get("max_offset_m"),
            crops=str(cfg.get("crops", "grid")),
            ring_m=ring_m(cfg),
            look_point_min_variance=cfg.get("look_point_min_variance"),
            weights=key("weights", "inverse"),
            softmin_tau=float(key("softmin_tau", 0.3)),
            look_point_from=key("look_point_from", "network"),
            view_interpolation=str(key("view_interpolation", "area")),
            search_passes=cfg.get("search_passes"),
            scene_only=str(key("scene_only", "paper")),
        )


@dataclass(frozen=True)
class FlightContext:
    """What a flight's folder says that a correction needs: its frames' and the networks' cameras (flight.json), its map
    (satmap.json, for ``crops=map``) and its crops' side and size."""

    frame_camera: dict | None = None
    network_camera: dict | None = None
    sat_map: SatelliteMap | None = None
    satellite: dict | None = None


class Geolocalizer:
    """One correction from a UAV image and a position prior (DESIGN §5).

    Args:
        scene: scene network (distances and the 1/d weights); required.
        camera: camera_hybrid or camera_regression network; None for the scene-only variant.
        loaders: image loaders (size, normalisation) of each network's training data.
        settings: the ``geoloc`` keys (:class:`LocalizerSettings`), each checked here against the database and the networks:
        flight: what the flight's folder says of its cameras, map and crops (:class:`FlightContext`).

    The settings:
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
            uses the grid (with ``scene_only=paper``): its estimate is the crops' weighted centre.
        weights: camera variants: ``inverse`` (paper eq. 3: ``1/d_i``) or
            ``softmin`` (beyond the paper: :func:`~xview.geoloc.estimate.softmin_weights`
            with ``softmin_tau``): the scene network's distance tells a crop
            centred on the look point from one a few metres off far better than
            ``1/d`` weighs it. The scene-only variant keeps the paper's.
        look_point_from: camera variants: where each candidate's look point
            comes from (:func:`~xview.geoloc.estimate.weighted_pose`): ``network``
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
        scene_only: what the scene-only variant estimates (:data:`SCENE_ONLY`).
            ``paper``: the camera position, the ``1/d``-weighted centre of the
            k database crops nearest the predicted position. ``search``
            (beyond the paper; needs ``crops=map``): the look point, the
            weighted centre of the crops a camera variant's search cuts about
            the predicted look point (its rings, ``weights``, surface and
            ``look_point_min_variance``), as that search's look point is with
            ``look_point_from=centres``; the camera position is it less the
            predicted look offset (:meth:`correct_at`). The scene network
            matched crops centred on the look point, not below the camera.
        surface: camera variants and ``scene_only=search`` with ``look_point_from="centres"`` (beyond the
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

    def __init__(
        self,
        db: SatelliteDatabase,
        scene: SceneModel,
        scene_loader: ImageLoader,
        camera: CameraModel | None = None,
        camera_loader: ImageLoader | None = None,
        settings: LocalizerSettings | None = None,
        *,
        flight: FlightContext | None = None,
        surface: SurfaceHeight | None = None,
        matcher: CropMatcher | None = None,
        bias: NetworkBias | None = None,
    ):
        s = LocalizerSettings() if settings is None else settings
        fc = FlightContext() if flight is None else flight
        k, min_variance, max_offset_m, crops, ring_m = s.k, s.min_variance, s.max_offset_m, s.crops, s.ring_m
        look_point_min_variance, weights, softmin_tau, look_point_from = s.look_point_min_variance, s.weights, s.softmin_tau, s.look_point_from
        view_interpolation, search_passes = s.view_interpolation, s.search_passes
        frame_camera, network_camera, sat_map, satellite = fc.frame_camera, fc.network_camera, fc.sat_map, fc.satellite
        self.settings = s
        if not 1 <= k <= len(db):
            raise ConfigError(f"geoloc.k={k}: must be in [1, {len(db)}], the size of the satellite database in {db.folder}")
        if crops not in CROPS:
            raise ConfigError(f"geoloc.crops={crops!r}: use one of {CROPS}")
        if s.scene_only not in SCENE_ONLY:
            raise ConfigError(f"geoloc.scene_only={s.scene_only!r}: use one of {SCENE_ONLY}")
        self.scene_search = s.scene_searches(camera is not None, matcher is not None)
        if self.scene_search and crops != "map":
            raise ConfigError("geoloc.scene_only=search cuts the scene-only variant's crops from the flight's map: set geoloc.crops=map, or scene_only=paper")
        if crops == "map" and (camera is not None or self.scene_search):
            if sat_map is None or satellite is None:
                raise ConfigError("geoloc.crops=map needs the flight's satellite map (satmap.json) and its crops' side and size (flight.json 'satellite')")
            rings = np.atleast_1d(np.asarray(ring_m, dtype=np.float64))
            if k > 1 and not (rings.size and np.all(rings > 0)):
                raise ConfigError(f"geoloc.ring_m={ring_m}: must be > 0 metres (one radius or a list) when geoloc.k > 1")
            if max_offset_m is not None:
                raise ConfigError(
                    f"geoloc.max_offset_m={max_offset_m} selects among the grid's crops; "
                    "with geoloc.crops=map every crop is cut within geoloc.ring_m of the look point: set one or the other"
                )
            if abs(sat_map.m_per_px - float(satellite["side_m"]) / int(satellite["size_px"])) > 1e-6 * sat_map.m_per_px:
                raise DataError(
                    f"{sat_map.path} has {sat_map.m_per_px:g} m per pixel but "
                    f"the flight's crops {float(satellite['side_m']) / int(satellite['size_px']):g}; "
                    "regenerate the map (delete satmap.png and satmap.json, rerun `python -m xview.sim.flight`)"
                )
        self.search_passes = checked_search_passes(search_passes, crops)
        if camera is not None:
            SurfaceHeight.check_use(None if surface is None else (surface.height_m if surface.dsm is None else "dsm"), look_point_from)
        searches = camera is not None or self.scene_search  # the paper's scene-only estimate is a camera position, not a look point
        self.surface = surface if searches else None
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
        if look_point_min_variance is not None and (
            np.ndim(look_point_min_variance) != 1 or len(look_point_min_variance) != 2 or not all(float(v) > 0 for v in look_point_min_variance)
        ):
            raise ConfigError(
                f"geoloc.look_point_min_variance={look_point_min_variance}: give two variances > 0 (m², x and y), "
                "e.g. [36, 36], or null (the floors of x and y)"
            )
        self.look_point_min_variance = look_point_min_variance
        self._look_floor = {} if look_point_min_variance is None else {"look_point_min_variance": tuple(float(v) for v in look_point_min_variance)}
        if max_offset_m is not None and not max_offset_m > 0:
            raise ConfigError(f"geoloc.max_offset_m={max_offset_m}: must be > 0 metres, or null (all k candidates, the paper)")
        self.max_offset_m = max_offset_m
        self.matcher = matcher
        if bias is not None and camera is None:
            raise ConfigError("geoloc.network_bias: the biases of a camera network, given to a variant without one")
        self.bias = bias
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
        if self.camera is None and self.matcher is None and not self.scene_search:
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
        if self.camera is None and not self.scene_search:
            return self.correct(uav_rgb, self.search_centre(state))
        g, shift = self._ground_and_shift(state)
        estimate = self.correct(uav_rgb, g if shift is None else g - shift)
        if shift is not None and estimate.look_point is not None and estimate.source != "matcher":
            estimate = replace(estimate, look_point=estimate.look_point + shift)
        if self.scene_search:  # the camera lies the predicted look offset short of the look point found
            estimate = replace(estimate, position=np.array([*(estimate.look_point - (g - state[:2])), np.nan]))
        return estimate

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
        return self.crops == "map" and (self.camera is not None or self.scene_search)

    def map_centres(self, prior_xy: np.ndarray) -> np.ndarray:
        """Centres (1 + (k − 1)·rings, 2) of the crops cut from the map: ``prior_xy`` and k − 1 on each ring about it (:func:`ring_centres`),
        each kept inside the map."""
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
            estimate = None
            if self.camera is not None:
                estimate = self._estimate(centres, d, self.camera.decode(self.camera.encode_uav(self.camera_loader.tensor(uav_rgb)[None]), sat_camera))
            if self.matcher is not None:
                reader = [lambda i=int(i): read_image(self.db.paths[i]) for i in idx]
                matched = self.matcher.estimate(uav_rgb, centres, d, reader, [int(i) for i in idx], network=estimate)
                if matched is not None or self.camera is None:
                    return matched
            return scene_only_pose(centres, d, **self._floor()) if estimate is None else estimate
        if self.camera is None:  # scene_only=search: the crops about the look point, weighed by the scene network alone
            centres = self.map_centres(prior_xy)
            sat_scene = self.scene.sat_features(torch.stack([self.scene_loader.tensor(c) for c in self._map_crops(centres)]))
            d = self.scene.distance(f_uav, sat_scene).numpy()
            return scene_search_pose(centres, d, self._weights(d), self._look_floors())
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
            matched = self.matcher.estimate(uav_rgb, centres, d, crops, network=estimate)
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
            return scene_search_pose(centres, d, self._weights(d), self._look_floors()) if self.scene_search else scene_only_pose(centres, d, **self._floor())
        sats_c = torch.stack([self.camera_loader.tensor(c) for c in crops])
        uav_c = self.camera_loader.tensor(uav_rgb)[None].expand(len(crops), -1, -1, -1)
        return self._estimate(centres, d, self.camera(uav_c, sats_c))

    def camera_pose(self, out: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera network's poses from its outputs: positions relative to the crops (k, 3) m, headings and tilts (k,)
        deg, with its ``bias`` (``geoloc.network_bias``, fitted on validation pairs) taken off the altitude and tilt."""
        rel, heading, tilt = (t.double().numpy() for t in self.camera.pose(out))
        if self.bias is not None:
            rel, tilt = self.bias.apply(rel, tilt)
        return rel, heading, tilt

    def _estimate(self, centres: np.ndarray, d: np.ndarray, out: dict) -> GeolocEstimate:
        rel, heading, tilt = self.camera_pose(out)
        w = self._weights(d)
        return weighted_pose(centres, rel, heading, tilt, d, **self._floor(), **self._look_floor, weights=w, look_point_from=self.look_point_from)

    def _weights(self, d: np.ndarray) -> np.ndarray | None:
        """The candidates' weights (``geoloc.weights``): a softmin of the scene distances ``d``, or None for paper eq. 3's 1/d."""
        return softmin_weights(d, self.softmin_tau) if self.weights == "softmin" else None

    def _look_floors(self) -> tuple[float, float]:
        """The look point's variance floors: ``look_point_min_variance``, else those of x and y in ``min_variance`` (else 1 m²)."""
        floors = self._look_floor.get("look_point_min_variance") or (tuple(self.min_variance[:2]) if self.min_variance is not None else (1.0, 1.0))
        return tuple(float(v) for v in floors)

    def _floor(self) -> dict:
        return {} if self.min_variance is None else {"min_variance": tuple(self.min_variance)}
