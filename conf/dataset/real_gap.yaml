# dataset=real with the appearance gap of a real pair: every UAV view gets a look of its own (colour and white
# balance, gamma, contrast, saturation, haze, blur, shadows, a light field), drawn per view, as a photo taken on
# another day by another sensor differs from the map (xview/sim/appearance.py). Same seed, so the same poses, labels
# and satellite crops as dataset=real: only the UAV images differ.
#   python -m xview.sim.generate dataset=real_gap
defaults:
  - real
  - _self_
name: real_gap
appearance:
  white_balance: 0.15
  grade: 0.06
  gamma: [0.7, 1.4]
  contrast: [0.7, 1.2]
  saturation: [0.4, 1.2]
  haze: [0.0, 0.3]
  blur_px: [0.0, 1.2]
  shadow: 0.4
  light_field: 0.25
