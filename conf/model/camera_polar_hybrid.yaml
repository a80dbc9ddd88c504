# xview's rotation-aware camera network (beyond the paper; xview/models/camera_polar.py):
# heading classified by circular correlation of polar feature maps, altitude, tilt
# and the horizontal offset regressed in the heading-aligned frame.
_target_: xview.models.camera_polar.CameraPolarHybrid
_convert_: all
optimizer:
  lr: 2.0e-3
scheduler:                 # cosine decay to 0 over the run's epochs (stepped per epoch; callbacks.epoch_budget shortens it to the epochs max_time allows)
  _target_: xview.training.budget.CosineLR
  _partial_: true
  T_max: ${trainer.max_epochs}
  eta_min: 0.0
angles: 72                 # heading bins of 5°; a multiple of 4 (k·90° rotations are whole shifts)
radii: 32
log_radius: false          # true: log-polar (a change of scale, i.e. altitude, is a shift along the radius)
min_radius: 0.015625       # log-polar only: innermost radius, a fraction of half the image side
max_radius: 1.0            # outermost radius, a fraction of half the image side
supersample: 2             # polar samples per bin and axis, averaged (anti-aliasing of the outer rings)
widths: [32, 64, 64, 96, 96]
radial_strides: [1, 2]     # trunk layers that halve the radius
pose_widths: [128, 128]
pose_hidden: 256
pose_angle_pool: 4
pose_keep_radius: false    # true: the pose MLP takes each radial position of its convolved maps, not their mean (an ablation, not adopted:
                           #   docs/notebook/training.md)
scale_shifts: 0            # >0: the radial (log-scale) correlation of the two maps over ±shifts bins joins the pose head (altitude, tilt)
scale_offset: 0            # the bin that window is centred on (0: equal scales; < 0: the UAV image shows the ground larger than the crop)
fine_scale_layer: null     # a trunk layer (0-based): the same radial correlation on its maps, finer along the radius than the output's (null = off;
                           #   an ablation, not adopted: docs/notebook/training.md)
fine_scale_shifts: 0       # ... over ±shifts of that layer's bins (> 0 with fine_scale_layer)
fine_scale_offset: 0       # ... centred this many of its bins off equal scales
heading_weight: 1.0        # cross-entropy over the heading bins
z_weight: 0.1              # per metre
tilt_weight: 0.5           # per degree
xy_weight: 0.05            # per metre (L1 over forward and right)
align_noise_bins: 1        # training only: the satellite map is aligned at the true heading bin ± a uniform draw of this many bins (0: exact)
xy_estimate: regressed     # regressed | geometric (-z·tanθ along ψ; centred crops only) | residual (-z·tanθ forward plus the regressed
                           #   offset: the crop's jitter; the offset's L1 then trains z and θ too)
heading_objective: classify   # classify (cross-entropy over the bins) | regress (model=camera_polar_regression)
tilt_head: pose            # pose (the pose head regresses θ) | uav (a Cartesian CNN on the UAV image alone, xview/models/tilt.py; its θ̂ joins the pose head)
                           #   | uav_pair (that θ̂ plus the pose head's correction from the pair; the same weights as uav)
tilt_widths: [24, 48, 64, 96, 128]   # tilt_head=uav: the channels of its stride-2 stages
tilt_hidden: 128           # tilt_head=uav: its MLP's units
tilt_bins: 0               # 0: regress the tilt (L1); N >= 2: classify it over N bins of [0, 45] deg (cross-entropy), its estimate the softmax's mean
                           #   (an ablation, not adopted: docs/notebook/training.md)
tilt_ce_weight: 1.0        # with tilt_bins: the weight of that cross-entropy (the L1 of the estimate keeps tilt_weight)
freeze_tilt_net: false     # true: the UAV-only tilt net stays as model.pretrained left it (with uav_pair only the pair's correction of θ̂ trains;
                           #   a candidate for the mixed stage: docs/notebook/training.md)
pretrained: null           # a camera_polar_hybrid / camera_polar_regression checkpoint whose weights start this network (e.g. a fit on
                           #   the procedural cities before one on the mixed data); null: random init
