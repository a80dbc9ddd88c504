"""Cross-view geolocalization (SPEC §5): networks + satellite database → one pose estimate.

The satellite branches' outputs do not depend on the UAV image, so they are
computed once per database (and per checkpoint) and stored beside it
(``satdb_features_<key>.pt``): the scene features, and the satellite half of
the camera heads' first layer. A correction then runs the UAV branches once,
and only the rest of the heads for the k candidates; :meth:`Geolocalizer.correct_naive`
runs the k pairs through the full networks, as the paper did, for checks and
the benchmark.
"""

from __future__ import annotations

import hashlib
import io
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from xview.errors import ConfigError, DataError, DataNotFoundError
from xview.data.datasets import ImageLoader
from xview.geoloc_math import GeolocEstimate, nearest_satellites, scene_only_pose, weighted_pose
from xview.io import atomic_write_bytes, read_csv
from xview.models.camera import CameraModel
from xview.models.scene import SceneModel

log = logging.getLogger(__name__)

VARIANTS = ("vo", "vo_scene", "vo_regression", "vo_hybrid")


@dataclass(frozen=True)
class SatelliteDatabase:
    """Georeferenced satellite crops: centres (M, 2) metres in the world frame, and their image files."""

    folder: Path
    centres: np.ndarray
    paths: list[Path]

    @classmethod
    def load(cls, flight_dir: str | Path) -> "SatelliteDatabase":
        flight_dir = Path(flight_dir)
        csv_path = flight_dir / "satdb.csv"
        if not csv_path.exists():
            raise DataNotFoundError(f"{flight_dir} has no satellite database (satdb.csv); generate the flight with `python -m xview.sim.flight`")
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


def checkpoint_key(*paths: Path | None) -> str:
    """A short key naming checkpoint files by path, size and time: the cache of their database features."""
    h = hashlib.sha1()
    for p in paths:
        if p is not None:
            st = Path(p).stat()
            h.update(f"{Path(p).resolve()}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


class Geolocalizer:
    """One correction from a UAV image and a position prior (SPEC §5).

    Args:
        scene: scene network (distances and the 1/d weights); required.
        camera: camera_hybrid or camera_regression network; None for the scene-only variant.
        loaders: image loaders (size, normalisation) of each network's training data.
        k: candidates per correction (paper: 9).
    """

    def __init__(self, db: SatelliteDatabase, scene: SceneModel, scene_loader: ImageLoader, camera: CameraModel | None = None, camera_loader: ImageLoader | None = None, *, k: int = 9, min_variance=None, cache_key: str = "", batch_size: int = 64):
        if not 1 <= k <= len(db):
            raise ConfigError(f"geoloc.k={k}: must be in [1, {len(db)}], the size of the satellite database in {db.folder}")
        self.db, self.scene, self.camera, self.k = db, scene.eval(), camera.eval() if camera is not None else None, k
        self.scene_loader, self.camera_loader = scene_loader, camera_loader or scene_loader
        self.min_variance = min_variance
        self.sat_scene, self.sat_camera = self._database_features(cache_key, batch_size)

    # -- database features, once ------------------------------------------------
    @torch.no_grad()
    def _database_features(self, cache_key: str, batch_size: int) -> tuple[torch.Tensor, dict[str, torch.Tensor] | None]:
        path = self.db.folder / f"satdb_features_v2_{cache_key}.pt" if cache_key else None  # v2: head halves
        if path is not None and path.exists():
            blob = torch.load(path, map_location="cpu", weights_only=True)
            if blob["count"] == len(self.db):
                return blob["scene"], blob.get("camera")
        scene, camera = [], []
        for i in range(0, len(self.db), batch_size):
            chunk = self.db.paths[i : i + batch_size]
            scene.append(self.scene.sat_features(torch.stack([self.scene_loader(p) for p in chunk])))
            if self.camera is not None:
                camera.append(self.camera.sat_trunk_features(torch.stack([self.camera_loader(p) for p in chunk])))
        out = (torch.cat(scene), torch.cat(camera) if camera else None)
        if out[1] is not None:  # the satellite half of the heads' first layers, per crop
            out = (out[0], self.camera.first_layer_part(out[1], "sat"))
        if path is not None:
            buf = io.BytesIO()
            torch.save({"count": len(self.db), "scene": out[0], **({"camera": out[1]} if out[1] is not None else {})}, buf)  # camera: {head: (M, hidden)}
            atomic_write_bytes(path, buf.getvalue())
            log.info("cached satellite features of %d crops in %s", len(self.db), path)
        return out

    # -- one correction ------------------------------------------------------------
    @torch.no_grad()
    def correct(self, uav_rgb: np.ndarray, prior_xy: np.ndarray) -> GeolocEstimate:
        """The weighted pose of the k nearest database crops (cached satellite features)."""
        idx = nearest_satellites(self.db.centres, np.asarray(prior_xy, float)[:2], self.k)
        f_uav = self.scene.uav_features(self.scene_loader.tensor(uav_rgb)[None])
        d = self.scene.distance(f_uav, self.sat_scene[idx]).numpy()
        if self.camera is None:
            return scene_only_pose(self.db.centres[idx], d, **self._floor())
        f_c = self.camera.uav_trunk_features(self.camera_loader.tensor(uav_rgb)[None])
        out = self.camera.heads_from_parts(self.camera.first_layer_part(f_c, "uav"), {n: v[idx] for n, v in self.sat_camera.items()})
        return self._estimate(idx, d, out)

    @torch.no_grad()
    def correct_naive(self, uav_rgb: np.ndarray, prior_xy: np.ndarray) -> GeolocEstimate:
        """The same correction with every pair through both full networks (the paper's way)."""
        idx = nearest_satellites(self.db.centres, np.asarray(prior_xy, float)[:2], self.k)
        sats = torch.stack([self.scene_loader(self.db.paths[i]) for i in idx])
        uav = self.scene_loader.tensor(uav_rgb)[None].expand(len(idx), -1, -1, -1)
        d = self.scene(uav, sats).numpy()
        if self.camera is None:
            return scene_only_pose(self.db.centres[idx], d, **self._floor())
        sats_c = torch.stack([self.camera_loader(self.db.paths[i]) for i in idx])
        uav_c = self.camera_loader.tensor(uav_rgb)[None].expand(len(idx), -1, -1, -1)
        return self._estimate(idx, d, self.camera(uav_c, sats_c))

    def _estimate(self, idx: np.ndarray, d: np.ndarray, out: dict) -> GeolocEstimate:
        rel, heading, tilt = (t.double().numpy() for t in self.camera.pose(out))
        return weighted_pose(self.db.centres[idx], rel, heading, tilt, d, **self._floor())

    def _floor(self) -> dict:
        return {} if self.min_variance is None else {"min_variance": tuple(self.min_variance)}
