"""Tests of the procedural cities (small rasters at 1 m/px to stay fast)."""

from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from xview.sim.cities import (  # noqa: E402
    CITY_NAMES,
    TEST_CITIES,
    TRAIN_CITIES,
    CityLayers,
    _shadow,
    city_style,
    generate_city,
)

SIZE, GSD = 640, 1.0


@pytest.fixture(scope="module")
def cities() -> dict[str, CityLayers]:
    return {name: generate_city(name, SIZE, GSD, seed=3) for name in CITY_NAMES}


def test_names_and_styles() -> None:
    assert len(TRAIN_CITIES) == 9 and len(TEST_CITIES) == 3
    assert not set(TRAIN_CITIES) & set(TEST_CITIES)
    assert len({city_style(n) for n in CITY_NAMES}) == len(CITY_NAMES)
    with pytest.raises(ValueError, match="chicago"):
        city_style("gotham")


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="gsd_m"):
        generate_city("chicago", 128, 0.0, 0)
    with pytest.raises(ValueError, match="gsd_m"):
        generate_city("chicago", 128, -1.0, 0)
    with pytest.raises(ValueError, match="size_px"):
        generate_city("chicago", 63, 1.0, 0)
    with pytest.raises(ValueError, match="valid names"):
        generate_city("gotham", 128, 1.0, 0)


def test_deterministic() -> None:
    a = generate_city("boston", 256, 1.0, seed=7)
    b = generate_city("boston", 256, 1.0, seed=7)
    c = generate_city("boston", 256, 1.0, seed=8)
    for x, y in ((a.map_rgb, b.map_rgb), (a.earth_rgb, b.earth_rgb), (a.dsm_m, b.dsm_m)):
        assert np.array_equal(x, y)
    assert not np.array_equal(a.map_rgb, c.map_rgb)
    assert not np.array_equal(a.dsm_m, c.dsm_m)


def test_shapes_ranges_and_buildings(cities: dict[str, CityLayers]) -> None:
    for name, c in cities.items():
        assert c.map_rgb.shape == c.earth_rgb.shape == (SIZE, SIZE, 3), name
        assert c.map_rgb.dtype == c.earth_rgb.dtype == np.uint8
        assert c.dsm_m.shape == (SIZE, SIZE) and c.dsm_m.dtype == np.float32
        assert c.dsm_m.min() == 0.0 and c.dsm_m.max() <= 80.0, name
        assert (c.dsm_m == 0).mean() > 0.2, name  # plenty of ground
        assert (c.dsm_m > 3).mean() > 0.01, name  # buildings / trees everywhere
        assert 30 < c.map_rgb.mean() < 220 and c.map_rgb.std() > 15, name


def test_gsd_keeps_the_city() -> None:
    """Half the resolution over the same metres gives the same city."""
    fine = generate_city("st_louis", 512, 1.0, seed=1)
    coarse = generate_city("st_louis", 256, 2.0, seed=1)
    down = cv2.resize(fine.dsm_m, (256, 256), interpolation=cv2.INTER_AREA)
    assert np.corrcoef(down.ravel(), coarse.dsm_m.ravel())[0, 1] > 0.8


def test_styles_differ(cities: dict[str, CityLayers]) -> None:
    def stats(c: CityLayers) -> tuple[float, float]:
        b = c.dsm_m > 3
        return float(b.mean()), float(c.dsm_m[b].mean())

    cov_chi, h_chi = stats(cities["chicago"])
    cov_spr, h_spr = stats(cities["springfield"])
    assert cov_chi > 1.5 * cov_spr
    assert h_chi > 1.5 * h_spr
    means = np.array([c.map_rgb.reshape(-1, 3).mean(0) for c in cities.values()])
    assert np.linalg.norm(means - means.mean(0), axis=1).mean() > 3  # palettes differ


def test_map_and_earth_share_geometry(cities: dict[str, CityLayers]) -> None:
    for name in ("chicago", "miami", "springfield"):
        c = cities[name]
        m = c.map_rgb.astype(np.float32)
        e = c.earth_rgb.astype(np.float32)
        assert np.abs(m - e).mean() > 5, name
        gm = cv2.Laplacian(cv2.GaussianBlur(m.mean(2), (0, 0), 1.5), cv2.CV_32F)
        ge = cv2.Laplacian(cv2.GaussianBlur(e.mean(2), (0, 0), 1.5), cv2.CV_32F)
        assert np.corrcoef(gm.ravel(), ge.ravel())[0, 1] > 0.5, name


def test_shadow_direction() -> None:
    """A 20 m tower with the sun in the south at 45 deg shades 20 m of ground north of it."""
    dsm = np.zeros((100, 100), np.float32)
    dsm[50:60, 45:55] = 20.0
    s = _shadow(dsm, 1.0, 180.0, 45.0)
    assert s[35:50, 48:52].all()  # north of the tower
    assert not s[61:, :].any() and not s[:25, :].any()  # nothing south, nothing too far
    assert not s[50:60, 45:55].any()  # roof is lit


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum() + 1e-9))


def test_no_repetition(cities: dict[str, CityLayers]) -> None:
    rng = np.random.default_rng(0)
    k = int(170 / GSD)
    for name in ("chicago", "san_francisco", "springfield", "portland"):
        grey = cities[name].map_rgb.astype(np.float32).mean(2)
        n = grey.shape[0] - k
        pairs = 0
        while pairs < 12:
            (r0, c0), (r1, c1) = rng.integers(0, n, (2, 2))
            if np.hypot(r0 - r1, c0 - c1) * GSD < 100:
                continue
            pairs += 1
            assert _ncc(grey[r0 : r0 + k, c0 : c0 + k], grey[r1 : r1 + k, c1 : c1 + k]) < 0.5, name
        for r, c in rng.integers(0, n, (3, 2)):
            res = cv2.matchTemplate(grey, grey[r : r + k, c : c + k], cv2.TM_CCOEFF_NORMED)
            best = np.unravel_index(np.argmax(res), res.shape)
            assert abs(best[0] - r) <= 3 and abs(best[1] - c) <= 3, name
            res[max(0, r - 50) : r + 50, max(0, c - 50) : c + 50] = -1
            assert res.max() < 0.6, name  # no second place that looks the same
