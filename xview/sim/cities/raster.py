"""A city's rasters: its polygons drawn at the ground sample distance, shaded and textured into the two appearances and the DSM."""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from xview.sim.cities.layout import _build_scene, _jit, _Lattice, _make_lattice, _Scene, _water_polys
from xview.sim.cities.styles import _CAR_COLOURS, _ONE, _SHIFT, RGB, CityLayers, CityStyle, city_style

# ----------------------------------------------------------------------------- raster


def _px(pts: np.ndarray, gsd: float) -> np.ndarray:
    """World metres (..., 2) -> cv2 fixed-point pixel coordinates, int32."""
    return np.round(pts * (_ONE / gsd)).astype(np.int32)


def _value_noise(rng: np.random.Generator, n_px: int, size_m: float, cells_m: tuple[float, ...], amps: tuple[float, ...], channels: int = 1) -> np.ndarray:
    """Multi-octave value noise, float32 (n_px, n_px[, channels]), zero mean-ish.

    Each octave is a random grid with cells of ``cells_m`` metres upsampled with
    cv2.resize; coarse octaves are summed at low resolution, so only one full-
    resolution resize happens per call.
    """
    acc = None
    for cell, amp in sorted(zip(cells_m, amps), reverse=True):
        g = int(math.ceil(size_m / cell)) + 2
        grid = (rng.random((g, g, channels), dtype=np.float32) - 0.5) * (2 * amp)
        res = min(n_px, g * 4)  # enough samples per cell for smooth interpolation
        up = cv2.resize(grid, (res, res), interpolation=cv2.INTER_LINEAR).reshape(res, res, channels)
        acc = up if acc is None else cv2.resize(acc, (res, res), interpolation=cv2.INTER_LINEAR).reshape(res, res, channels) + up
    assert acc is not None
    if acc.shape[0] != n_px:
        acc = cv2.resize(acc, (n_px, n_px), interpolation=cv2.INTER_LINEAR).reshape(n_px, n_px, channels)
    return acc[..., 0] if channels == 1 else acc


@dataclass
class _Canvas:
    """Geometry and albedo rasters shared by both appearances (all (n, n) north-up)."""

    albedo: np.ndarray  # (n, n, 3) uint8 RGB, unlit surface colour
    veg: np.ndarray  # (n, n) uint8, 255 = vegetation (season grading applies)
    aspect: np.ndarray  # (n, n) uint8, 0 = flat, 1..255 = pitched-roof facet azimuth code
    crown: np.ndarray  # (n, n) float32, tree crown height, metres
    dsm: np.ndarray  # (n, n) float32, metres above ground


def _aspect_code(az_deg: np.ndarray) -> np.ndarray:
    """Compass azimuth of a roof facet's downhill normal -> uint8 code 1..255."""
    return (1 + np.round((az_deg % 360.0) / 360.0 * 254)).astype(np.uint8)


def _to_pixels(lat: _Lattice, gsd: float, polys: list[np.ndarray], sub: float = 0.0) -> list[np.ndarray]:
    """Map many lattice polygons at once to fixed-point pixels.

    A warped lattice bends straight edges, so there edges are subdivided
    every ``sub`` metres; rotation and bilinear node jitter keep them straight.
    """
    if not polys:
        return []
    if sub > 0 and lat.warp:  # small polygons stay straight enough
        polys = [_subdivide(p, sub) if np.ptp(p, 0).max() > 3 * sub else p for p in polys]
    ends = np.cumsum([len(p) for p in polys]).tolist()
    px = _px(lat.to_world(np.concatenate(polys)), gsd)
    return [px[a:b] for a, b in zip([0] + ends[:-1], ends)]


def _dry(wmask: np.ndarray, polys: list[np.ndarray]) -> np.ndarray:
    """(len(polys),) bool: the polygon's first vertex is away from water."""
    if not polys:
        return np.zeros(0, bool)
    c = np.array([p[0] for p in polys]) // (_ONE * 8)
    return wmask[np.clip(c[:, 1], 0, wmask.shape[0] - 1), np.clip(c[:, 0], 0, wmask.shape[1] - 1)] == 0


