"""The plan of docs/RESULTS.md: every step of the pipeline, what it runs, what it reads and where its summary lies."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


OUT = ROOT / "outputs" / "results"


DOC = ROOT / "docs" / "RESULTS.md"


RECORD = DOC.parent / "results" / "record"  # the committed summaries of the runs behind RESULTS.md (same paths as under OUT)


#: The cpu_ training steps, whose checkpoints evaluate and the flights read (:func:`inputs_of`).
CAMERA_STEPS = ("train_scene", "train_camera_hybrid", "train_camera_regression")


ROLES = ("camera_hybrid", "scene", "camera_regression")  # the hybrid first: the scene network starts from its trunks


#: The recipes' family (conf/experiment/<it>_<role>.yaml, <it>_paper_<role>.yaml, <it>_procedural_camera_hybrid.yaml).
RECIPES = "cpu"


#: The procedural dataset ``run`` takes where neither ``--dataset`` nor the record names one: the cpu cities filmed as a camera films.
DEFAULT_DATASET = "cpu_film"


#: The datasets every run shares whatever its procedural dataset (``--dataset``): the real tiles without and with the appearance
#: gap, and the training data of the cpu_ and paper_ recipes, the cpu_film cities beside the real tiles (conf/dataset/mixed.yaml).
REAL_DATASETS = ("real", "real_gap")


TRAIN_DATASET = "mixed"


SHARED_DATASETS = (*REAL_DATASETS, TRAIN_DATASET)


#: The procedural-only hybrid (``cpu_procedural_camera_hybrid`` on ``--dataset``): the ablation's row on the real tiles, and the
#: fit the cpu_ camera networks start from (``model.pretrained``).
PROCEDURAL_STEP = "train_procedural_camera_hybrid"


#: ``geoloc.max_offset_m`` of the nearest-crops flight: the 50 m grid's half-diagonal (35.4 m), rounded up, so
#: that every look point keeps its nearest crop and rarely more than two; the camera networks trained on crops
#: at most 30 m off (``data.sat_jitter_m``).
NEAREST_M = 40.0


#: The validation flight: the paper flight's plan over a seen (train/val) city, one of the two on which the
#: beyond-the-paper correction settings (conf/correction/search.yaml) were chosen; the test city's flight only reports them.
VAL_CITY, VAL_FLIGHT = "boston", "paper_val"


#: The second validation flight: the same plan with another seed over another seen city (a smaller one: over Chicago's
#: high-rises the VO fails, docs/TRAINING.md, ninth round). The search's settings are chosen on the mean of the validation flights.
VAL2_CITY, VAL2_FLIGHT, VAL2_SEED = "springfield", "paper_val2", 1


#: The third validation flight: neither plan above reaches the tilts of the test city's, whose plan holds 36–38° for 14 %
#: of the flight (boston's 0 %, springfield's 3 %), where its corrections err most. Over Miami (seen), seed 0 holds them for
#: 15 %, the closest share among the seen cities' plans of seeds 0–3 (Chicago's high-rises aside), chosen on the plans alone.
VAL3_CITY, VAL3_FLIGHT, VAL3_SEED = "miami", "paper_val3", 0


#: Each validation flight's steps: (flight step, its simulate_search step, its sweep step, city, flight name).
VAL_STEPS = (
    ("flight_val", "simulate_search_val", "sweep_search_val", VAL_CITY, VAL_FLIGHT),
    ("flight_val2", "simulate_search_val2", "sweep_search_val2", VAL2_CITY, VAL2_FLIGHT),
    ("flight_val3", "simulate_search_val3", "sweep_search_val3", VAL3_CITY, VAL3_FLIGHT),
)


#: Each validation flight's ``python -m xview.sim.flight`` overrides beyond ``dataset=<it> flight=paper``.
VAL_FLIGHT_ARGS = {
    "flight_val": (f"flight.city={VAL_CITY}", f"flight.name={VAL_FLIGHT}"),
    "flight_val2": (f"flight.city={VAL2_CITY}", f"flight.seed={VAL2_SEED}", f"flight.name={VAL2_FLIGHT}"),
    "flight_val3": (f"flight.city={VAL3_CITY}", f"flight.seed={VAL3_SEED}", f"flight.name={VAL3_FLIGHT}"),
}


#: The flights where drift matters (issue 32): data step -> (flight preset, its extra overrides, the flight's name). A second
#: unseen city's flight (Orlando, with a seed of its own) reports beside Detroit's.
DRIFT_FLIGHTS = {
    "flight_realistic": ("realistic", (), "realistic"),
    "flight_long": ("long", (), "long"),
    "flight_orlando": ("paper", ("flight.city=orlando", "flight.seed=2", "flight.name=paper_orlando"), "paper_orlando"),
}


#: A :data:`SEARCH_SWEEP` row's marker: its run takes the floors of the 25 m-jitter val errors, as the rounds before the thirteenth did.
JITTER_FLOORS = "<the 25 m-jitter val floors>"


#: The choices behind conf/correction/search.yaml, each run on each validation flight (VO and VO + hybrid): a label and
#: the overrides beyond ``correction=search``. Steps ``sweep_search_val``, ``sweep_search_val2`` and ``sweep_search_val3``; RESULTS.md tabulates them.
#: Rows are appended, never inserted: a row's outputs are kept under its index.
SEARCH_SWEEP = (
    ("the kept settings (conf/correction/search.yaml)", []),
    ("the bilinear view (the eighth round's, `geoloc.view_interpolation=linear`)", ["geoloc.view_interpolation=linear"]),
    (
        "v6's settings: the area view, x, y only, the paper's Q, σ ≥ 6 m for the look point",
        ["geoloc.view_interpolation=area", "fusion.components=[x,y]", "fusion.process_noise=0.01", "geoloc.look_point_min_variance=[36,36]"],
    ),
    ("x, y only: the VO keeps the altitude", ["fusion.components=[x,y]"]),
    (
        "the altitude moves the camera, not the tilt (`fusion.keep_look_offset=false`; the kept setting from the fourteenth round, when this row repeats the first)",
        ["fusion.keep_look_offset=false"],
    ),
    ("the paper's Q = 0.01", ["fusion.process_noise=0.01"]),
    ("Q = 0.03 for x and y", ["fusion.process_noise=[0.03,0.03,0.01,0.01,0.01,0.01]"]),
    ("Q = 0.003 for the altitude", ["fusion.process_noise=[0.02,0.02,0.003,0.01,0.01,0.01]"]),
    ("σ ≥ 6 m for the look point (v6's floor)", ["geoloc.look_point_min_variance=[36,36]"]),
    ("all five components", ["fusion.components=null"]),
    ("τ = 0.3 (v5's τ)", ["geoloc.softmin_tau=0.3"]),
    (
        "no search: one 15 m ring, 1/d, the network's look point (on flat ground, which the network's own look point assumes)",
        ["geoloc.ring_m=15", "geoloc.weights=inverse", "geoloc.look_point_from=network", "geoloc.surface_height_m=null"],
    ),
    (
        "the paper's filter on the same crops (camera position, all components, Q = 0.01, flat ground)",
        ["fusion.position=camera", "fusion.components=null", "fusion.process_noise=0.01", "fusion.keep_look_offset=false", "geoloc.surface_height_m=null"],
    ),
    ("Q = 0.1 for x and y (the ninth round's)", ["fusion.process_noise=[0.1,0.1,0.01,0.01,0.01,0.01]"]),
    ("Q = 0.05 for x and y", ["fusion.process_noise=[0.05,0.05,0.01,0.01,0.01,0.01]"]),
    ("two search passes, the second about the first's look point (`geoloc.search_passes=2`)", ["geoloc.search_passes=2"]),
    ("M's floors from the hybrid's 25 m-jitter val errors, not its centred val errors (the rounds before the thirteenth)", [JITTER_FLOORS]),
    ("the paper's six states: the VO's scale not estimated (the rounds before the thirteenth)", ["fusion.vo_scale=null"]),
    ("flat ground: the search's look point where the axis meets z = 0 (the rounds before the fourteenth)", ["geoloc.surface_height_m=null"]),
    ("the look offset kept, on the surfaces of the DEM", ["fusion.keep_look_offset=true"]),
    ("flat ground and the look offset kept (the thirteenth round's settings)", ["geoloc.surface_height_m=null", "fusion.keep_look_offset=true"]),
    ("the true height map, not the DEM (`geoloc.surface_height_m=dsm`: a privileged input, the fourteenth round's)", ["geoloc.surface_height_m=dsm"]),
)


def search_floors(evaluate_metrics: Path) -> list[str]:
    """``geoloc.min_variance=`` of the look-point search: the hybrid's errors on the centred val split.

    The search cuts its crops about the predicted look point and puts the look point among their centres, a few metres
    from the true one (its mean look-point error on the validation flights: 3–5 m), so its crops are off-centre by far
    less than the 25 m-jitter val set's. Of the floors only the altitude's acts (the search's filter takes the look
    point, with floors of its own, and the altitude): σ ≥ 11.5 m instead of 16.2 m on cpu_film, which its flights'
    altitudes (σ ≈ 10.5 m about their mean) support. On the two validation flights: 7.25 m against 7.58 m
    (docs/TRAINING.md, thirteenth round).
    """
    from xview.fusion.correctors import floor_overrides

    return floor_overrides(evaluate_metrics, split="val")


#: The look-point search's Table II steps (``correction=search``): their oracle carries a look point too (``oracle.look_point_m``).
SEARCH_FLIGHTS = (
    *(sim for _, sim, _, _, _ in VAL_STEPS), "simulate_search", "simulate_matcher", "simulate_robust", "simulate_robust_orlando", "simulate_realistic",
    "simulate_long", "simulate_weak_val", "simulate_weak", "simulate_weak_orlando", "simulate_kidnapped_val", "simulate_kidnapped", "simulate_kidnapped_orlando",
)  # fmt: skip


#: Table II: the flight with the cpu_ networks and the oracle at the cpu_ hybrid's validation errors, under
#: the VO with and without its local bundle adjustment (a VO that drifts), the VO increments in the paper's
#: world frame and in the body frame, the camera networks on their nearest crops only and on crops cut from
#: the map, and the look-point search on the validation flight and on Detroit's (beyond the paper): step ->
#: (folder under the outputs, overrides of simulate_flight.py).
FLIGHTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "simulate": ("flight", ()),
    "simulate_paper_vo": ("flight_paper_vo", ("+vo.params.window=0",)),
    "simulate_body": ("flight_body", ("fusion.increments=body",)),
    "simulate_paper_vo_body": ("flight_paper_vo_body", ("+vo.params.window=0", "fusion.increments=body")),
    "simulate_nearest": ("flight_nearest", (f"geoloc.max_offset_m={NEAREST_M:g}",)),
    "simulate_map": ("flight_map", ("geoloc.crops=map",)),
    "simulate_search_val": ("flight_search_val", ("correction=search", f"flight_name={VAL_FLIGHT}")),
    "simulate_search_val2": ("flight_search_val2", ("correction=search", f"flight_name={VAL2_FLIGHT}")),
    "simulate_search_val3": ("flight_search_val3", ("correction=search", f"flight_name={VAL3_FLIGHT}")),
    "simulate_search": ("flight_search", ("correction=search",)),
    "simulate_matcher": ("flight_matcher", ("correction=search", "geoloc.matcher=sift", "variants=[vo,vo_scene,vo_matcher,vo_regression,vo_hybrid,vo_oracle]")),
    # Where drift matters (issue 32): the robust correction over the clean flights, the realistic camera, the long flight, a weak VO and a kidnapped start
    "simulate_robust": ("flight_robust", ("correction=robust",)),
    "simulate_robust_orlando": ("flight_robust_orlando", ("correction=robust", "flight_name=paper_orlando")),
    "simulate_realistic": ("flight_realistic", ("correction=robust", "flight_name=realistic", "vo.intrinsics_error=0.01")),
    "simulate_long": ("flight_long", ("correction=robust", "flight_name=long")),
    "simulate_weak_val": ("flight_weak_val", ("correction=robust", f"flight_name={VAL_FLIGHT}", "+vo.params.window=0")),
    "simulate_weak": ("flight_weak", ("correction=robust", "+vo.params.window=0")),
    "simulate_weak_orlando": ("flight_weak_orlando", ("correction=robust", "flight_name=paper_orlando", "+vo.params.window=0")),
    "simulate_kidnapped_val": (
        "flight_kidnapped_val",
        ("correction=robust", f"flight_name={VAL_FLIGHT}", "fusion.start.offset_m=300", "fusion.start.heading_known=false"),
    ),
    "simulate_kidnapped": ("flight_kidnapped", ("correction=robust", "fusion.start.offset_m=300", "fusion.start.heading_known=false")),
    "simulate_kidnapped_orlando": (
        "flight_kidnapped_orlando",
        ("correction=robust", "flight_name=paper_orlando", "fusion.start.offset_m=300", "fusion.start.heading_known=false", "fusion.start.seed=1"),
    ),
}


#: The robust correction's Table II steps (issue 32), in RESULTS.md's order.
DRIFT_STEPS = tuple(name for name in FLIGHTS if FLIGHTS[name][1][:1] == ("correction=robust",))


def flight_step_of(step: str) -> str:
    """The data step that makes the flight a Table II step flies (its ``flight_name=``, else the paper flight's)."""
    names = {VAL_FLIGHT: "flight_val", VAL2_FLIGHT: "flight_val2", VAL3_FLIGHT: "flight_val3", **{name: data for data, (_, _, name) in DRIFT_FLIGHTS.items()}}
    sweep = next((fl for fl, _, sw, _, _ in VAL_STEPS if step == sw), None)
    if sweep:
        return sweep
    given = [a.split("=", 1)[1] for a in FLIGHTS.get(step, ("", ()))[1] if a.startswith("flight_name=")]
    return names[given[-1]] if given else "flight"


#: Every step of ``run``, in its order (``--only`` takes these names).
STEPS = (
    "data", "data_jitter", *(f"data_{d}" for d in SHARED_DATASETS), "flight", *(fl for fl, _, _, _, _ in VAL_STEPS), *DRIFT_FLIGHTS,
    PROCEDURAL_STEP, *(f"train_{k}{r}" for r in ROLES for k in ("", "paper_")), "evaluate", "evaluate_procedural", "evaluate_paper",
    *FLIGHTS, *(sweep for _, _, sweep, _, _ in VAL_STEPS),
)  # fmt: skip


#: The data steps (:func:`data_done`): generations that resume from what their folders hold.
DATA_STEPS = ("data", "data_jitter", *(f"data_{d}" for d in SHARED_DATASETS), "flight", *(fl for fl, _, _, _, _ in VAL_STEPS), *DRIFT_FLIGHTS)


#: Each step's summary under the outputs (and in the record), where it has one: what RESULTS.md is written from.
SUMMARIES: dict[str, str] = {
    PROCEDURAL_STEP: f"{PROCEDURAL_STEP}/metrics.json",
    **{f"train_{k}{r}": f"train_{k}{r}/metrics.json" for r in ROLES for k in ("", "paper_")},
    "evaluate": "evaluate/metrics.json",
    "evaluate_procedural": "evaluate_procedural/metrics.json",
    "evaluate_paper": "evaluate_paper/metrics.json",
    **{name: f"{folder}/table_ii.json" for name, (folder, _) in FLIGHTS.items()},
    **{f"{sweep}_{i:02d}": f"{sweep}/{i:02d}/table_ii.json" for _, _, sweep, _, _ in VAL_STEPS for i in range(len(SEARCH_SWEEP))},
}


def data_done(data_root: Path, dataset: str) -> dict[str, Path]:
    """The file that marks each data step done: the generation's own metadata (a dataset's manifest, a flight's flight.json), :func:`_made` once complete."""
    return {"data": data_root / dataset / "manifest.json", "data_jitter": data_root / f"{dataset}_jitter25" / "manifest.json",
            **{f"data_{d}": data_root / d / "manifest.json" for d in SHARED_DATASETS},
            "flight": data_root / dataset / "flights" / "paper" / "flight.json",
            **{step: data_root / dataset / "flights" / name / "flight.json" for step, _, _, _, name in VAL_STEPS},
            **{step: data_root / dataset / "flights" / name / "flight.json" for step, (_, _, name) in DRIFT_FLIGHTS.items()}}  # fmt: skip


def train_args(role: str, kind: str, dataset: str) -> list[str]:
    """``python train.py``'s arguments for a role's recipe: ``kind`` "" or "paper_" on the mixed data (:data:`TRAIN_DATASET`, the
    recipes' own), "procedural_" on the procedural ``dataset``; each named on the command line."""
    data = dataset if kind == "procedural_" else TRAIN_DATASET
    return ["train.py", f"experiment={RECIPES}_{kind}{role}", f"dataset={data}"]


def dataset_of(command: str) -> str | None:
    """The procedural dataset a recorded step's command ran on: its ``dataset=`` (a jitter set's base: cpu_jitter25 is cpu's), else
    the recipes' own; None for the datasets every run shares (:data:`SHARED_DATASETS`: the real tiles, the mixed training data)."""
    words = [w.split("=", 1)[1] for w in command.split() if w.startswith("dataset=")]
    if not words:
        return RECIPES
    name = words[-1].removesuffix("_jitter25")
    return None if name in SHARED_DATASETS else name


def _step_of(name: str) -> str:
    """The step a recorded run belongs to: a sweep's row (``sweep_search_val_03``) is its sweep's."""
    head = name.rpartition("_")[0]
    return head if head in {sweep for _, _, sweep, _, _ in VAL_STEPS} else name


def inputs_of(step: str) -> tuple[str, ...]:
    """The training and evaluation steps whose outputs ``step`` reads (its checkpoints, evaluate.py's errors).

    Datasets and flights are left out: a fresh machine regenerates them (the
    generators are seeded) before any step can run.
    """
    if step == "train_scene":
        return ("train_camera_hybrid",)  # it starts from the hybrid's trunks
    if step in ("train_camera_hybrid", "train_camera_regression", "evaluate_procedural"):
        return (PROCEDURAL_STEP,)  # they start from its weights, or evaluate them
    if step == "evaluate":
        return CAMERA_STEPS
    if step == "evaluate_paper":
        return tuple(s.replace("train_", "train_paper_") for s in CAMERA_STEPS)
    if step.startswith(("simulate", "sweep_search_val")):
        return ("evaluate", *CAMERA_STEPS)
    return ()


#: What each drift flight is, for its row (issue 32).
DRIFT_LABELS = {
    "simulate_robust": "the clean paper flight", "simulate_robust_orlando": "the clean paper flight plan over Orlando",
    "simulate_realistic": "the realistic camera (`flight=realistic`, the VO's focal length 1 % off)", "simulate_long": "the long flight (`flight=long`, 15 min)",
    "simulate_weak_val": "a weak VO (`+vo.params.window=0`), over boston: validation", "simulate_weak": "a weak VO (`+vo.params.window=0`)",
    "simulate_weak_orlando": "a weak VO over Orlando", "simulate_kidnapped_val": "a kidnapped start (300 m off, no heading), over boston: validation",
    "simulate_kidnapped": "a kidnapped start (300 m off, no heading)", "simulate_kidnapped_orlando": "a kidnapped start over Orlando",
}  # fmt: skip
