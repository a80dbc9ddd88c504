# The simulated flight of Table II (paper §IV-B):
#   python simulate_flight.py dataset=<demo|cpu|paper> scene_ckpt=... hybrid_ckpt=... regression_ckpt=...
#   python simulate_flight.py -m geoloc.k=1,5,9,16 ...      # sweep k
defaults:
  - paths: default
  - hydra: default
  - dataset: demo
  - _self_
  - correction: paper      # paper | search | robust | robust_drift (beyond the paper: conf/correction/*.yaml)

task_name: simulate_flight
flight_name: paper
flight_dir: ${paths.data_dir}/${dataset.name}/flights/${flight_name}
scene_ckpt: null           # model=scene checkpoint (all geolocalization variants weigh by its distances)
hybrid_ckpt: null          # model=camera_hybrid checkpoint
regression_ckpt: null      # model=camera_regression checkpoint
variants: [vo, vo_scene, vo_regression, vo_hybrid, vo_oracle]   # Table II rows; drop those you have no checkpoint for
oracle:                    # vo_oracle: corrections = truth + Gaussian noise with these mean errors (Table I's, cpu_ hybrid, val)
  horizontal_m: 20.0       # set them from your evaluate.py run (python -m xview.results does)
  vertical_m: 10.0
  heading_deg: 6.0
  tilt_deg: 5.0
  look_point_m: null       # beyond the paper: each correction also carries the look point, truth + noise of this mean error (Table I's
                           #   look_point_m), for fusion.position=look_point (correction=search); null: the camera position only (the paper)
  seed: 0

geoloc:                    # DESIGN §5
  k: 9                     # paper: the 9 nearest satellite images (a 50 m grid)
  min_variance: [25.0, 25.0, 25.0, 4.0, 1.0]   # floors of M: m^2 (x, y, z), deg^2 (heading, tilt)
  network_min_variance: null   # a camera network's own floors in place of min_variance, e.g. {regression: [...]} (beyond the paper;
                               #   null: every network takes min_variance): a network that errs more should never claim the hybrid's floors
  network_bias: null           # a camera network's altitude and tilt biases taken off its estimates (beyond the paper; null: none), e.g.
                               #   {hybrid: {at_tilt_deg: [5, 15, 25, 35, 45], z_m: [...], tilt_deg: [...]}}: the mean estimate less the truth
                               #   over validation pairs by estimated tilt (xview/geoloc/calibration.py; python -m xview.geoloc.calibration fits them)
  max_offset_m: null       # camera variants: only the candidates centred within this of the look point (beyond the paper; null = all k)
  crops: grid              # camera variants: grid = the database's crops (the paper); map = crops cut from the flight's satmap.png,
                           #   one on the look point, k-1 on each ring of ring_m (beyond the paper)
  ring_m: 15.0             # crops=map: radius of the ring of the k-1 other crops, metres; a list: k-1 crops on each ring, e.g. [10, 20]
  weights: inverse         # camera variants: inverse = paper eq. 3 (1/d); softmin = exp(-(z - min z)/tau) of the standardised scene
                           #   distances (beyond the paper)
  softmin_tau: 0.3         # weights=softmin: sharpness (small: the nearest-looking crop alone)
  look_point_from: network # camera variants' look point: network = crop centre + the network's offset; centres = the crop centres alone
                           #   (with softmin: a search)
  view_interpolation: area     # how a frame comes down to the networks' resolution: area = the mean of its pixels; linear = a bilinear sample at
                               #   each network pixel's centre, which they read like their training renders (python -m xview.evaluation.view_check); area did
                               #   better on the validation flights with either correction (docs/notebook/config-history.md)
  search_passes: 1         # crops=map: each pass after the first cuts its crops about the look point of the one before (beyond the paper; 1: one pass)
  look_point_min_variance: null   # floors (m^2, x and y) of the camera networks' look point covariance, for fusion.position=look_point; null: those of x and y
  surface_height_m: null   # look_point_from=centres (beyond the paper; null: flat ground): the height of the surfaces a search finds. The scene
                           #   network matches what the image's centre shows, and at a tilt a roof h above the ground lies h*tan(tilt) short of the
                           #   flat-ground look point: the search is cut about the surface point and its look point moved ahead by h*tan(tilt). A
                           #   number (m); dem: the mean of a DEM (geoloc.dem) in a square of surface_window_m about the look point; dsm: the same
                           #   of the flight world's true height map (a privileged input: no user has it)
  surface_window_m: 60.0   # surface_height_m=dsm or dem: the side (m) of that square
  dem: null                # surface_height_m=dem: a DEM as a user has one, a single-band GeoTIFF of heights above the ground (m); null: the
                           #   flight's own dem.tif, which python -m xview.sim.flight writes from the world's height map: 30 m cells, 4 m of noise
  scene_only: paper        # the scene-only variant (vo_scene): paper = the camera position, the 1/d-weighted centre of the k database crops
                           #   nearest the predicted position; search = the look point, the weighted centre of the crops a camera variant's
                           #   search cuts about the predicted look point (crops=map: its rings, weights, surface, look-point floors), less
                           #   the predicted look offset for the camera (beyond the paper: the scene network matches crops centred on the look point)
  matcher: null            # beyond the paper: sift = each camera variant also runs SIFT + RANSAC on its best crops (by scene distance) and takes
                           #   that pose where it passes the thresholds below, its network's estimate elsewhere; variant vo_matcher is SIFT alone
  matcher_crops: 3         # how many of the candidates the matcher tries, best scene distance first
  matcher_min_inliers: 15  # a matcher's pose needs this many RANSAC inliers ...
  matcher_max_error_px: 1.5    # ... at most this RMS transfer error, satellite pixels
  matcher_confirm_min_inliers: 6     # ... or this many (null: off) where the camera network's estimate agrees: its heading within
  matcher_confirm_heading_deg: 10.0  #   this of the matcher's and its position within matcher_confirm_m (vo_matcher has no network
  matcher_confirm_m: 80.0            #   to agree: matcher_min_inliers alone)
  matcher_max_roll_deg: 10.0         # a pose whose rotation lies further than this from a camera without roll is refused
  matcher_sigma: [3.0, 3.0, 5.0, 2.0]   # the covariance a matcher's pose claims: sigma horizontal m, vertical m, heading deg, tilt deg
