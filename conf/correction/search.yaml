# @package _global_
# Beyond the paper: the camera variants search for the look point, and the filter takes it through g(p, psi, theta).
#   python simulate_flight.py correction=search ...
# Each key is an option of conf/flight.yaml; the values were chosen on the mean of the validation flights over seen cities
# (flight_name=paper_val over boston, paper_val2 over springfield, paper_val3 over miami, which reaches the test flight's
# tilts), never on the test city's flight (docs/results/flights.md, "The choices behind correction=search"; docs/TRAINING.md).
# The figures behind each choice: docs/notebook/config-history.md.
geoloc:
  crops: map                    # crops cut from the flight's satmap.png around the predicted look point ...
  ring_m: [10.0, 20.0]          # ... the centre and k-1 crops on each ring, radii in m (17 crops for k = 9)
  weights: softmin              # the scene distances, standardised within a correction, sharpen the weights:
  softmin_tau: 0.1              #   a crop centred on the look point looks nearest (smaller tau: the nearest-looking crop weighs more)
  look_point_from: centres      # the look point is where the weights put it among the crop centres (the networks' own offsets shrink toward the crop centre)
  view_interpolation: area      # area (a frame's pixels averaged) | linear (bilinear samples): area did better on the validation flights' mean
  look_point_min_variance: [16.0, 16.0]   # m^2 (x, y): sigma >= 4 m per axis, about the validation flights' mean look-point error
  scene_only: search            # the scene-only variant searches the same crops for the look point (the paper's: the grid's crops about the
                                #   predicted camera): on the validation flights' mean, VO + scene 7.8 m against 14.5 m (VO 14.2 m)
  search_passes: 1              # crop passes, each about the previous one's look point: a second pass ties with one at twice the cost
  surface_height_m: dem         # the crops that look nearest lie short of the flat-ground look point by the height of the roofs and crowns the
                                #   image's centre shows times tan(tilt): the search is cut where the predicted axis meets the mean height of a
                                #   DEM as a user has one (the flight's dem.tif: 30 m cells, 4 m of noise; geoloc.dem names another) about the
                                #   look point, and its look point moved ahead to the ground; dsm reads the world's true height map instead, a
                                #   privileged input (both rows in docs/RESULTS.md's sweep)
fusion:
  position: look_point          # an EKF update through g(p, psi, theta): a network's tilt error no longer moves the camera
  components: [x, y, z]         # the VO keeps the orientation (its heading and tilt drift less than the networks err); the altitude
                                #   is the networks' (with it the flights err far less than with x, y alone)
  keep_look_offset: false       # false: a corrected altitude moves the camera by dz*tan(tilt) and keeps the VO's tilt; true: it keeps the
                                #   look offset z*tan(tilt) and moves the tilt (false is the better with surface_height_m above)
  vo_scale: [1.0e-3, 1.0e-9]    # the VO's scale factor as a seventh state, [variance at the start, variance added a frame]: sigma 3 % at
                                #   the start, ~0.6 % a minute; it gains on the validation flights' mean
  process_noise: [0.02, 0.02, 0.01, 0.01, 0.01, 0.01]   # Q per frame (x, y, z in m^2; the angles in deg^2): 2x the paper's for x and y,
                                #   whose VO errors grow by metres in tens of seconds (chosen in a sweep over Q_xy on the validation flights)
