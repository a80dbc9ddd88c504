# @package _global_
# The camera-regression role on a 2-core CPU in <= 30 minutes (measured: docs/RESULTS.md):
#   python train.py experiment=cpu_camera_regression
# The rotation-aware network with every output regressed, the heading too
# (model=camera_polar_regression), on cpu_camera_hybrid's recipe, which this preset takes
# whole: the two differ only in classifying or regressing the heading (the paper's §IV-A).
# The Melekhov-faithful network: experiment=cpu_paper_camera_regression (the paper's optimiser)
# and experiment=cpu_melekhov_camera_regression (this machine's optimiser).
defaults:
  - cpu_camera_hybrid
  - override /model: camera_polar_regression

tags: [cpu, camera_regression]
