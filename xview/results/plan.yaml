# The plan of docs/RESULTS.md (xview/results/plan.py reads it; python -m xview.results run runs it). Each entry is a step of
# the pipeline; its command is the README's own (python -m xview.sim.flight, python simulate_flight.py) with these overrides.
# Rows of search_sweep are appended, never inserted: a row's outputs are kept under its index.

# geoloc.max_offset_m of the nearest-crops flight: the 50 m grid's half-diagonal (35.4 m), rounded up, so that every look
# point keeps its nearest crop and rarely more than two; the camera networks trained on crops at most 30 m off.
nearest_m: 40.0

# The paper flight's plan over seen (train/val) cities, where the beyond-the-paper settings are chosen; the test city's
# flight only reports them. boston first; springfield with another seed (a smaller city: over Chicago's high-rises the VO
# fails); miami with seed 0, whose plan holds 36-38 deg of tilt for 15 % of the flight as the test city's does for 14 %
# (boston's 0 %, springfield's 3 %), the closest share among the seen cities' plans of seeds 0-3, chosen on the plans alone.
validation_flights:
  - {step: flight_val, simulate: simulate_search_val, sweep: sweep_search_val, city: boston, name: paper_val, seed: null}
  - {step: flight_val2, simulate: simulate_search_val2, sweep: sweep_search_val2, city: springfield, name: paper_val2, seed: 1}
  - {step: flight_val3, simulate: simulate_search_val3, sweep: sweep_search_val3, city: miami, name: paper_val3, seed: 0}

# The flights where drift matters (issue 32), and a second unseen city's (Orlando, with a seed of its own).
drift_flights:
  - {step: flight_realistic, preset: realistic, overrides: [], name: realistic}
  - {step: flight_long, preset: long, overrides: [], name: long}
  - {step: flight_orlando, preset: paper, overrides: [flight.city=orlando, flight.seed=2, flight.name=paper_orlando], name: paper_orlando}
  # the realistic camera over the validation flight's plan (boston), where the VO's settings for it are chosen
  - {step: flight_realistic_val, preset: realistic, overrides: [flight.city=boston, flight.name=realistic_val], name: realistic_val, validation: true}
  # the long flight's plan over boston, where the long flight's settings are chosen (its test flight flies Detroit)
  - {step: flight_long_val, preset: long, overrides: [flight.city=boston, flight.name=long_val], name: long_val, validation: true}