fusion:                    # DESIGN §6
  correction_hz: 1.0       # paper: corrections at 1 Hz, predictions at the 20 Hz frame rate
  process_noise: 0.01      # Q = diag(0.01 x 6)
  process_noise_per_m: null    # beyond the paper: variances added per metre of the VO's travel beside Q (a scalar or 6, m^2 and deg^2 a metre):
                               #   a VO drifts with the distance it covers; null: none (the paper)
  adaptive_noise: null     # beyond the paper: [n, max]: Q (and the per-metre noise) scaled by the innovations' mean size per component
                           #   over about n corrections, between 1 and max, so that a VO drifting faster than Q says does not make the
                           #   filter reject the corrections that would hold it; null: off (the paper)
  adaptive_bias: false     # adaptive_noise only; true: Q's scale also follows the innovations' mean (whitened, over the same n corrections),
                           #   which a steady drift moves long before any one innovation is large against a noisy fix (beyond the paper)
  init_variance: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]   # P0: the flight starts from a known pose
  increments: world        # world: the paper (VO increments in the VO's frame); body: re-expressed in the filter's orientation, so heading
                           #   corrections steer the travel too
  gate_chi2: null          # Mahalanobis gate on corrections (off in the paper); e.g. 20.5 = chi2(5) at 0.999
  gate_heading_deg: null   # beyond the paper: a correction whose heading lies further than this (deg) from the filter's is rejected
                           #   (a network's heading outlier, which position=camera turns into a camera position tens of metres off); null: off.
                           #   Only where fusion.components takes the heading. A rejection is a strike toward fusion.relocalize's lost:
                           #   without relocalize, a filter whose heading is off by more than the gate rejects every later fix
  position: camera         # what a correction's horizontal measurement is: camera = the network's camera position (the paper);
                           #   look_point = its look point, an EKF update through g(p, psi, theta) (beyond the paper)
  components: null         # which of a correction's components the filter takes: null = all measured (the paper); e.g. [x, y, z]:
                           #   position only, the VO keeps the orientation (beyond the paper)
  travel_jacobian: false   # increments=body only; true: the prediction's Jacobian couples the travel to the orientation (an extended Kalman
                           #   prediction, F = I + d(R dp)/d(heading, tilt, roll)), so the position fixes correct a drifting heading and tilt
                           #   too (beyond the paper); angles: the same, only for a variant whose fixes measure an angle (not the scene
                           #   network's look point alone, whose innovations would turn the heading and tilt unchecked); false: F = I (the paper)
  keep_look_offset: false  # position=look_point only; true: a measured altitude keeps the look offset z*tan(tilt) and moves the tilt, not
                           #   the camera (beyond the paper); false: it moves the camera by dz*tan(tilt) and keeps the VO's tilt
  relocalize: null         # beyond the paper: lost detection and wide-area re-localization (xview/geoloc/relocalize.py, RelocalizeSettings), e.g.
                           #   {candidates: 10, agree_m: 60, lost_chi2: 30, lost_after: 3, lost_sigma_m: 50}: lost after lost_after corrections in a row
                           #   rejected or past lost_chi2, or a horizontal sigma past lost_sigma_m; then the scene network ranks the whole database,
                           #   the camera network verifies the best candidates, and the filter restarts from their pose; null: off (the paper).
                           #   Its other keys (RelocalizeSettings): lost_agree_m (strikes count in a row only while their innovations agree within
                           #   it; null: any), confirm / confirm_m / confirm_gap_s (re-localizations in a row that agree, spaced in flight time),
                           #   pool (best | consensus), agree_deg (pooled estimates agree in heading too; null: any), max_jump_m, max_turn_deg
                           #   (lost in flight, a restart lies within max_jump_m of the filter and heads within max_turn_deg of its heading),
                           #   hold_after (a kidnapped start's re-localization bounds the next by max_jump_m once this many corrections held),
                           #   grid_m (with geoloc.crops=map: crops cut from the map every grid_m metres are ranked, indexed before the flight;
                           #   null: the database's), confirm_along (filter: a chain's re-localizations carried by the filter's motion; fix: by
                           #   the VO's motion turned to each one's own heading), start_confirm_gap_s / start_confirm_along (the same while
                           #   lost from the start; null: as in flight), keep_within_m (lost in flight, a re-localization this near keeps the
                           #   filter's pose), attitude (filter: a restart keeps the filter's roll, and its
                           #   tilt unless fusion.components takes the tilt; found: the network's tilt and a level roll), reset_sigma
  start:                   # the filter's first state: the true one (the paper), or a kidnapped start
    offset_m: 0.0          # this far from the true position, in a direction drawn from seed (300: issue 32's kidnapped start)
    heading_known: true    # false: a heading drawn from seed; with relocalize the filter starts lost
    seed: 0
  vo_scale: null           # beyond the paper: the VO's scale factor k as a seventh state (p += k * dp_VO), [variance at the start, variance added
                           #   a frame], e.g. [1.0e-3, 1.0e-9] (sigma 3 %, ~0.6 % a minute); null: the paper's six states
vo:
  kind: opencv             # opencv: the real monocular VO; noise_model: fast tests only
  align_distance_m: 100.0  # paper: scale and frame fixed on the first 100 m of ground truth
  intrinsics_error: 0.0    # the VO's calibration: the nominal pinhole with its focal length off by this share (0.01: 1 % long)
  undistort: false         # true: the VO also knows the lens's radial distortion (the flight's camera.effects.distortion) and undistorts each
                           #   frame before tracking, as a calibrated real VO does (beyond the paper); false: it knows no lens distortion
  output: final            # which trajectory the filter reads: final (the paper's: the keyframes as the run ended with them, the frames
                           #   between interpolated: not causal) or online (each frame's pose as the VO gave it then: causal, beyond the paper)
  seed: 0
  cache: true              # reuse the VO cached beside the flight (same flight, settings and VO code); false: run it again and time it
                           #   (it rewrites the cache with the same poses: the VO is deterministic, its RANSACs seeded)
  params: {}               # the VO's settings (VOSettings, xview/vo/monocular.py), e.g. +vo.params.window=0: no local bundle adjustment
