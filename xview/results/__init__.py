"""docs/RESULTS.md, generated from real runs: ``make results`` (write) and ``make results-run`` (run, then write).

``python -m xview.results run`` runs every step the results come from, each
the README's own command, and records its command, wall time and machine in
``outputs/results/runs.json``; a step whose output exists is skipped, so an
interrupted run resumes, unless that output was made by another command or
with other values in a preset the command names (:func:`preset_digests`):
such a step is refused, with the folder to move aside. Each finished step's summary (runs.json, and the
step's own metrics.json or table_ii.json: a few KB, no checkpoint, no image
but the plots beside RESULTS.md) is also kept in the committed record,
docs/results/record/, the same paths as under outputs/results/. A fresh clone
has no outputs/, and the whole pipeline takes longer than one sitting on this
machine; once the record holds every step, ``run --only <steps>`` reruns just
the steps a change touches (after checking that their inputs are here or
among those steps), and the others keep their recorded figures. RESULTS.md is
not rewritten from an incomplete record (``--partial`` forces it).
``python -m xview.results`` (``write``) then builds
docs/RESULTS.md from those outputs (the record where a step has none here): Table I and the scene table
(``evaluate.py``: chance and classical rows, the paper's numbers), the
ablation (the paper's recipe against the cpu_ recipe on the same data and
budget), Table II (``simulate_flight.py``, with the oracle row), the plots,
and every target of the issue marked met or missed with its number.

Steps (``--only`` picks some; ``--dataset`` the procedural dataset, by default the record's (:func:`default_dataset`), e.g.
``cpu_film``; a partial rerun on another dataset than the record's is refused, since RESULTS.md would mix them):
data, data_jitter (the procedural dataset and its 25 m-jitter val set), data_real, data_real_gap and data_mixed (the real
tiles without and with the appearance gap, and the mixed training data: every run shares them), flight,
train_procedural_camera_hybrid (the hybrid on the procedural cities alone: the ablation's row, and the start of the cpu_
camera networks), train_<role> (cpu_ recipes, on the mixed data) and train_paper_<role> (the paper's recipes, same data,
≤ 30 min), evaluate (the procedural val and test, the jitter val, the real tiles' val and test without and with the gap),
evaluate_procedural and evaluate_paper (the same sets), simulate, simulate_paper_vo, simulate_body and
simulate_paper_vo_body (``fusion.increments=body``), simulate_nearest
(``geoloc.max_offset_m``, M floored at the hybrid's jitter-val errors) and
simulate_map (``geoloc.crops=map``, the same floors); flight_val, flight_val2 and flight_val3 (the paper's flight
plan over three seen cities, with other seeds, the third reaching the test flight's tilts), simulate_search_val,
simulate_search_val2 and simulate_search_val3 on them and simulate_search (``correction=search``, M floored at
the hybrid's centred val errors), simulate_matcher (the search with ``geoloc.matcher=sift`` and the matcher's own row);
flight_realistic, flight_long and flight_orlando (issue 32's drift flights) and the robust correction's steps over them and
the validation flights (simulate_robust*, simulate_realistic, simulate_long, simulate_weak*, simulate_kidnapped*; a
``*_val_heading``, ``*_val_agree`` or ``*_val_gap`` step is a candidate setting on a validation flight: xview/results/plan.yaml);
sweep_search_val, sweep_search_val2 and sweep_search_val3 (the choices behind ``correction=search``, :data:`SEARCH_SWEEP`,
on each validation flight); time_<step> for each drift test flight's step (:data:`TIMED`: the real-time factor, VO + hybrid
flown again alone on the machine with its VO rerun, after every other step and never beside another, whatever ``--jobs`` says).

``--jobs N`` runs the flight steps (simulate_* and the sweeps' rows, which read only the checkpoints, evaluate's
figures and their flight) N at a time, each with the cores shared out (:data:`THREAD_VARS`) and its output in
``outputs/results/logs/<step>.log``; the record gives each such step's threads beside its wall time.
"""
