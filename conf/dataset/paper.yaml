# The paper's dataset (Shetty & Gao 2019, §II DATASET): ~27K train, ~3K val
# pairs from 9 seen cities, ~3K test pairs from 3 unseen cities.
name: paper
seed: 0                      # same seed + config -> identical labels and images
counts:
  train: 27000               # §II: ~27K (x4 by rotation augmentation at training time)
  val: 3000                  # §II: ~3K, same cities as train
  test: 3000                 # §II: ~3K, unseen cities
world:
  # Names of procedural cities (xview.sim.cities) or keys of `orthophotos`.
  train: [atlanta, austin, boston, champaign, chicago, miami, san_francisco, springfield, st_louis]   # §II
  val: null                  # null: val draws from the train worlds (seen, §II); or a list of its own worlds
  test: [detroit, orlando, portland]                                                                 # §II
  gsd_m: 0.5                 # procedural cities' raster resolution, m/px (<= 0.5)
  cuboid_m: 1000.0           # side of the square of sampled UAV positions per city, m
  orthophotos: {}            # name: {path: ..., gsd_m: ..., uav_path: null, z_m: null, tilt_deg: null} (z_m, tilt_deg: this
                             #   world's own sampling ranges, e.g. a 1.5 km tile's; null: the dataset's)
camera:                      # DESIGN §1
  hfov_deg: 60.0
  width_px: 224              # §III: 224-px network inputs
  height_px: 224
satellite:                   # DESIGN §2: north-up nadir crop from 300 m with a 60° FOV
  side_m: 346.41             # 2 * 300 m * tan(30°)
  size_px: 224
  jitter_m: 0.0              # DESIGN §2 centre jitter (beyond the paper): crop centre = look point + a uniform draw in this disc
sampling:                    # §II: cuboid 100-200 m above ground, tilt 0-45°, roll 0, any heading
  z_m: [100.0, 200.0]
  tilt_deg: [0.0, 45.0]
render:
  flat: false                # true: ignore building heights (pure homography views)
  antialias: true            # mip-pyramid sampling; false: plain bilinear (aliases)
  noise_std: 2.0             # UAV sensor noise, grey levels
  supersample: 1             # UAV views: 1 samples each pixel once through the mip pyramid; s films s x s samples a
                             #   pixel and averages them, as a sensor integrates (and as a flight frame comes down to the networks)
appearance:                  # the UAV views' own look, drawn per view (xview/sim/appearance.py); these values change nothing
  white_balance: 0.0         # R, G, B gains each in 1 ± this
  grade: 0.0                 # cross-channel colour mixing, off-diagonal entries in ± this
  gamma: [1.0, 1.0]          # exponent range on [0, 1] intensities
  contrast: [1.0, 1.0]       # gain about the view's mean grey
  saturation: [1.0, 1.0]     # 0 = grey
  haze: [0.0, 0.0]           # share of bluish air light mixed in
  blur_px: [0.0, 0.0]        # Gaussian sigma, view pixels
  shadow: 0.0                # dark end lifted (+) or deepened (−) by up to this share of its distance to mid-grey
  light_field: 0.0           # smooth multiplicative light field (cloud shadows), 1 ± this at its extremes
appearance_worlds: all       # whose UAV views get that look: all, or orthophotos (the worlds built from an orthophoto, whose views and
                             #   crops come from one raster; a procedural city renders its views from an earth appearance of its own)
