"""A city's geometry: the street lattice, the blocks' buildings, trees, cars and water, as polygons in metres."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from xview.sim.cities.styles import _CAR_COLOURS, _GREEN_TREES, _GREY_ROOFS, RGB, CityStyle

# ----------------------------------------------------------------------------- lattice


@dataclass
class _Lattice:
    """Street lattice: roads at ``u = us[i]`` and ``v = vs[j]`` (metres), mapped to the world."""

    us: np.ndarray  # (nu,) road positions along u, metres
    vs: np.ndarray  # (nv,) road positions along v, metres
    wu: np.ndarray  # (nu,) road widths, metres
    wv: np.ndarray  # (nv,) road widths, metres
    jitter: np.ndarray  # (nu, nv, 2) intersection displacement in world metres
    rot: np.ndarray  # (2, 2) lattice -> world rotation
    centre: float  # world coordinate of the lattice origin (both axes), metres
    warp: list[tuple[float, float, float, float, float]]  # (ax, ay, ku, kv, phase)

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Map lattice points (..., 2) [u, v] metres to world (..., 2) [x east, y south] metres."""
        u, v = uv[..., 0], uv[..., 1]
        xy = np.stack([u, v], -1) @ self.rot.T + self.centre
        for ax, ay, ku, kv, ph in self.warp:
            s = np.sin(ku * u + kv * v + ph)
            xy[..., 0] += ax * s
            xy[..., 1] += ay * s
        i = np.clip(np.searchsorted(self.us, u) - 1, 0, len(self.us) - 2)
        j = np.clip(np.searchsorted(self.vs, v) - 1, 0, len(self.vs) - 2)
        fu = np.clip((u - self.us[i]) / (self.us[i + 1] - self.us[i]), 0.0, 1.0)[..., None]
        fv = np.clip((v - self.vs[j]) / (self.vs[j + 1] - self.vs[j]), 0.0, 1.0)[..., None]
        jt = self.jitter
        xy += (1 - fu) * (1 - fv) * jt[i, j] + fu * (1 - fv) * jt[i + 1, j] + (1 - fu) * fv * jt[i, j + 1] + fu * fv * jt[i + 1, j + 1]
        return xy


def _road_positions(rng: np.random.Generator, half: float, spacing: float, jit: float) -> np.ndarray:
    """Road positions covering [-half, half] metres with jittered spacing."""
    n = int(2 * half / (spacing * 0.5)) + 4
    steps = spacing * np.clip(1 + jit * rng.standard_normal(n), 0.5, 1.7)
    pos = -half - rng.uniform(0, spacing) + np.concatenate([[0.0], np.cumsum(steps)])
    return pos[: int(np.searchsorted(pos, half)) + 2]


def _make_lattice(rng: np.random.Generator, st: CityStyle, size_m: float) -> _Lattice:
    """Street lattice covering the whole ``size_m`` square whatever its rotation and warp."""
    half = size_m / math.sqrt(2) + st.warp_m + 3 * st.node_jitter_m + max(st.block_m)
    us = _road_positions(rng, half, st.block_m[0], st.spacing_jitter)
    vs = _road_positions(rng, half, st.block_m[1], st.spacing_jitter)
    widths = []
    for pos in (us, vs):
        w = np.full(len(pos), st.street_width_m) * rng.uniform(0.9, 1.1, len(pos))
        w[rng.integers(st.arterial_every) :: st.arterial_every] = st.arterial_width_m
        widths.append(w)
    a = math.radians(st.grid_angle_deg)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])  # ccw on a y-down map
    warp = []
    for _ in range(0 if st.layout == "grid" else 3):  # grids stay straight whatever warp_m says
        th = rng.uniform(0, 2 * math.pi)
        k = 2 * math.pi / (st.warp_wavelength_m * rng.uniform(0.7, 1.4))
        amp = st.warp_m * rng.uniform(0.4, 0.8)
        dirn = rng.uniform(0, 2 * math.pi)
        warp.append((amp * math.cos(dirn), amp * math.sin(dirn), k * math.cos(th), k * math.sin(th), rng.uniform(0, 6.3)))
    jitter = np.clip(rng.standard_normal((len(us), len(vs), 2)) * st.node_jitter_m, -2.5 * st.node_jitter_m, 2.5 * st.node_jitter_m)
    return _Lattice(us, vs, widths[0], widths[1], jitter, rot, size_m / 2, warp)


