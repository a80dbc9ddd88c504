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
sweep_search_val, sweep_search_val2 and sweep_search_val3 (the choices behind ``correction=search``, :data:`SEARCH_SWEEP`,
on each validation flight).

``--jobs N`` runs the flight steps (simulate_* and the sweeps' rows, which read only the checkpoints, evaluate's
figures and their flight) N at a time, each with the cores shared out (:data:`THREAD_VARS`) and its output in
``outputs/results/logs/<step>.log``; the record gives each such step's threads beside its wall time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from xview.provenance import CODE_PATHS, code_version, version_label

ROOT = Path(__file__).resolve().parents[1]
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
    ("v6's settings: the area view, x, y only, the paper's Q, σ ≥ 6 m for the look point", ["geoloc.view_interpolation=area", "fusion.components=[x,y]", "fusion.process_noise=0.01", "geoloc.look_point_min_variance=[36,36]"]),
    ("x, y only: the VO keeps the altitude", ["fusion.components=[x,y]"]),
    ("the altitude moves the camera, not the tilt (`fusion.keep_look_offset=false`; the kept setting from the fourteenth round, when this row repeats the first)", ["fusion.keep_look_offset=false"]),
    ("the paper's Q = 0.01", ["fusion.process_noise=0.01"]),
    ("Q = 0.03 for x and y", ["fusion.process_noise=[0.03,0.03,0.01,0.01,0.01,0.01]"]),
    ("Q = 0.003 for the altitude", ["fusion.process_noise=[0.02,0.02,0.003,0.01,0.01,0.01]"]),
    ("σ ≥ 6 m for the look point (v6's floor)", ["geoloc.look_point_min_variance=[36,36]"]),
    ("all five components", ["fusion.components=null"]),
    ("τ = 0.3 (v5's τ)", ["geoloc.softmin_tau=0.3"]),
    ("no search: one 15 m ring, 1/d, the network's look point (on flat ground, which the network's own look point assumes)", ["geoloc.ring_m=15", "geoloc.weights=inverse", "geoloc.look_point_from=network", "geoloc.surface_height_m=null"]),
    ("the paper's filter on the same crops (camera position, all components, Q = 0.01, flat ground)", ["fusion.position=camera", "fusion.components=null", "fusion.process_noise=0.01", "fusion.keep_look_offset=false", "geoloc.surface_height_m=null"]),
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

#: The search text's clause for ``fusion.vo_scale``.
_VO_SCALE_TEXT = (
    "It also estimates the VO's scale factor as a seventh state (`fusion.vo_scale`): the monocular VO's scale, fixed on the first 100 m, "
    "drifts by several percent over a flight, and the corrections measure it through the travel it multiplies (docs/TRAINING.md, thirteenth round). "
)

def _surface_text(summary: dict[str, Any]) -> str:
    """The search text's clause for ``geoloc.surface_height_m``: nothing on flat ground."""
    h = summary.get("surface_height_m")
    if not h:
        return ""
    window = f"their mean in a {float(summary.get('surface_window_m') or 60.0):g} m square about the look point"
    rasters = {"dsm": f"the surfaces of the flight world's true height map (`geoloc.surface_height_m=dsm`, {window}; a privileged input, which no user has)",
               "dem": f"the surfaces of a DEM as a user has one (`geoloc.surface_height_m=dem`: the flight's dem.tif, 30 m cells with 4 m of noise; {window})"}
    where = rasters[h] if h in rasters else f"surfaces {float(h):g} m above the ground (`geoloc.surface_height_m={h}`)"
    return ("The crops that look nearest lie short of the flat-ground look point, by the height of the roofs and crowns the image's centre shows times tanθ, "
            f"so the search is cut where the predicted optical axis meets {where} and the look point it finds is moved ahead by h·tanθ to the ground "
            "(docs/TRAINING.md, fourteenth round). ")


#: The search text's clause for ``fusion.keep_look_offset=true``.
_KEEP_OFFSET_TEXT = (
    "A corrected altitude moves the tilt, not the camera (`fusion.keep_look_offset=true`): the look offset z·tanθ stays as the VO had it, "
    "since the monocular VO's altitude and tilt errors partly cancel in it, and the network's altitude error no longer shifts the camera "
    "by Δz·tanθ along its heading (docs/TRAINING.md, ninth round). "
)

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
    "simulate_kidnapped_val": ("flight_kidnapped_val", ("correction=robust", f"flight_name={VAL_FLIGHT}", "fusion.start.offset_m=300", "fusion.start.heading_known=false")),
    "simulate_kidnapped": ("flight_kidnapped", ("correction=robust", "fusion.start.offset_m=300", "fusion.start.heading_known=false")),
    "simulate_kidnapped_orlando": ("flight_kidnapped_orlando", ("correction=robust", "flight_name=paper_orlando", "fusion.start.offset_m=300", "fusion.start.heading_known=false", "fusion.start.seed=1")),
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
#: The variables that set a step's threads when it runs beside others (``run --jobs``): torch's and OpenCV's pools.
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


def machine() -> str:
    """The CPU model, core count and torch version, for every figure's context."""
    model = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import torch

    return f"{model}, {os.cpu_count()} cores, torch {torch.__version__}, {platform.system()}"


# ----------------------------------------------------------------------------
# run
# ----------------------------------------------------------------------------
class Runner:
    """Runs the steps as subprocesses from the repository root; records each in runs.json, here and in the record.

    ``runs`` holds the steps run on this machine only (outputs/results/runs.json);
    the record (docs/results/record/runs.json) gets each one's entry once its
    summary is there, unless it holds a later run of that step.
    """

    def __init__(self, out: Path = OUT, record: Path = RECORD, conf: Path = ROOT / "conf"):
        self.out, self.record, self.conf = out, record, conf
        self.out.mkdir(parents=True, exist_ok=True)
        self.path = out / "runs.json"
        self.runs: dict[str, Any] = _load(self.path, {})
        self.code = code_version()  # this checkout's, for the steps found done (a step that runs takes its own as it starts)
        self.lock = threading.Lock()  # runs.json, here and in the record, written by one step at a time (:meth:`steps`)

    def step(self, name: str, args: list[str], done: Path, threads: int | None = None) -> None:
        """Run step ``name`` (``python <args>``) unless ``done`` and its entry say it ran with this command; record it.

        ``threads``: the step runs beside others (:meth:`steps`), with that many threads and its output in
        ``logs/<name>.log`` under the outputs, not on this terminal.
        """
        if self.done(name, args, done):
            return
        command = " ".join(["python", *args])
        resumed = name in DATA_STEPS and done.parent.is_dir() and any(done.parent.iterdir())  # a generation resumed: its earlier part is not in this wall time
        code = code_version()  # before the step: what it ran with
        t0 = time.perf_counter()
        if threads is None:
            print(f"\n[results] {name}\n$ {command}", flush=True)
            status = subprocess.run([sys.executable, *args], cwd=ROOT).returncode
        else:
            log = self.out / "logs" / f"{name}.log"
            log.parent.mkdir(parents=True, exist_ok=True)
            print(f"[results] {name}: started, {threads} thread{'s' * (threads > 1)}, output in {log.relative_to(ROOT) if log.is_relative_to(ROOT) else log}\n$ {command}", flush=True)
            env = {**os.environ, **{var: str(threads) for var in THREAD_VARS}}
            with log.open("w") as f:
                status = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
        if status != 0:
            raise SystemExit(f"[results] step {name} failed with status {status}; fix it and run again (finished steps are kept)"
                             + (f"; its output: {self.out / 'logs' / f'{name}.log'}" if threads is not None else ""))
        entry = {"command": command, "presets": preset_digests(args, self.conf), "code": code, "wall_s": time.perf_counter() - t0, "machine": machine(),
                 "finished": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()), **({"resumed": True} if resumed else {}), **({"threads": threads} if threads is not None else {})}
        with self.lock:
            self.runs[name] = entry
            _write_json(self.path, self.runs)
            self.keep(name, done)
        if threads is not None:
            print(f"[results] {name}: finished in {entry['wall_s'] / 60:.1f} min", flush=True)

    def steps(self, todo: list[tuple[str, list[str], Path]], jobs: int = 1) -> None:
        """Steps that read only finished steps' outputs, ``jobs`` at a time (each with the cores shared out), in order for 1.

        Every step is checked first (:meth:`done` refuses one made by another command before anything runs); after a
        failure (or an interrupt) no further step starts, those running finish and are recorded, and the failure is raised.
        """
        todo = [(name, args, done) for name, args, done in todo if not self.done(name, args, done)]
        if jobs <= 1 or len(todo) <= 1:
            for name, args, done in todo:
                self.step(name, args, done)
            return
        threads = max(1, (os.cpu_count() or 1) // min(jobs, len(todo)))
        failed: list[BaseException] = []

        def one(item: tuple[str, list[str], Path]) -> None:
            if failed:
                return
            try:
                self.step(*item, threads=threads)
            except BaseException as e:  # noqa: BLE001 -- SystemExit from a failed step: raised below, once the others end
                failed.append(e)
                print(e.code if isinstance(e, SystemExit) else f"[results] {item[0]}: {e!r}", file=sys.stderr, flush=True)

        pool = ThreadPoolExecutor(max_workers=jobs)
        try:
            for future in [pool.submit(one, item) for item in todo]:
                future.result()
        except BaseException as e:  # an interrupt here: no further step starts (the running ones end as their processes do)
            failed.append(e)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if failed:
            raise failed[0]

    def done(self, name: str, args: list[str], done: Path) -> bool:
        """Whether step ``name`` is done here with this command (its entry kept in the record); refused if made otherwise."""
        command = " ".join(["python", *args])
        presets = preset_digests(args, self.conf)
        if _made(done) and name in self.runs:
            where = done.relative_to(ROOT) if done.is_relative_to(ROOT) else done
            if self.runs[name].get("command", command) != command:
                raise SystemExit(
                    f"[results] step {name}: its outputs ({where}) were made by another command than this version's:\n"
                    f"  was: {self.runs[name]['command']}\n  now: {command}\n"
                    f"move {done.parent} aside (or delete it) and run again; this step was not run"
                )
            was = self.runs[name].get("presets") or {}  # runs recorded before the digests have none: nothing to compare
            changed = sorted(f for f in was.keys() & presets.keys() if was[f] != presets[f])
            if changed:
                raise SystemExit(
                    f"[results] step {name}: its outputs ({where}) were made with other values in {', '.join(changed)} than this version's "
                    f"(its keys changed, not only its comments): move {done.parent} aside (or delete it) and run again; this step was not run"
                )
            made, now = self.runs[name].get("code") or {}, self.code or {}
            if made.get("code") and now.get("code") and made["code"] != now["code"]:  # code changes are many, and most leave a step's figures as they are
                print(f"[results] {name}: done ({where}) with other code in {', '.join(CODE_PATHS)} (commit {version_label(made)}; this checkout "
                      f"{version_label(now)}): its figures stand; move {done.parent} aside to make them again with this code", flush=True)
            else:
                print(f"[results] {name}: done ({where})", flush=True)
            with self.lock:
                self.keep(name, done)
            return True
        return False

    def keep(self, name: str, done: Path) -> None:
        """This machine's run of ``name``: its summary (``done``, where it lies under the outputs), then its entry, into the record."""
        recorded = _load(self.record / "runs.json", {})
        if name in recorded and recorded[name]["finished"] > self.runs[name]["finished"]:
            print(f"[results] {name}: the record holds a later run ({recorded[name]['finished']}); it is left as it is", flush=True)
            return
        if done.is_relative_to(self.out):
            _write_json(self.record / done.relative_to(self.out), _relative(json.loads(done.read_text())))
        recorded[name] = _relative(self.runs[name])
        _write_json(self.record / "runs.json", recorded)


def preset_digests(args: list[str], conf: Path) -> dict[str, str]:
    """A digest of each preset a step's command selects (``group=name`` with ``conf/<group>/<name>.yaml``, e.g.
    ``correction=search``), keyed by the file's path under the repository: of its parsed keys and values, so
    that a comment does not count and a changed value does. :class:`Runner` refuses a step whose outputs were
    made with another digest. Only the files the command names count, not the base configs (conf/flight.yaml
    gains keys whose defaults keep the old behaviour) nor what a preset's own defaults list pulls in."""
    from omegaconf import OmegaConf

    digests = {}
    for arg in args:
        group, eq, name = arg.partition("=")
        if not eq or group.startswith(("+", "~", "hydra")) or "/" in name:
            continue
        path = conf / group.replace(".", "/") / f"{name}.yaml"
        if path.is_file():
            values = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
            key = str(path.relative_to(conf.parent)) if path.is_relative_to(conf.parent) else str(path)
            digests[key] = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:16]
    return digests


