"""Orthophoto worlds: a user's own north-up raster as a world.

Any RGB raster (PNG, JPEG, TIFF) with its ground sample distance, or a
GeoTIFF whose transform gives it; optionally a second raster of the same area
for the UAV (earth) appearance, otherwise a photometric domain shift of the
map raster stands in for it. No-data (alpha = 0, or white / pure black
regions touching the border, and the blended fringe along them) is masked, and
every view that touches it is rejected by the pose sampler. Open water is
found on the map raster (:func:`water_mask`): a pair over it has no answer,
and the reports give it its own row.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import cv2
import numpy as np

from xview.errors import ConfigError, DataError, DataNotFoundError
from xview.io import read_image
from xview.sim.world import World

_TIFF = {".tif", ".tiff"}
#: No-data white: every channel at least this (the MassGIS mosaics pad with 250-255, not only 255).
NO_DATA_WHITE = 250
#: Pixels next to the no-data padding are a blend of it and the imagery (measured on the MassGIS tiles: the first
#: ring averages 140 grey levels where the imagery two pixels further in averages 25-90): masked too.
NO_DATA_FRINGE_PX = 2


def load_orthophoto(path: str | Path, gsd_m: float | None = None, *, uav_path: str | Path | None = None, name: str | None = None, seed: int = 0) -> World:
    """Read an orthophoto world.

    Args:
        path: the map raster (north-up).
        gsd_m: metres per pixel; required unless ``path`` is a GeoTIFF with a
            transform (a given value must then agree with it).
        uav_path: optional raster of the same area and size for UAV views.
        seed: seeds the photometric shift when ``uav_path`` is None.
    """
    path = Path(path)
    rgb, alpha, transform = _read_raster(path)
    x0, y0 = 0.0, None
    if transform is not None:
        t_gsd, x0, y0 = transform
        if gsd_m is not None and abs(gsd_m - t_gsd) > 1e-6 * t_gsd:
            raise ConfigError(f"{path}: world.gsd_m={gsd_m} disagrees with the GeoTIFF transform ({t_gsd} m/px); drop world.gsd_m")
        gsd_m = t_gsd
    if gsd_m is None:
        raise ConfigError(f"{path} has no georeferencing: give its ground sample distance as world.gsd_m (metres per pixel)")
    if not gsd_m > 0:
        raise ConfigError(f"world.gsd_m={gsd_m}: must be > 0 (metres per pixel)")
    h, w = rgb.shape[:2]
    if y0 is None:
        y0 = h * gsd_m  # the raster's south-west corner at the origin
    valid = no_data_mask(rgb, alpha)
    if uav_path is not None:
        earth, _, _ = _read_raster(Path(uav_path))
        if earth.shape != rgb.shape:
            raise DataError(
                f"{uav_path}: UAV raster is {earth.shape[1]}x{earth.shape[0]} px, the map raster {path} is {w}x{h}; "
                "they must cover the same area at the same size"
            )
    else:
        earth = photometric_shift(rgb, np.random.default_rng([seed, zlib.crc32((name or path.stem).encode())]))
    return World(
        name=name or path.stem,
        gsd_m=float(gsd_m),
        x0_m=float(x0),
        y0_m=float(y0),
        map_rgb=rgb,
        earth_rgb=earth,
        dsm_m=np.zeros((h, w), np.float32),
        valid=None if valid.all() else valid,
        kind="orthophoto",
        water=water_mask(rgb, valid, float(gsd_m)),
    )


def no_data_mask(rgb: np.ndarray, alpha: np.ndarray | None = None, fringe_px: int = NO_DATA_FRINGE_PX) -> np.ndarray:
    """(H, W) bool, True where the raster has data.

    No-data is alpha = 0, and white (every channel >= :data:`NO_DATA_WHITE`) or
    pure black regions connected to the raster border (the padding of a
    mosaic), widened by ``fringe_px`` pixels of blended edge; black or white
    pixels inside the imagery (shadows, roofs) stay valid.
    """
    valid = np.ones(rgb.shape[:2], bool) if alpha is None else alpha > 0
    padding = np.zeros(rgb.shape[:2], bool)
    for pure in (np.all(rgb == 0, axis=-1), np.all(rgb >= NO_DATA_WHITE, axis=-1)):
        if not pure.any():
            continue
        n, labels = cv2.connectedComponents(pure.astype(np.uint8), connectivity=4)
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        border = border[border > 0]
        padding |= np.isin(labels, border)
    if fringe_px > 0 and padding.any():
        padding = cv2.dilate(padding.astype(np.uint8), np.ones((2 * fringe_px + 1,) * 2, np.uint8)) > 0
    return valid & ~padding


#: Open water (:func:`water_mask`): the luminance's standard deviation over a window of this side (m) stays under
#: WATER_STD grey levels, its mean under WATER_LUMA, over a connected area of at least WATER_AREA_M2. Chosen by eye on the
#: 14 MassGIS tiles (lakes, ponds, sea; fields, golf greens and roofs, which are smooth but brighter, stay land).
WATER_WINDOW_M, WATER_STD, WATER_LUMA, WATER_AREA_M2 = 15.0, 6.0, 110.0, 5000.0


def water_mask(rgb: np.ndarray, valid: np.ndarray | None, gsd_m: float) -> np.ndarray:
    """(H, W) bool: open water, smooth and dark over a large connected area, on a north-up raster at ``gsd_m`` m/px.

    A heuristic (no survey says where water is): it finds lakes, ponds and calm
    sea; bright or wavy water stays land.
    """
    lum = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32)
    k = max(3, int(round(WATER_WINDOW_M / gsd_m)) | 1)
    mean = cv2.blur(lum, (k, k))
    std = np.sqrt(np.maximum(cv2.blur(lum * lum, (k, k)) - mean * mean, 0.0))
    smooth = (std < WATER_STD) & (mean < WATER_LUMA)
    if valid is not None:
        smooth &= valid
    opened = cv2.morphologyEx(smooth.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] * gsd_m * gsd_m >= WATER_AREA_M2
    return keep[labels]


def photometric_shift(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A second appearance of the same raster: colour grading, gamma, blur and sensor noise.

    Stands in for a separate UAV capture when the user has only one raster.
    """
    x = rgb.astype(np.float32) / 255.0
    grade = np.eye(3, dtype=np.float32) + rng.uniform(-0.08, 0.08, (3, 3)).astype(np.float32)
    x = x @ grade.T
    x = np.clip(x * rng.uniform(0.85, 1.1) + rng.uniform(-0.04, 0.04, 3).astype(np.float32), 0, 1) ** rng.uniform(0.8, 1.2)
    x = cv2.GaussianBlur(x, (0, 0), 0.8)
    x = x * 255.0 + rng.normal(0.0, 3.0, x.shape).astype(np.float32)
    return np.clip(x + 0.5, 0, 255).astype(np.uint8)


