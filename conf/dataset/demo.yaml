# Generates in about a minute: the paper's geometry and all 12 cities, at
# 1 m/px, few small pairs. For the whole-pipeline demo and quick looks.
defaults:
  - paper
  - _self_
name: demo
counts:
  train: 360
  val: 72
  test: 72
world:
  gsd_m: 1.0
  cuboid_m: 800.0
camera:
  width_px: 96
  height_px: 96
satellite:
  size_px: 96