def _relative(data: Any) -> Any:
    """``data`` with this clone's absolute paths made relative to the repository (the record is read by other clones)."""
    if isinstance(data, str):
        return data.replace(str(ROOT) + os.sep, "")
    if isinstance(data, dict):
        return {k: _relative(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_relative(v) for v in data]
    return data


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)


def best_ckpt(run_dir: Path) -> str:
    """The best checkpoint of a training step, which must be on this machine (the record keeps figures, not weights)."""
    ckpt = _ckpt_here(run_dir)
    if ckpt is None:
        raise SystemExit(
            f"[results] {(_load(run_dir / 'metrics.json') or {}).get('best_ckpt') or run_dir / 'metrics.json'} is not on this machine (docs/results/record keeps {run_dir.name}'s figures, not its weights): "
            f"run `python -m xview.results run --only {run_dir.name} …` first, or with the steps that need it"
        )
    return ckpt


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


def _made(done: Path) -> bool:
    """Whether a step's marker says its outputs are there: the file exists and, where it says whether it is complete
    (a generation's metadata, a dataset's manifest.json or a flight's flight.json, both written with
    ``complete: false`` first), it says so; an interrupted generation is not taken for done."""
    if not done.exists():
        return False
    try:
        meta = json.loads(done.read_text())
    except (ValueError, OSError):
        return True  # not a JSON summary: its existence is the whole story
    return not isinstance(meta, dict) or meta.get("complete", True) is not False


def _ckpt_here(run_dir: Path) -> str | None:
    """A training step's best checkpoint, if it is on this machine."""
    ckpt = (_load(run_dir / "metrics.json") or {}).get("best_ckpt")
    return ckpt if ckpt and Path(ckpt).exists() else None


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


def check_one_dataset(dataset: str, only: set[str] | None, recorded: dict[str, Any]) -> None:
    """A partial rerun (``only``) on ``dataset`` when the record's other steps ran on another: refused, before anything runs."""
    if only is None:
        return  # the whole pipeline: each step is replaced in its turn
    others = [n for n, r in recorded.items() if _step_of(n) not in only and dataset_of(r.get("command", "")) not in (None, dataset)]
    if others:
        steps = sorted({_step_of(n) for n in others}, key=lambda n: STEPS.index(n) if n in STEPS else len(STEPS))
        was = sorted({dataset_of(recorded[n].get("command", "")) for n in others})
        raise SystemExit(
            f"error: --dataset {dataset} --only …: the record's {', '.join(steps[:6])}{' …' if len(steps) > 6 else ''} ran on dataset {', '.join(was)}, "
            f"and RESULTS.md would mix the two; pass --dataset {was[0]} to rerun on the record's dataset, or run the whole pipeline "
            f"(`python -m xview.results run --dataset {dataset}`, which resumes) (nothing was run)"
        )


def preflight(want, out: Path, data_root: Path, dataset: str) -> None:
    """Before any step runs: every wanted step's inputs are on this machine, or made by a wanted step first."""
    data = data_done(data_root, dataset)
    problems: list[tuple[str, str]] = []
    for step in STEPS:
        if not want(step):
            continue
        needs = list(inputs_of(step))
        if step == PROCEDURAL_STEP:
            needs.append("data")
        elif step.startswith("train_"):
            needs.append(f"data_{TRAIN_DATASET}")
        elif step.startswith("evaluate"):
            needs += ["data", "data_jitter", *(f"data_{d}" for d in REAL_DATASETS)]
        elif step.startswith(("simulate", "sweep_search_val")):
            needs.append(flight_step_of(step))
        for need in needs:
            if want(need):
                continue
            if need in data:
                here = _made(data[need])
            elif need.startswith("train_"):
                here = _ckpt_here(out / need) is not None
            else:
                here = (out / SUMMARIES[need]).exists()
            if not here:
                problems.append((step, need))
    if problems:
        missing = sorted({need for _, need in problems}, key=STEPS.index)
        said = "; ".join(f"{step} needs {need}'s outputs on this machine" for step, need in problems)
        raise SystemExit(f"error: {said}: add {' '.join(missing)} to --only (nothing was run)")