# ----------------------------------------------------------------------------- scene


@dataclass
class _Scene:
    """Primitives in lattice metres, accumulated block by block, drawn in order."""

    sidewalks: list[np.ndarray] = field(default_factory=list)
    grounds: list[tuple[np.ndarray, RGB]] = field(default_factory=list)  # (poly, rgb)
    strokes: list[tuple[list[np.ndarray], RGB, float]] = field(default_factory=list)  # (polylines, rgb, width_m)
    cars: list[tuple[float, float, float, float, float, int]] = field(default_factory=list)  # (u, v, len, width, ang, colour index)
    buildings: list[tuple[list[np.ndarray], RGB, float, bool]] = field(default_factory=list)  # (contours, rgb, h, gable)
    boxes: list[tuple[np.ndarray, RGB, float]] = field(default_factory=list)  # rooftop boxes: (poly, rgb, h)
    trees: list[tuple[float, float, float, float, RGB, bool]] = field(default_factory=list)  # (u, v, r, h, rgb, palm)


def _rect(u0: float, v0: float, u1: float, v1: float) -> np.ndarray:
    """Axis-aligned lattice rectangle as a (4, 2) polygon."""
    return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])


def _rotrect(cu: float, cv: float, length: float, width: float, ang: float) -> np.ndarray:
    """Rectangle of ``length`` x ``width`` metres centred at (cu, cv), turned by ``ang`` rad."""
    c, s = math.cos(ang), math.sin(ang)
    d = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
    return d @ np.array([[c, s], [-s, c]]) + [cu, cv]


def _jit(rng: np.random.Generator, rgb: RGB, amount: float) -> RGB:
    """``rgb`` with a random brightness and per-channel jitter (fraction ``amount``)."""
    r0, r1, r2, r3 = rng.random(4).tolist()
    g = 1 + amount * (2 * r0 - 1)
    sd = 255 * amount * 0.5
    return (
        min(255, max(0, int(rgb[0] * g + sd * (r1 - 0.5)))),
        min(255, max(0, int(rgb[1] * g + sd * (r2 - 0.5)))),
        min(255, max(0, int(rgb[2] * g + sd * (r3 - 0.5)))),
    )


def _pick(rng: np.random.Generator, palette: tuple[RGB, ...], amount: float = 0.08) -> RGB:
    return _jit(rng, palette[rng.integers(len(palette))], amount)


def _add_tree(sc: _Scene, rng: np.random.Generator, st: CityStyle, u: float, v: float, scale: float = 1.0) -> None:
    """One tree of random size at lattice (u, v)."""
    if rng.random() < st.palm_frac:
        sc.trees.append((u, v, rng.uniform(2.0, 3.2), rng.uniform(7.0, 14.0), _pick(rng, _GREEN_TREES, 0.12), True))
    else:
        r = rng.uniform(2.5, 6.0) * scale
        sc.trees.append((u, v, r, min(20.0, max(5.0, r * rng.uniform(1.6, 3.0))), _pick(rng, st.tree_palette, 0.12), False))


def _add_parked_car(sc: _Scene, rng: np.random.Generator, cu: float, cv: float, ang: float) -> None:
    r = rng.random(4).tolist()
    sc.cars.append((cu, cv, 4.2 + 0.8 * r[0], 1.8 + 0.2 * r[1], ang + 0.08 * (r[2] - 0.5), int(r[3] * len(_CAR_COLOURS))))