def _draw(sc: _Scene, lat: _Lattice, st: CityStyle, water: list[np.ndarray], n: int, gsd: float, rng: np.random.Generator) -> _Canvas:
    """Rasterise the scene: ground, strokes, water, cars, buildings, trees."""
    alb = np.empty((n, n, 3), np.uint8)
    alb[:] = st.road_rgb
    aspect = np.zeros((n, n), np.uint8)
    dsm = np.zeros((n, n), np.float32)
    crown = np.zeros((n, n), np.float32)
    aa = cv2.LINE_AA
    cv2.fillPoly(alb, _to_pixels(lat, gsd, sc.sidewalks, 8.0), st.paving_rgb, aa, _SHIFT)
    for poly, (_, rgb) in zip(_to_pixels(lat, gsd, [g[0] for g in sc.grounds], 8.0), sc.grounds):
        cv2.fillPoly(alb, [poly], rgb, aa, _SHIFT)
    for (_lines, rgb, w), px in zip(sc.strokes, [_to_pixels(lat, gsd, s[0]) for s in sc.strokes]):
        if px:
            cv2.polylines(alb, px, False, rgb, max(1, int(round(w / gsd))), aa, _SHIFT)
    wmask = _draw_water(alb, lat, st, water, n, gsd, rng)
    _draw_cars(alb, dsm, sc, lat, gsd, wmask)
    _draw_buildings(alb, aspect, dsm, sc, lat, gsd, wmask)
    _draw_trees(alb, crown, dsm, sc, lat, gsd, wmask)
    return _Canvas(alb, _vegetation(alb), aspect, crown, dsm)


