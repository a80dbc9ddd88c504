# Procedural cities and real tiles in one dataset, to train networks that work on both: the cpu_film cities
# (their own ranges, z 100-200 m, tilt 0-45 deg) and the MassGIS tiles of dataset=real (z 100-150 m, tilt 0-30 deg,
# each tile's own), every UAV view with the appearance gap of dataset=real_gap. The splits keep real_gap's tiles: train
# tiles in train, val tiles in val (beside the seen cities), test tiles in test (beside the unseen cities).
# Pair i of a split goes to its world i mod n, so the 17 train worlds share the train pairs about equally.
#   python -m xview.sim.generate dataset=mixed
defaults:
  - real_gap
  - _self_
name: mixed
counts:
  train: 10200
  val: 900
  test: 900
world:
  train: [atlanta, austin, boston, champaign, chicago, miami, san_francisco, springfield, st_louis, massgis_17278960, massgis_17728720, massgis_18628795, massgis_21328975, massgis_23129125, massgis_25229185, massgis_26129290, massgis_26578795]
  val: [atlanta, austin, boston, champaign, chicago, miami, san_francisco, springfield, st_louis, massgis_21628930, massgis_25979230, massgis_26429275]
  test: [detroit, orlando, portland, massgis_18778720, massgis_24928900, massgis_17428750]
sampling:
  z_m: [100.0, 200.0]
  tilt_deg: [0.0, 45.0]