def _flat_building(sc: _Scene, rng: np.random.Generator, st: CityStyle, fp: tuple[float, float, float, float], h: float, hole: bool) -> None:
    """Flat-roofed building on footprint (u0, v0, u1, v1), maybe an L, courtyard or podium + tower."""
    u0, v0, u1, v1 = fp
    du, dv = u1 - u0, v1 - v0
    rgb = _pick(rng, st.roof_palette)
    main = fp
    if hole and min(du, dv) > 28 and rng.random() < st.courtyard_prob:
        m = rng.uniform(7.0, 11.0)
        sc.buildings.append(([_rect(u0, v0, u1, v1), _rect(u0 + m, v0 + m, u1 - m, v1 - m)], rgb, h, False))
        return
    if min(du, dv) > 14 and rng.random() < st.lshape_prob:
        cu, cv = rng.uniform(0.3, 0.6) * du, rng.uniform(0.3, 0.6) * dv
        poly = np.array([[u0, v0], [u1, v0], [u1, v1 - cv], [u1 - cu, v1 - cv], [u1 - cu, v1], [u0, v1]])
        sc.buildings.append(([poly], rgb, h, False))
        main = (u0, v0, u1 - cu, v1) if (du - cu) * dv > du * (dv - cv) else (u0, v0, u1, v1 - cv)
    elif h > 30 and min(du, dv) > 20 and rng.random() < st.tower_prob:
        podium = rng.uniform(8.0, 18.0)
        sc.buildings.append(([_rect(*fp)], rgb, podium, False))
        m = min(du, dv) * rng.uniform(0.12, 0.25)
        main = (u0 + m * rng.uniform(0.5, 1.5), v0 + m * rng.uniform(0.5, 1.5), u1 - m * rng.uniform(0.5, 1.5), v1 - m * rng.uniform(0.5, 1.5))
        sc.buildings.append(([_rect(*main)], _pick(rng, st.roof_palette), h, False))
    else:
        sc.buildings.append(([_rect(*fp)], rgb, h, False))
    _roof_boxes(sc, rng, main, h)


def _roof_boxes(sc: _Scene, rng: np.random.Generator, fp: tuple[float, float, float, float], h: float) -> None:
    """AC units and skylights on a big flat roof (footprint in lattice metres)."""
    u0, v0, u1, v1 = fp
    area = (u1 - u0) * (v1 - v0)
    if area < 250 or min(u1 - u0, v1 - v0) < 8:
        return
    for _ in range(rng.poisson(area / 220)):
        a, b = rng.uniform(1.2, 4.0, 2)
        cu, cv = rng.uniform(u0 + 2 + a / 2, u1 - 2 - a / 2), rng.uniform(v0 + 2 + b / 2, v1 - 2 - b / 2)
        if rng.random() < 0.7:
            sc.boxes.append((_rect(cu - a / 2, cv - b / 2, cu + a / 2, cv + b / 2), _jit(rng, (196, 198, 200), 0.08), h + rng.uniform(0.8, 2.5)))
        else:  # skylight: dark glass, flush with the roof
            sc.boxes.append((_rect(cu - a / 2, cv - b / 2, cu + a / 2, cv + b / 2), _jit(rng, (70, 84, 96), 0.1), h + 0.1))