def run(dataset: str, only: set[str] | None, out: Path = OUT, record: Path = RECORD, jobs: int = 1) -> None:
    """Run the steps (``only``, or all) on ``dataset``; the flights and the sweeps' rows ``jobs`` at a time (:meth:`Runner.steps`)."""
    if jobs < 1:
        raise SystemExit(f"error: --jobs {jobs}: give 1 or more flights to run at a time (nothing was run)")
    r = Runner(out, record)
    want = (lambda name: only is None or name in only)  # noqa: E731
    jitter = f"{dataset}_jitter25"
    here = sorted({dataset_of(v.get("command", "")) for v in r.runs.values()} - {dataset, None})
    if here:  # every step would be refused in its turn, as made by another command
        raise SystemExit(f"error: {r.out.relative_to(ROOT) if r.out.is_relative_to(ROOT) else r.out} holds runs on dataset {', '.join(here)}, not {dataset}: "
                         "move it aside (their figures stay in docs/results/record) and run again (nothing was run)")
    check_one_dataset(dataset, only, {**_load(r.record / "runs.json", {}), **r.runs})
    preflight(want, r.out, ROOT / "data", dataset)
    done = data_done(ROOT / "data", dataset)
    if want("data"):
        r.step("data", ["-m", "xview.sim.generate", f"dataset={dataset}"], done["data"])
    if want("data_jitter"):
        r.step("data_jitter", ["-m", "xview.sim.generate", f"dataset={jitter}"], done["data_jitter"])
    for d in SHARED_DATASETS:  # the real tiles (../shared/data/massgis, or XVIEW_MASSGIS) and the mixed training data
        if want(f"data_{d}"):
            r.step(f"data_{d}", ["-m", "xview.sim.generate", f"dataset={d}"], done[f"data_{d}"])
    if want("flight"):
        r.step("flight", ["-m", "xview.sim.flight", f"dataset={dataset}", "flight=paper"], done["flight"])
    for step, extra in VAL_FLIGHT_ARGS.items():  # the paper's flight plan over seen cities: where the beyond-the-paper correction settings are chosen
        if want(step):
            r.step(step, ["-m", "xview.sim.flight", f"dataset={dataset}", "flight=paper", *extra], done[step])
    for step, (preset, extra, _) in DRIFT_FLIGHTS.items():
        if want(step):
            r.step(step, ["-m", "xview.sim.flight", f"dataset={dataset}", f"flight={preset}", *extra], done[step])
    if want(PROCEDURAL_STEP):
        r.step(PROCEDURAL_STEP, [*train_args("camera_hybrid", "procedural_", dataset), f"hydra.run.dir={r.out / PROCEDURAL_STEP}"], r.out / SUMMARIES[PROCEDURAL_STEP])
    for role in ROLES:
        for kind in ("", "paper_"):
            name = f"train_{kind}{role}"
            if not want(name):
                continue
            run_dir = r.out / name
            extra = []
            if role == "scene" and not kind:  # the scene network starts from the hybrid's polar trunks
                extra = [f"model.pretrained={best_ckpt(r.out / 'train_camera_hybrid')}"]
            elif not kind:  # the camera networks start from the procedural fit: two fits of <= 30 min
                extra = [f"model.pretrained={best_ckpt(r.out / PROCEDURAL_STEP)}"]
            r.step(name, [*train_args(role, kind, dataset), *extra, f"hydra.run.dir={run_dir}"], r.out / SUMMARIES[name])
    slots = lambda kind: [f"scene_ckpt={best_ckpt(r.out / f'train_{kind}scene')}", f"hybrid_ckpt={best_ckpt(r.out / f'train_{kind}camera_hybrid')}", f"regression_ckpt={best_ckpt(r.out / f'train_{kind}camera_regression')}"]  # noqa: E731
    sets = [f"jitter_data_dir={ROOT / 'data' / jitter}", *(f"{d}_data_dir={ROOT / 'data' / d}" for d in REAL_DATASETS)]  # beside the procedural val and test
    if want("evaluate"):
        r.step("evaluate", ["evaluate.py", f"dataset={dataset}", *sets, *slots(""), f"hydra.run.dir={r.out / 'evaluate'}"], r.out / SUMMARIES["evaluate"])
    if want("evaluate_procedural"):
        r.step("evaluate_procedural", ["evaluate.py", f"dataset={dataset}", *sets, "baselines=false", f"hybrid_ckpt={best_ckpt(r.out / PROCEDURAL_STEP)}", f"hydra.run.dir={r.out / 'evaluate_procedural'}"], r.out / SUMMARIES["evaluate_procedural"])
    if want("evaluate_paper"):
        r.step("evaluate_paper", ["evaluate.py", f"dataset={dataset}", *sets, "baselines=false", *slots("paper_"), f"hydra.run.dir={r.out / 'evaluate_paper'}"], r.out / SUMMARIES["evaluate_paper"])
    todo: list[tuple[str, list[str], Path]] = []  # the flights and the sweeps' rows: each reads only the checkpoints, evaluate's figures and its flight
    flights = {name: (folder, list(extra)) for name, (folder, extra) in FLIGHTS.items()}
    wanted = [name for name in flights if want(name)]
    if wanted:
        from xview.fusion.correctors import floor_overrides, oracle_overrides

        oracle = oracle_overrides(r.out / "evaluate" / "metrics.json")
        look_oracle = oracle_overrides(r.out / "evaluate" / "metrics.json", look_point=True)  # the search's filter takes look points: so does its oracle
        floors = floor_overrides(r.out / "evaluate" / "metrics.json")  # the hybrid's 25 m-jitter val errors: crops up to 35 m (grid) or 20 m + the filter's error (map) off
        for name in ("simulate_nearest", "simulate_map"):
            flights[name][1].extend(floors)
        for name in SEARCH_FLIGHTS:  # the search's crops are centred within a few metres of the look point: its centred val errors
            flights[name][1].extend(search_floors(r.out / "evaluate" / "metrics.json"))
        for name in wanted:
            folder, extra = flights[name]
            run_dir = r.out / folder
            todo.append((name, ["simulate_flight.py", f"dataset={dataset}", *slots(""), *(look_oracle if name in SEARCH_FLIGHTS else oracle), *extra, f"hydra.run.dir={run_dir}"], r.out / SUMMARIES[name]))
    for _, _, sweep, _, flight_name in VAL_STEPS:
        if not want(sweep):
            continue
        from xview.fusion.correctors import floor_overrides

        metrics = r.out / "evaluate" / "metrics.json"
        for i, (_, extra) in enumerate(SEARCH_SWEEP):
            run_dir = r.out / sweep / f"{i:02d}"
            floors = floor_overrides(metrics) if JITTER_FLOORS in extra else search_floors(metrics)
            extra = [e for e in extra if e != JITTER_FLOORS]
            args = ["simulate_flight.py", f"dataset={dataset}", f"flight_name={flight_name}", "variants=[vo,vo_hybrid]", *slots(""), "correction=search", *floors, *extra, f"hydra.run.dir={run_dir}"]
            todo.append((f"{sweep}_{i:02d}", args, r.out / SUMMARIES[f"{sweep}_{i:02d}"]))
    r.steps(todo, jobs)


# ----------------------------------------------------------------------------
# write
# ----------------------------------------------------------------------------
def _plot(png: Path, copy: Path, alt: str) -> list[str]:
    """A run's plot copied beside docs/RESULTS.md, as a Markdown image line.

    Where the run is not on this machine (its figures come from the record), the
    copy committed with them stays; none if neither exists.
    """
    if png.exists():
        shutil.copy(png, copy)
    elif png.parent.exists() or not copy.exists():  # the run here made no such plot, or there is none to keep
        return []
    return [f"![{alt}](results/{copy.name})"]


def _slope_clause(ev: dict | None) -> str:
    """`` (the hybrid recovers s of a crop's true look point offset …)`` from evaluate.py's ``look_point_slope``, or nothing where it was not measured."""
    slope = ((ev or {}).get("camera", {}).get("hybrid", {}).get("val_jitter") or {}).get("look_point_slope")
    if slope is None:
        return ""
    return f" (on the 25 m-jitter val set the hybrid's estimated offset has a slope of {slope:.2f} against the true one: `look_point_slope`, evaluate.py)"


