"""Procedural, seeded cities: the embedded default world of the simulator.

Every city is a square north-up raster (row 0 = north, column grows east) of
``size_px`` x ``size_px`` pixels at ``gsd_m`` metres per pixel, made of

* ``dsm_m``: height above ground in metres (0 = ground, roofs / crowns / cars > 0),
* ``map_rgb``: the "Google Maps" appearance (what a satellite crop gives),
* ``earth_rgb``: the "Google Earth" appearance of the SAME geometry, with another
  colour grading, season, sun (so other shadows), a little blur and sensor noise.

Both appearances are true orthophotos: a roof is drawn at its footprint, so the
texture can be draped on the DSM by a renderer.

Geometry is drawn from a street lattice ``(u, v)`` in metres that is mapped to
the world by a rotation, a smooth warp (curvy suburbs) and bilinear node
jitter (organic old towns).  All random draws are in metres and depend only on
the raster side in metres, so ``gsd_m`` changes resolution, not the city.
World coordinates ``(x, y)`` are metres east and south of the north-west corner.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import cv2
import numpy as np

from xview.errors import ConfigError

TRAIN_CITIES = (
    "atlanta",
    "austin",
    "boston",
    "champaign",
    "chicago",
    "miami",
    "san_francisco",
    "springfield",
    "st_louis",
)
TEST_CITIES = ("detroit", "orlando", "portland")  # unseen cities, as in the paper
CITY_NAMES = TRAIN_CITIES + TEST_CITIES

RGB = tuple[int, int, int]
_SHIFT = 4  # cv2 drawing fixed-point bits: sub-pixel vertices
_ONE = 1 << _SHIFT


@dataclass(frozen=True)
class CityStyle:
    """Every knob of one city; lengths in metres, angles in degrees, colours RGB."""

    description: str
    layout: str  # "grid" (straight) | "organic" (jittered, mildly bent) | "curvy" (strongly bent)
    grid_angle_deg: float  # street grid rotation, counter-clockwise on the north-up map
    block_m: tuple[float, float]  # mean road spacing along the two grid axes
    spacing_jitter: float  # relative std of the spacing between neighbouring roads
    node_jitter_m: float  # std of each intersection's displacement (organic streets)
    warp_m: float  # amplitude of the smooth bending of the network (curvy streets)
    warp_wavelength_m: float
    street_width_m: float
    arterial_width_m: float
    arterial_every: int  # every n-th road of each axis is an arterial
    sidewalk_m: float
    core_radius: float  # downtown radius, fraction of half the raster side
    suburb_radius: float  # houses up to here, farmland beyond (> 1.5: none)
    park_frac: float  # fraction of blocks that are parks
    parking_frac: float  # fraction of blocks that are parking lots
    coverage: float  # fraction of downtown lots that hold a building
    frontage_m: tuple[float, float]  # downtown lot width range
    core_height_m: float  # median building height at the very centre
    edge_height_m: float  # median building height at the downtown edge
    height_sigma: float  # log-normal spread of building heights
    house_height_m: tuple[float, float]
    house_frontage_m: tuple[float, float]
    lshape_prob: float
    courtyard_prob: float
    tower_prob: float  # tall buildings drawn as podium + tower
    whole_block_prob: float  # downtown block covered by one building
    roof_palette: tuple[RGB, ...]
    house_roof_palette: tuple[RGB, ...]
    road_rgb: RGB
    paving_rgb: RGB  # sidewalks, plazas, driveways
    lawn_rgb: RGB
    tree_palette: tuple[RGB, ...]
    park_trees_per_ha: float
    yard_trees: float  # mean trees per house lot
    street_tree_m: float  # spacing of street trees, 0 = none
    palm_frac: float  # fraction of trees that are small palms
    pool_prob: float  # backyard pools per house
    water: str  # "none" | "lake_east" | "coast_east" | "bay_north" | "river"
    water_rgb: RGB
    map_sun: tuple[float, float]  # (azimuth from north clockwise, elevation)
    earth_sun: tuple[float, float]
    earth_veg_gain: tuple[float, float, float]  # season: RGB gain on vegetation
    earth_tint: tuple[float, float, float]  # RGB gain of the whole earth image
    earth_saturation: float


_GREY_ROOFS: tuple[RGB, ...] = ((150, 150, 148), (120, 122, 125), (178, 176, 170), (95, 98, 102), (200, 198, 192))
_BRICK_ROOFS: tuple[RGB, ...] = ((140, 82, 62), (118, 70, 58), (160, 110, 88), (96, 84, 78), (130, 120, 110))
_PASTEL_ROOFS: tuple[RGB, ...] = ((232, 230, 222), (214, 196, 170), (200, 214, 216), (236, 214, 200), (190, 190, 186))
_SHINGLES: tuple[RGB, ...] = ((92, 88, 84), (120, 104, 90), (70, 72, 76), (140, 128, 112), (110, 80, 66))
_TILE_ROOFS: tuple[RGB, ...] = ((176, 98, 70), (196, 130, 96), (150, 84, 64), (222, 206, 186), (160, 150, 140))
_GREEN_TREES: tuple[RGB, ...] = ((52, 82, 42), (66, 96, 48), (40, 70, 38), (78, 104, 58))
_DRY_TREES: tuple[RGB, ...] = ((74, 86, 52), (92, 98, 62), (60, 74, 46))

# One style per city, loosely after the real one.
_STYLES: dict[str, CityStyle] = {
    # atlanta: tree-canopy city, mid-rise downtown, organic-ish streets, no water.
    "atlanta": CityStyle(
        description="leafy, mid-rise core, jittered streets, dense tree canopy, no water",
        layout="organic", grid_angle_deg=8.0, block_m=(120.0, 100.0), spacing_jitter=0.25, node_jitter_m=9.0, warp_m=15.0, warp_wavelength_m=900.0,
        street_width_m=9.0, arterial_width_m=16.0, arterial_every=4, sidewalk_m=2.5,
        core_radius=0.35, suburb_radius=1.6, park_frac=0.08, parking_frac=0.06,
        coverage=0.7, frontage_m=(18.0, 40.0), core_height_m=55.0, edge_height_m=12.0, height_sigma=0.5,
        house_height_m=(5.0, 9.0), house_frontage_m=(16.0, 26.0), lshape_prob=0.25, courtyard_prob=0.1, tower_prob=0.35, whole_block_prob=0.08,
        roof_palette=_GREY_ROOFS, house_roof_palette=_SHINGLES, road_rgb=(78, 78, 80), paving_rgb=(176, 172, 164),
        lawn_rgb=(84, 118, 60), tree_palette=_GREEN_TREES, park_trees_per_ha=160.0, yard_trees=2.5, street_tree_m=10.0, palm_frac=0.0, pool_prob=0.04,
        water="none", water_rgb=(60, 80, 90),
        map_sun=(150.0, 55.0), earth_sun=(215.0, 40.0), earth_veg_gain=(1.05, 0.95, 0.8), earth_tint=(1.04, 1.0, 0.94), earth_saturation=0.95,
    ),
    # austin: rotated downtown grid by the Colorado river, low sprawl, dry lawns.
    "austin": CityStyle(
        description="grid rotated 20 deg, river through town, dry tones, mid-rise core",
        layout="grid", grid_angle_deg=20.0, block_m=(90.0, 90.0), spacing_jitter=0.1, node_jitter_m=0.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=9.0, arterial_width_m=18.0, arterial_every=3, sidewalk_m=2.5,
        core_radius=0.3, suburb_radius=1.2, park_frac=0.06, parking_frac=0.1,
        coverage=0.75, frontage_m=(15.0, 35.0), core_height_m=50.0, edge_height_m=10.0, height_sigma=0.55,
        house_height_m=(4.0, 8.0), house_frontage_m=(15.0, 24.0), lshape_prob=0.2, courtyard_prob=0.05, tower_prob=0.35, whole_block_prob=0.05,
        roof_palette=_GREY_ROOFS, house_roof_palette=_TILE_ROOFS, road_rgb=(84, 82, 80), paving_rgb=(190, 184, 172),
        lawn_rgb=(114, 132, 70), tree_palette=_DRY_TREES, park_trees_per_ha=90.0, yard_trees=1.2, street_tree_m=14.0, palm_frac=0.0, pool_prob=0.1,
        water="river", water_rgb=(66, 86, 94),
        map_sun=(160.0, 62.0), earth_sun=(230.0, 45.0), earth_veg_gain=(1.1, 0.98, 0.8), earth_tint=(1.06, 1.0, 0.92), earth_saturation=1.0,
    ),
    # boston: irregular organic streets, brick row houses, river (Charles).
    "boston": CityStyle(
        description="irregular organic streets, brick roofs, courtyards, river",
        layout="organic", grid_angle_deg=-12.0, block_m=(75.0, 60.0), spacing_jitter=0.35, node_jitter_m=12.0, warp_m=25.0, warp_wavelength_m=500.0,
        street_width_m=8.0, arterial_width_m=14.0, arterial_every=4, sidewalk_m=2.0,
        core_radius=0.55, suburb_radius=1.6, park_frac=0.06, parking_frac=0.04,
        coverage=0.85, frontage_m=(8.0, 20.0), core_height_m=24.0, edge_height_m=12.0, height_sigma=0.45,
        house_height_m=(7.0, 12.0), house_frontage_m=(8.0, 14.0), lshape_prob=0.3, courtyard_prob=0.25, tower_prob=0.15, whole_block_prob=0.06,
        roof_palette=_BRICK_ROOFS, house_roof_palette=_BRICK_ROOFS, road_rgb=(74, 74, 76), paving_rgb=(168, 150, 136),
        lawn_rgb=(82, 112, 58), tree_palette=_GREEN_TREES, park_trees_per_ha=140.0, yard_trees=0.8, street_tree_m=12.0, palm_frac=0.0, pool_prob=0.0,
        water="river", water_rgb=(56, 72, 84),
        map_sun=(140.0, 48.0), earth_sun=(205.0, 35.0), earth_veg_gain=(1.15, 0.92, 0.72), earth_tint=(1.05, 0.98, 0.92), earth_saturation=0.9,
    ),
    # champaign: small college town, low houses, lots of green, farmland around.
    "champaign": CityStyle(
        description="sparse regular grid, low houses, lawns, farmland at the edges",
        layout="grid", grid_angle_deg=0.0, block_m=(110.0, 130.0), spacing_jitter=0.08, node_jitter_m=0.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=8.0, arterial_width_m=13.0, arterial_every=5, sidewalk_m=2.0,
        core_radius=0.12, suburb_radius=0.62, park_frac=0.07, parking_frac=0.05,
        coverage=0.55, frontage_m=(20.0, 40.0), core_height_m=14.0, edge_height_m=8.0, height_sigma=0.35,
        house_height_m=(4.0, 7.5), house_frontage_m=(18.0, 28.0), lshape_prob=0.2, courtyard_prob=0.05, tower_prob=0.1, whole_block_prob=0.05,
        roof_palette=_GREY_ROOFS, house_roof_palette=_SHINGLES, road_rgb=(88, 88, 88), paving_rgb=(182, 178, 170),
        lawn_rgb=(96, 134, 66), tree_palette=_GREEN_TREES, park_trees_per_ha=110.0, yard_trees=1.8, street_tree_m=13.0, palm_frac=0.0, pool_prob=0.03,
        water="none", water_rgb=(64, 84, 88),
        map_sun=(165.0, 58.0), earth_sun=(140.0, 42.0), earth_veg_gain=(0.95, 1.08, 0.85), earth_tint=(1.0, 1.02, 0.98), earth_saturation=1.05,
    ),
    # chicago: dense rectilinear grid, tall downtown, Lake Michigan to the east.
    "chicago": CityStyle(
        description="dense rectilinear grid, tall towers, lake on the east side",
        layout="grid", grid_angle_deg=0.0, block_m=(100.0, 80.0), spacing_jitter=0.12, node_jitter_m=0.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=10.0, arterial_width_m=20.0, arterial_every=4, sidewalk_m=3.0,
        core_radius=0.55, suburb_radius=1.6, park_frac=0.04, parking_frac=0.06,
        coverage=0.92, frontage_m=(14.0, 32.0), core_height_m=75.0, edge_height_m=18.0, height_sigma=0.45,
        house_height_m=(6.0, 12.0), house_frontage_m=(8.0, 12.0), lshape_prob=0.25, courtyard_prob=0.12, tower_prob=0.55, whole_block_prob=0.12,
        roof_palette=_GREY_ROOFS, house_roof_palette=_BRICK_ROOFS, road_rgb=(70, 70, 72), paving_rgb=(170, 168, 162),
        lawn_rgb=(86, 118, 62), tree_palette=_GREEN_TREES, park_trees_per_ha=120.0, yard_trees=0.5, street_tree_m=11.0, palm_frac=0.0, pool_prob=0.0,
        water="lake_east", water_rgb=(48, 82, 104),
        map_sun=(150.0, 50.0), earth_sun=(210.0, 33.0), earth_veg_gain=(1.0, 1.0, 0.9), earth_tint=(0.96, 1.0, 1.06), earth_saturation=0.95,
    ),
    # miami: coast and canals, pastel / white roofs, palms, pools.
    "miami": CityStyle(
        description="ocean to the east, pastel and white roofs, palms and pools",
        layout="grid", grid_angle_deg=0.0, block_m=(95.0, 70.0), spacing_jitter=0.15, node_jitter_m=0.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=9.0, arterial_width_m=18.0, arterial_every=4, sidewalk_m=2.5,
        core_radius=0.3, suburb_radius=1.6, park_frac=0.05, parking_frac=0.07,
        coverage=0.7, frontage_m=(15.0, 35.0), core_height_m=60.0, edge_height_m=12.0, height_sigma=0.5,
        house_height_m=(4.0, 8.0), house_frontage_m=(15.0, 22.0), lshape_prob=0.2, courtyard_prob=0.05, tower_prob=0.4, whole_block_prob=0.04,
        roof_palette=_PASTEL_ROOFS, house_roof_palette=_TILE_ROOFS, road_rgb=(90, 90, 92), paving_rgb=(214, 208, 196),
        lawn_rgb=(110, 140, 70), tree_palette=_GREEN_TREES, park_trees_per_ha=90.0, yard_trees=1.2, street_tree_m=14.0, palm_frac=0.7, pool_prob=0.35,
        water="coast_east", water_rgb=(40, 110, 124),
        map_sun=(170.0, 65.0), earth_sun=(120.0, 50.0), earth_veg_gain=(1.05, 1.0, 0.9), earth_tint=(1.04, 1.02, 0.96), earth_saturation=1.1,
    ),
    # san_francisco: grid rotated ~ -10 deg, dense pastel row houses, bay to the north.
    "san_francisco": CityStyle(
        description="grid rotated, dense narrow row houses, bay on the north side",
        layout="grid", grid_angle_deg=-10.0, block_m=(115.0, 75.0), spacing_jitter=0.08, node_jitter_m=0.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=10.0, arterial_width_m=18.0, arterial_every=5, sidewalk_m=3.0,
        core_radius=0.35, suburb_radius=1.6, park_frac=0.04, parking_frac=0.04,
        coverage=0.95, frontage_m=(7.0, 14.0), core_height_m=60.0, edge_height_m=11.0, height_sigma=0.45,
        house_height_m=(7.0, 11.0), house_frontage_m=(7.0, 10.0), lshape_prob=0.15, courtyard_prob=0.05, tower_prob=0.35, whole_block_prob=0.05,
        roof_palette=_PASTEL_ROOFS, house_roof_palette=_PASTEL_ROOFS, road_rgb=(92, 92, 94), paving_rgb=(196, 192, 184),
        lawn_rgb=(98, 124, 70), tree_palette=_GREEN_TREES, park_trees_per_ha=130.0, yard_trees=0.2, street_tree_m=0.0, palm_frac=0.0, pool_prob=0.0,
        water="bay_north", water_rgb=(52, 84, 104),
        map_sun=(175.0, 52.0), earth_sun=(230.0, 38.0), earth_veg_gain=(1.1, 0.95, 0.85), earth_tint=(1.02, 1.0, 1.04), earth_saturation=0.92,
    ),
    # springfield: sparse curvy suburb, low houses, green, farmland around, a lake.
    "springfield": CityStyle(
        description="curvy suburban streets, low houses, lots of green, farmland edges",
        layout="curvy", grid_angle_deg=30.0, block_m=(140.0, 110.0), spacing_jitter=0.15, node_jitter_m=3.0, warp_m=45.0, warp_wavelength_m=600.0,
        street_width_m=8.0, arterial_width_m=13.0, arterial_every=5, sidewalk_m=1.5,
        core_radius=0.1, suburb_radius=0.65, park_frac=0.08, parking_frac=0.04,
        coverage=0.5, frontage_m=(20.0, 40.0), core_height_m=12.0, edge_height_m=7.0, height_sigma=0.3,
        house_height_m=(4.0, 7.0), house_frontage_m=(20.0, 30.0), lshape_prob=0.2, courtyard_prob=0.02, tower_prob=0.05, whole_block_prob=0.05,
        roof_palette=_GREY_ROOFS, house_roof_palette=_SHINGLES, road_rgb=(86, 86, 86), paving_rgb=(180, 176, 168),
        lawn_rgb=(92, 132, 60), tree_palette=_GREEN_TREES, park_trees_per_ha=120.0, yard_trees=2.0, street_tree_m=0.0, palm_frac=0.0, pool_prob=0.06,
        water="none", water_rgb=(60, 82, 86),
        map_sun=(155.0, 60.0), earth_sun=(250.0, 40.0), earth_veg_gain=(1.2, 0.95, 0.7), earth_tint=(1.04, 1.0, 0.94), earth_saturation=1.0,
    ),
    # st_louis: regular grid, brick, the Mississippi as a wide river.
    "st_louis": CityStyle(
        description="regular grid, brick roofs, wide river, mid-rise core",
        layout="grid", grid_angle_deg=5.0, block_m=(110.0, 95.0), spacing_jitter=0.1, node_jitter_m=2.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=9.0, arterial_width_m=17.0, arterial_every=4, sidewalk_m=2.5,
        core_radius=0.35, suburb_radius=1.6, park_frac=0.06, parking_frac=0.09,
        coverage=0.8, frontage_m=(12.0, 30.0), core_height_m=45.0, edge_height_m=12.0, height_sigma=0.45,
        house_height_m=(6.0, 11.0), house_frontage_m=(10.0, 16.0), lshape_prob=0.25, courtyard_prob=0.15, tower_prob=0.3, whole_block_prob=0.06,
        roof_palette=_BRICK_ROOFS, house_roof_palette=_BRICK_ROOFS, road_rgb=(80, 78, 78), paving_rgb=(176, 166, 154),
        lawn_rgb=(90, 120, 62), tree_palette=_GREEN_TREES, park_trees_per_ha=120.0, yard_trees=1.2, street_tree_m=12.0, palm_frac=0.0, pool_prob=0.0,
        water="river", water_rgb=(80, 84, 82),
        map_sun=(145.0, 52.0), earth_sun=(200.0, 38.0), earth_veg_gain=(1.1, 0.96, 0.78), earth_tint=(1.05, 1.0, 0.94), earth_saturation=0.95,
    ),
    # detroit (test): wide grid, vacant green lots, low-rise, the Detroit river.
    "detroit": CityStyle(
        description="wide grid, vacant green lots, low-rise, river",
        layout="grid", grid_angle_deg=12.0, block_m=(130.0, 70.0), spacing_jitter=0.12, node_jitter_m=1.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=9.0, arterial_width_m=22.0, arterial_every=4, sidewalk_m=2.5,
        core_radius=0.25, suburb_radius=1.6, park_frac=0.1, parking_frac=0.1,
        coverage=0.55, frontage_m=(15.0, 35.0), core_height_m=45.0, edge_height_m=9.0, height_sigma=0.5,
        house_height_m=(5.0, 8.0), house_frontage_m=(10.0, 16.0), lshape_prob=0.2, courtyard_prob=0.1, tower_prob=0.3, whole_block_prob=0.05,
        roof_palette=_GREY_ROOFS, house_roof_palette=_SHINGLES, road_rgb=(82, 82, 84), paving_rgb=(172, 170, 164),
        lawn_rgb=(100, 124, 64), tree_palette=_GREEN_TREES, park_trees_per_ha=100.0, yard_trees=1.0, street_tree_m=14.0, palm_frac=0.0, pool_prob=0.0,
        water="river", water_rgb=(58, 80, 92),
        map_sun=(160.0, 48.0), earth_sun=(215.0, 36.0), earth_veg_gain=(1.0, 1.02, 0.88), earth_tint=(0.98, 1.0, 1.04), earth_saturation=1.0,
    ),
    # orlando (test): curvy suburbs by a lake, tile roofs, palms and pools.
    "orlando": CityStyle(
        description="curvy suburbs by a lake, park ponds, tile roofs, palms, pools",
        layout="curvy", grid_angle_deg=-25.0, block_m=(120.0, 95.0), spacing_jitter=0.15, node_jitter_m=4.0, warp_m=35.0, warp_wavelength_m=550.0,
        street_width_m=8.0, arterial_width_m=16.0, arterial_every=4, sidewalk_m=1.5,
        core_radius=0.15, suburb_radius=1.6, park_frac=0.06, parking_frac=0.08,
        coverage=0.6, frontage_m=(18.0, 36.0), core_height_m=30.0, edge_height_m=9.0, height_sigma=0.45,
        house_height_m=(4.0, 7.0), house_frontage_m=(16.0, 22.0), lshape_prob=0.2, courtyard_prob=0.05, tower_prob=0.25, whole_block_prob=0.05,
        roof_palette=_PASTEL_ROOFS, house_roof_palette=_TILE_ROOFS, road_rgb=(88, 88, 90), paving_rgb=(206, 200, 188),
        lawn_rgb=(104, 138, 66), tree_palette=_GREEN_TREES, park_trees_per_ha=100.0, yard_trees=1.0, street_tree_m=0.0, palm_frac=0.45, pool_prob=0.3,
        water="lake_east", water_rgb=(54, 96, 96),
        map_sun=(165.0, 66.0), earth_sun=(105.0, 48.0), earth_veg_gain=(1.05, 1.0, 0.9), earth_tint=(1.03, 1.01, 0.97), earth_saturation=1.08,
    ),
    # portland (test): small blocks on a slightly rotated grid, lush, river.
    "portland": CityStyle(
        description="small square blocks, lush green, mid-rise core, river through town",
        layout="grid", grid_angle_deg=-8.0, block_m=(65.0, 65.0), spacing_jitter=0.06, node_jitter_m=1.0, warp_m=0.0, warp_wavelength_m=1000.0,
        street_width_m=8.0, arterial_width_m=16.0, arterial_every=5, sidewalk_m=2.5,
        core_radius=0.35, suburb_radius=1.6, park_frac=0.08, parking_frac=0.05,
        coverage=0.85, frontage_m=(12.0, 30.0), core_height_m=45.0, edge_height_m=11.0, height_sigma=0.45,
        house_height_m=(6.0, 10.0), house_frontage_m=(12.0, 18.0), lshape_prob=0.2, courtyard_prob=0.1, tower_prob=0.3, whole_block_prob=0.1,
        roof_palette=_GREY_ROOFS, house_roof_palette=_SHINGLES, road_rgb=(76, 78, 80), paving_rgb=(172, 172, 168),
        lawn_rgb=(78, 122, 58), tree_palette=_GREEN_TREES, park_trees_per_ha=170.0, yard_trees=1.5, street_tree_m=10.0, palm_frac=0.0, pool_prob=0.0,
        water="river", water_rgb=(58, 78, 80),
        map_sun=(150.0, 45.0), earth_sun=(205.0, 32.0), earth_veg_gain=(0.9, 1.06, 0.9), earth_tint=(0.98, 1.0, 1.03), earth_saturation=0.98,
    ),
}

_CAR_COLOURS: tuple[RGB, ...] = (
    (235, 235, 235), (30, 30, 32), (150, 152, 156), (110, 112, 118), (160, 30, 30), (40, 60, 120), (190, 190, 195),
)


def city_style(name: str) -> CityStyle:
    """The style table entry of ``name``; ValueError for an unknown city."""
    try:
        return _STYLES[name]
    except KeyError:
        raise ConfigError(f"unknown city {name!r}; valid names: {', '.join(CITY_NAMES)}") from None


@dataclass
class CityLayers:
    """One city: north-up rasters of identical geometry (row 0 = north)."""

    map_rgb: np.ndarray  # (H, W, 3) uint8 RGB, satellite-map appearance
    earth_rgb: np.ndarray  # (H, W, 3) uint8 RGB, 3D-earth appearance, same geometry
    dsm_m: np.ndarray  # (H, W) float32 metres above ground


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
    return (min(255, max(0, int(rgb[0] * g + sd * (r1 - 0.5)))), min(255, max(0, int(rgb[1] * g + sd * (r2 - 0.5)))), min(255, max(0, int(rgb[2] * g + sd * (r3 - 0.5)))))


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
                    ca, cb = rng.uniform(yard[0] + pb / 2, max(yard[0] + pb / 2 + 0.1, yard[1] - pb / 2)), rng.uniform(yard[2] + pa / 2, max(yard[2] + pa / 2 + 0.1, yard[3] - pa / 2))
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
            for off in ((-0.2, 0.2) if arterial else (0.0,)):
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
    kind = np.select(
        [~inside, r > st.suburb_radius, x < st.park_frac, x < st.park_frac + st.parking_frac, downtown], [0, 1, 2, 3, 4], 5
    )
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


def _draw(sc: _Scene, lat: _Lattice, st: CityStyle, water: list[np.ndarray], n: int, gsd: float, rng: np.random.Generator) -> _Canvas:
    """Rasterise the scene: ground, strokes, water, cars, buildings, trees."""
    alb = np.empty((n, n, 3), np.uint8)
    alb[:] = st.road_rgb
    aspect = np.zeros((n, n), np.uint8)
    dsm = np.zeros((n, n), np.float32)
    crown = np.zeros((n, n), np.float32)
    aa = cv2.LINE_AA

    def world(polys: list[np.ndarray], sub: float = 0.0) -> list[np.ndarray]:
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

    cv2.fillPoly(alb, world(sc.sidewalks, 8.0), st.paving_rgb, aa, _SHIFT)
    for poly, (_, rgb) in zip(world([g[0] for g in sc.grounds], 8.0), sc.grounds):
        cv2.fillPoly(alb, [poly], rgb, aa, _SHIFT)
    for (lines, rgb, w), px in zip(sc.strokes, [world(s[0]) for s in sc.strokes]):
        if px:
            cv2.polylines(alb, px, False, rgb, max(1, int(round(w / gsd))), aa, _SHIFT)
    # water over the ground layers (rivers get bridges); 3-D objects near water are dropped below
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

    def dry(polys: list[np.ndarray]) -> np.ndarray:
        """(len(polys),) bool: the polygon's first vertex is away from water."""
        if not polys:
            return np.zeros(0, bool)
        c = np.array([p[0] for p in polys]) // (_ONE * 8)
        return wmask[np.clip(c[:, 1], 0, wmask.shape[0] - 1), np.clip(c[:, 0], 0, wmask.shape[1] - 1)] == 0

    if sc.cars:
        car = np.array(sc.cars)
        c, s_ = np.cos(car[:, 4]), np.sin(car[:, 4])
        corner = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) / 2
        for f, colour in ((1.0, None), (0.5, (36, 40, 46))):  # body, then the dark glass cabin
            lu, lv = corner[:, 0] * car[:, 2:3] * f, corner[:, 1] * car[:, 3:4] * f
            quads = np.stack([car[:, :1] + c[:, None] * lu - s_[:, None] * lv, car[:, 1:2] + s_[:, None] * lu + c[:, None] * lv], -1)
            px = _px(lat.to_world(quads), gsd)
            keep = dry(list(px))
            if colour is None:
                for k, rgb in enumerate(_CAR_COLOURS):
                    cv2.fillPoly(alb, list(px[keep & (car[:, 5] == k)]), rgb, aa, _SHIFT)
                cv2.fillPoly(dsm, list(px[keep]), 1.5, cv2.LINE_8, _SHIFT)
            else:
                cv2.fillPoly(alb, list(px[keep]), colour, aa, _SHIFT)

    cont_px = world([c for b in sc.buildings for c in b[0]])
    first = np.cumsum([0] + [len(b[0]) for b in sc.buildings])
    ok_b = dry([cont_px[k] for k in first[:-1]])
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
    boxes = world([b[0] for b in sc.boxes])
    for px, (_, rgb, h), ok in zip(boxes, sc.boxes, dry(boxes)):
        if ok:
            cv2.fillConvexPoly(alb, px, rgb, aa, _SHIFT)
            cv2.fillConvexPoly(dsm, px, float(h), cv2.LINE_8, _SHIFT)

    if sc.trees:
        tr = np.array([t[:4] for t in sc.trees])
        centres = _px(lat.to_world(tr[:, :2]), gsd)
        for (cx, cy), (r, h), (_, _, _, _, rgb, palm), ok in zip(centres.tolist(), tr[:, 2:4].tolist(), sc.trees, dry(list(centres[:, None]))):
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
    return _Canvas(alb, _vegetation(alb), aspect, crown, dsm)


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


def _render(cv: _Canvas, gsd: float, sun: tuple[float, float], veg_gain: tuple[float, float, float], tint: tuple[float, float, float], saturation: float,
            normals: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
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