def _dense_block(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float], h_med: float) -> None:
    """Downtown block: lots along the long side, most holding a building."""
    u0, v0, u1, v1 = blk
    sc.grounds.append((_rect(*blk), _jit(rng, st.paving_rgb, 0.06)))
    along_u = (u1 - u0) >= (v1 - v0)
    L0, L1, D0, D1 = (u0, u1, v0, v1) if along_u else (v0, v1, u0, u1)

    def fp(a0: float, a1: float, b0: float, b1: float) -> tuple[float, float, float, float]:
        return (a0, b0, a1, b1) if along_u else (b0, a0, b1, a1)

    def height() -> float:
        return min(77.0, max(3.5, h_med * math.exp(st.height_sigma * rng.standard_normal())))  # + roof boxes <= 80

    if rng.random() < st.whole_block_prob:
        m = rng.uniform(0.0, 2.0)
        _flat_building(sc, rng, st, fp(L0 + m, L1 - m, D0 + m, D1 - m), height(), True)
        return
    depth = D1 - D0
    rows = [(D0, D1, False)] if depth < 40 else [(D0, D0 + depth * rng.uniform(0.42, 0.58), False)]
    if depth >= 40:
        rows.append((rows[0][1], D1, True))
    for r0, r1, far in rows:
        a = L0
        while a < L1 - 4:
            w = rng.uniform(*st.frontage_m)
            b = min(a + w, L1) if L1 - (a + w) > 6 else L1
            if rng.random() < st.coverage:
                front, back = rng.uniform(0, 0.08) * (r1 - r0), rng.uniform(0, 0.3) * (r1 - r0)
                if far:
                    front, back = back, front
                g0, g1 = rng.uniform(0, 1.5, 2) * (rng.random() < 0.5)
                _flat_building(sc, rng, st, fp(a + g0, b - g1, r0 + front, r1 - back), height(), False)
            elif (b - a) * (r1 - r0) > 500 and rng.random() < 0.6:
                _parking_lot(sc, rng, st, fp(a + 1, b - 1, r0 + 1, r1 - 1))
            else:
                sc.grounds.append((_rect(*fp(a + 1, b - 1, r0 + 1, r1 - 1)), _jit(rng, st.lawn_rgb, 0.1)))
                for _ in range(rng.poisson(2)):
                    tu, _, tv, _ = fp(rng.uniform(a + 1, b - 1), 0.0, rng.uniform(r0 + 1, r1 - 1), 0.0)
                    _add_tree(sc, rng, st, tu, tv)
            a = b


def _house_block(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float]) -> None:
    """Residential block: house lots with lawns, gable roofs, driveways, yard trees, pools."""
    u0, v0, u1, v1 = blk
    along_u = (u1 - u0) >= (v1 - v0)
    L0, L1, D0, D1 = (u0, u1, v0, v1) if along_u else (v0, v1, u0, u1)

    def pt(a: float, b: float) -> tuple[float, float]:
        return (a, b) if along_u else (b, a)

    def rect(a0: float, a1: float, b0: float, b1: float) -> np.ndarray:
        return _rect(*pt(a0, b0), *pt(a1, b1))

    sc.grounds.append((_rect(*blk), _jit(rng, st.lawn_rgb, 0.06)))
    depth = D1 - D0
    rows = [(D0, D1, False)] if depth < 34 else [(D0, D0 + depth / 2, False), (D0 + depth / 2, D1, True)]
    ang_long = 0.0 if along_u else math.pi / 2
    for r0, r1, far in rows:
        a = L0
        while a < L1 - 8:
            w = rng.uniform(*st.house_frontage_m)
            b = min(a + w, L1) if L1 - (a + w) > 8 else L1
            sc.grounds.append((rect(a, b, r0, r1), _jit(rng, st.lawn_rgb, 0.1)))
            hw = min(rng.uniform(8.0, 15.0), b - a - 3)
            hd = min(rng.uniform(8.0, 13.0), (r1 - r0) * 0.6)
            setback = rng.uniform(3.0, max(3.5, (r1 - r0) - hd - 4))
            setback = min(setback, 9.0)
            c0 = a + rng.uniform(1.2, max(1.3, b - a - hw - 1.2))
            h0, h1 = (r1 - setback - hd, r1 - setback) if far else (r0 + setback, r0 + setback + hd)
            if hw > 5 and hd > 5:
                sc.buildings.append(([rect(c0, c0 + hw, h0, h1)], _pick(rng, st.house_roof_palette), rng.uniform(*st.house_height_m), True))
                # driveway from the street to the house front, on the free side
                dw0 = c0 + hw + 0.5 if b - (c0 + hw) > 4 else max(a, c0 - 3.5)
                d0, d1 = (h1, r1) if far else (r0, h0)
                sc.grounds.append((rect(dw0, dw0 + 3.0, d0, d1), _jit(rng, st.paving_rgb, 0.06)))
                if rng.random() < 0.45 and d1 - d0 > 5:
                    _add_parked_car(sc, rng, *pt(dw0 + 1.5, d0 + (d1 - d0) / 2), ang_long + math.pi / 2)
                yard = (a + 2, b - 2, r0 + 2, h0 - 1) if far else (a + 2, b - 2, h1 + 1, r1 - 2)
                if yard[3] - yard[2] > 5 and rng.random() < st.pool_prob:
                    pa, pb = rng.uniform(3, 5), rng.uniform(5, 9)
                    ca, cb = (
                        rng.uniform(yard[0] + pb / 2, max(yard[0] + pb / 2 + 0.1, yard[1] - pb / 2)),
                        rng.uniform(yard[2] + pa / 2, max(yard[2] + pa / 2 + 0.1, yard[3] - pa / 2)),
                    )
                    sc.grounds.append((_rotrect(*pt(ca, cb), pb, pa, ang_long), _jit(rng, (70, 170, 200), 0.06)))
            for _ in range(rng.poisson(st.yard_trees)):
                _add_tree(sc, rng, st, *pt(rng.uniform(a + 2, b - 2), rng.uniform(r0 + 2, r1 - 2)), 0.9)
            a = b


