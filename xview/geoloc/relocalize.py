"""Wide-area re-localization: the whole database ranked, the best candidates verified (fusion.relocalize)."""

from __future__ import annotations

import hashlib
import io
import logging
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xview import geometry as G
from xview.errors import ConfigError, whole_number
from xview.geoloc.estimate import (
    GeolocEstimate,
    weighted_pose,
)
from xview.geoloc.localizer import Geolocalizer
from xview.io import atomic_write_bytes

log = logging.getLogger(__name__)


POOLS = ("best", "consensus")


#: How a confirmation chain carries its re-localizations (``fusion.relocalize.confirm_along``).
CONFIRM_ALONG = ("filter", "fix")

#: Where a restarted filter's tilt and roll come from (``fusion.relocalize.attitude``).
ATTITUDES = ("filter", "found")


@dataclass(frozen=True)
class RelocalizeSettings:
    """``fusion.relocalize`` (beyond the paper; None: off): when the filter says it is lost, and how it finds itself again."""

    candidates: int = 10  # the database crops the scene network ranks best over the whole database, verified by the camera network
    agree_m: float = 60.0  # the estimates whose look points lie within this of the best-ranked one's are pooled
    lost_chi2: float = 30.0  # a correction whose squared Mahalanobis innovation exceeds this is a strike ...
    lost_after: int = 3  # ... and this many strikes in a row say the filter is lost
    lost_sigma_m: float = 50.0  # so does a horizontal sigma of the filter past this (the search radius of a correction)
    reset_sigma: tuple[float, ...] = (15.0, 15.0, 10.0, 10.0, 5.0, 5.0)  # the filter's sigma after a re-localization: x, y, z m; heading, tilt, roll deg
    confirm: int = 1  # the filter restarts once this many re-localizations in a row agree, each carried by the VO to the next (1: the first)
    confirm_m: float = 50.0  # ... within this (m, horizontally)
    pool: str = "best"  # best: the estimates that agree with the best-ranked candidate's look point; consensus: the largest such group
    max_jump_m: float | None = None  # a filter lost in flight restarts only within this of where the VO has carried it (None: anywhere)
    max_turn_deg: float | None = None  # ... and only with a heading within this of the filter's, which its VO has carried too (None: any)
    keep_within_m: float | None = None  # lost in flight, a re-localization within this of the filter ends the episode but keeps the filter's
    #   pose: the filter was where it is found, the corrections were wrong (None: every re-localization restarts the filter)
    lost_agree_m: float | None = None  # strikes count in a row only while their horizontal innovations agree within this (m; None: any)
    confirm_gap_s: float = 0.0  # the re-localizations a confirmation chains lie at least this far apart in flight time (s; 0: every correction)
    agree_deg: float | None = None  # pooled estimates must also agree in heading within this (deg; None: any): one place seen at two headings is two groups
    hold_after: int = 0  # a kidnapped start's re-localization bounds later ones by max_jump_m only once this many corrections in a row held (0: at once)
    grid_m: float | None = None  # rank crops cut from the map (geoloc.crops=map) every grid_m metres, indexed before the flight (None: the database's)
    confirm_along: str = "filter"  # how an earlier re-localization of a chain is carried to the next: filter = by the filter's own predicted
    #   motion (its heading, unknown while lost, turns it); fix = by the VO's motion turned to that re-localization's own heading
    start_confirm_gap_s: float | None = None  # lost from the start (a kidnapped start): confirm_gap_s then (None: confirm_gap_s) ...
    start_confirm_along: str | None = None  # ... and confirm_along then (None: confirm_along): a filter that never knew its heading carries
    #   a chain best along each re-localization's own (fix), and a look-alike seen from consecutive frames confirms itself unless spaced
    attitude: str = "filter"  # the restarted filter's tilt and roll: filter = its own (the VO's), the tilt re-localized only where
    #   fusion.components takes the tilt; found = the camera network's tilt and a level roll (before 2026-12-24)

    @classmethod
    def from_config(cls, cfg: Any) -> "RelocalizeSettings | None":
        """``fusion.relocalize`` checked (None where null or empty): each key converted by its kind, and each bound named."""
        if not cfg:
            return None
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"fusion.relocalize: unknown keys {unknown}; its keys are {sorted(known)}")
        counts = {
            "candidates": ("the best crops the camera network verifies", 1),
            "lost_after": ("strikes in a row", 1),
            "confirm": ("re-localizations in a row that must agree, 1 or more", 1),
            "hold_after": ("corrections in a row, 0 for none", 0),
        }
        values: dict[str, Any] = {}
        for key, value in dict(cfg).items():
            if key in counts:
                values[key] = whole_number(f"fusion.relocalize.{key}", value, counts[key][0], minimum=counts[key][1])
            elif key == "reset_sigma":
                values[key] = tuple(float(v) for v in value)
            elif value is None or key in _CHOICES:  # a choice (a name); null where that key allows it (checked below)
                values[key] = None if value is None else str(value)
            else:
                try:
                    values[key] = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(f"fusion.relocalize.{key}={value!r}: give a number ({_BOUNDS[key][1]})") from None
        out = cls(**values)
        for key, (ok, what) in _BOUNDS.items():
            v, nullable = getattr(out, key), cls.__dataclass_fields__[key].default is None
            if not ((v is None and nullable) or (v is not None and ok(v))):
                raise ConfigError(f"fusion.relocalize.{key}={v!r}: must be {what}" + (" or null" if nullable else ""))
        if len(out.reset_sigma) != 6 or not all(v > 0 for v in out.reset_sigma):
            raise ConfigError(f"fusion.relocalize.reset_sigma={list(out.reset_sigma)}: six sigmas > 0 (x, y, z m; heading, tilt, roll deg)")
        for key, choices in _CHOICES.items():
            v = getattr(out, key)
            if not (v in choices or (v is None and cls.__dataclass_fields__[key].default is None)):
                raise ConfigError(f"fusion.relocalize.{key}={v!r}: use one of {list(choices)}")
        return out


