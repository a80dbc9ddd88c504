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

The package: styles (each city's knobs), layout (its polygons in metres) and raster (drawn, shaded and textured).
"""

from xview.sim.cities.raster import _shadow, generate_city
from xview.sim.cities.styles import CITY_NAMES, TEST_CITIES, TRAIN_CITIES, CityLayers, CityStyle, city_style

__all__ = ["CITY_NAMES", "TEST_CITIES", "TRAIN_CITIES", "CityLayers", "CityStyle", "city_style", "generate_city", "_shadow"]
