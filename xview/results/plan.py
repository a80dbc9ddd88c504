"""The plan of docs/RESULTS.md: every step of the pipeline, what it runs, what it reads and where its summary lies."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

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


#: The roles whose recipes train on another mix, with the paper's recipe for the role beside them (the ablation's same data): the
#: hybrid on the cities' views without the appearance gap, the real tiles' with it (conf/dataset/mixed_tiles_gap.yaml).
ROLE_TRAIN_DATASETS = {"camera_hybrid": "mixed_tiles_gap"}


SHARED_DATASETS = (*REAL_DATASETS, TRAIN_DATASET, *ROLE_TRAIN_DATASETS.values())


def train_dataset(role: str) -> str:
    """The mixed data a role's cpu_ and paper_ recipes train on."""
    return ROLE_TRAIN_DATASETS.get(role, TRAIN_DATASET)


#: The procedural-only hybrid (``cpu_procedural_camera_hybrid`` on ``--dataset``): the ablation's row on the real tiles, and the
#: fit the cpu_ camera networks start from (``model.pretrained``).
PROCEDURAL_STEP = "train_procedural_camera_hybrid"


#: The plan's data (xview/results/plan.yaml): the validation and drift flights, Table II's steps, the search's sweep.
PLAN = OmegaConf.to_container(OmegaConf.load(Path(__file__).with_name("plan.yaml")))
NEAREST_M = float(PLAN["nearest_m"])
#: Each validation flight's steps: (flight step, its simulate_search step, its sweep step, city, flight name).
VAL_STEPS = tuple((v["step"], v["simulate"], v["sweep"], v["city"], v["name"]) for v in PLAN["validation_flights"])
(_, _, _, VAL_CITY, VAL_FLIGHT), (_, _, _, VAL2_CITY, VAL2_FLIGHT), (_, _, _, VAL3_CITY, VAL3_FLIGHT) = VAL_STEPS
#: Each validation flight's ``python -m xview.sim.flight`` overrides beyond ``dataset=<it> flight=paper``.
VAL_FLIGHT_ARGS = {
    v["step"]: (f"flight.city={v['city']}", *([f"flight.seed={v['seed']}"] if v["seed"] is not None else []), f"flight.name={v['name']}")
    for v in PLAN["validation_flights"]
}
#: The flights where drift matters (issue 32): data step -> (flight preset, its extra overrides, the flight's name).
DRIFT_FLIGHTS = {f["step"]: (f["preset"], tuple(f["overrides"]), f["name"]) for f in PLAN["drift_flights"]}
#: A :data:`SEARCH_SWEEP` row's marker: its run takes the floors of the 25 m-jitter val errors, as the rounds before the thirteenth did.
JITTER_FLOORS = "<the 25 m-jitter val floors>"
#: The choices behind conf/correction/search.yaml, each run on each validation flight: (label, overrides beyond ``correction=search``).
SEARCH_SWEEP = tuple((row["label"], list(row["overrides"])) for row in PLAN["search_sweep"])


def search_floors(evaluate_metrics: Path) -> list[str]:
    """``geoloc.min_variance=`` of the look-point search: the hybrid's errors on the centred val split.

    The search cuts its crops about the predicted look point and puts the look point among their centres, a few metres
    from the true one (its mean look-point error on the validation flights: 3–5 m), so its crops are off-centre by far
    less than the 25 m-jitter val set's. Of the floors only the altitude's acts (the search's filter takes the look
    point, with floors of its own, and the altitude): σ ≥ 11.5 m instead of 16.2 m on cpu_film, which its flights'
    altitudes (σ ≈ 10.5 m about their mean) support. On the two validation flights: 7.25 m against 7.58 m
    (docs/notebook/training.md, thirteenth round).
    """
    from xview.fusion.correctors import floor_overrides

    return floor_overrides(evaluate_metrics, split="val")


