# The paper's simulated flight (Shetty & Gao 2019, §IV-B; DESIGN §6).
name: paper
city: detroit              # an unseen test city (paper: Detroit)
seed: 0
frames: 4000               # 4000 consecutive frames ...
rate_hz: 20.0              # ... at 20 Hz: 200 s
speed_mps: 12.5            # ~2.5 km in ~200 s
straight_s: 10.0           # first pure translation: 125 m (> 100 m for the VO scale fit)
max_turn_dps: 12.0         # heading rate limit, deg/s
z_m: null                  # null: the dataset's altitude range
tilt_deg: [5.0, 40.0]      # within the dataset's 0-45°
satdb_spacing_m: 50.0      # satellite database every 50 m over the flight region
camera:                    # the flight's own camera, not the networks' input: a real camera's resolution
  hfov_deg: 60.0           # >= the dataset's: the networks see the centre crop of their training field of view
  width_px: 512
  height_px: 512