def _altitude_floor_clause(summary: dict[str, Any], ev: dict | None) -> str:
    """`` M never claims the altitude better than σ = … m (…). `` from a search run's floors, naming the Table I split they match."""
    floors = summary.get("min_variance") or []
    if len(floors) < 3:
        return ""
    from xview.fusion.correctors import sigma_from_mean_errors

    sigma = float(floors[2]) ** 0.5
    named = ""
    for split, what in (("val", "centred val errors"), ("val_jitter", "25 m-jitter val errors")):
        m = ((ev or {}).get("camera", {}).get("hybrid", {}).get(split)) or {}
        if "vertical_m_mean" in m and abs(float(sigma_from_mean_errors({k: m[f"{k}_mean"] for k in ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")})[2]) - sigma) < 0.05:
            named = f", the hybrid's {what}"
    return f"M never claims the altitude better than σ = {sigma:.1f} m (`geoloc.min_variance`{named}). "


def _variant_section(title: str, text: str, summary: dict[str, Any]) -> list[str]:
    """A Table II variant: its heading, what differs from the paper's flight, and its table (without the table's own title)."""
    from xview.fusion.table import table_ii_markdown

    return [f"### {title}", "", text, "", _demote(table_ii_markdown(summary)).split("\n", 1)[1], ""]


def _load(path: Path, default: Any = None) -> Any:
    return json.loads(path.read_text()) if path.exists() else default


class Source:
    """The runs' summaries: under the outputs where a step ran here, else in the committed record."""

    def __init__(self, out: Path, record: Path):
        self.out, self.record = out, record

    def __call__(self, rel: str) -> dict[str, Any] | None:
        here = _load(self.out / rel)
        return here if here is not None else _load(self.record / rel)


def write(out: Path = OUT, doc: Path = DOC, record: Path | None = None, readme: Path | None = None) -> str:
    """docs/RESULTS.md from the outputs under ``out``, or the record (default: ``results/record`` beside ``doc``) where a step has none; missing steps are said to be missing."""
    from xview.evaluation.pairs import PROCEDURAL_SETS, scene_markdown, table_i_markdown
    from xview.fusion.table import process_noise_label, ring_label, table_ii_markdown

    record = doc.parent / "results" / "record" if record is None else record
    src = Source(out, record)
    runs = {**_load(record / "runs.json", {}), **_load(out / "runs.json", {})}
    ev, ev_paper, flight = src("evaluate/metrics.json"), src("evaluate_paper/metrics.json"), src("flight/table_ii.json")
    ev_procedural = src("evaluate_procedural/metrics.json")
    lines = [
        "# Results",
        "",
        "Generated by `python -m xview.results` from the runs below (`python -m xview.results run` made them); never edited by hand.",
        "Every network starts from random initialisation: no Places365 or other pretrained weights exist on this machine.",
        "",
    ]
    dataset = runs_dataset(runs)
    mixed = [n for n, r in runs.items() if dataset_of(r.get("command", "")) not in (None, dataset)]
    if mixed:  # a whole rerun on another dataset, interrupted: the record holds both
        lines += [f"**Mixed datasets:** {', '.join(mixed)} ran on another dataset than the data step's ({dataset}); they are flagged under Runs "
                  f"(`python -m xview.results run --dataset {dataset}` reruns them).", ""]
    absent = missing_runs(out, record)
    if absent:  # written with --partial
        lines += [f"**Incomplete:** no run of {', '.join(absent)} here or in docs/results/record; the sections that need them say so (`python -m xview.results run --only {' '.join(absent)}`).", ""]
    assets = doc.parent / "results"
    assets.mkdir(parents=True, exist_ok=True)
    if ev:
        lines += [_demote(table_i_markdown(ev, ev["command"], sets=PROCEDURAL_SETS)), ""]
        if ev.get("scene"):
            lines += [_demote(scene_markdown(ev, ev["command"], sets=PROCEDURAL_SETS)), ""]
            for split in ("val", "test"):
                lines += _plot(out / "evaluate" / f"scene_distances_{split}.png", assets / f"scene_distances_{split}.png", f"scene distances, {split}")
            lines.append("")
    else:
        lines += ["## Table I", "", "Not run yet: `python -m xview.results run --only evaluate`.", ""]
    lines += real_markdown(ev, ev_procedural, out, assets)
    lines += [ablation_markdown(ev, ev_paper, dataset, ev_procedural), ""]
    if flight:
        lines += [_demote(table_ii_markdown(flight)), ""]
        for name in ("trajectories", "errors"):
            lines += _plot(out / "flight" / f"{name}.png", assets / f"flight_{name}.png", f"flight {name}")
        lines.append("")
    else:
        lines += ["## Table II", "", "Not run yet: `python -m xview.results run --only simulate`.", ""]
    paper_vo = src("flight_paper_vo/table_ii.json")
    if paper_vo:
        lines += _variant_section(
            "Table II with a VO that drifts",
            "The same flight and networks, the VO without its local bundle adjustment (`+vo.params.window=0`), "
            f"which drifts by {paper_vo['results']['vo']['position_rmse_pct']:.1f} % (the paper's ORB-SLAM2: 5.5 %), so the corrections have something to correct. "
            "With the paper's Q = 0.01 the filter trusts the VO far more than a 1 Hz correction" + _oracle_share_clause(paper_vo) + ".",
            paper_vo,
        )
        lines += _plot(out / "flight_paper_vo" / "trajectories.png", assets / "flight_paper_vo_trajectories.png", "flight trajectories, paper-like VO") + [""]
    for name, what in (("flight_body", "the VO with its local bundle adjustment"), ("flight_paper_vo_body", "the VO without it (`+vo.params.window=0`)")):
        body = src(f"{name}/table_ii.json")
        if body:
            lines += _variant_section(
                f"Table II, VO increments in the body frame (`fusion.increments=body`), {what}",
                "Beyond the paper: the VO's motion in its own camera frame, re-expressed in the filter's orientation, "
                "so that a corrected heading also corrects the direction of travel (the paper's filter moves along the VO's drifted frame).",
                body,
            )
    nearest = src("flight_nearest/table_ii.json")
    if nearest:
        lines += _variant_section(
            f"Table II, the camera networks on their nearest crops (`geoloc.max_offset_m={NEAREST_M:g}`, M floored at the hybrid's 25 m-jitter val errors)",
            f"Beyond the paper: of the k = {nearest['k']} candidates (for 9, a 3×3 block of the 50 m grid, up to 100 m from the look point) the camera "
            f"variants keep those within {NEAREST_M:g} m, which the networks' training jitter covers, and M never claims less than "
            "the hybrid's errors on the 25 m-jitter val set (`geoloc.min_variance`, from evaluate.py). The scene-only row is the paper's.",
            nearest,
        )
    map_flight = src("flight_map/table_ii.json")
    if map_flight:
        lines += _variant_section(
            "Table II, the camera networks on crops cut from the map at the predicted look point (`geoloc.crops=map`, M floored at the hybrid's 25 m-jitter val errors)",
            f"Beyond the paper: instead of the 50 m grid's crops, the camera variants cut their k = {map_flight['k']} crops from the flight region's "
            f"georeferenced map (`satmap.png`): one centred on the look point g(p, ψ, θ) predicted by the filter, the others on {ring_label(map_flight['ring_m'])} "
            "about it. Their crops are then off the true look point by the filter's own error (and the ring), not by up to 35 m of grid. M has the floors "
            "of the nearest-crops table above (`geoloc.min_variance`, from evaluate.py), so that the two differ only in their crops. The scene-only row is the paper's.",
            map_flight,
        )
    search_val = src("flight_search_val/table_ii.json")
    search = src("flight_search/table_ii.json")
    summary = search or search_val or {}
    comps = summary.get("components") or ["x", "y", "z"]  # the runs' own fusion.components and Q (conf/correction/search.yaml)
    q = process_noise_label(summary.get("process_noise"))
    q_text = f"Q = {q} a frame, against the paper's 0.01" if q else "Q stays the paper's"
    search_text = (
        "Beyond the paper (`correction=search`, conf/correction/search.yaml): the camera variants cut their crops from the map about the predicted look "
        f"point on {ring_label(summary.get('ring_m', [10.0, 20.0]))}, weight them by the softmin of the scene network's distances "
        "(standardised within each correction), which tell a crop centred on the look point from one a few metres off, and put the look point where the "
        f"weights put it among the crop centres: the camera networks' own offsets shrink toward the crop centre{_slope_clause(ev)}. "
        "The filter takes that look point through g(p, ψ, θ) in an extended Kalman update"
        f"{', with the altitude,' if 'z' in comps else ''} and keeps the VO's orientation, which drifts less than the networks err"
        f"{'' if 'z' in comps else ', and its altitude'} (`fusion.components=[{','.join(comps)}]`; {q_text}). "
        f"{_VO_SCALE_TEXT if summary.get('vo_scale') else ''}{_surface_text(summary)}"
        f"{_KEEP_OFFSET_TEXT if summary.get('keep_look_offset') and 'z' in comps else ''}{_altitude_floor_clause(summary, ev) if 'z' in comps else ''}The scene-only row is the paper's; "
        + (
            f"the oracle measures what the search measures: the look point, the true one plus Gaussian noise of the hybrid's Table I look-point error "
            f"({summary['oracle_look_point_m']:.1f} m on val, `oracle.look_point_m`){', and the altitude with its Table I error' if 'z' in comps else ''}; "
            if summary.get("oracle_look_point_m")
            else "the oracle, which has no look point, corrects the camera position, "
        )
        + f"its heading{' and tilt' if 'z' in comps else ', tilt and altitude'} left out like the networks'."
    )
    if summary.get("view_interpolation") == "linear":
        search_text += (
            " The networks see each frame through bilinear samples at their own resolution (`geoloc.view_interpolation=linear`), which they read "
            "without the altitude and tilt bias of the default area-averaged view (`python -m xview.evaluation.view_check`; docs/TRAINING.md, eighth round)."
        )
    city = (search or flight or {}).get("city")
    test_city = str(city).title() if city else "test city's"
    for _, sim, _, _, _ in VAL_STEPS:
        val = src(f"{FLIGHTS[sim][0]}/table_ii.json")
        if val:
            lines += _variant_section(
                f"Table II on a validation flight ({val.get('city')}, a seen city), the look-point search (`correction=search`): where its settings were chosen",
                search_text + f" These settings were chosen on the mean of the validation flights' figures; the {test_city} table below only reports them.",
                val,
            )
    lines += sweep_markdown(src)
    if search:
        lines += _variant_section("Table II, the look-point search (`correction=search`), chosen on the validation flights", search_text, search)
        for name in ("errors", "corrections"):
            lines += _plot(out / "flight_search" / f"{name}.png", assets / f"flight_search_{name}.png", f"flight {name}, look-point search")
        lines.append("")
    matcher = src("flight_matcher/table_ii.json")
    if matcher:
        m = matcher.get("matcher") or {}
        lines += _variant_section(
            "Table II with the matcher (`geoloc.matcher=sift`), the look-point search",
            "Beyond the paper: the search of the section above, and each camera variant also runs SIFT + RANSAC on its "
            f"{m.get('crops', 3)} crops the scene network ranks best, taking that pose (with σ {', '.join(f'{v:g}' for v in m.get('sigma', []))}: "
            f"horizontal m, vertical m, heading °, tilt °) where it has ≥ {m.get('min_inliers')} inliers within {m.get('max_error_px')} px, and its "
            "network's estimate elsewhere. The matcher row is SIFT alone on the scene network's best crops: where it finds no pose there is no correction.",
            matcher,
        )
    lines += drift_markdown(src, out, assets)
    lines += [targets_markdown(ev, flight, runs, map_flight, search), ""]
    lines += [real_targets_markdown(ev), ""]
    lines += [drift_targets_markdown(src, runs), ""]
    lines += ["## Runs", "", "Each step's figures are kept in docs/results/record/ (`python -m xview.results run --only <step>` reruns one). "
              "Code: the commit each step ran at (+: with changes to the code not committed; ?: whether it had any not known; —: not recorded).", ""]
    lines += ["| step | command | wall time | machine | code | finished (UTC) |", "|---|---|---|---|---|---|"]
    for name, r in runs.items():
        stale = [d for d in inputs_of(name) if d in runs and runs[d]["finished"] > r["finished"]]
        flag = f" **(before {', '.join(stale)}, whose outputs it reads: rerun it)**" if stale else ""
        if name in mixed:
            flag += f" **(on dataset {dataset_of(r['command'])}, not {dataset}: rerun it)**"
        lines.append(f"| {name} | `{r['command']}` | {_wall_text(r)} | {r['machine']} | {version_label(r.get('code'))} | {r['finished']}{flag} |")
    text = ("\n".join(lines) + "\n").replace(str(ROOT) + os.sep, "")  # paths relative to the repository
    tmp = doc.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(doc)
    readme = ROOT / "README.md" if readme is None and doc == DOC else readme
    if readme is not None and readme.exists():
        write_headline(readme, headline_markdown(ev, search or flight))
    return text


HEADLINE = ("<!-- headline: written by python -m xview.results from docs/results/record; do not edit -->", "<!-- /headline -->")


def headline_markdown(ev: dict | None, flight: dict | None) -> str:
    """README's headline: the hybrid's Table I on the unseen cities and the real test tiles, the scene network, and Table II on
    the test city, each beside the paper and chance (docs/RESULTS.md has every table)."""
    from xview.evaluation.pairs import PAPER_TABLE_I
    from xview.fusion.table import PAPER_TABLE_II

    fmt = lambda m: "—" if not m else " / ".join(f"{m[f'{k}_mean']:.1f}" for k in MATCHER_COLUMNS)  # noqa: E731
    cam, ref = (ev or {}).get("camera", {}).get("hybrid", {}), (ev or {}).get("reference", {})
    chance = ref.get("chance", {})
    paper = " / ".join(f"{v:.1f}" for i, v in enumerate(PAPER_TABLE_I[("hybrid", "test")]) if i != 2)
    lines = ["| | xview | the paper | chance | SIFT + RANSAC |", "|---|---|---|---|---|"]
    lines.append(f"| Table I, the camera hybrid, unseen cities (horiz. m / vert. m / heading ° / tilt °) | {fmt(cam.get('test'))} | {paper} | {fmt(chance.get('test'))} | {fmt(ref.get('classical', {}).get('test'))} |")
    lines.append(f"| the same, real test tiles with the appearance gap | {fmt(cam.get('real_gap_test'))} | — | {fmt(chance.get('real_gap_test'))} | {fmt(ref.get('classical', {}).get('real_gap_test'))} |")
    scene, sc = (ev or {}).get("scene", {}), (ev or {}).get("scene_reference", {}).get("chance", {})
    cell = lambda m: "—" if not m else f"{m['auroc']:.3f}, {100 * m['recall@1']:.1f} %"  # noqa: E731
    for key, label in (("test", "unseen cities"), ("real_gap_test", "real test tiles with the gap")):
        lines.append(f"| the scene network, {label} (ROC-AUC, Recall@1) | {cell(scene.get(key))} | histograms only | {cell(sc.get(key))} | |")
    r = (flight or {}).get("results", {})
    if "vo" in r and "vo_hybrid" in r:
        lines.append(f"| Table II, {str(flight.get('city', '?')).title()}: VO + hybrid (VO alone), position RMSE | {r['vo_hybrid']['position_rmse_m']:.1f} m ({r['vo']['position_rmse_m']:.1f} m) | "
                     f"{PAPER_TABLE_II['vo_hybrid'][0]:.1f} m ({PAPER_TABLE_II['vo'][0]:.1f} m) | VO alone | |")
    return "\n".join(lines)


def write_headline(readme: Path, table: str) -> None:
    """Replace the block between README's :data:`HEADLINE` markers with ``table``."""
    text = readme.read_text()
    start, end = text.find(HEADLINE[0]), text.find(HEADLINE[1])
    if start < 0 or end < start:
        return
    new = text[: start + len(HEADLINE[0])] + "\n" + table + "\n" + text[end:]
    if new != text:
        tmp = readme.with_suffix(".tmp")
        tmp.write_text(new)
        tmp.replace(readme)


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


def sweep_markdown(src: "Source") -> list[str]:
    """The table of the choices behind ``correction=search`` (:data:`SEARCH_SWEEP`) on each validation flight, from their
    summaries in ``src``, with the mean of the flights' figures where every flight ran the row; nothing where none ran."""
    from xview.fusion.table import rmse_cell

    flights = []  # (city, the runs of SEARCH_SWEEP's rows: None where one did not run)
    for _, _, sweep, city, _ in VAL_STEPS:
        runs = [src(f"{sweep}/{i:02d}/table_ii.json") for i in range(len(SEARCH_SWEEP))]
        if any(runs):
            flights.append((next(r for r in runs if r).get("city", city), runs))
    if not flights:
        return []
    vo_text = "; ".join(
        f"{city} {rmse_cell(next(r for r in runs if r)['results']['vo'], ' m')}" for city, runs in flights
    )
    lines = [
        f"### The choices behind `correction=search`, on the validation flights ({', '.join(city for city, _ in flights)})",
        "",
        f"Each row is `python simulate_flight.py … correction=search <its keys>` on each flight (`python -m xview.results run --only {' '.join(s for _, _, s, _, _ in VAL_STEPS)}`; "
        f"the commands are under Runs). VO alone (position RMSE, horizontal / vertical): {vo_text}.",
        "",
        "| row | keys beyond `correction=search` | " + " | ".join(f"{city}: VO + hybrid (horizontal / vertical)" for city, _ in flights) + " | mean | the hybrid's look point error |",
        "|---|---|" + "---|" * len(flights) + "---|---|",
    ]
    for i, (label, extra) in enumerate(SEARCH_SWEEP):
        ran = [runs[i] for _, runs in flights]
        if not any(ran):
            continue
        cells = [rmse_cell(r["results"]["vo_hybrid"], " m") if r else "—" for r in ran]
        mean = f"{sum(r['results']['vo_hybrid']['position_rmse_m'] for r in ran) / len(ran):.2f} m" if all(ran) else "—"
        looks = [r["stats"]["vo_hybrid"].get("correction_look_point_m") if r else None for r in ran]
        look = " / ".join("—" if v is None else f"{v:.1f} m" for v in looks)
        keys = " ".join("`geoloc.min_variance` of the 25 m-jitter val errors" if e == JITTER_FLOORS else f"`{e}`" for e in extra) or "—"
        lines.append(f"| {label} | {keys} | {' | '.join(cells)} | {mean} | {look} |")
    return lines + [""]


def ablation_markdown(ev: dict | None, ev_paper: dict | None, dataset: str = DEFAULT_DATASET, ev_procedural: dict | None = None) -> str:
    """Each role's paper recipe against its cpu_ recipe, on the same data and budget, and the procedural-only hybrid; evaluated on ``dataset``."""
    lines = [
        f"## Ablation — the paper's recipe and the cpu_ recipe, same data ({TRAIN_DATASET}), each fit ≤ 30 min (wall times under Runs), evaluated on {dataset}",
        "",
        "Camera roles: horizontal / vertical (m), heading / tilt (°), means. Scene: ROC-AUC, Recall@1 among the city's crops. "
        "The procedural-only hybrid is the cpu_ recipe before the real tiles (`cpu_procedural_camera_hybrid`, on the procedural cities alone), "
        "the fit the cpu_ camera networks start from; the real tiles' figures of every row are in the Real imagery section.",
        "",
        "| role | recipe | model | validation | test | validation, crops off-centre |",
        "|---|---|---|---|---|---|",
    ]
    if not ev and not ev_paper:
        return "\n".join(lines[:1] + ["", "Not run yet: `python -m xview.results run`."])
    fmt = lambda m: "—" if m is None else f"{m['horizontal_m_mean']:.1f} / {m['vertical_m_mean']:.1f} / {m['heading_deg_mean']:.1f} / {m['tilt_deg_mean']:.1f}"  # noqa: E731
    cell = lambda m: "—" if m is None else f"{m['auroc']:.3f}, R@1 {100 * m['recall@1']:.1f} %"  # noqa: E731

    def missing(label: str, recipe: str, kind: str) -> str:
        """A recipe with no evaluation here or in the record: said, with the steps that make it (its evaluation reads all three roles' checkpoints)."""
        steps = " ".join([*(f"train_{kind}{r}" for r in ROLES), "evaluate" + ("_paper" if kind else "")])
        return f"| {label} | {recipe} | — | not in this record: `python -m xview.results run --only {steps}` | | |"

    row = (ev_procedural or {}).get("camera", {}).get("hybrid")
    if row:
        lines.append(f"| camera hybrid | procedural only (`cpu_procedural_camera_hybrid`) | {row['model']} | {fmt(row.get('val'))} | {fmt(row.get('test'))} | {fmt(row.get('val_jitter'))} |")
    for role in ("hybrid", "regression"):
        for kind, recipe, e in (("paper_", "paper (`cpu_paper_camera_" + role + "`)", ev_paper), ("", "cpu_ (`cpu_camera_" + role + "`)", ev)):
            row = (e or {}).get("camera", {}).get(role)
            if row:
                lines.append(f"| camera {role} | {recipe} | {row['model']} | {fmt(row.get('val'))} | {fmt(row.get('test'))} | {fmt(row.get('val_jitter'))} |")
            elif e is None:
                lines.append(missing(f"camera {role}", recipe, kind))
    for kind, recipe, e in (("paper_", "paper (`cpu_paper_scene`)", ev_paper), ("", "cpu_ (`cpu_scene`)", ev)):
        s = (e or {}).get("scene")
        if s:
            lines.append(f"| scene | {recipe} | {e.get('scene_model')} | {cell(s.get('val'))} | {cell(s.get('test'))} | |")
        elif e is None:
            lines.append(missing("scene", recipe, kind))
    return "\n".join(lines)


#: Issue 31's bar for the procedural test split: no worse than 1.2 x the record's figures before the real tiles (docs/RESULTS.md
#: at 7b20284: the cpu_ hybrid on cpu_film's test split, horizontal m, vertical m, heading °, tilt °).
PROCEDURAL_TEST_BEFORE = {"horizontal_m": 11.71, "vertical_m": 11.43, "heading_deg": 2.39, "tilt_deg": 3.12}
#: Pair errors the networks with the matcher must match or beat (issue 31: the better of the network and the matcher, per column).
MATCHER_COLUMNS = ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")


def real_markdown(ev: dict | None, ev_procedural: dict | None, out: Path, assets: Path) -> list[str]:
    """The real tiles' section: Table I on their val and test splits without and with the appearance gap (the procedural-only
    hybrid beside the cpu_ networks), open water as its own rows, and the scene table."""
    from xview.evaluation.pairs import REAL_SETS, scene_markdown, table_i_markdown

    if not ev or not any(k in (ev.get("sets") or {}) for k in REAL_SETS):
        return ["## Real imagery", "", f"Not run yet: `python -m xview.results run --only {' '.join(f'data_{d}' for d in SHARED_DATASETS)} evaluate`.", ""]
    merged = json.loads(json.dumps(ev))
    procedural = (ev_procedural or {}).get("camera", {}).get("hybrid")
    if procedural:
        merged["camera"] = {"hybrid, procedural only": procedural, **merged["camera"]}
    lines = [
        "## Real imagery",
        "",
        "The 14 MassGIS orthophoto tiles (1.5 km at 1 m, leaf-off Massachusetts; `conf/dataset/real.yaml`): 8 train (in `dataset=mixed`, beside the "
        "cpu cities), 3 val and 3 test, never a tile in two splits; each tile's white no-data wedges masked, so that no view or crop draws on them; "
        "z 100–150 m and tilt 0–30°, which a 1.5 km tile holds. `real`: the UAV views and the crops from the same raster; `real_gap`: every UAV view with "
        "an appearance of its own (white balance, grade, gamma, contrast, saturation, haze, blur, shadows, a light field; `conf/dataset/real_gap.yaml`), "
        "as a photo of another day and sensor differs from the map. A pair whose view is at least half over open water has nothing to match: such "
        "pairs are rows of their own (over land, over open water), beside the whole split. The cpu_ networks train on `dataset=mixed`, the camera "
        "networks starting from the procedural-only hybrid (`model.pretrained`), which is the ablation's row here. The rows with the matcher take "
        "SIFT + RANSAC's pose where it has enough inliers within the error threshold (`matcher_min_inliers`, `matcher_max_error_px` of evaluate.py), "
        "the network's elsewhere. The paper has no real-imagery figure: its rows are its own Table I, on its data.",
        "",
        _demote(table_i_markdown(merged, ev["command"], sets=REAL_SETS, title="Real imagery — camera localization on the MassGIS tiles")),
        "",
    ]
    if ev.get("scene"):
        lines += [_demote(scene_markdown(ev, ev["command"], sets=REAL_SETS)), ""]
        for key in ("real_gap_val", "real_gap_test"):
            lines += _plot(out / "evaluate" / f"scene_distances_{key}.png", assets / f"scene_distances_{key}.png", f"scene distances, {key}")
        lines.append("")
    return lines


#: What each drift flight is, for its row (issue 32).
DRIFT_LABELS = {
    "simulate_robust": "the clean paper flight", "simulate_robust_orlando": "the clean paper flight plan over Orlando",
    "simulate_realistic": "the realistic camera (`flight=realistic`, the VO's focal length 1 % off)", "simulate_long": "the long flight (`flight=long`, 15 min)",
    "simulate_weak_val": "a weak VO (`+vo.params.window=0`), over boston: validation", "simulate_weak": "a weak VO (`+vo.params.window=0`)",
    "simulate_weak_orlando": "a weak VO over Orlando", "simulate_kidnapped_val": "a kidnapped start (300 m off, no heading), over boston: validation",
    "simulate_kidnapped": "a kidnapped start (300 m off, no heading)", "simulate_kidnapped_orlando": "a kidnapped start over Orlando",
}  # fmt: skip


def drift_markdown(src: "Source", out: Path, assets: Path) -> list[str]:
    """Table II where drift matters (issue 32): each flight's row with the robust correction, and the error over time."""
    runs = {name: src(f"{FLIGHTS[name][0]}/table_ii.json") for name in DRIFT_STEPS}
    if not any(runs.values()):
        return []
    from xview.fusion.table import rmse_cell

    variants = ("vo", "vo_scene", "vo_regression", "vo_hybrid", "vo_oracle")
    lines = [
        "## Table II where drift matters: the robust correction (`correction=robust`)",
        "",
        "Beyond the paper (conf/correction/robust.yaml): the look-point search above, with an innovation gate (`fusion.gate_chi2`), process noise "
        "that grows with the VO's travel (`fusion.process_noise_per_m`), and a filter that tells when it is lost and finds itself again over the whole "
        "database (`fusion.relocalize`: the scene network ranks every crop, the camera network verifies the best). The search reads the flight's DEM "
        "(30 m cells, 4 m of noise), as a user has one: the map, that DEM, the camera and the frames are all that any row but the oracle reads; the "
        "oracle reads the truth (plus Table I's errors). Position RMSE, m (horizontal / vertical); the validation flights are over a seen city, "
        "Detroit and Orlando unseen.",
        "",
        "| flight | km | VO | VO + scene | VO + regression | VO + hybrid | oracle | hybrid / VO | the hybrid re-localized |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, run in runs.items():
        if not run:
            lines.append(f"| {DRIFT_LABELS[name]} | not run: `python -m xview.results run --only {name}` | | | | | | | |")
            continue
        r = run["results"]
        cells = [rmse_cell(r[v]) if v in r else "—" for v in variants]
        ratio = f"{r['vo_hybrid']['position_rmse_m'] / r['vo']['position_rmse_m']:.2f}" if "vo" in r and "vo_hybrid" in r else "—"
        h = r.get("vo_hybrid", {})
        found = "—" if "relocalized_s" not in h else ("never" if h["relocalized_s"] is None else f"at {h['relocalized_s']:.0f} s, then {h['after_horizontal_rmse_m']:.1f} m")
        lines.append(f"| {DRIFT_LABELS[name]} | {run['length_m'] / 1000:.1f} | " + " | ".join(cells) + f" | {ratio} | {found} |")
    lines.append("")
    for name, title in (("simulate_long", "the long flight"), ("simulate_kidnapped", "the kidnapped start"), ("simulate_weak", "the weak VO")):
        lines += _plot(out / FLIGHTS[name][0] / "errors.png", assets / f"{FLIGHTS[name][0]}_errors.png", f"position error over time, {title}")
    return lines + [""]


def drift_targets_markdown(src: "Source", runs: dict) -> str:
    """Issue 32's targets on the test flights (Detroit, Orlando), with the numbers."""
    rows: list[tuple[str, str, bool | None]] = []
    r = lambda name: (src(f"{FLIGHTS[name][0]}/table_ii.json") or {}).get("results", {})  # noqa: E731
    rmse = lambda res, v: res[v]["position_rmse_m"]  # noqa: E731
    real = r("simulate_realistic")
    if "vo" in real and "vo_hybrid" in real:
        rows.append((f"realistic camera: VO + hybrid ≤ 0.3 × VO (the VO drifts {real['vo']['position_rmse_pct']:.1f} %)", f"{rmse(real, 'vo_hybrid'):.2f} vs {0.3 * rmse(real, 'vo'):.2f}", rmse(real, "vo_hybrid") <= 0.3 * rmse(real, "vo")))
    for name, city in (("simulate_weak", "Detroit"), ("simulate_weak_orlando", "Orlando")):
        w = r(name)
        if "vo" in w and "vo_hybrid" in w:
            rows.append((f"weak VO, {city} ({w['vo']['position_rmse_pct']:.1f} % drift): VO + hybrid ≤ 0.3 × VO", f"{rmse(w, 'vo_hybrid'):.2f} vs {0.3 * rmse(w, 'vo'):.2f}", rmse(w, "vo_hybrid") <= 0.3 * rmse(w, "vo")))
        if "vo" in w and "vo_oracle" in w:
            rows.append((f"weak VO, {city}: the oracle ≤ 0.15 × VO", f"{rmse(w, 'vo_oracle'):.2f} vs {0.15 * rmse(w, 'vo'):.2f}", rmse(w, "vo_oracle") <= 0.15 * rmse(w, "vo")))
    long = r("simulate_long").get("vo_hybrid")
    if long:
        rows.append(("long flight: the last minute's error ≤ 1.5 × the first minute's, VO + hybrid", f"{long['last_minute_rmse_m']:.2f} vs {1.5 * long['first_minute_rmse_m']:.2f}", long["last_minute_rmse_m"] <= 1.5 * long["first_minute_rmse_m"]))
    for name, city in (("simulate_kidnapped", "Detroit"), ("simulate_kidnapped_orlando", "Orlando")):
        k = r(name).get("vo_hybrid")
        if k and "relocalized_s" in k:
            t, after = k["relocalized_s"], k["after_horizontal_rmse_m"]
            rows.append((f"kidnapped start, {city}: re-localized within 30 s", "never" if t is None else f"{t:.0f} s", t is not None and t <= 30))
            rows.append((f"kidnapped start, {city}: horizontal error ≤ 25 m after (RMSE)", "—" if after is None else f"{after:.2f} m", after is not None and after <= 25))
    for name, city in (("simulate_robust", "Detroit"), ("simulate_robust_orlando", "Orlando")):
        c = r(name)
        order = ("vo", "vo_scene", "vo_regression", "vo_hybrid")
        if all(v in c for v in order):
            shown = f"{rmse(c, order[0]):.2f}" + "".join(f" {'≥' if rmse(c, a) >= rmse(c, b) else '<'} {rmse(c, b):.2f}" for a, b in zip(order, order[1:]))
            rows.append((f"clean flight, {city}, without the true height map: VO ≥ + scene ≥ + regression ≥ + hybrid", shown, all(rmse(c, a) >= rmse(c, b) for a, b in zip(order, order[1:]))))
            rows.append((f"clean flight, {city}: VO + hybrid ≤ 0.5 × VO", f"{rmse(c, 'vo_hybrid'):.2f} vs {0.5 * rmse(c, 'vo'):.2f}", rmse(c, "vo_hybrid") <= 0.5 * rmse(c, "vo")))
    for name in DRIFT_STEPS:
        run = src(f"{FLIGHTS[name][0]}/table_ii.json")
        st = (run or {}).get("stats", {}).get("vo_hybrid")
        if st and run.get("duration_s"):
            per_s = (st["wall_s"] + (run.get("vo_wall_s") or 0.0)) / run["duration_s"]
            rows.append((f"{DRIFT_LABELS[name]}: VO + hybrid at ≥ 2× real time (its fusion, corrections and re-localization included)", f"{1 / per_s:.1f}×", per_s <= 0.5))
    lines = ["## Targets (issue 32, drift)", "", "| target | measured | |", "|---|---|---|"]
    lines += [f"| {t} | {v} | {_check(ok)} |" for t, v, ok in rows] if rows else ["| not run yet | | |"]
    return "\n".join(lines)


def real_targets_markdown(ev: dict | None) -> str:
    """Issue 31's targets: the real test tiles with the appearance gap (hybrid, with the matcher, scene) and the procedural test split."""
    rows: list[tuple[str, str, bool | None]] = []
    cam, ref = (ev or {}).get("camera", {}), (ev or {}).get("reference", {})
    key = "real_gap_test"
    h, c, cl, hm = cam.get("hybrid", {}).get(key), ref.get("chance", {}).get(key), ref.get("classical", {}).get(key), cam.get("hybrid + matcher", {}).get(key)
    if h:
        rows.append(("real test tiles, with the gap: hybrid heading ≤ 10°", f"{h['heading_deg_mean']:.2f}°", h["heading_deg_mean"] <= 10))
    if h and c:
        for name, share in (("horizontal_m", 0.5), ("vertical_m", 0.7)):
            rows.append((f"real test tiles, with the gap: hybrid {name.split('_')[0]} ≤ {share} × chance ({c[f'{name}_mean']:.2f} m)", f"{h[f'{name}_mean']:.2f} m", h[f"{name}_mean"] <= share * c[f"{name}_mean"]))
    if h and cl and hm:
        for name in MATCHER_COLUMNS:
            best = min(h[f"{name}_mean"], cl[f"{name}_mean"])
            rows.append((f"real test tiles, with the gap: hybrid + matcher {name.replace('_', ' ')} ≤ the better of hybrid and matcher ({best:.2f})", f"{hm[f'{name}_mean']:.2f}", hm[f"{name}_mean"] <= best + 1e-9))
    s, sc = (ev or {}).get("scene", {}).get(key), (ev or {}).get("scene_reference", {}).get("chance", {}).get(key)
    if s:
        rows.append(("real test tiles, with the gap: scene ROC-AUC ≥ 0.9", f"{s['auroc']:.3f}", s["auroc"] >= 0.9))
        if sc:
            rows.append((f"real test tiles, with the gap: scene Recall@1 ≥ 10 × chance ({100 * sc['recall@1']:.2f} %)", f"{100 * s['recall@1']:.1f} %", s["recall@1"] >= 10 * sc["recall@1"]))
    t = cam.get("hybrid", {}).get("test")
    if t:
        for name, before in PROCEDURAL_TEST_BEFORE.items():
            rows.append((f"procedural test: hybrid {name.replace('_', ' ')} ≤ 1.2 × {before} (before the real tiles)", f"{t[f'{name}_mean']:.2f}", t[f"{name}_mean"] <= 1.2 * before))
    lines = ["## Targets (issue 31, real imagery)", "", "Held-out real places are evaluated outside the project.", "", "| target | measured | |", "|---|---|---|"]
    lines += [f"| {t} | {v} | {_check(ok)} |" for t, v, ok in rows] if rows else ["| not run yet | | |"]
    return "\n".join(lines)


def _oracle_share_clause(summary: dict[str, Any]) -> str:
    """What share of the VO's error the oracle keeps on a flight, as a clause (none without both rows)."""
    r = summary.get("results") or {}
    if "vo" not in r or "vo_oracle" not in r or not r["vo"]["position_rmse_m"]:
        return ""
    share = r["vo_oracle"]["position_rmse_m"] / r["vo"]["position_rmse_m"]
    return f": even the oracle keeps {100 * share:.0f} % of the VO's position RMSE ({r['vo_oracle']['position_rmse_m']:.1f} against {r['vo']['position_rmse_m']:.1f} m)"


def _check(ok: bool | None) -> str:
    return "—" if ok is None else ("met" if ok else "**missed**")


def table_ii_targets(flight: dict | None, label: str) -> list[tuple[str, str, bool | None]]:
    """Table II's targets on one flight summary: the paper's ordering, VO+hybrid ≤ 0.5 × VO, and the oracle's margin."""
    if not flight:
        return []
    rows: list[tuple[str, str, bool | None]] = []
    r = {k: v["position_rmse_m"] for k, v in flight["results"].items()}
    order = ("vo", "vo_scene", "vo_regression", "vo_hybrid")
    missing = [k for k in order if k not in r]
    if missing:  # a flight run without some variants: the ordering is not measured, and says which
        rows.append((f"{label}: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid", f"not run: {', '.join(missing)}", None))
    else:  # each comparison shown as it is: ≥ where it holds, < where it fails (to the metre's hundredth)
        shown = f"{r[order[0]]:.2f}" + "".join(f" {'≥' if r[a] >= r[b] else '<'} {r[b]:.2f}" for a, b in zip(order, order[1:]))
        rows.append((f"{label}: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid", shown, all(r[a] >= r[b] for a, b in zip(order, order[1:]))))
    if "vo" in r and "vo_hybrid" in r:
        rows.append((f"{label}: VO+hybrid ≤ 0.5 × VO", f"{r['vo_hybrid']:.2f} vs {0.5 * r['vo']:.2f}", r["vo_hybrid"] <= 0.5 * r["vo"]))
    if "vo" in r and "vo_oracle" in r:
        rows.append((f"{label}: the oracle beats VO alone by a wide margin (≤ 0.5 ×)", f"{r['vo_oracle']:.2f} vs {r['vo']:.2f}", r["vo_oracle"] <= 0.5 * r["vo"]))
    return rows


def targets_markdown(ev: dict | None, flight: dict | None, runs: dict, map_flight: dict | None = None, search: dict | None = None) -> str:
    """Every target of the issue, with the measured number and whether it is met."""
    from xview.evaluation.pairs import TABLE_I_TARGETS

    rows: list[tuple[str, str, bool | None]] = []
    cam = (ev or {}).get("camera", {})
    hyb, reg = cam.get("hybrid", {}), cam.get("regression", {})
    chance = (ev or {}).get("reference", {}).get("chance", {})
    for split, lim in TABLE_I_TARGETS.items():
        for key, limit in lim.items():
            m = hyb.get(split)
            v = None if m is None else m[f"{key}_mean"]
            rows.append((f"cpu_ hybrid, {split}: mean {key.replace('_', ' ')} ≤ {limit}", "—" if v is None else f"{v:.2f}", None if v is None else v <= limit))
    for split in ("val", "test"):
        r, h, c = reg.get(split), hyb.get(split), chance.get(split)
        if r and c:
            rows.append((f"regression, {split}: horizontal below chance ({c['horizontal_m_mean']:.1f} m)", f"{r['horizontal_m_mean']:.2f}", r["horizontal_m_mean"] < c["horizontal_m_mean"]))
        if r and h:
            rows.append((f"regression, {split}: horizontal worse than the hybrid ({h['horizontal_m_mean']:.1f} m)", f"{r['horizontal_m_mean']:.2f}", r["horizontal_m_mean"] > h["horizontal_m_mean"]))
    scene, sref = (ev or {}).get("scene", {}), (ev or {}).get("scene_reference", {})
    for split in ("val", "test"):
        s = scene.get(split)
        if s:
            rows.append((f"scene, {split}: ROC-AUC ≥ 0.85", f"{s['auroc']:.3f}", s["auroc"] >= 0.85))
            cl = sref.get("classical", {}).get(split)
            if cl:
                rows.append((f"scene, {split}: ROC-AUC above the classical row ({cl['auroc']:.3f})", f"{s['auroc']:.3f}", s["auroc"] > cl["auroc"]))
    s, c = scene.get("test"), sref.get("chance", {}).get("test")
    if s and c:
        rows.append((f"scene, test: Recall@1 ≥ 10 × chance ({100 * c['recall@1']:.2f} %)", f"{100 * s['recall@1']:.1f} %", s["recall@1"] >= 10 * c["recall@1"]))
    rows += table_ii_targets(flight, "Table II")
    rows += table_ii_targets(map_flight, "Table II, crops cut from the map (`geoloc.crops=map`)")
    rows += table_ii_targets(search, "Table II, the look-point search (`correction=search`)")
    for name, run in runs.items():  # the cpu_ fits' budget, and the paper_ fits' (the ablation's same budget)
        if name.startswith("train_"):
            rows.append((f"{name}: python train.py ≤ 30 min", f"{run['wall_s'] / 60:.1f} min", run["wall_s"] <= 30 * 60))
    lines = ["## Targets (issue 7)", "", "| target | measured | |", "|---|---|---|"]
    lines += [f"| {t} | {v} | {_check(ok)} |" for t, v, ok in rows]
    return "\n".join(lines + ["", flight_targets_markdown(flight, runs)])


def flight_targets_markdown(flight: dict | None, runs: dict) -> str:
    """Issue 8's targets: the flight's generation time and the VO on the cpu paper flight (better than ORB-SLAM2)."""
    rows: list[tuple[str, str, bool | None]] = []
    if "flight" in runs:
        f = runs["flight"]
        rows.append((f"{f['command']} ≤ 10 min", _wall_text(f), None if f.get("resumed") else f["wall_s"] <= 600))  # a resumed generation: not timed in full
    vo = (flight or {}).get("results", {}).get("vo")
    if vo:
        cam = flight.get("camera") or {}
        where = f" ({cam['width_px']}x{cam['height_px']} px frames)" if cam else ""
        rows += [
            (f"VO position RMSE ≤ 5 % of the trajectory{where} (aim ≤ 2 %; ORB-SLAM2 5.5 %)", f"{vo['position_rmse_pct']:.2f} %", vo["position_rmse_pct"] <= 5),
            ("VO heading RMSE ≤ 3° (ORB-SLAM2 3.2°)", f"{vo['heading_rmse_deg']:.2f}°", vo["heading_rmse_deg"] <= 3),
            ("VO tilt RMSE ≤ 5° (ORB-SLAM2 10.9°)", f"{vo['tilt_rmse_deg']:.2f}°", vo["tilt_rmse_deg"] <= 5),
            ("VO frames lost", str(flight.get("vo_lost_frames", "—")), None),
        ]
    lines = ["## Targets (issue 8)", "", "Frames per second and the real-time factor: `make bench-vo`.", "", "| target | measured | |", "|---|---|---|"]
    lines += [f"| {t} | {v} | {_check(ok)} |" for t, v, ok in rows]
    return "\n".join(lines)


def _wall_text(run: dict[str, Any]) -> str:
    """A step's wall time in the Runs table, with how it ran where that bears on it (``resumed``, ``threads``)."""
    text = f"{run['wall_s'] / 60:.1f} min"
    if run.get("resumed"):
        text += " (resumed: the earlier part of the generation not timed)"
    if run.get("threads"):
        text += f" ({run['threads']} thread{'s' * (run['threads'] > 1)}, beside other flights: `--jobs`)"
    return text


def _demote(markdown: str) -> str:
    """A generated table's own '# Title' as a '## Title' section of RESULTS.md."""
    return markdown.replace("\n# ", "\n## ") if not markdown.startswith("# ") else "#" + markdown




def runs_dataset(runs: dict[str, Any]) -> str:
    """The procedural dataset a set of runs is on: its data step's, else :data:`DEFAULT_DATASET`."""
    return (dataset_of(runs["data"].get("command", "")) or DEFAULT_DATASET) if "data" in runs else DEFAULT_DATASET


def default_dataset(record: Path = RECORD) -> str:
    """The dataset ``run`` takes without ``--dataset``: the committed record's, so that a rerun remakes what RESULTS.md shows."""
    return runs_dataset(_load(record / "runs.json", {}))


def missing_runs(out: Path = OUT, record: Path = RECORD) -> list[str]:
    """The steps of which neither this machine's outputs nor the record have a run with its summary (the sweep: each of its runs)."""
    sweeps = [sweep for _, _, sweep, _, _ in VAL_STEPS]
    names = [n for n in STEPS if n not in sweeps] + [f"{sweep}_{i:02d}" for sweep in sweeps for i in range(len(SEARCH_SWEEP))]

    def has(where: Path, name: str) -> bool:
        return name in _load(where / "runs.json", {}) and (name not in SUMMARIES or (where / SUMMARIES[name]).exists())

    return [n for n in names if not (has(out, n) or has(record, n))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("action", nargs="?", default="write", choices=("write", "run"))
    ap.add_argument("--dataset", help=f"the procedural dataset the data, procedural fit, evaluation and flight steps run on (default: the record's, {default_dataset()}; "
                    f"the cpu_ and paper_ recipes train on {TRAIN_DATASET}, the real tiles are {' and '.join(REAL_DATASETS)})")
    ap.add_argument("--only", nargs="*", help=f"steps to run (default: all): {', '.join(STEPS)}")
    ap.add_argument("--jobs", type=int, default=1, help="run: the flights and the sweeps' rows this many at a time, the cores shared among them (default 1)")
    ap.add_argument("--partial", action="store_true", help="write RESULTS.md even where some steps have no run, here or in the record (they are said to be missing)")
    args = ap.parse_args()
    unknown = sorted(set(args.only or ()) - set(STEPS))
    if unknown:
        raise SystemExit(f"error: --only {' '.join(unknown)}: no such step; the steps are {', '.join(STEPS)}")
    if args.action == "run":
        if args.dataset is None:
            args.dataset = default_dataset()
            where = "the record's (docs/results/record/runs.json)" if "data" in _load(RECORD / "runs.json", {}) else f"{DEFAULT_DATASET}: the record has no data step"
            print(f"[results] dataset {args.dataset}: {where}; --dataset picks another", file=sys.stderr)
        run(args.dataset, set(args.only) if args.only else None, jobs=args.jobs)
    missing = missing_runs()
    if missing and not args.partial:
        # A RESULTS.md written from an incomplete record would drop the tables it shows now.
        print(f"[results] {DOC.relative_to(ROOT)} left as it was: no run of {', '.join(missing)} here or in docs/results/record; "
              f"run them (`python -m xview.results run --only <step> …`) or pass --partial", file=sys.stderr)
        raise SystemExit(0 if args.action == "run" else 2)
    write()
    print(f"wrote {DOC.relative_to(ROOT)} from {OUT.relative_to(ROOT)} and docs/results/record")


def cli() -> None:
    """``main`` with the entry points' convention: a message on stderr, exit status 2."""
    try:
        main()
    except SystemExit as e:
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            raise SystemExit(2) from None
        raise


if __name__ == "__main__":
    cli()
