"""The make-like runner behind python -m xview.results run: each step once, resumed where its outputs exist, recorded."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from xview.provenance import CODE_PATHS, code_version, version_label
from xview.results.plan import (
    DATA_STEPS,
    DRIFT_FLIGHTS,
    FLIGHTS,
    JITTER_FLOORS,
    OUT,
    PROCEDURAL_STEP,
    REAL_DATASETS,
    RECORD,
    ROBUST_STEPS,
    ROLES,
    ROOT,
    SEARCH_FLIGHTS,
    SEARCH_SWEEP,
    SHARED_DATASETS,
    STEPS,
    SUMMARIES,
    TIMED,
    TIMED_OVERRIDES,
    VAL_FLIGHT_ARGS,
    VAL_STEPS,
    _step_of,
    data_done,
    dataset_of,
    flight_step_of,
    hybrid_bias,
    inputs_of,
    regression_floors,
    search_floors,
    train_args,
    train_dataset,
)
from xview.results.record import _load

#: The variables that set a step's threads when it runs beside others (``run --jobs``): torch's and OpenCV's pools.
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


def machine() -> str:
    """The CPU model, core count, whether it has bf16 instructions (a fit's precision and its epochs in the budget depend
    on it: the same "AMD EPYC" name has come both with and without) and torch version, for every figure's context."""
    model = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import torch

    from xview.training.precision import cpu_has_bf16

    return f"{model}, {os.cpu_count()} cores, {'bf16' if cpu_has_bf16() else 'no bf16'}, torch {torch.__version__}, {platform.system()}"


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
            print(
                f"[results] {name}: started, {threads} thread{'s' * (threads > 1)}, "
                f"output in {log.relative_to(ROOT) if log.is_relative_to(ROOT) else log}\n$ {command}",
                flush=True,
            )
            env = {**os.environ, **{var: str(threads) for var in THREAD_VARS}}
            with log.open("w") as f:
                status = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
        if status != 0:
            raise SystemExit(
                f"[results] step {name} failed with status {status}; fix it and run again (finished steps are kept)"
                + (f"; its output: {self.out / 'logs' / f'{name}.log'}" if threads is not None else "")
            )
        entry = {
            "command": command,
            "presets": preset_digests(args, self.conf),
            "code": code,
            "wall_s": time.perf_counter() - t0,
            "machine": machine(),
            "finished": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
            **({"resumed": True} if resumed else {}),
            **({"threads": threads} if threads is not None else {}),
        }
        with self.lock:  # the file read again: another runner on these outputs may have finished steps since
            self.runs = {**_load(self.path, {}), name: entry}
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
                print(
                    f"[results] {name}: done ({where}) with other code in {', '.join(CODE_PATHS)} (commit {version_label(made)}; this checkout "
                    f"{version_label(now)}): its figures stand; move {done.parent} aside to make them again with this code",
                    flush=True,
                )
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
            f"[results] {(_load(run_dir / 'metrics.json') or {}).get('best_ckpt') or run_dir / 'metrics.json'} is not on this machine "
            f"(docs/results/record keeps {run_dir.name}'s figures, not its weights): "
            f"run `python -m xview.results run --only {run_dir.name} …` first, or with the steps that need it"
        )
    return ckpt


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
            needs.append(f"data_{train_dataset(step.removeprefix('train_').removeprefix('paper_'))}")
        elif step.startswith("evaluate"):
            needs += ["data", "data_jitter", *(f"data_{d}" for d in REAL_DATASETS)]
        elif step.startswith(("simulate", "sweep_search_val", "time_")):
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
    want = lambda name: only is None or name in only  # noqa: E731
    here = sorted({dataset_of(v.get("command", "")) for v in r.runs.values()} - {dataset, None})
    if here:  # every step would be refused in its turn, as made by another command
        raise SystemExit(
            f"error: {r.out.relative_to(ROOT) if r.out.is_relative_to(ROOT) else r.out} holds runs on dataset {', '.join(here)}, not {dataset}: "
            "move it aside (their figures stay in docs/results/record) and run again (nothing was run)"
        )
    check_one_dataset(dataset, only, {**_load(r.record / "runs.json", {}), **r.runs})
    preflight(want, r.out, ROOT / "data", dataset)
    _data_steps(r, want, dataset)
    _train_steps(r, want, dataset)
    _evaluate_steps(r, want, dataset)
    r.steps(_flight_steps(r, want, dataset) + _sweep_steps(r, want, dataset), jobs)
    r.steps(_timed_steps(r, want, dataset), 1)  # alone on the machine: their wall times are the real-time factor


