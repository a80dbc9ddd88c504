# The cpu dataset's geometry with every satellite crop off its look point by up
# to 25 m (DESIGN §2 centre jitter), as the flight's 50 m database grid is: the
# val split measures the camera networks off-centre (evaluate.py jitter_data_dir).
# Its worlds and poses are the cpu dataset's own cities; the pairs are new.
defaults:
  - cpu
  - _self_
name: cpu_jitter25
counts:
  train: 600                 # not used for training; every split needs pairs
  val: 600
  test: 600
satellite:
  jitter_m: 25.0
