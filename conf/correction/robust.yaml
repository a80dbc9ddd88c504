# @package _global_
# Beyond the paper: the look-point search (correction=search) with a filter that can tell it is lost and find itself
# again, for a VO that drifts, a long flight and a kidnapped start:
#   python simulate_flight.py correction=robust ...
# Each key is an option of conf/flight.yaml.
defaults:
  - search
  - _self_
fusion:
  gate_chi2: 16.3               # a correction whose squared Mahalanobis innovation passes chi2(3) at 0.999 (the look point and the altitude) is rejected
  process_noise_per_m: [0.01, 0.01, 0.002, 0.0, 0.0, 0.0]   # beside Q: m^2 per metre of VO travel for x, y and z (a VO drifts with distance)
  relocalize:                   # lost after 3 corrections in a row rejected or past lost_chi2, or a horizontal sigma past 50 m: the scene network
    candidates: 10              #   ranks the whole database, the camera network verifies its 10 best, the estimates within 60 m of the best-ranked
    agree_m: 60.0               #   one's are pooled, and the filter restarts from that pose
    lost_chi2: 30.0
    lost_after: 3
    lost_sigma_m: 50.0
    reset_sigma: [15.0, 15.0, 10.0, 10.0, 5.0, 5.0]