def _park_block(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float]) -> None:
    """Park: lawn, trees, curved footpaths, sometimes a pond."""
    u0, v0, u1, v1 = blk
    sc.grounds.append((_rect(*blk), _jit(rng, st.lawn_rgb, 0.06)))
    area_ha = (u1 - u0) * (v1 - v0) / 1e4
    if rng.random() < 0.3 and min(u1 - u0, v1 - v0) > 50:
        t = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        ra, rb = (u1 - u0) * rng.uniform(0.15, 0.3), (v1 - v0) * rng.uniform(0.15, 0.3)
        rr = 1 + 0.15 * np.sin(3 * t + rng.uniform(0, 6))
        cu, cv = (u0 + u1) / 2 + rng.uniform(-0.1, 0.1) * (u1 - u0), (v0 + v1) / 2
        sc.grounds.append((np.stack([cu + ra * rr * np.cos(t), cv + rb * rr * np.sin(t)], -1), _jit(rng, st.water_rgb, 0.05)))
    paths = []
    for _ in range(rng.integers(1, 4)):
        mid = [rng.uniform(u0, u1), rng.uniform(v0, v1)]
        if rng.random() < 0.5:
            p = np.array([[rng.uniform(u0, u1), v0], mid, [rng.uniform(u0, u1), v1]])
        else:
            p = np.array([[u0, rng.uniform(v0, v1)], mid, [u1, rng.uniform(v0, v1)]])
        t = np.linspace(0, 1, 16)[:, None]
        paths.append((1 - t) ** 2 * p[0] + 2 * t * (1 - t) * p[1] + t**2 * p[2])  # quadratic Bezier
    sc.strokes.append((paths, _jit(rng, (196, 186, 160), 0.05), rng.uniform(2.5, 4.0)))
    n = rng.poisson(st.park_trees_per_ha * area_ha)
    for cu, cv in zip(rng.uniform(u0 + 2, u1 - 2, n), rng.uniform(v0 + 2, v1 - 2, n)):
        _add_tree(sc, rng, st, float(cu), float(cv), 1.2)