def _checkpoints(r: "Runner", kind: str = "") -> list[str]:
    """evaluate.py's and simulate_flight.py's three checkpoint overrides: the cpu_ fits' (``kind=""``) or the paper_ fits'."""
    return [
        f"scene_ckpt={best_ckpt(r.out / f'train_{kind}scene')}",
        f"hybrid_ckpt={best_ckpt(r.out / f'train_{kind}camera_hybrid')}",
        f"regression_ckpt={best_ckpt(r.out / f'train_{kind}camera_regression')}",
    ]


def _data_steps(r: "Runner", want, dataset: str) -> None:
    """The generations: the procedural dataset and its jitter val set, the real tiles and the mixed data, and the flights."""
    jitter = f"{dataset}_jitter25"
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


def _train_steps(r: "Runner", want, dataset: str) -> None:
    """The procedural fit, then each role's cpu_ fit (from its weights) and paper_ fit."""
    if want(PROCEDURAL_STEP):
        r.step(
            PROCEDURAL_STEP,
            [*train_args("camera_hybrid", "procedural_", dataset), f"hydra.run.dir={r.out / PROCEDURAL_STEP}"],
            r.out / SUMMARIES[PROCEDURAL_STEP],
        )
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


def _evaluate_steps(r: "Runner", want, dataset: str) -> None:
    """evaluate.py on the cpu_ fits (with the baselines), the procedural fit and the paper_ fits, on every evaluation set."""
    slots = lambda kind: _checkpoints(r, kind)  # noqa: E731
    jitter = f"{dataset}_jitter25"
    sets = [f"jitter_data_dir={ROOT / 'data' / jitter}", *(f"{d}_data_dir={ROOT / 'data' / d}" for d in REAL_DATASETS)]  # beside the procedural val and test
    if want("evaluate"):
        r.step("evaluate", ["evaluate.py", f"dataset={dataset}", *sets, *slots(""), f"hydra.run.dir={r.out / 'evaluate'}"], r.out / SUMMARIES["evaluate"])
    if want("evaluate_procedural"):
        r.step(
            "evaluate_procedural",
            [
                "evaluate.py",
                f"dataset={dataset}",
                *sets,
                "baselines=false",
                f"hybrid_ckpt={best_ckpt(r.out / PROCEDURAL_STEP)}",
                f"hydra.run.dir={r.out / 'evaluate_procedural'}",
            ],
            r.out / SUMMARIES["evaluate_procedural"],
        )
    if want("evaluate_paper"):
        r.step(
            "evaluate_paper",
            ["evaluate.py", f"dataset={dataset}", *sets, "baselines=false", *slots("paper_"), f"hydra.run.dir={r.out / 'evaluate_paper'}"],
            r.out / SUMMARIES["evaluate_paper"],
        )