# Table II: the flight with the cpu_ networks and the oracle at the cpu_ hybrid's validation errors (folder: under the
# outputs). search: the look-point search (its oracle carries a look point, its floors are the centred val errors');
# label: the row of the drift table.
flights:
  - {step: simulate, folder: flight, overrides: []}
  - {step: simulate_paper_vo, folder: flight_paper_vo, overrides: [+vo.params.window=0]}         # a VO that drifts
  - {step: simulate_body, folder: flight_body, overrides: [fusion.increments=body]}
  - {step: simulate_paper_vo_body, folder: flight_paper_vo_body, overrides: [+vo.params.window=0, fusion.increments=body]}
  - {step: simulate_nearest, folder: flight_nearest, overrides: [geoloc.max_offset_m=40]}
  - {step: simulate_map, folder: flight_map, overrides: [geoloc.crops=map]}
  - {step: simulate_search_val, folder: flight_search_val, overrides: [correction=search, flight_name=paper_val], search: true}
  - {step: simulate_search_val2, folder: flight_search_val2, overrides: [correction=search, flight_name=paper_val2], search: true}
  - {step: simulate_search_val3, folder: flight_search_val3, overrides: [correction=search, flight_name=paper_val3], search: true}
  - {step: simulate_search, folder: flight_search, overrides: [correction=search], search: true}
  - {step: simulate_matcher, folder: flight_matcher, search: true,
     overrides: [correction=search, geoloc.matcher=sift, "variants=[vo,vo_scene,vo_matcher,vo_regression,vo_hybrid,vo_oracle]"]}
  # where drift matters (issue 32): the robust correction over the clean flights, the realistic camera, the long flight,
  # a weak VO and a kidnapped start, each also over a validation flight where its settings are chosen
  - {step: simulate_robust, folder: flight_robust, overrides: [correction=robust], search: true, label: the clean paper flight}
  - {step: simulate_robust_orlando, folder: flight_robust_orlando, overrides: [correction=robust, flight_name=paper_orlando], search: true,
     label: the clean paper flight plan over Orlando}
  - {step: simulate_robust_val, folder: flight_robust_val, overrides: [correction=robust, flight_name=paper_val], search: true,
     label: "the clean paper flight plan over boston: validation"}
  - {step: simulate_robust_val_scene_paper, folder: flight_robust_val_scene_paper, search: true,
     overrides: [correction=robust, flight_name=paper_val, geoloc.scene_only=paper, "variants=[vo,vo_scene]"],
     label: "the same, the paper's scene-only variant (`geoloc.scene_only=paper`: the grid's crops about the predicted camera, kept before the thirty-first round): validation"}
  - {step: simulate_robust_val2, folder: flight_robust_val2, overrides: [correction=robust, flight_name=paper_val2], search: true,
     label: "the clean paper flight plan over springfield: validation"}
  - {step: simulate_robust_val2_scene_paper, folder: flight_robust_val2_scene_paper, search: true,
     overrides: [correction=robust, flight_name=paper_val2, geoloc.scene_only=paper, "variants=[vo,vo_scene]"],
     label: "the same, the paper's scene-only variant: validation"}
  - {step: simulate_robust_val3, folder: flight_robust_val3, overrides: [correction=robust, flight_name=paper_val3], search: true,
     label: "the clean paper flight plan over miami: validation"}
  - {step: simulate_robust_val3_scene_paper, folder: flight_robust_val3_scene_paper, search: true,
     overrides: [correction=robust, flight_name=paper_val3, geoloc.scene_only=paper, "variants=[vo,vo_scene]"],
     label: "the same, the paper's scene-only variant: validation"}
  - {step: simulate_realistic, folder: flight_realistic, overrides: [correction=robust, flight_name=realistic, vo.intrinsics_error=0.01, vo.undistort=true],
     search: true, label: "the realistic camera (`flight=realistic`, the VO's focal length 1 % off, its frames undistorted by the lens's calibration)"}
  - {step: simulate_realistic_val, folder: flight_realistic_val, search: true,
     overrides: [correction=robust, flight_name=realistic_val, vo.intrinsics_error=0.01],
     label: "the realistic camera over boston's plan: validation"}
  - {step: simulate_realistic_val_undistort, folder: flight_realistic_val_undistort, search: true,
     overrides: [correction=robust, flight_name=realistic_val, vo.intrinsics_error=0.01, vo.undistort=true],
     label: "the same, the VO undistorting each frame with the lens's calibration (`vo.undistort`, a candidate): validation"}
  - {step: simulate_long, folder: flight_long, overrides: [correction=robust, flight_name=long], search: true, label: "the long flight (`flight=long`, 15 min)"}
  - {step: simulate_long_val, folder: flight_long_val, overrides: [correction=robust, flight_name=long_val], search: true,
     label: "the long flight's plan over boston: validation"}
  - {step: simulate_weak_val, folder: flight_weak_val, overrides: [correction=robust, flight_name=paper_val, +vo.params.window=0], search: true,
     label: "a weak VO (`+vo.params.window=0`), over boston: validation"}
  - {step: simulate_weak_val_drift, folder: flight_weak_val_drift, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val, +vo.params.window=0],
     label: "the same, `correction=robust_drift` (the camera position and tilt taken, a drifting VO's Q, a 15° heading gate, a 300 m reach; adopted for the weak VO): validation"}
  - {step: simulate_weak_val2_drift, folder: flight_weak_val2_drift, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val2, +vo.params.window=0],
     label: "the same over springfield: validation"}
  - {step: simulate_weak_val3_drift, folder: flight_weak_val3_drift, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val3, +vo.params.window=0],
     label: "the same over miami: validation"}
  # robust_drift as kept before the thirtieth round (no heading gate, robust's 150 m reach), on the same three flights
  - {step: simulate_weak_val_drift_open, folder: flight_weak_val_drift_open, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val, +vo.params.window=0, fusion.gate_heading_deg=null, fusion.relocalize.max_jump_m=150],
     label: "the weak VO over boston, `robust_drift` without the heading gate and with a 150 m reach (kept before the thirtieth round): validation"}
  - {step: simulate_weak_val2_drift_open, folder: flight_weak_val2_drift_open, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val2, +vo.params.window=0, fusion.gate_heading_deg=null, fusion.relocalize.max_jump_m=150],
     label: "the same over springfield: validation"}
  - {step: simulate_weak_val3_drift_open, folder: flight_weak_val3_drift_open, search: true,
     overrides: [correction=robust_drift, flight_name=paper_val3, +vo.params.window=0, fusion.gate_heading_deg=null, fusion.relocalize.max_jump_m=150],
     label: "the same over miami: validation"}
  - {step: simulate_weak, folder: flight_weak, overrides: [correction=robust_drift, +vo.params.window=0], search: true,
     label: "a weak VO (`+vo.params.window=0`, `correction=robust_drift`)"}
  - {step: simulate_weak_orlando, folder: flight_weak_orlando, overrides: [correction=robust_drift, flight_name=paper_orlando, +vo.params.window=0], search: true,
     label: "a weak VO over Orlando (`correction=robust_drift`)"}
  - {step: simulate_kidnapped_val, folder: flight_kidnapped_val, search: true, label: "a kidnapped start (300 m off, no heading), over boston: validation",
     overrides: [correction=robust, flight_name=paper_val, fusion.start.offset_m=300, fusion.start.heading_known=false]}
  # candidates of the re-localization, each on the validation flights before correction=robust changes (off in it today)
  - {step: simulate_robust_val_heading, folder: flight_robust_val_heading, search: true,
     label: "the clean plan over boston, the pooled estimates agreeing in heading within 30° (`agree_deg`, a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, +fusion.relocalize.agree_deg=30]}
  - {step: simulate_weak_val_heading, folder: flight_weak_val_heading, search: true,
     label: "the weak VO over boston, `agree_deg=30` (a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, +vo.params.window=0, +fusion.relocalize.agree_deg=30]}
  - {step: simulate_kidnapped_val_heading, folder: flight_kidnapped_val_heading, search: true,
     label: "the kidnapped start over boston, `agree_deg=30` (a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, fusion.start.offset_m=300, fusion.start.heading_known=false, +fusion.relocalize.agree_deg=30]}
  - {step: simulate_robust_val_agree, folder: flight_robust_val_agree, search: true,
     label: "the clean plan over boston, strikes that agree within 40 m (`lost_agree_m`, a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, +fusion.relocalize.lost_agree_m=40]}
  - {step: simulate_weak_val_agree, folder: flight_weak_val_agree, search: true,
     label: "the weak VO over boston, `lost_agree_m=40` (a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, +vo.params.window=0, +fusion.relocalize.lost_agree_m=40]}
  - {step: simulate_kidnapped_val_gap, folder: flight_kidnapped_val_gap, search: true,
     label: "the kidnapped start over boston, confirmations 5 s apart (`confirm_gap_s`, a candidate): validation",
     overrides: [correction=robust, flight_name=paper_val, fusion.start.offset_m=300, fusion.start.heading_known=false, +fusion.relocalize.confirm_gap_s=5]}
  - {step: simulate_kidnapped, folder: flight_kidnapped, search: true, label: "a kidnapped start (300 m off, no heading)",
     overrides: [correction=robust, fusion.start.offset_m=300, fusion.start.heading_known=false]}
  - {step: simulate_kidnapped_orlando, folder: flight_kidnapped_orlando, search: true, label: a kidnapped start over Orlando,
     overrides: [correction=robust, flight_name=paper_orlando, fusion.start.offset_m=300, fusion.start.heading_known=false, fusion.start.seed=1]}

# The choices behind conf/correction/search.yaml, each run on each validation flight (VO and VO + hybrid): a label and the
# overrides beyond correction=search. <the 25 m-jitter val floors>: that row's run takes M's floors from the 25 m-jitter val
# errors, as the rounds before the thirteenth did.
search_sweep:
  - {label: the kept settings (conf/correction/search.yaml), overrides: []}
  - {label: "the bilinear view (the eighth round's, `geoloc.view_interpolation=linear`)", overrides: [geoloc.view_interpolation=linear]}
  - {label: "v6's settings: the area view, x, y only, the paper's Q, σ ≥ 6 m for the look point",
     overrides: [geoloc.view_interpolation=area, "fusion.components=[x,y]", fusion.process_noise=0.01, "geoloc.look_point_min_variance=[36,36]"]}
  - {label: "x, y only: the VO keeps the altitude", overrides: ["fusion.components=[x,y]"]}
  - {label: "the altitude moves the camera, not the tilt (`fusion.keep_look_offset=false`; the kept setting from the fourteenth round, when this row repeats the first)",
     overrides: [fusion.keep_look_offset=false]}
  - {label: the paper's Q = 0.01, overrides: [fusion.process_noise=0.01]}
  - {label: Q = 0.03 for x and y, overrides: ["fusion.process_noise=[0.03,0.03,0.01,0.01,0.01,0.01]"]}
  - {label: Q = 0.003 for the altitude, overrides: ["fusion.process_noise=[0.02,0.02,0.003,0.01,0.01,0.01]"]}
  - {label: "σ ≥ 6 m for the look point (v6's floor)", overrides: ["geoloc.look_point_min_variance=[36,36]"]}
  - {label: all five components, overrides: [fusion.components=null]}
  - {label: "τ = 0.3 (v5's τ)", overrides: [geoloc.softmin_tau=0.3]}
  - {label: "no search: one 15 m ring, 1/d, the network's look point (on flat ground, which the network's own look point assumes)",
     overrides: [geoloc.ring_m=15, geoloc.weights=inverse, geoloc.look_point_from=network, geoloc.surface_height_m=null]}
  - {label: "the paper's filter on the same crops (camera position, all components, Q = 0.01, flat ground)",
     overrides: [fusion.position=camera, fusion.components=null, fusion.process_noise=0.01, fusion.keep_look_offset=false, geoloc.surface_height_m=null]}
  - {label: Q = 0.1 for x and y (the ninth round's), overrides: ["fusion.process_noise=[0.1,0.1,0.01,0.01,0.01,0.01]"]}
  - {label: Q = 0.05 for x and y, overrides: ["fusion.process_noise=[0.05,0.05,0.01,0.01,0.01,0.01]"]}
  - {label: "two search passes, the second about the first's look point (`geoloc.search_passes=2`)", overrides: [geoloc.search_passes=2]}
  - {label: "M's floors from the hybrid's 25 m-jitter val errors, not its centred val errors (the rounds before the thirteenth)", overrides: ["<the 25 m-jitter val floors>"]}
  - {label: "the paper's six states: the VO's scale not estimated (the rounds before the thirteenth)", overrides: [fusion.vo_scale=null]}
  - {label: "flat ground: the search's look point where the axis meets z = 0 (the rounds before the fourteenth)", overrides: [geoloc.surface_height_m=null]}
  - {label: "the look offset kept, on the surfaces of the DEM", overrides: [fusion.keep_look_offset=true]}
  - {label: flat ground and the look offset kept (the thirteenth round's settings), overrides: [geoloc.surface_height_m=null, fusion.keep_look_offset=true]}
  - {label: "the true height map, not the DEM (`geoloc.surface_height_m=dsm`: a privileged input, the fourteenth round's)", overrides: [geoloc.surface_height_m=dsm]}
