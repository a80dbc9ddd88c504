# @package _global_
# The camera-hybrid role on the procedural cities alone, on a 2-core CPU in <= 30 minutes (measured: docs/TRAINING.md,
# docs/RESULTS.md): the procedural stage, the ablation's row and the start of experiment=cpu_camera_hybrid.
#   python train.py experiment=cpu_procedural_camera_hybrid
# xview's rotation-aware network (model=camera_polar_hybrid: polar heading classification,
# pose regression in the heading-aligned frame) from random init; decoded images in RAM;
# three quarters of the training crops re-cut up to 30 m off their look point (the flight's
# 50 m database grid puts the nearest crop up to 35 m off); the radial (scale) correlation of
# the two maps in the pose head (model.scale_shifts), its window centred 2 bins below equal scales
# (model.scale_offset), mirrored pairs (data.mirror), 24 epochs, and the tilt from the UAV image
# alone by a small Cartesian CNN (model.tilt_head=uav, xview/models/tilt.py).
# docs/TRAINING.md has the recipe's val and 25 m-jitter val figures.
# The paper's network at the same budget: experiment=cpu_paper_camera_hybrid.
defaults:
  - override /dataset: cpu_film   # the cpu cities filmed as a camera films (the networks' view of a flight frame)
  - override /optimizer: adamw
  - override /model: camera_polar_hybrid
  - override /trainer: cpu

tags: [cpu, procedural, camera_hybrid]
data:
  image_size: 128
  batch_size: 8              # on a CPU without bf16 a step costs the same per pair at any batch: 8 takes 8x the steps in the
                             #   budget (docs/TRAINING.md; on a Xeon with AMX: 64)
  rotations: random
  num_workers: 0             # images come from RAM (data.cache): workers would only compete for the 2 cores
  cache: true
  sat_jitter_m: 30.0
  sat_jitter_fraction: 0.75
  mirror: 0.5                # half the pairs mirrored left to right, labels with them (a mirrored world)
model:
  optimizer:
    lr: 2.0e-3
  log_radius: true
  min_radius: 0.0625
  tilt_weight: 1.0
  scale_shifts: 3            # the two maps' radial correlation over ±3 bins (log-polar: scale, i.e. altitude and tilt)
  scale_offset: -2           # ... centred 2 bins below equal scales: the UAV image shows the ground 1.5-3x larger than the crop
  tilt_head: uav             # the tilt from the UAV image alone (xview/models/tilt.py): about half the pose head's val tilt error
trainer:
  precision: bf16-mixed
  max_epochs: 24             # the cosine schedule's length (~80 s an epoch on this 2-core CPU: callbacks.epoch_budget plans 22)
  max_time: "00:00:29:00"    # on a slower machine callbacks.epoch_budget ends the fit, and the decay, after the epochs that fit in it