def _read_raster(path: Path) -> tuple[np.ndarray, np.ndarray | None, tuple[float, float, float] | None]:
    """RGB uint8, alpha (or None) and, for a GeoTIFF, (gsd, x0, y0) of its transform."""
    if not path.is_file():
        raise DataNotFoundError(
            f"orthophoto raster not found: {path} (set dataset.world.orthophotos.<name>.path; "
            "the real-tile presets read dataset.world.massgis_dir, or the XVIEW_MASSGIS environment variable)"
        )
    transform = None
    if path.suffix.lower() in _TIFF:
        import tifffile

        try:
            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                image = page.asarray()
                transform = _geotiff_transform(page, path)
        except (tifffile.TiffFileError, ValueError, OSError) as e:
            if isinstance(e, ValueError) and "GeoTIFF" in str(e):
                raise
            raise DataError(f"orthophoto raster cannot be decoded: {path} ({e})") from e
    else:
        image = read_image(path, unchanged=True)
    if image.dtype == np.uint16:
        image = (image / 257.0 + 0.5).astype(np.uint8)
    if image.dtype != np.uint8:
        raise DataError(f"{path}: {image.dtype} rasters are not supported; give 8- or 16-bit RGB(A)")
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=-1)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise DataError(f"{path}: expected an RGB or RGBA raster, got shape {image.shape}")
    alpha = image[..., 3] if image.shape[2] == 4 else None
    return np.ascontiguousarray(image[..., :3]), alpha, transform