def _flight_steps(r: "Runner", want, dataset: str) -> list[tuple[str, list[str], Path]]:
    """Table II's flights (:data:`FLIGHTS`), with the oracle's and M's floors from evaluate.py's figures; each reads only the
    checkpoints, evaluate's figures and its flight."""
    slots = lambda kind: _checkpoints(r, kind)  # noqa: E731
    todo: list[tuple[str, list[str], Path]] = []
    flights = {name: (folder, list(extra)) for name, (folder, extra) in FLIGHTS.items()}
    wanted = [name for name in flights if want(name)]
    if wanted:
        from xview.fusion.correctors import floor_overrides, oracle_overrides

        oracle = oracle_overrides(r.out / "evaluate" / "metrics.json")
        look_oracle = oracle_overrides(r.out / "evaluate" / "metrics.json", look_point=True)  # the search's filter takes look points: so does its oracle
        floors = floor_overrides(
            r.out / "evaluate" / "metrics.json"
        )  # the hybrid's 25 m-jitter val errors: crops up to 35 m (grid) or 20 m + the filter's error (map) off
        for name in ("simulate_nearest", "simulate_map"):
            flights[name][1].extend(floors)
        for name in SEARCH_FLIGHTS:  # the search's crops are centred within a few metres of the look point: its centred val errors
            flights[name][1].extend(search_floors(r.out / "evaluate" / "metrics.json") + regression_floors(r.out / "evaluate" / "metrics.json"))
        bias = hybrid_bias(r.out / "evaluate", ROOT / "data" / dataset / "val" / "labels.csv") if any(n in ROBUST_STEPS for n in wanted) else []
        for name in ROBUST_STEPS:  # the robust correction takes the tilt: the hybrid's biases, fitted on its validation pairs, off its fixes
            flights[name][1].extend(bias)
        for name in wanted:
            folder, extra = flights[name]
            run_dir = r.out / folder
            todo.append(
                (
                    name,
                    [
                        "simulate_flight.py",
                        f"dataset={dataset}",
                        *slots(""),
                        *(look_oracle if name in SEARCH_FLIGHTS else oracle),
                        *extra,
                        f"hydra.run.dir={run_dir}",
                    ],
                    r.out / SUMMARIES[name],
                )
            )
    return todo


def _sweep_steps(r: "Runner", want, dataset: str) -> list[tuple[str, list[str], Path]]:
    """The search sweep's rows (:data:`SEARCH_SWEEP`) on each validation flight."""
    slots = lambda kind: _checkpoints(r, kind)  # noqa: E731
    todo: list[tuple[str, list[str], Path]] = []
    for _, _, sweep, _, flight_name in VAL_STEPS:
        if not want(sweep):
            continue
        from xview.fusion.correctors import floor_overrides

        metrics = r.out / "evaluate" / "metrics.json"
        for i, (_, extra) in enumerate(SEARCH_SWEEP):
            run_dir = r.out / sweep / f"{i:02d}"
            floors = floor_overrides(metrics) if JITTER_FLOORS in extra else search_floors(metrics)
            extra = [e for e in extra if e != JITTER_FLOORS]
            args = [
                "simulate_flight.py",
                f"dataset={dataset}",
                f"flight_name={flight_name}",
                "variants=[vo,vo_hybrid]",
                *slots(""),
                "correction=search",
                *floors,
                *extra,
                f"hydra.run.dir={run_dir}",
            ]
            todo.append((f"{sweep}_{i:02d}", args, r.out / SUMMARIES[f"{sweep}_{i:02d}"]))
    return todo


def _timed_steps(r: "Runner", want, dataset: str) -> list[tuple[str, list[str], Path]]:
    """The real-time factor's steps (:data:`TIMED`): each its drift test flight's command, VO + hybrid alone, the VO run again."""
    names = [name for name in TIMED if want(name)]
    base = {step: args for step, args, _ in _flight_steps(r, lambda n: n in {TIMED[t] for t in names}, dataset)}
    todo = []
    for name in names:
        args = [a for a in base[TIMED[name]] if not a.startswith("hydra.run.dir=")]
        done = r.out / SUMMARIES[name]
        todo.append((name, [*args, *TIMED_OVERRIDES, f"hydra.run.dir={done.parent}"], done))
    return todo