def _parking_lot(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float]) -> None:
    """Asphalt lot with rows of striped stalls (5 m x 2.6 m) and parked cars."""
    u0, v0, u1, v1 = blk
    sc.grounds.append((_rect(*blk), _jit(rng, st.road_rgb, 0.08)))
    along_u = (u1 - u0) >= (v1 - v0)
    L0, L1, D0, D1 = (u0, u1, v0, v1) if along_u else (v0, v1, u0, u1)
    occupancy = rng.uniform(0.3, 0.95)
    stripes = []
    d = D0 + 1.0
    ang = math.pi / 2 if along_u else 0.0  # cars point across the aisle
    while d + 5 <= D1 - 1:
        xs = np.arange(L0 + 1.5, L1 - 1.5, 2.6)
        for x in xs:
            seg = np.array([[x, d], [x, d + 5]])
            stripes.append(seg if along_u else seg[:, ::-1])
        for x in xs[:-1]:
            if rng.random() < occupancy:
                c = (x + 1.3 + rng.normal(0, 0.12), d + 2.5 + rng.normal(0, 0.2))
                _add_parked_car(sc, rng, *(c if along_u else c[::-1]), ang)
        d += 5.0 if (len(stripes) // max(len(xs), 1)) % 2 == 1 else 5.0 + 6.5  # double rows share a line, then an aisle
    if stripes:
        sc.strokes.append((stripes, (222, 222, 214), 0.15))


def _farm_block(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float]) -> None:
    """Farmland: one to three fields with crop rows, sometimes a farmstead."""
    u0, v0, u1, v1 = blk
    crops: tuple[RGB, ...] = ((118, 140, 70), (150, 150, 90), (170, 150, 100), (132, 112, 80), (96, 128, 60), (186, 170, 110))
    n = rng.integers(1, 4)
    cuts = np.sort(rng.uniform(u0, u1, n - 1))
    edges = np.concatenate([[u0], cuts, [u1]])
    for a, b in zip(edges[:-1], edges[1:]):
        rgb = _pick(rng, crops, 0.06)
        sc.grounds.append((_rect(a, v0, b, v1), rgb))
        sp = rng.uniform(3.0, 6.0)
        dark = tuple(int(c * 0.85) for c in rgb)
        if rng.random() < 0.5:
            rows = [np.array([[x, v0 + 1], [x, v1 - 1]]) for x in np.arange(a + 1, b - 1, sp)]
        else:
            rows = [np.array([[a + 1, y], [b - 1, y]]) for y in np.arange(v0 + 1, v1 - 1, sp)]
        sc.strokes.append((rows, dark, 1.0))  # type: ignore[arg-type]
    if rng.random() < 0.15:
        cu, cv = rng.uniform(u0 + 20, max(u0 + 21, u1 - 20)), rng.uniform(v0 + 20, max(v0 + 21, v1 - 20))
        sc.grounds.append((_rect(cu - 15, cv - 15, cu + 15, cv + 15), _jit(rng, st.lawn_rgb, 0.06)))
        sc.buildings.append(([_rect(cu - 6, cv - 5, cu + 6, cv + 5)], _pick(rng, st.house_roof_palette), rng.uniform(5, 8), True))
        sc.buildings.append(([_rect(cu + 4, cv + 7, cu + 14, cv + 14)], _pick(rng, _GREY_ROOFS), rng.uniform(4, 7), False))
        for _ in range(rng.poisson(6)):
            _add_tree(sc, rng, st, cu + rng.uniform(-15, 15), cv + rng.uniform(-15, 15))


def _street_edges(sc: _Scene, rng: np.random.Generator, st: CityStyle, blk: tuple[float, float, float, float], trees: bool) -> None:
    """Street trees on the sidewalk and cars parked along the curb of one block."""
    u0, v0, u1, v1 = blk
    sw = st.sidewalk_m
    for (a, b), fixed, horizontal, out in (((u0, u1), v0, True, -1), ((u0, u1), v1, True, 1), ((v0, v1), u0, False, -1), ((v0, v1), u1, False, 1)):
        if trees and st.street_tree_m > 0:
            for t in np.arange(a + 4 + rng.uniform(0, st.street_tree_m), b - 4, st.street_tree_m):
                if rng.random() < 0.8:
                    off = fixed + out * sw * 0.5
                    t = t + rng.normal(0, 1.0)
                    _add_tree(sc, rng, st, *((t, off) if horizontal else (off, t)), 0.8)
        t = a + rng.uniform(2, 8)
        off = fixed + out * (sw + 1.2)
        while t < b - 4:
            if rng.random() < 0.35:
                _add_parked_car(sc, rng, *((t, off) if horizontal else (off, t)), 0.0 if horizontal else math.pi / 2)
            t += rng.uniform(5.5, 7.0)


