# A dataset that trains in tens of minutes on a 2-core CPU: the paper's
# geometry and cities, fewer pairs, 128-px images.
defaults:
  - paper
  - _self_
name: cpu
counts:
  train: 6000
  val: 600
  test: 600
camera:
  width_px: 128
  height_px: 128
satellite:
  size_px: 128