def regression_floors(evaluate_metrics: Path) -> list[str]:
    """``geoloc.network_min_variance=`` of the look-point search's flights: the regression network's M floored at its own
    centred val errors, not the hybrid's (:func:`search_floors`), which it errs past by half again.

    With the hybrid's floors its altitude and heading were taken as if they were the hybrid's: on the robust validation
    flights (boston, springfield, miami) VO + regression 6.89 / 4.70 / 21.71 m, its own floors 5.7 / 4.1 / 12.0 m
    (docs/notebook/training.md, thirty-third round). The sweep's rows run the hybrid alone and keep :func:`search_floors`.
    Nothing where evaluate.py had no regression network (its flights then take the shared floors).
    """
    from xview.fusion.correctors import floors_list
    from xview.io import read_json

    if "regression" not in read_json(evaluate_metrics).get("camera", {}):
        return []
    return [f"geoloc.network_min_variance={{regression:{floors_list(evaluate_metrics, 'regression', 'val')}}}"]


def hybrid_bias(evaluate_dir: Path, labels_csv: Path) -> list[str]:
    """``geoloc.network_bias=`` of the robust correction's flights (``correction=robust``): the hybrid's altitude and tilt
    biases by estimated tilt, fitted on its validation pairs (evaluate.py's ``pairs_hybrid_val.csv`` and the split's
    labels, :func:`~xview.geoloc.calibration.fit_bias_from_pairs`), taken off its estimates.

    On cpu_film's validation pairs the hybrid errs by -3.6 m and +1.8° at the 10-30° of tilt a paper flight holds; on
    the five robust validation flights (boston, springfield, miami, the realistic camera and the long flight over boston)
    its fixes' altitude and tilt errors were -4.3 m and +1.3° on average, -2.0 m and +0.4° with the biases off. With the
    tilt taken (as conf/correction/robust.yaml now does), VO + hybrid 6.33 m on average on the first four against 6.93 m without
    the biases. The regression's biases did not carry to the flights (its tilt +2.0° became +0.8°, its altitude -2.6 m
    became -3.5 m; VO + regression 7.78 m against 7.28 m without): it takes none (docs/notebook/training.md, the
    thirty-fourth round). Nothing where evaluate.py wrote no hybrid pairs of the validation split.
    """
    from xview.geoloc.calibration import bias_override, fit_bias_from_pairs

    pairs = evaluate_dir / "pairs_hybrid_val.csv"
    return [bias_override({"hybrid": fit_bias_from_pairs(pairs, labels_csv)})] if pairs.is_file() else []


#: Table II's steps: step -> (folder under the outputs, overrides of simulate_flight.py).
FLIGHTS: dict[str, tuple[str, tuple[str, ...]]] = {f["step"]: (f["folder"], tuple(f["overrides"])) for f in PLAN["flights"]}
#: The look-point search's Table II steps: their oracle carries a look point too (``oracle.look_point_m``), their floors are the centred val errors'.
SEARCH_FLIGHTS = tuple(f["step"] for f in PLAN["flights"] if f.get("search"))
#: What each drift flight is, for its row of the drift table (issue 32).
DRIFT_LABELS = {f["step"]: f["label"] for f in PLAN["flights"] if "label" in f}


#: The robust corrections' Table II steps (issue 32: correction=robust and robust_drift), in RESULTS.md's order.
DRIFT_STEPS = tuple(name for name in FLIGHTS if FLIGHTS[name][1][:1] in (("correction=robust",), ("correction=robust_drift",)))


#: The steps of the robust correction itself (``correction=robust``, not robust_drift): they take the hybrid's biases (:func:`hybrid_bias`).
ROBUST_STEPS = tuple(name for name in FLIGHTS if "correction=robust" in FLIGHTS[name][1])


#: The drift flights over a seen city's plan (``validation: true``), where their settings are chosen.
VAL_DRIFT_FLIGHTS = frozenset(f["step"] for f in PLAN["drift_flights"] if f.get("validation"))


