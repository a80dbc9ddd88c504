# xview's rotation-aware scene network (beyond the paper; xview/models/scene_polar.py):
# polar descriptors, similarity = the best circular correlation, d = 1 - similarity.
_target_: xview.models.scene_polar.ScenePolar
_convert_: all
optimizer:
  lr: 1.0e-3
scheduler:                 # cosine decay to 0 over the run's epochs (stepped per epoch; callbacks.epoch_budget shortens it to the epochs max_time allows)
  _target_: xview.training.budget.CosineLR
  _partial_: true
  T_max: ${trainer.max_epochs}
  eta_min: 0.0
objective: infonce         # infonce (every other crop of the batch is a negative) | contrastive (paper eq. 2 on d)
temperature: 20.0          # InfoNCE similarity scale
margin: 0.5                # contrastive only: margin on d in [0, 2]
pretrained: null           # a camera_polar_hybrid or scene_polar checkpoint whose polar trunks start this network
angles: 72
radii: 32
log_radius: false
min_radius: 0.015625
max_radius: 1.0
supersample: 2
widths: [32, 64, 64, 96, 96]
radial_strides: [1, 2]