def _lane_marks(lat: _Lattice, st: CityStyle, farm: np.ndarray) -> list[tuple[list[np.ndarray], RGB, float]]:
    """Centre lines (solid yellow on arterials, dashed white on streets), clear of intersections.

    ``farm`` (nu + 1, nv + 1) bool: farm cells, padded by one; streets between fields have none.
    """
    out: list[tuple[list[np.ndarray], RGB, float]] = []
    for along, cross, wcross, widths, fields in ((lat.us, lat.vs, lat.wv, lat.wu, farm), (lat.vs, lat.us, lat.wu, lat.wv, farm.T)):
        lo, hi = cross[0], cross[-1]
        yellow, white = [], []
        for i, (pos, w) in enumerate(zip(along, widths)):
            arterial = w >= st.arterial_width_m
            t = np.arange(lo, hi, 1.5 if arterial else 3.0)
            k = np.clip(np.searchsorted(cross, t), 1, len(cross) - 1)
            clear = (t - cross[k - 1] > wcross[k - 1] / 2 + 2) & (cross[k] - t > wcross[k] / 2 + 2)
            if not arterial:  # cell (i - 1, k - 1) and (i, k - 1) are padded (i, k) and (i + 1, k)
                clear &= ~(fields[i, k] & fields[i + 1, k])
            for off in (-0.2, 0.2) if arterial else (0.0,):
                pts = np.stack([np.full_like(t, pos + off), t], -1)
                if along is lat.vs:
                    pts = pts[:, ::-1]
                if arterial:
                    yellow.extend(pts[s : e + 1] for s, e in _runs(clear))
                else:
                    white.extend(pts[i : i + 2] for i in np.flatnonzero(clear[:-1] & clear[1:])[::2])
            if arterial:
                for lane in (-w / 4, w / 4):
                    pts = np.stack([np.full_like(t, pos + lane), t], -1)
                    if along is lat.vs:
                        pts = pts[:, ::-1]
                    white.extend(pts[i : i + 2] for i in np.flatnonzero(clear[:-1] & clear[1:])[::3])
        out.append((yellow, (214, 180, 60), 0.2))
        out.append((white, (226, 226, 220), 0.2))
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index pairs of the True runs of a 1-D mask (end inclusive)."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def _block_types(rng: np.random.Generator, st: CityStyle, lat: _Lattice, size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per lattice cell (nu-1, nv-1): block type code and distance from the centre (fraction of half side).

    Codes: 0 outside the raster, 1 farm, 2 park, 3 parking, 4 downtown, 5 houses.
    """
    half = size_m / 2
    ua, ub = lat.us[:-1] + lat.wu[:-1] / 2, lat.us[1:] - lat.wu[1:] / 2
    va, vb = lat.vs[:-1] + lat.wv[:-1] / 2, lat.vs[1:] - lat.wv[1:] / 2
    centre = lat.to_world(np.stack(np.meshgrid((ua + ub) / 2, (va + vb) / 2, indexing="ij"), -1))
    du, dv = np.meshgrid(ub - ua, vb - va, indexing="ij")
    reach = np.hypot(du, dv)[..., None] / 2 + 10
    inside = ((centre > -reach) & (centre < size_m + reach)).all(-1) & (np.minimum(du, dv) >= 10)
    r = np.hypot(*(centre - half).transpose(2, 0, 1)) / half * rng.uniform(0.9, 1.1, du.shape)
    x = rng.random(du.shape)
    downtown = (r < st.core_radius) | ((r < st.core_radius * 1.6) & (rng.random(du.shape) < 0.4))
    kind = np.select([~inside, r > st.suburb_radius, x < st.park_frac, x < st.park_frac + st.parking_frac, downtown], [0, 1, 2, 3, 4], 5)
    return kind, r


def _build_scene(rng: np.random.Generator, st: CityStyle, lat: _Lattice, size_m: float) -> _Scene:
    """All blocks of the city, typed by distance from the centre.

    Fields swallow the minor roads between them, so farmland is crossed by
    arterials only.
    """
    sc = _Scene()
    kind, dist = _block_types(rng, st, lat, size_m)
    farm = np.pad(kind == 1, 1)  # padded: farm[i + 1, j + 1] is cell (i, j)
    tree_house = rng.uniform(0.6, 1.0)
    sw = st.sidewalk_m
    for i, j in zip(*np.nonzero(kind)):
        k = int(kind[i, j])
        a0, a1 = lat.us[i] + lat.wu[i] / 2, lat.us[i + 1] - lat.wu[i + 1] / 2
        b0, b1 = lat.vs[j] + lat.wv[j] / 2, lat.vs[j + 1] - lat.wv[j + 1] / 2
        if k == 1:
            # grow over half of each minor road shared with another field: (u0, u1, v0, v1) sides
            widths = (lat.wu[i], lat.wu[i + 1], lat.wv[j], lat.wv[j + 1])
            neighbour_farm = (farm[i, j + 1], farm[i + 2, j + 1], farm[i + 1, j], farm[i + 1, j + 2])
            g = [w / 2 if f and w < st.arterial_width_m else 0.0 for w, f in zip(widths, neighbour_farm)]
            _farm_block(sc, rng, st, (a0 - g[0], b0 - g[2], a1 + g[1], b1 + g[3]))
            continue
        sc.sidewalks.append(_rect(a0, b0, a1, b1))
        blk = (a0 + sw, b0 + sw, a1 - sw, b1 - sw)
        if k == 2:
            _park_block(sc, rng, st, blk)
        elif k == 3:
            _parking_lot(sc, rng, st, blk)
        elif k == 4:
            t = min(dist[i, j] / st.core_radius, 1.6) / 1.6
            _dense_block(sc, rng, st, blk, st.edge_height_m + (st.core_height_m - st.edge_height_m) * (1 - t) ** 1.5)
        else:
            _house_block(sc, rng, st, blk)
        _street_edges(sc, rng, st, blk, k == 2 or rng.random() < tree_house)
    sc.strokes.extend(_lane_marks(lat, st, farm))
    return sc


# ----------------------------------------------------------------------------- water


def _water_polys(rng: np.random.Generator, st: CityStyle, size_m: float) -> list[np.ndarray]:
    """Water polygons in world metres for the style's water kind."""
    s = size_m
    t = np.linspace(-0.1, 1.1, 200) * s

    def wavy(n: int = 3) -> np.ndarray:
        w = np.zeros_like(t)
        for k in range(n):
            lam = s * rng.uniform(0.2, 0.7) / (k + 1)
            w += s * 0.03 / (k + 1) * np.sin(2 * math.pi * t / lam + rng.uniform(0, 6.3))
        return w

    big = 0.2 * s
    if st.water == "lake_east" or st.water == "coast_east":
        xs = s * rng.uniform(0.78, 0.86) + wavy()
        return [np.concatenate([np.stack([xs, t], -1), [[s + big, t[-1]], [s + big, t[0]]]])]
    if st.water == "bay_north":
        ys = s * rng.uniform(0.12, 0.2) + wavy()
        return [np.concatenate([np.stack([t, ys], -1), [[t[-1], -big], [t[0], -big]]])]
    if st.water == "river":
        width = s * rng.uniform(0.05, 0.09)
        c = s * rng.uniform(0.3, 0.7) + wavy(2) * 2
        ang = rng.uniform(-0.5, 0.5) + (math.pi / 2 if rng.random() < 0.5 else 0.0)
        side = np.concatenate([np.stack([t, c - width / 2], -1), np.stack([t[::-1], c[::-1] + width / 2], -1)]) - s / 2
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        return [side @ rot.T + s / 2]
    return []
