# @package _global_
# Beyond the paper: the camera variants search for the look point, and the filter takes it through g(p, psi, theta).
#   python simulate_flight.py correction=search ...
# Each key is an option of conf/flight.yaml; the values were chosen on the mean of validation flights over seen cities
# (flight_name=paper_val over boston, flight_name=paper_val2 over springfield; from the thirteenth round also
# flight_name=paper_val3 over miami, which reaches the test flight's tilts), never on the test city's flight
# (docs/RESULTS.md, "The choices behind correction=search"; docs/TRAINING.md).
geoloc:
  crops: map                    # crops cut from the flight's satmap.png around the predicted look point ...
  ring_m: [10.0, 20.0]          # ... the centre and k-1 crops on each ring (17 for k = 9)
  weights: softmin              # the scene distances, standardised within a correction, sharpen the weights:
  softmin_tau: 0.1              #   a crop centred on the look point looks nearest (0.3 up to v5's networks)
  look_point_from: centres      # the look point is where the weights put it among the crop centres (the networks' own offsets shrink toward the crop centre)
  view_interpolation: area      # the default view; linear (bilinear samples) reads boston's altitude without the area view's +7 m bias
                                #   (python -m xview.evaluation.view_check) but springfield's worse: 6.85 against 8.55 m there, 10.32 against 4.54 m
                                #   here (the figures in these comments: the two flights' VO + hybrid, docs/RESULTS.md's sweep)
  look_point_min_variance: [16.0, 16.0]   # m^2: sigma >= 4 m per axis; the val flight's look points erred by 4.3 m on average (sigma >= 6 m up to v6)
  search_passes: 1              # one pass: a second about the first's look point gave 6.56 against 6.54 m on the two flights' mean, a tie at twice the cost
  surface_height_m: dem         # the crops that look nearest lie short of the flat-ground look point by the height of the roofs and crowns the
                                #   image's centre shows times tan(tilt): the search is cut where the predicted axis meets the mean height of a
                                #   DEM as a user has one (the flight's dem.tif: 30 m cells, 4 m of noise; geoloc.dem names another) about the
                                #   look point, and its look point moved ahead to the ground; dsm reads the world's true height map instead, a
                                #   privileged input (both rows in docs/RESULTS.md's sweep)
fusion:
  position: look_point          # an EKF update through g(p, psi, theta): a network's tilt error no longer moves the camera
  components: [x, y, z]         # the VO keeps the orientation (its heading and tilt drift less than the networks err); the altitude
                                #   is the networks' (x, y only: 10.74 m on the two flights' mean, against 6.54 m with the altitude)
  keep_look_offset: false       # a corrected altitude moves the camera by dz*tan(tilt) and keeps the VO's tilt. Kept true from the ninth round
                                #   (8.55 against 10.56 m over boston): it kept the VO's look offset, 2-6 m short, which cancelled the flat-ground
                                #   look point's own shortfall; with the surfaces above, false gives 6.90 against 7.33 m on the three flights' mean
  vo_scale: [1.0e-3, 1.0e-9]    # the VO's scale factor a seventh state (sigma 3 % at the start, ~0.6 % a minute): it gained on all three
                                #   validation flights with the twelfth round's networks (7.05 / 7.28 / 12.30 m against 7.13 / 7.41 / 13.74 m, docs/TRAINING.md, thirteenth round);
                                #   with refitted networks the three's mean still gains (7.35 against 7.54 m), boston and springfield alone lose
  process_noise: [0.02, 0.02, 0.01, 0.01, 0.01, 0.01]   # Q per frame: 2x the paper's for x and y, whose VO errors grow by metres in tens of
                                #   seconds; the two flights' mean over Q_xy = 0.01, 0.02, 0.03, 0.05, 0.1: 6.77, 6.54, 6.62, 6.84, 7.40 m
