# The paper's flight filmed as a real camera films it (xview/sim/camera_effects.py): the same plan, frames and database,
# the frames through a survey camera's lens, shutter, auto-exposure, sensor and encoder. The light differs between the map
# and the flight as in every flight over a procedural city: the frames film its earth appearance (another sun, season and
# grade than the map's). Fly it with the VO given a calibration off by 1 % (simulate_flight.py vo.intrinsics_error=0.01).
#   python -m xview.sim.flight dataset=cpu_film flight=realistic
defaults:
  - paper
  - _self_
name: realistic
camera:
  effects:
    exposure_s: 0.02         # 1/50 s: motion blur of about 1-2 px at 12.5 m/s and 12 deg/s
    blur_samples: 8
    vignetting: 0.35         # the corners 35 % darker
    distortion: [-0.08, 0.01]    # mild barrel distortion (k1, k2), which the VO does not know of
    auto_exposure_s: 1.0     # the gain follows the scene's brightness with a 1 s lag
    exposure_target: 118.0
    shot_noise: 0.5          # photon noise: sigma 8 grey levels at mid-grey, with the read noise
    read_noise: 3.0
    jpeg_quality: 70
