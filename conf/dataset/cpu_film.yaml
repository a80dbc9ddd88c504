# The cpu dataset with UAV views filmed the way a camera films: each 128-px pixel is the mean of 4x4 samples
# (render.supersample), as a flight's 512-px frame comes down to the networks (geoloc.view_interpolation=area).
# With supersample 1 the networks read the mip pyramid's blur as altitude and tilt, and a flight frame reads
# differently over each city (python -m xview.evaluation.view_check; docs/TRAINING.md).
#   python -m xview.sim.generate dataset=cpu_film
defaults:
  - cpu
  - _self_
name: cpu_film
render:
  supersample: 4
