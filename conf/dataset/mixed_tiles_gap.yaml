# dataset=mixed with the appearance gap on the real tiles' views only: a procedural city renders its UAV views from
# an earth appearance of its own (its pairs already differ from the map), so its views keep the look a flight's frames
# have, and the cues the tilt is read from: the procedural-only hybrid's tilt on the cities' val views is 2.6 deg, and
# 11.1 deg on the same views with the gap (docs/notebook/training.md, thirty-second round). Same seed, so the same poses,
# labels, satellite crops and real-tile views as dataset=mixed: only the cities' UAV views differ.
#   python -m xview.sim.generate dataset=mixed_tiles_gap
defaults:
  - mixed
  - _self_
name: mixed_tiles_gap
appearance_worlds: orthophotos
