# Real orthophotos: the 14 MassGIS tiles (1500 x 1500 px at 1 m, leaf-off, Massachusetts; ../shared/data/massgis/README.md),
# each tile its own world in a local frame, its white no-data wedges masked (xview/sim/orthophoto.py). A tile is in one
# split only: 8 train, 3 val, 3 test, each split with suburbs, water and forest.
#   python -m xview.sim.generate dataset=real         (XVIEW_MASSGIS=<folder of the tiles> where they lie elsewhere)
# The UAV views and the crops come from the same raster (uav_path: null: a mild photometric shift of it stands in for the
# UAV's capture); dataset=real_gap gives every UAV view an appearance of its own, as a photo of another day and sensor.
# A 1.5 km tile holds views of the paper's 200 m and 45 deg only in its middle: each tile samples z 100-150 m and
# tilt 0-30 deg (z_m, tilt_deg below).
defaults:
  - cpu_film
  - _self_
name: real
counts:
  train: 4000
  val: 300
  test: 300
world:
  massgis_dir: ${oc.env:XVIEW_MASSGIS,../shared/data/massgis}   # relative paths are read from the folder you run in
  train: [massgis_17278960, massgis_17728720, massgis_18628795, massgis_21328975, massgis_23129125, massgis_25229185, massgis_26129290, massgis_26578795]
  val: [massgis_21628930, massgis_25979230, massgis_26429275]
  test: [massgis_18778720, massgis_24928900, massgis_17428750]
  orthophotos:
    massgis_17278960: {path: '${dataset.world.massgis_dir}/17278960_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # suburb and forest
    massgis_17428750: {path: '${dataset.world.massgis_dir}/17428750_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # farmland and forest
    massgis_17728720: {path: '${dataset.world.massgis_dir}/17728720_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # lake shore
    massgis_18628795: {path: '${dataset.world.massgis_dir}/18628795_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # railway and village
    massgis_18778720: {path: '${dataset.world.massgis_dir}/18778720_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # town centre and river
    massgis_21328975: {path: '${dataset.world.massgis_dir}/21328975_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # highway and suburb
    massgis_21628930: {path: '${dataset.world.massgis_dir}/21628930_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # golf course, pond, suburb
    massgis_23129125: {path: '${dataset.world.massgis_dir}/23129125_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # lake and forest
    massgis_24928900: {path: '${dataset.world.massgis_dir}/24928900_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # coastal suburb
    massgis_25229185: {path: '${dataset.world.massgis_dir}/25229185_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # coastal town
    massgis_25979230: {path: '${dataset.world.massgis_dir}/25979230_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # rocky coast and sea
    massgis_26129290: {path: '${dataset.world.massgis_dir}/26129290_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # forest
    massgis_26429275: {path: '${dataset.world.massgis_dir}/26429275_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # industrial and forest
    massgis_26578795: {path: '${dataset.world.massgis_dir}/26578795_15.png', gsd_m: 1.0, uav_path: null, z_m: [100.0, 150.0], tilt_deg: [0.0, 30.0]}   # beach and sea
sampling:
  z_m: [100.0, 150.0]
  tilt_deg: [0.0, 30.0]
