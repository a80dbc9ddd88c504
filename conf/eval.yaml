# Pair-level evaluation (Table I) and the scene network's histograms, ROC-AUC and retrieval:
#   python evaluate.py dataset=<demo|cpu|paper> hybrid_ckpt=... regression_ckpt=... scene_ckpt=...
defaults:
  - paths: default
  - hydra: default
  - dataset: demo
  - _self_

task_name: evaluate
data_dir: ${paths.data_dir}/${dataset.name}   # any dataset in the format of docs/DATASET.md
hybrid_ckpt: null          # model=camera_hybrid checkpoint
regression_ckpt: null      # model=camera_regression checkpoint
scene_ckpt: null           # model=scene checkpoint
jitter_data_dir: null      # a dataset whose crops lie off their look point (e.g. ${paths.data_dir}/cpu_jitter25): camera networks also on its val split
real_data_dir: null        # real tiles (e.g. ${paths.data_dir}/real): every network also on its val and test splits
real_gap_data_dir: null    # real tiles with the appearance gap (e.g. ${paths.data_dir}/real_gap): the same
matcher_min_inliers: 15    # the networks' rows with the matcher: its pose where it has this many RANSAC inliers ...
matcher_max_error_px: 1.5  # ... at most this RMS transfer error (satellite px), the network's elsewhere
matcher_confirm_min_inliers: 6     # also a weaker match of this many inliers (null: off) where the network agrees: its heading
matcher_confirm_heading_deg: 10.0  #   within this of the matcher's, and its position within matcher_confirm_m
matcher_confirm_m: 80.0            #   (all three chosen on the val pairs: docs/notebook/training.md, nineteenth round)
matcher_max_roll_deg: 10.0         # every matcher's pose (the classical rows too) is refused where its rotation lies further than this
                                   #   from a camera without roll (a wrong match's homography often needs a rolled camera)
splits: [val, test]        # val: seen cities; test: unseen cities (paper Table I)
baselines: true            # the reference rows: chance (from each split's labels) and, with classical, SIFT + RANSAC; false drops
                           #   them all, and with them the networks' rows with the matcher (they take the classical runs' poses)
classical: true            # the classical rows: SIFT + RANSAC homography (about a minute per split)
progress: true
batch_size: 32
precision: null            # null: the checkpoint's training precision (bf16-mixed -> bf16 autocast); or 32-true
bf16_fallback: true        # bf16 on a CPU without bf16 instructions runs as 32-true (as train.py does; xview/training/precision.py)
num_workers: 2
