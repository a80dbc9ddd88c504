# The paper's flight, slower and shorter for the demo dataset's small cities.
defaults:
  - paper
  - _self_
name: demo
frames: 2000               # 100 s at 20 Hz
speed_mps: 11.0            # ~1.1 km
camera:
  width_px: 256            # keeps make demo within its 20 minutes
  height_px: 256
