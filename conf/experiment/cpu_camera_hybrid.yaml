# @package _global_
# The camera-hybrid role on a 2-core CPU in <= 30 minutes: the procedural recipe (cpu_procedural_camera_hybrid) on the
# mixed data, the procedural cities and the real MassGIS tiles with the appearance gap on the tiles' views only
# (dataset=mixed_tiles_gap: the cities' views as a flight films them, which keeps their tilt; dataset=mixed, the gap on
# every view, is the ablation's row in docs/notebook/training.md), started from a fit of that recipe (model.pretrained):
# each fit <= 30 min (docs/TRAINING.md; docs/RESULTS.md).
#   python train.py experiment=cpu_procedural_camera_hybrid
#   python train.py experiment=cpu_camera_hybrid model.pretrained=<that fit's best checkpoint>
# model.pretrained=null trains it from random init on the mixed data alone (the ablation's row).
# The paper's network at the same budget: experiment=cpu_paper_camera_hybrid.
defaults:
  - cpu_procedural_camera_hybrid
  - override /dataset: mixed_tiles_gap

tags: [cpu, camera_hybrid]
