# A long flight, for drift: 15 min and about 11 km over the same unseen city, with turns and altitude and tilt changes
# within the dataset's ranges (the path loops over the city, steered back toward its centre when it strays), filmed at
# 10 Hz to keep its generation and VO within a sitting (9000 frames; the paper's flight: 4000 at 20 Hz).
#   python -m xview.sim.flight dataset=cpu_film flight=long
defaults:
  - paper
  - _self_
name: long
frames: 9000               # 900 s at 10 Hz
rate_hz: 10.0
speed_mps: 12.5            # ~11 km