def _draw_water(alb: np.ndarray, lat: _Lattice, st: CityStyle, water: list[np.ndarray], n: int, gsd: float, rng: np.random.Generator) -> np.ndarray:
    """Water over the ground layers (rivers get bridges); returns the coarse water mask (8 px cells) that keeps 3-D objects off it."""
    aa = cv2.LINE_AA
    beach = (196, 184, 150)
    wmask = np.zeros((n // 8 + 1, n // 8 + 1), np.uint8)
    for wp in water:
        px = _px(wp, gsd)
        if st.water in ("coast_east", "bay_north"):
            cv2.polylines(alb, [px[:200]], False, _jit(rng, beach, 0.04), max(1, int(30 / gsd)), aa, _SHIFT)
        cv2.fillPoly(alb, [px], st.water_rgb, aa, _SHIFT)
        cv2.fillPoly(wmask, [np.round(wp / (8 * gsd) * _ONE).astype(np.int32)], 255, cv2.LINE_8, _SHIFT)
        if st.water == "river":  # bridges: arterials drawn again over the river
            for along, widths, vertical in ((lat.us, lat.wu, True), (lat.vs, lat.wv, False)):
                cross = lat.vs if vertical else lat.us
                t = np.linspace(cross[0], cross[-1], 400)
                for pos, w in zip(along, widths):
                    if w >= st.arterial_width_m:
                        pts = np.stack([np.full_like(t, pos), t] if vertical else [t, np.full_like(t, pos)], -1)
                        cv2.polylines(alb, [_px(lat.to_world(pts), gsd)], False, st.road_rgb, max(1, int(round(w / gsd))), aa, _SHIFT)
    wmask = cv2.dilate(wmask, np.ones((3, 3), np.uint8)) if water else wmask
    return wmask


def _draw_cars(alb: np.ndarray, dsm: np.ndarray, sc: _Scene, lat: _Lattice, gsd: float, wmask: np.ndarray) -> None:
    """Parked cars away from water: the body in its colour, then the dark glass cabin; 1.5 m in the DSM."""
    if not sc.cars:
        return
    aa = cv2.LINE_AA
    car = np.array(sc.cars)
    c, s_ = np.cos(car[:, 4]), np.sin(car[:, 4])
    corner = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) / 2
    for f, colour in ((1.0, None), (0.5, (36, 40, 46))):  # body, then the dark glass cabin
        lu, lv = corner[:, 0] * car[:, 2:3] * f, corner[:, 1] * car[:, 3:4] * f
        quads = np.stack([car[:, :1] + c[:, None] * lu - s_[:, None] * lv, car[:, 1:2] + s_[:, None] * lu + c[:, None] * lv], -1)
        px = _px(lat.to_world(quads), gsd)
        keep = _dry(wmask, list(px))
        if colour is None:
            for k, rgb in enumerate(_CAR_COLOURS):
                cv2.fillPoly(alb, list(px[keep & (car[:, 5] == k)]), rgb, aa, _SHIFT)
            cv2.fillPoly(dsm, list(px[keep]), 1.5, cv2.LINE_8, _SHIFT)
        else:
            cv2.fillPoly(alb, list(px[keep]), colour, aa, _SHIFT)


def _draw_buildings(alb: np.ndarray, aspect: np.ndarray, dsm: np.ndarray, sc: _Scene, lat: _Lattice, gsd: float, wmask: np.ndarray) -> None:
    """Buildings (roofs with a gable or a parapet) and roof boxes away from water, with their heights in the DSM."""
    aa = cv2.LINE_AA
    cont_px = _to_pixels(lat, gsd, [c for b in sc.buildings for c in b[0]])
    first = np.cumsum([0] + [len(b[0]) for b in sc.buildings])
    ok_b = _dry(wmask, [cont_px[k] for k in first[:-1]])
    edge = max(1, int(round(0.8 / gsd)))
    for (contours, rgb, h, gable), k, ok in zip(sc.buildings, first, ok_b):
        px = cont_px[k : k + len(contours)]
        if not ok:
            continue
        cv2.fillPoly(alb, px, rgb, aa, _SHIFT)
        cv2.fillPoly(dsm, px, float(h), cv2.LINE_8, _SHIFT)
        if gable:
            _draw_gable(alb, aspect, px[0], rgb)
        else:
            cv2.polylines(alb, px, True, tuple(int(c * 0.72) for c in rgb), edge, aa, _SHIFT)  # parapet
    boxes = _to_pixels(lat, gsd, [b[0] for b in sc.boxes])
    for px, (_, rgb, h), ok in zip(boxes, sc.boxes, _dry(wmask, boxes)):
        if ok:
            cv2.fillConvexPoly(alb, px, rgb, aa, _SHIFT)
            cv2.fillConvexPoly(dsm, px, float(h), cv2.LINE_8, _SHIFT)


def _draw_trees(alb: np.ndarray, crown: np.ndarray, dsm: np.ndarray, sc: _Scene, lat: _Lattice, gsd: float, wmask: np.ndarray) -> None:
    """Trees away from water: round crowns as stepped domes, palms as stars of fronds; the crowns in the DSM."""
    if not sc.trees:
        return
    aa = cv2.LINE_AA
    tr = np.array([t[:4] for t in sc.trees])
    centres = _px(lat.to_world(tr[:, :2]), gsd)
    for (cx, cy), (r, h), (_, _, _, _, rgb, palm), ok in zip(centres.tolist(), tr[:, 2:4].tolist(), sc.trees, _dry(wmask, list(centres[:, None]))):
        if not ok:
            continue
        rp = int(r / gsd * _ONE)
        if palm:  # star of fronds, turned by the position; crown height only at the centre
            for a in np.arange(7) * (2 * math.pi / 7) + (cx % 7):
                tip = (int(cx + rp * math.cos(a)), int(cy + rp * math.sin(a)))
                cv2.line(alb, (cx, cy), tip, rgb, max(1, int(0.9 / gsd)), aa, _SHIFT)
            cv2.circle(crown, (cx, cy), rp // 2, h, -1, cv2.LINE_8, _SHIFT)
            continue
        cv2.circle(alb, (cx, cy), rp, rgb, -1, aa, _SHIFT)
        cv2.circle(crown, (cx, cy), rp, h * 0.7, -1, cv2.LINE_8, _SHIFT)  # stepped dome, smoothed before shading
        cv2.circle(crown, (cx, cy), rp // 2, h, -1, cv2.LINE_8, _SHIFT)
    np.maximum(dsm, crown, out=dsm)


def _vegetation(alb: np.ndarray) -> np.ndarray:
    """(n, n) uint8 mask, 255 where the RGB albedo is green: lawns, crowns, green crops.

    Every palette colour of the table is chosen so that only plants have
    G clearly above both R and B, so no separate vegetation layer is drawn.
    """
    r, g, b = cv2.split(alb)
    return cv2.compare(cv2.subtract(g, cv2.max(r, b)), 4, cv2.CMP_GT)  # saturating subtract


def _subdivide(poly: np.ndarray, step: float) -> np.ndarray:
    """Closed polygon (k, 2) with points inserted every ``step`` metres along each edge."""
    d = np.roll(poly, -1, 0) - poly
    m = np.maximum(1, (np.hypot(d[:, 0], d[:, 1]) / step).astype(int))
    edge = np.repeat(np.arange(len(poly)), m)
    frac = (np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)) / m[edge]
    return poly[edge] + d[edge] * frac[:, None]


def _draw_gable(alb: np.ndarray, aspect: np.ndarray, px: np.ndarray, rgb: RGB) -> None:
    """Split a rectangular house footprint (4, 2) fixed-point px along its long axis into two facets."""
    p0, p1, p2, p3 = px.tolist()

    def mid(a: list[int], b: list[int]) -> list[int]:
        return [(a[0] + b[0]) // 2, (a[1] + b[1]) // 2]

    if math.dist(p0, p1) >= math.dist(p1, p2):  # ridge parallel to p0 -> p1
        m0, m1 = mid(p0, p3), mid(p1, p2)
        facets = ([p0, p1, m1, m0], [m0, m1, p2, p3])
    else:
        m0, m1 = mid(p0, p1), mid(p3, p2)
        facets = ([p0, m0, m1, p3], [m0, p1, p2, m1])
    rc, rr = (m0[0] + m1[0]) / 2, (m0[1] + m1[1]) / 2
    for f in facets:
        dc, dr = sum(q[0] for q in f) / 4 - rc, sum(q[1] for q in f) / 4 - rr  # downhill direction, pixel (col, row)
        code = int(_aspect_code(np.array(math.degrees(math.atan2(dc, -dr)))))
        cv2.fillConvexPoly(aspect, np.array(f, np.int32), code, cv2.LINE_8, _SHIFT)
    cv2.line(alb, tuple(m0), tuple(m1), (int(rgb[0] * 0.8), int(rgb[1] * 0.8), int(rgb[2] * 0.8)), 1, cv2.LINE_AA, _SHIFT)


# ----------------------------------------------------------------------------- appearance


def _shadow(dsm: np.ndarray, gsd: float, az_deg: float, el_deg: float) -> np.ndarray:
    """Cast-shadow mask (n, n) bool of a north-up DSM (metres) for a sun at compass ``az_deg``, ``el_deg``.

    Prefix doubling: with offsets [0, L) covered, S(p) = max(S(p), S(p + L d) - L gsd tan(el))
    covers [0, 2L), where d is the unit pixel step toward the sun (rounded per step).
    """
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az), -math.cos(az)])  # (col, row) toward the sun
    drop = gsd * math.tan(el)  # ray rise per pixel, metres
    reach = float(dsm.max()) / drop  # longest shadow, pixels
    s = dsm.copy()
    n = dsm.shape[0]
    step = 1  # offsets [0, step) are covered so far
    while step <= reach and step < n:
        dc, dr = np.round(d * step).astype(int)
        h = math.hypot(dc, dr) * drop  # exact drop for the rounded offset
        dst = s[max(0, -dr) : n - max(0, dr), max(0, -dc) : n - max(0, dc)]
        src = s[max(0, dr) : n - max(0, -dr), max(0, dc) : n - max(0, -dc)]
        np.maximum(dst, src - np.float32(h), out=dst)
        step *= 2
    np.subtract(s, dsm, out=s)
    return s > np.float32(0.3)


