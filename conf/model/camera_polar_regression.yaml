# The regression role on xview's rotation-aware network (beyond the paper; xview/models/camera_polar.py):
# the camera_polar_hybrid's polar trunks and aligned pose head, with the heading regressed too
# (the circular mean of the correlation's softmax, trained on its wrapped L1 error) where the
# hybrid classifies it: the paper's classification-vs-regression comparison (§IV-A) on this network.
defaults:
  - camera_polar_hybrid
  - _self_

_target_: xview.models.camera_polar.CameraPolarRegression
heading_objective: regress
heading_weight: 0.05       # per degree of wrapped heading error
