"""Orthophoto worlds: no-data masking, GeoTIFF transforms, bad rasters."""

from pathlib import Path

import numpy as np
import pytest
import tifffile

from xview.sim.orthophoto import load_orthophoto, no_data_mask

AUKERMAN = Path(__file__).resolve().parent / "data" / "aukerman" / "aukerman_crop.png"


def test_aukerman_white_border_is_no_data_but_white_inside_is_not():
    world = load_orthophoto(AUKERMAN, 0.5)
    assert world.valid is not None
    white = np.all(world.map_rgb == 255, -1)
    assert not world.valid[white & ~world.valid].any()
    assert not world.valid[-1, :].all()  # the mosaic's white padding along the south edge
    assert world.valid[world.shape[0] // 2, world.shape[1] // 2]
    assert world.kind == "orthophoto" and world.gsd_m == 0.5
    # No UAV raster given: a photometric shift of the same raster, same geometry.
    assert world.earth_rgb.shape == world.map_rgb.shape
    assert 3 < np.abs(world.earth_rgb.astype(int) - world.map_rgb).mean() < 60


def test_interior_black_and_white_stay_valid():
    rgb = np.full((50, 60, 3), 128, np.uint8)
    rgb[:, :5] = 0  # border padding
    rgb[20:25, 20:25] = 0  # a dark shadow inside
    rgb[30:33, 40:45] = 255  # a white roof inside
    alpha = np.full((50, 60), 255, np.uint8)
    alpha[-3:] = 0
    valid = no_data_mask(rgb, alpha)
    assert not valid[:, :5].any() and not valid[-3:].any()
    assert valid[20:25, 20:25].all() and valid[30:33, 40:45].all()


def test_geotiff_transform_gives_gsd_and_origin(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 255, (40, 50, 3), dtype=np.uint8)
    path = tmp_path / "ortho.tif"
    tags = [
        (33550, 12, 3, (0.25, 0.25, 0.0), False),  # ModelPixelScale
        (33922, 12, 6, (0.0, 0.0, 0.0, 500000.0, 4400000.0, 0.0), False),  # ModelTiepoint
    ]
    tifffile.imwrite(path, rgb, photometric="rgb", extratags=tags)
    world = load_orthophoto(path)
    assert world.gsd_m == 0.25 and world.x0_m == 500000.0 and world.y0_m == 4400000.0
    np.testing.assert_array_equal(world.map_rgb, rgb)
    np.testing.assert_allclose(world.to_world(np.array([0.0, 0.0])), [500000.125, 4399999.875])
    with pytest.raises(ValueError, match="disagrees"):
        load_orthophoto(path, 0.5)


def test_plain_raster_needs_a_gsd(tmp_path):
    with pytest.raises(ValueError, match="gsd_m"):
        load_orthophoto(AUKERMAN)
    with pytest.raises(ValueError, match="gsd_m"):
        load_orthophoto(AUKERMAN, 0.0)


def test_uav_raster_must_match(tmp_path):
    small = tmp_path / "small.png"
    import cv2

    cv2.imwrite(str(small), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="same area"):
        load_orthophoto(AUKERMAN, 0.5, uav_path=small)


def test_missing_raster_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.tif"):
        load_orthophoto(tmp_path / "missing.tif", 1.0)