#: The number keys of :class:`RelocalizeSettings` and their bounds: (whether a value is allowed, what it must be).
_BOUNDS = {
    **{k: (lambda v: v > 0, "> 0") for k in ("agree_m", "lost_chi2", "lost_sigma_m", "confirm_m", "max_jump_m", "lost_agree_m", "grid_m", "keep_within_m")},
    **{k: (lambda v: v >= 0, ">= 0") for k in ("confirm_gap_s", "start_confirm_gap_s")},
    **{k: (lambda v: 0 < v <= 180, "in (0, 180]") for k in ("agree_deg", "max_turn_deg")},
}
#: The choice keys of :class:`RelocalizeSettings` and their values.
_CHOICES = {"pool": POOLS, "confirm_along": CONFIRM_ALONG, "start_confirm_along": CONFIRM_ALONG, "attitude": ATTITUDES}


class Relocalizer:
    """Wide-area re-localization (beyond the paper): where the filter is lost, the scene network ranks every crop of
    the database against the frame, the camera network estimates the pose on the ``candidates`` best, and the
    estimates whose look points agree with the best-ranked one's (``agree_m``), and with ``agree_deg`` whose headings
    agree too, are pooled into a pose the filter restarts from. The database's scene codes are computed once, on the first call.
    """

    def __init__(self, geolocalizer: Geolocalizer, settings: RelocalizeSettings):
        if geolocalizer.camera is None:
            raise ConfigError("fusion.relocalize needs a camera network to verify the scene network's candidates: a vo_hybrid or vo_regression variant")
        self.g, self.settings = geolocalizer, settings
        self.grid: tuple[np.ndarray, torch.Tensor] | None = None  # grid_m: the map crops' centres (n, 2) and scene codes
        if settings.grid_m is not None:
            if geolocalizer.sat_map is None or not geolocalizer.satellite:
                raise ConfigError(
                    f"fusion.relocalize.grid_m={settings.grid_m:g} cuts its crops from the flight's map: "
                    "set geoloc.crops=map, or grid_m=null (the database's crops)"
                )
            self.grid = map_index(geolocalizer, settings.grid_m)

    @torch.no_grad()
    def candidates(self, uav_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The ``candidates`` crops the scene network ranks best for a frame, best first, and the camera network's pose on
        each: centres (k, 2) m, scene distances (k,), positions relative to the centres (k, 3) m, headings and tilts (k,) deg."""
        g = self.g
        view = g.network_view(uav_rgb)
        f_uav = g.scene.uav_features(g.scene_loader.tensor(view)[None])
        d = (g.scene.distance(f_uav, g._codes(np.arange(len(g.db)))[0]) if self.grid is None else g.scene.index_distance(f_uav, self.grid[1])).numpy()
        best = np.argsort(d)[: min(self.settings.candidates, len(d))]
        if self.grid is None:
            centres, camera_codes = g.db.centres[best], g._codes(best)[1]
        else:
            centres = self.grid[0][best]
            camera_codes = g.camera.encode_sat(torch.stack([g.camera_loader.tensor(c) for c in g._map_crops(centres)]))
        out = g.camera.decode(g.camera.encode_uav(g.camera_loader.tensor(view)[None]), camera_codes)
        rel, heading, tilt = g.camera_pose(out)
        return centres, d[best], rel, heading, tilt

    def __call__(self, uav_rgb: np.ndarray) -> GeolocEstimate:
        centres, d, rel, heading, tilt = self.candidates(uav_rgb)
        looks = centres + G.look_point_offset(rel, heading, tilt)
        agree = pooled_candidates(looks, heading, self.settings)
        return weighted_pose(centres[agree], rel[agree], heading[agree], tilt[agree], d[agree], **self.g._floor())


#: Map indexes built this process, oldest first: (the map's, grid_m, crop side and size, the scene network's and its loader's
#: fingerprints) -> (centres, scene codes as index_codes keeps them); at most _KEEP_INDEXES of them (~350 MB each for a 12.5 m grid).
_INDEXES: dict[tuple, tuple[np.ndarray, torch.Tensor]] = {}
_KEEP_INDEXES = 2


def network_fingerprint(net: torch.nn.Module) -> str:
    """A digest of every parameter and buffer of ``net``: two checkpoints share an index only where their weights are the same."""
    h = hashlib.sha256()
    for name, tensor in net.state_dict().items():
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def map_fingerprint(sat_map) -> tuple:
    """The map's file, extent and pixel size, and a digest of its pixels: a map regenerated at the same path is another map."""
    return (str(sat_map.path), sat_map.x_left, sat_map.y_top, sat_map.m_per_px, sat_map.image.shape, hashlib.sha256(sat_map.image.tobytes()).hexdigest())


def _features_code() -> str:
    """A digest of the code that turns a crop into scene features (the models, the crops' cutting, this module): a changed
    network or crop never reuses an index kept before it (as the VO's cache hashes the VO's code)."""
    import xview.geoloc.database
    import xview.models

    files = sorted(Path(xview.models.__file__).parent.glob("*.py")) + [Path(xview.geoloc.database.__file__), Path(__file__)]
    return hashlib.sha1(b"".join(p.read_bytes() for p in files)).hexdigest()


def _index_key(g: Geolocalizer, grid_m: float) -> tuple:
    """What a map's index depends on: the map, the grid, the crops' side and size, the scene network (its class and
    weights) and its loader, and the code that computes the features."""
    side, size = float(g.satellite["side_m"]), int(g.satellite["size_px"])
    return (
        map_fingerprint(g.sat_map), float(grid_m), side, size, type(g.scene).__qualname__, network_fingerprint(g.scene),
        repr(vars(g.scene_loader)), _features_code(),
    )  # fmt: skip


def _index_file(sat_map, key: tuple) -> Path | None:
    """Where a map's index is kept between runs: beside the map's file, named by a digest of ``key`` (the map's pixels,
    the grid, the crops and the scene network's weights), so that any change makes another file; None for a map read
    from no file."""
    if getattr(sat_map, "path", None) is None:
        return None
    return Path(sat_map.path).parent / f"relocalize_index_{hashlib.sha1(repr(key).encode()).hexdigest()[:16]}.npz"


def _load_index(path: Path | None) -> tuple[np.ndarray, torch.Tensor] | None:
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path) as z:
            centres, features = z["centres"], torch.from_numpy(z["features"])
        if centres.ndim != 2 or centres.shape[1] != 2 or len(centres) != len(features):
            raise ValueError(f"{len(centres)} centres for {len(features)} crops' features")
        return centres, features
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:  # a damaged cache is built again, never trusted
        log.warning("re-localization: the map index %s cannot be read (%s); building it again", path, e)
        return None