def is_validation(step: str) -> bool:
    """Whether a Table II step flies a validation flight (over a seen city), where settings are chosen, not reported."""
    return flight_step_of(step) in {fl for fl, _, _, _, _ in VAL_STEPS} | VAL_DRIFT_FLIGHTS


def flight_step_of(step: str) -> str:
    """The data step that makes the flight a Table II step flies (its ``flight_name=``, else the paper flight's)."""
    step = step.removeprefix("time_") if step.startswith("time_simulate") else step  # a timed step flies its step's flight
    names = {VAL_FLIGHT: "flight_val", VAL2_FLIGHT: "flight_val2", VAL3_FLIGHT: "flight_val3", **{name: data for data, (_, _, name) in DRIFT_FLIGHTS.items()}}
    sweep = next((fl for fl, _, sw, _, _ in VAL_STEPS if step == sw), None)
    if sweep:
        return sweep
    given = [a.split("=", 1)[1] for a in FLIGHTS.get(step, ("", ()))[1] if a.startswith("flight_name=")]
    return names[given[-1]] if given else "flight"


#: The real-time factor's steps (issue 32): ``time_<step>`` flies each drift test flight's step again, VO + hybrid alone and
#: its VO run again (``vo.cache=false``), into ``time_<its folder>``; ``run`` runs them after every other step and one at a time,
#: never beside another (``--jobs``), so that their wall times are the flight's own on the whole machine.
TIMED: dict[str, str] = {f"time_{name}": name for name in DRIFT_STEPS if not is_validation(name)}
TIMED_OVERRIDES = ("variants=[vo_hybrid]", "vo.cache=false")


#: Every step of ``run``, in its order (``--only`` takes these names).
STEPS = (
    "data", "data_jitter", *(f"data_{d}" for d in SHARED_DATASETS), "flight", *(fl for fl, _, _, _, _ in VAL_STEPS), *DRIFT_FLIGHTS,
    PROCEDURAL_STEP, *(f"train_{k}{r}" for r in ROLES for k in ("", "paper_")), "evaluate", "evaluate_procedural", "evaluate_paper",
    *FLIGHTS, *(sweep for _, _, sweep, _, _ in VAL_STEPS), *TIMED,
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
    **{name: f"time_{FLIGHTS[step][0]}/table_ii.json" for name, step in TIMED.items()},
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
    """``python train.py``'s arguments for a role's recipe: ``kind`` "" or "paper_" on the role's mixed data (:func:`train_dataset`),
    "procedural_" on the procedural ``dataset``; each named on the command line."""
    data = dataset if kind == "procedural_" else train_dataset(role)
    return ["train.py", f"experiment={RECIPES}_{kind}{role}", f"dataset={data}"]


def old_training_data(runs: dict[str, dict]) -> list[tuple[str, str, str]]:
    """The recorded cpu_ and paper_ fits whose command trained on other data than their role's now (:func:`train_dataset`):
    (step, the data it trained on, the role's data now)."""
    out = []
    for role in ROLES:
        for kind in ("", "paper_"):
            name = f"train_{kind}{role}"
            was = _dataset_word((runs.get(name) or {}).get("command", ""))
            if was is not None and was != train_dataset(role):
                out.append((name, was, train_dataset(role)))
    return out


def _dataset_word(command: str) -> str | None:
    """The last ``dataset=`` of a recorded command, or None."""
    words = [w.split("=", 1)[1] for w in command.split() if w.startswith("dataset=")]
    return words[-1] if words else None


def dataset_of(command: str) -> str | None:
    """The procedural dataset a recorded step's command ran on: its ``dataset=`` (a jitter set's base: cpu_jitter25 is cpu's), else
    the recipes' own; None for the datasets every run shares (:data:`SHARED_DATASETS`: the real tiles, the mixed training data)."""
    word = _dataset_word(command)
    if word is None:
        return RECIPES
    name = word.removesuffix("_jitter25")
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
    if step.startswith(("simulate", "sweep_search_val", "time_")):
        return ("evaluate", *CAMERA_STEPS)
    return ()
