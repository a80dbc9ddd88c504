# @package _global_
# Beyond the paper: the look-point search (correction=search) with a filter that can tell it is lost and find itself
# again, for a VO that drifts, a long flight and a kidnapped start:
#   python simulate_flight.py correction=robust ...
# Each key is an option of conf/flight.yaml.
defaults:
  - search
  - _self_
# The hybrid's altitude and tilt biases come off its fixes where given (geoloc.network_bias: `python -m xview.results run` passes those
# fitted on its validation pairs; `python -m xview.geoloc.calibration` prints them for a user's own evaluate.py run).
fusion:
  components: [x, y, z, heading, tilt]  # a VO that drifts drifts in heading too: the networks' heading is taken (search keeps the VO's);
                                #   and its tilt: a look point places the camera h/cos^2(tilt) (3.4 m at 150 m) off per degree of the
                                #   filter's tilt error, and the VO's wanders by 1-2 deg (the oracle on miami's validation flight: 8.9 m
                                #   with the VO's tilt, 4.8 m with the tilt taken, the Q and the Jacobian below)
  process_noise: [0.02, 0.02, 0.01, 0.01, 0.0001, 0.01]   # Q a frame: search's, but the tilt's 100 x smaller, so that the filter averages
                                #   the networks' tilt (sigma 3-4 deg a fix) over tens of seconds instead of following each fix
  travel_jacobian: angles       # the travel follows the filter's heading and tilt, so the look points correct them too (an EKF prediction),
                                #   for the variants whose fixes measure an angle; the scene-only variant's look points alone would turn
                                #   its heading and tilt unchecked (boston's realistic validation flight: 9.9 -> 71.2 m coupled)
  increments: body              # the VO's motion follows the filter's corrected heading, not the VO's own drifted one
  adaptive_noise: [10, 100]     # Q scaled by the innovations' mean size over about 10 corrections (1 to 100 x): a VO that drifts
                                #   faster than Q says no longer makes the filter reject the corrections that would hold it
  gate_chi2: 16.3               # a correction whose squared Mahalanobis innovation passes chi2(3) at 0.999 (the look point and the altitude) is rejected
  process_noise_per_m: [0.01, 0.01, 0.002, 0.0, 0.0, 0.0]   # beside Q: m^2 per metre of VO travel for x, y and z (a VO drifts with distance)
  relocalize:                   # lost after 3 corrections in a row rejected or past lost_chi2, or a horizontal sigma past 50 m: the scene network
    candidates: 10              #   ranks the whole database, the camera network estimates the pose on its 10 best, the estimates whose look
    agree_m: 60.0               #   points lie within 60 m of each other are grouped, and the filter restarts from the largest group's pose
    lost_chi2: 30.0
    lost_after: 3
    lost_sigma_m: 50.0
    reset_sigma: [15.0, 15.0, 10.0, 10.0, 5.0, 5.0]
    confirm: 2                  # the filter restarts once two re-localizations in a row agree within confirm_m, the VO carrying
    confirm_m: 50.0             #   the first to the second (one alone is often a look-alike place)
    start_confirm_gap_s: 5.0    # lost from the start (a kidnapped start), the two lie 5 s of flight apart and the VO carries the first along
    start_confirm_along: fix    #   its own heading (the filter never knew one): on miami's kidnapped validation start a look-alike 673 m off,
                                #   seen from consecutive frames, confirmed itself at once; spaced, the place was found at 16 s, 12.6 m after
    pool: consensus             # the largest group of the candidates whose look points agree, not the best-ranked one's
    max_jump_m: 150.0           # lost in flight, the filter restarts only within 150 m of where its VO has carried it, and
    max_turn_deg: 45.0          #   heading within 45 deg of its heading (miami's kidnapped validation start took a look-alike 140 m and 174 deg off) ...
    hold_after: 10              # ... once a kidnapped start's re-localization has held 10 corrections in a row (before that: anywhere)
    keep_within_m: 25.0         # lost in flight, a re-localization within 25 m of the filter keeps the filter's pose (it was not lost: the
                                #   corrections were wrong, and a re-localization errs by 10-20 m itself)
    attitude: filter            # a restart keeps the filter's roll, and its tilt (the VO's) where the filter takes none: the network's tilt
                                #   and a level roll (found) turned every later VO step on the long flight by the tilt's error
    grid_m: 12.5                # the scene network ranks crops cut from the map every 12.5 m (indexed once, before the flight), not the
                                #   database's 50 m grid: on boston's plan its top candidate lies within 36 m of the truth 72 % of the time, not 29 %