def _crown_normals(crown: np.ndarray, gsd: float) -> tuple[np.ndarray, np.ndarray]:
    """Slopes (dh/dx east, dh/dy south), unitless, of the smoothed (n, n) crown height map, at half resolution.

    Crowns are shaded smoothly, so half resolution is enough and 4x cheaper.
    """
    m = max(2, crown.shape[0] // 2)
    half = cv2.resize(crown, (m, m), interpolation=cv2.INTER_AREA)
    half = cv2.GaussianBlur(half, (0, 0), max(0.6, 1.2 / (2 * gsd)))  # ~1.2 m: rounds the stepped domes
    k = 1.0 / (8 * gsd * crown.shape[0] / m)  # Sobel sums 8 x the step; half-res pixels are 2 gsd wide
    return cv2.Sobel(half, cv2.CV_32F, 1, 0, ksize=3, scale=k), cv2.Sobel(half, cv2.CV_32F, 0, 1, ksize=3, scale=k)


def _render(
    cv: _Canvas,
    gsd: float,
    sun: tuple[float, float],
    veg_gain: tuple[float, float, float],
    tint: tuple[float, float, float],
    saturation: float,
    normals: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """Lit, colour-graded RGB uint8 of the canvas for one sun (compass az, elevation; degrees)."""
    n = cv.dsm.shape[0]
    az, el = math.radians(sun[0]), math.radians(sun[1])
    sx, sy, sz = math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)
    # pitched roof facets (30 deg pitch) via a LUT on the facet azimuth code; 128 = lit like flat ground
    fa = np.radians((np.arange(256) - 1) / 254 * 360)
    p = math.radians(30)
    lut = (np.sin(fa) * math.sin(p) * sx - np.cos(fa) * math.sin(p) * sy + math.cos(p) * sz) / sz
    lut[0] = 1.0
    light = cv2.LUT(cv.aspect, np.clip(lut * 128, 50, 200).astype(np.uint8))
    gx, gy = normals
    dome = (-gx * sx - gy * sy + sz) / (np.sqrt(gx * gx + gy * gy + 1) * sz)
    dome = cv2.resize(cv2.convertScaleAbs(np.clip(dome, 0.45, 1.35), alpha=128), (n, n), interpolation=cv2.INTER_LINEAR)
    light = cv2.multiply(light, dome, scale=1 / 128)
    # shadow and season as one per-channel LUT on code = 2 * shadow + vegetation
    code = cv2.bitwise_or(_shadow(cv.dsm, gsd, sun[0], sun[1]).view(np.uint8) * np.uint8(2), cv.veg >> 7)
    table = np.zeros((256, 1, 3), np.float64)
    f_shadow = np.array([0.50, 0.55, 0.66])  # bluish skylight in shadow
    for c in range(4):
        table[c, 0] = (f_shadow if c & 2 else 1.0) * (np.array(veg_gain) if c & 1 else 1.0)
    factor = cv2.LUT(cv2.merge([code, code, code]), np.clip(table * 128, 0, 255).astype(np.uint8))
    out = cv2.multiply(cv2.multiply(cv.albedo, cv2.merge([light, light, light]), scale=1 / 128), factor, scale=1 / 128)
    # tint and saturation about the luma, as one colour matrix
    lum = np.array([0.299, 0.587, 0.114])
    mat = np.diag(tint) @ ((1 - saturation) * np.tile(lum, (3, 1)) + saturation * np.eye(3))
    return cv2.transform(out, mat.astype(np.float32))


def _texture(cv: _Canvas, rng: np.random.Generator, size_m: float) -> None:
    """Multiply the albedo by multi-octave value noise: fine wear and grain, coarse colour drift."""
    n = cv.dsm.shape[0]
    fine = _value_noise(rng, n, size_m, (1.5, 4.0, 12.0), (0.05, 0.05, 0.05))
    grain = cv2.convertScaleAbs(fine, alpha=128, beta=128)  # 128 = 1.0
    cv2.copyTo(cv2.convertScaleAbs(fine, alpha=320, beta=128), cv.veg, grain)  # lawns are rougher than roofs
    m = max(8, int(size_m / 8))  # coarse drift needs no more than 8 m samples
    coarse = _value_noise(rng, m, size_m, (40.0, 150.0, 500.0), (0.06, 0.06, 0.05), channels=3)
    coarse = cv2.resize(cv2.convertScaleAbs(coarse, alpha=128, beta=128), (n, n), interpolation=cv2.INTER_LINEAR)
    cv.albedo = cv2.multiply(cv2.multiply(cv.albedo, cv2.merge([grain, grain, grain]), scale=1 / 128), coarse, scale=1 / 128)


def generate_city(name: str, size_px: int, gsd_m: float, seed: int) -> CityLayers:
    """Generate city ``name`` as a ``size_px`` square at ``gsd_m`` metres per pixel.

    Deterministic in (name, size_px, gsd_m, seed).  The city's geometry depends
    on the side in metres (size_px * gsd_m), not on the resolution.
    """
    st = city_style(name)
    if not gsd_m > 0:
        raise ValueError(f"gsd_m must be > 0, got {gsd_m}")
    if int(size_px) != size_px or size_px < 64:
        raise ValueError(f"size_px must be an integer >= 64, got {size_px}")
    n = int(size_px)
    size_m = n * gsd_m
    rng = np.random.default_rng([int(seed) % 2**64, zlib.crc32(name.encode())])
    geo_rng, tex_rng, look_rng = rng.spawn(3)
    lat = _make_lattice(geo_rng, st, size_m)
    scene = _build_scene(geo_rng, st, lat, size_m)
    water = _water_polys(geo_rng, st, size_m)
    canvas = _draw(scene, lat, st, water, n, gsd_m, geo_rng)
    _texture(canvas, tex_rng, size_m)
    normals = _crown_normals(canvas.crown, gsd_m)
    # the map keeps the true season and is a bit punchier; the earth gets its own sun, season and grade
    map_rgb = _render(canvas, gsd_m, st.map_sun, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 1.08, normals)
    sun = (st.earth_sun[0] + look_rng.uniform(-12, 12), float(np.clip(st.earth_sun[1] + look_rng.uniform(-5, 5), 20, 70)))
    earth = _render(canvas, gsd_m, sun, st.earth_veg_gain, st.earth_tint, st.earth_saturation, normals)
    earth = cv2.GaussianBlur(earth, (0, 0), 0.8)
    grain = np.frombuffer(look_rng.bytes(n * n), np.uint8).reshape(n, n) & np.uint8(7)  # sensor noise, +-3.5
    earth = cv2.subtract(cv2.add(earth, cv2.merge([grain, grain, grain])), (4, 4, 4, 0))
    return CityLayers(map_rgb=map_rgb, earth_rgb=earth, dsm_m=canvas.dsm)
