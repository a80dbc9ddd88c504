"""The cities' styles: every knob of each procedural city (street layout, buildings, colours, sun), as data."""

from __future__ import annotations

from dataclasses import dataclass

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
# fmt: off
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
# fmt: on

_CAR_COLOURS: tuple[RGB, ...] = (
    (235, 235, 235),
    (30, 30, 32),
    (150, 152, 156),
    (110, 112, 118),
    (160, 30, 30),
    (40, 60, 120),
    (190, 190, 195),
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