def _geotiff_transform(page, path: Path) -> tuple[float, float, float] | None:
    """(gsd, x0, y0) of a north-up GeoTIFF with square pixels; None without georeferencing."""
    tags = page.tags
    if "ModelTransformationTag" in tags:
        m = np.asarray(tags["ModelTransformationTag"].value, float).reshape(4, 4)
        sx, rx, tx, ry, sy, ty = m[0, 0], m[0, 1], m[0, 3], m[1, 0], m[1, 1], m[1, 3]
        if abs(rx) > 1e-9 or abs(ry) > 1e-9:
            raise DataError(f"{path}: rotated GeoTIFF transforms are not supported; warp it north-up (e.g. gdalwarp)")
        scale, tie = (sx, -sy), (0.0, 0.0, tx, ty)
    elif "ModelPixelScaleTag" in tags and "ModelTiepointTag" in tags:
        scale = tags["ModelPixelScaleTag"].value[:2]
        t = tags["ModelTiepointTag"].value
        tie = (t[0], t[1], t[3], t[4])
    else:
        return None
    if abs(scale[0] - scale[1]) > 1e-6 * abs(scale[0]) or scale[0] <= 0:
        raise DataError(f"{path}: GeoTIFF pixels are {scale[0]} x {scale[1]} m; only square, north-up pixels are supported")
    gsd = float(scale[0])
    # The tie point maps raster (i, j) (pixel-corner convention) to (x, y).
    x0 = float(tie[2] - tie[0] * gsd)
    y0 = float(tie[3] + tie[1] * gsd)
    return gsd, x0, y0


def write_dem(path: str | Path, heights_m: np.ndarray, gsd_m: float, x0_m: float, y0_m: float) -> None:
    """A height raster as a single-band float32 GeoTIFF (north-up, square pixels of ``gsd_m``, top-left corner at
    ``(x0_m, y0_m)``: the ModelPixelScale and ModelTiepoint tags), written to a temporary name and renamed."""
    import tifffile

    path = Path(path)
    tags = [(33550, 12, 3, (float(gsd_m), float(gsd_m), 0.0), False), (33922, 12, 6, (0.0, 0.0, 0.0, float(x0_m), float(y0_m), 0.0), False)]
    tmp = path.with_name(path.name + ".tmp")
    tifffile.imwrite(tmp, np.asarray(heights_m, np.float32), extratags=tags)
    tmp.replace(path)


def read_dem(path: str | Path) -> tuple[np.ndarray, float, float, float]:
    """A height raster (a single-band GeoTIFF, metres above the ground the world's frame puts at z = 0): (H, W) float32, gsd, x0, y0."""
    import tifffile

    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"DEM not found: {path} (geoloc.dem; a flight's own, dem.tif, is written by python -m xview.sim.flight)")
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            heights = page.asarray()
            transform = _geotiff_transform(page, path)
    except (tifffile.TiffFileError, OSError) as e:
        raise DataError(f"DEM cannot be decoded: {path} ({e})") from e
    if transform is None or heights.ndim != 2:
        raise DataError(f"{path}: a DEM must be a single-band GeoTIFF with its transform (ModelPixelScale and ModelTiepoint, or ModelTransformation)")
    gsd, x0, y0 = transform
    return heights.astype(np.float32), gsd, x0, y0
