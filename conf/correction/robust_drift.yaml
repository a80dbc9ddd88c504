# @package _global_
# Beyond the paper: correction=robust for a VO that drifts by percent (a weak VO: no bundle adjustment, ~10 % drift),
#   python simulate_flight.py correction=robust_drift +vo.params.window=0 ...
# chosen on the weak-VO validation flight over boston (docs/notebook/training.md, twenty-third round). Such a VO's heading
# errs by degrees a second and its direction of travel by metres a second, so the filter takes what a good VO's does not
# need from the networks: the camera position (not the look point, which a drifting tilt would turn into a position error),
# the tilt, and a Q as large as that VO's errors.
defaults:
  - robust
  - _self_
fusion:
  position: camera
  components: [x, y, z, heading, tilt]
  process_noise: [0.02, 0.02, 0.01, 0.05, 0.2, 0.01]   # a frame, m^2 (x, y, z) and deg^2: the heading ~1 deg/s, the tilt ~2 deg/s at 20 Hz
  process_noise_per_m: [1.0, 1.0, 0.2, 0.0, 0.0, 0.0]  # m^2 a metre of travel: ~3.5 m/s of drift at 12.5 m/s
  adaptive_bias: true           # Q also follows the innovations' mean: a steady drift, long before one fix is large
  travel_jacobian: true         # the travel follows the filter's heading and tilt, so the fixes correct them too
  gate_chi2: 40.0               # robust's gate (16.3, chi2(3) at 0.999) rejected the fixes of five components that would hold such a VO, and each
                                #   rejection let it drift further: with 40 the oracle and the hybrid gain on all three weak-VO validation flights
                                #   (docs/notebook/training.md, twenty-fourth round)
  gate_heading_deg: 15.0        # a fix whose heading lies > 15 deg from the filter's is rejected: with the camera position taken, a heading
                                #   outlier swings the look offset z tan(tilt) about the look point, 90-135 m on miami's weak-VO flight, and
                                #   gate_chi2 40 took those fixes (twenty-ninth and thirtieth rounds: the three weak-VO validation flights)
  relocalize:
    max_jump_m: 300.0           # such a VO outruns robust's 150 m reach in the tens of seconds a filter is lost; with the gate (which
                                #   makes it lost sooner) the two hold the weak VO on all three validation flights, neither alone does
    max_turn_deg: null          # such a VO's heading drifts by degrees a second, so a filter lost for tens of seconds says little of the
                                #   heading it will be found at
    keep_within_m: null         # and its orientation is what drifts: a restart from the re-localization's heading and tilt, however near
geoloc:
  surface_height_m: null      # the camera position is what the filter takes: the DEM moves only the look point