@torch.no_grad()
def map_index(g: Geolocalizer, grid_m: float) -> tuple[np.ndarray, torch.Tensor]:
    """Centres (n, 2) of crops cut from ``g``'s map every ``grid_m`` metres (each wholly inside it), and their scene codes
    as the scene network indexes them (``index_codes``, ranked by ``index_distance``): the index a user builds of their
    map before the flight, once for every variant that shares the scene network. The crops' scene features are kept
    beside the map (``relocalize_index_<digest>.npz``, written through a temporary file), so that later flights over
    the same map with the same network read them instead of running the network over every crop again."""
    side, key = float(g.satellite["side_m"]), _index_key(g, grid_m)
    if key not in _INDEXES:
        m, t0 = g.sat_map, time.perf_counter()
        path = _index_file(m, key)
        kept = _load_index(path)
        if kept is not None:
            centres, features = kept
            how = f"read from {path}"
        else:
            h, w = m.image.shape[:2]
            xs = np.arange(m.x_left + side / 2, m.x_left + w * m.m_per_px - side / 2 + 1e-6, grid_m)
            ys = np.arange(m.y_top - h * m.m_per_px + side / 2, m.y_top - side / 2 + 1e-6, grid_m)
            if not (len(xs) and len(ys)):
                raise ConfigError(f"fusion.relocalize.grid_m: the map {m.path} is smaller than one {side:g} m crop")
            centres = np.array([(x, y) for y in ys for x in xs])
            batches = (torch.stack([g.scene_loader.tensor(c) for c in g._map_crops(centres[i : i + 64])]) for i in range(0, len(centres), 64))
            features = torch.cat([g.scene.sat_features(b) for b in batches])
            how = "indexed"
            if path is not None:
                try:
                    buf = io.BytesIO()
                    np.savez(buf, centres=centres, features=features.detach().float().cpu().numpy())  # bf16 or a GPU's: kept as float32
                    atomic_write_bytes(path, buf.getvalue())
                except OSError as e:  # a read-only map folder: the index is only not kept
                    log.warning("re-localization: the map index could not be kept at %s (%s)", path, e)
        while len(_INDEXES) >= _KEEP_INDEXES:  # a long process (the tests) flies many maps: keep the latest few
            _INDEXES.pop(next(iter(_INDEXES)))
        _INDEXES[key] = (centres, g.scene.index_codes(features))
        log.info("re-localization: %d map crops every %g m %s in %.1f s (before the flight)", len(centres), grid_m, how, time.perf_counter() - t0)
    return _INDEXES[key]


def pooled_candidates(looks: np.ndarray, heading_deg: np.ndarray, settings: RelocalizeSettings) -> np.ndarray:
    """(n,) bool: the candidates (ranked best first) pooled into the restart pose. Two agree when their look points
    (n, 2) lie within ``agree_m`` and, with ``agree_deg``, their headings within that; ``pool=best`` takes those that
    agree with the best-ranked candidate, ``consensus`` the largest such group (ties: the better-ranked centre)."""
    near = np.linalg.norm(looks[:, None] - looks[None], axis=2) <= settings.agree_m
    if settings.agree_deg is not None:
        near &= np.abs(G.angle_diff_deg(heading_deg[:, None], heading_deg[None])) <= settings.agree_deg
    return near[0 if settings.pool == "best" else int(np.argmax(near.sum(1)))]
