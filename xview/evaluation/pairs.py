"""Pair-level evaluation (Table I) and scene-network evaluation, behind ``evaluate.py``.

Camera checkpoints: the DESIGN §7 pair errors (means, medians, recall at 25 and
50 m) on the validation (seen cities) and test (unseen cities) splits, with
the very :class:`~xview.models.metrics.PairErrors` objects the model validates
with. Scene checkpoints: matching vs non-matching distance histograms, ROC-AUC,
and retrieval Recall@1/5/10 of the true satellite image among its city's crops.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchmetrics.classification import BinaryAUROC

from xview import geometry as G
from xview.data.datamodule import PairDataModule
from xview.data.format import open_dataset
from xview.errors import ConfigError
from xview.io import atomic_write_bytes, markdown_table, write_csv
from xview.models.base import checkpoint_dict, load_checkpoint
from xview.models.camera import CameraModel
from xview.models.metrics import ERROR_NAMES, METRIC_NAMES
from xview.models.scene import SceneModel
from xview.models.slots import SLOT_CLASSES
from xview.provenance import code_version
from xview.training.precision import effective_precision

log = logging.getLogger(__name__)

SLOTS = SLOT_CLASSES
ROW_NAMES = {"hybrid_ckpt": "hybrid", "regression_ckpt": "regression"}
RETRIEVAL_K = (1, 5, 10)


def datamodule_for(ckpt: str | Path, data_dir: str | Path, mode: str, batch_size: int, num_workers: int) -> PairDataModule:
    """A data module over ``data_dir`` with the image size and normalisation the checkpoint trained with."""
    hp = checkpoint_dict(ckpt).get("datamodule_hyper_parameters") or {}
    dm = PairDataModule(
        str(data_dir),
        mode=mode,
        image_size=int(hp.get("image_size", 224)),
        batch_size=batch_size,
        num_workers=num_workers,
        rotations="none",
        mean=hp.get("mean", (0.485, 0.456, 0.406)),
        std=hp.get("std", (0.229, 0.224, 0.225)),
        min_negative_distance_m=hp.get("min_negative_distance_m", 100.0),
        seed=hp.get("seed", 0),
        normalize=hp.get("normalize", "dataset"),
    )
    dm.setup()
    return dm


@torch.no_grad()
def evaluate_camera(model: CameraModel, dm: PairDataModule, split: str, out: Path, name: str, label: str | None = None) -> tuple[dict[str, float], np.ndarray]:
    """Pair errors of one split, and its estimates (N, 5): r̂ (3), ψ̂, θ̂; writes ``pairs_<name>_<label>.csv`` with every pair's errors."""
    model.eval()
    errors = model.val_errors
    errors.reset()
    loader = dm.val_dataloader() if split == "val" else dm.test_dataloader()
    preds = []
    for batch in loader:
        rel_hat, heading_hat, tilt_hat = model.pose(model(batch["uav"], batch["sat"]))
        errors.update(rel_hat, batch["rel"], heading_hat, batch["heading"], tilt_hat, batch["tilt"])
        preds.append(torch.cat([rel_hat, heading_hat[:, None], tilt_hat[:, None]], 1))
    metrics = {k: float(v) for k, v in errors.compute().items()}
    per_pair = {k: v.numpy() for k, v in errors.samples().items()}
    errors.reset()
    s = dm.index.splits[split]
    p = torch.cat(preds).numpy()
    rows = [
        {
            "pair_id": s.pair_ids[i],
            "city": s.cities[i],
            "rel_x_hat": p[i, 0],
            "rel_y_hat": p[i, 1],
            "rel_z_hat": p[i, 2],
            "heading_hat": p[i, 3],
            "tilt_hat": p[i, 4],
            **{n: per_pair[n][i] for n in METRIC_NAMES},
        }
        for i in range(len(s))
    ]
    write_csv(out / f"pairs_{name}_{label or split}.csv", list(rows[0]), rows)
    slope = look_point_slope(torch.cat(preds), torch.as_tensor(s.rel), torch.as_tensor(s.heading_deg), torch.as_tensor(s.tilt_deg))
    if slope is not None:
        metrics["look_point_slope"] = slope
    return metrics, p


def look_point_slope(preds: torch.Tensor, rel: torch.Tensor, heading: torch.Tensor, tilt: torch.Tensor) -> float | None:
    """How much of a crop's true look point offset the network recovers: the least-squares slope of its estimated offset on the true one,
    averaged over east and north.

    1 recovers it all, 0 always answers the crop centre. ``preds`` (N, 5): r̂ (3), ψ̂, θ̂. None where the
    crops are centred on their look points (offsets spread under a metre along an axis: no slope to fit).
    """
    truth = G.look_point_offset(rel.double(), heading.double(), tilt.double())
    if float(truth.std(0).min()) < 1.0:
        return None
    est = G.look_point_offset(preds[:, :3].double(), preds[:, 3].double(), preds[:, 4].double())
    t, e = truth - truth.mean(0), est - est.mean(0)
    return float(((t * e).sum(0) / (t * t).sum(0)).mean())


@torch.no_grad()
def evaluate_scene(model: SceneModel, dm: PairDataModule, split: str, out: Path, writer=None, label: str | None = None) -> dict[str, float]:
    """ROC-AUC, retrieval Recall@K within each city, and the distance histograms (PNG, TensorBoard); ``label`` names the set (the split's name by default)."""
    from xview.io.plots import distance_histogram_figure, save_figure

    model.eval()
    ds = dm.val_set if split == "val" else dm.test_set
    loader = dm.val_dataloader() if split == "val" else dm.test_dataloader()
    f_uav, f_sat, match, non = [], [], [], []
    for batch in loader:
        fu, fs, fn = model.uav_features(batch["uav"]), model.sat_features(batch["sat"]), model.sat_features(batch["sat_neg"])
        f_uav.append(fu)
        f_sat.append(fs)
        match.append(model.distance(fu, fs))
        non.append(model.distance(fu, fn))
    match_d, non_d = torch.cat(match), torch.cat(non)
    auroc = BinaryAUROC()
    auroc.update(-torch.cat([match_d, non_d]), torch.cat([torch.ones_like(match_d), torch.zeros_like(non_d)]).long())
    metrics = {"auroc": float(auroc.compute()), "d_match_mean": float(match_d.mean()), "d_non_match_mean": float(non_d.mean())}
    fu, fs = torch.cat(f_uav), torch.cat(f_sat)
    cities = ds.pairs.split.cities
    ranks = np.empty(len(cities), int)
    for city in np.unique(cities):
        idx = np.nonzero(cities == city)[0]
        d = model.pairwise_distance(fu[idx], fs[idx])
        true = d[torch.arange(len(idx)), torch.arange(len(idx))]
        ranks[idx] = (d < true[:, None]).sum(1).numpy()
    for k in RETRIEVAL_K:
        metrics[f"recall@{k}"] = float((ranks < k).mean())
    label = label or split
    fig = distance_histogram_figure(match_d.numpy(), non_d.numpy(), f"scene network, {label} (AUC {metrics['auroc']:.3f})")
    save_figure(fig, out / f"scene_distances_{label}.png", close=writer is None)
    if writer is not None:
        writer.add_figure(f"scene/{label}/distance_histograms", fig)
        writer.add_histogram(f"scene/{label}/distance_match", match_d)
        writer.add_histogram(f"scene/{label}/distance_non_match", non_d)
    return metrics


#: The evaluation sets a run can have: key -> (the config key of its dataset folder, its split, its label).
EVAL_SETS = {
    "val": ("data_dir", "val", "validation (seen cities)"),
    "test": ("data_dir", "test", "test (unseen cities)"),
    "val_jitter": ("jitter_data_dir", "val", "validation, crops off-centre"),
    "real_val": ("real_data_dir", "val", "real tiles, validation"),
    "real_test": ("real_data_dir", "test", "real tiles, test"),
    "real_gap_val": ("real_gap_data_dir", "val", "real tiles with the appearance gap, validation"),
    "real_gap_test": ("real_gap_data_dir", "test", "real tiles with the appearance gap, test"),
}
SET_LABELS = {key: label for key, (_, _, label) in EVAL_SETS.items()}
#: A pair whose UAV image is at least this share over open water has no answer: reported in a row of its own.
WATER_SHARE = 0.5
#: The rows of a set with open water in its labels: all pairs, those over land, those over open water.
SUBSETS = {"land": "over land", "water": "over open water"}
#: The paper's Table I (DESIGN §7): horizontal, vertical, 3D (m), heading, tilt (°) means.
PAPER_TABLE_I = {
    ("regression", "val"): (45.75, 17.00, 48.86, 37.66, 7.9),
    ("hybrid", "val"): (33.23, 15.72, 36.81, 32.07, 6.08),
    ("regression", "test"): (68.06, 17.32, 70.70, 70.64, 7.94),
    ("hybrid", "test"): (33.86, 16.05, 37.55, 31.68, 6.28),
}
#: Issue 7's bars for the cpu_ hybrid (mean errors, m and °), per evaluation set.
TABLE_I_TARGETS = {
    "val": {"heading_deg": 10, "horizontal_m": 20, "tilt_deg": 4, "vertical_m": 12},
    "test": {"heading_deg": 12, "horizontal_m": 25, "tilt_deg": 4, "vertical_m": 12},
    "val_jitter": {"heading_deg": 15, "horizontal_m": 30},
}


def _row(name: str, m: Mapping[str, float], note: str = "") -> list[str]:
    """A row of Table I's cells: the name, each error's mean (median), the recalls and the note."""
    cells = [f"{m[f'{e}_mean']:.2f} ({m[f'{e}_median']:.2f})" for e in ERROR_NAMES]
    return [name, *cells, f"{100 * m['recall_25m']:.1f} %", f"{100 * m['recall_50m']:.1f} %", note]


#: The evaluation sets of the procedural cities and of the real tiles (RESULTS.md gives each its table).
PROCEDURAL_SETS, REAL_SETS = ("val", "test", "val_jitter"), ("real_val", "real_test", "real_gap_val", "real_gap_test")


def table_i_markdown(
    results: Mapping[str, Any], command: str, sets: tuple[str, ...] | None = None, title: str = "Table I — camera localization", subsets: bool = True
) -> str:
    """Table I: per evaluation set (``sets``, or all), the chance and classical rows, every network (and with the matcher), and the paper's figure.

    A set whose labels say where the UAV image is over open water gets its
    land and open-water pairs as rows of their own beside the whole set (``subsets=False``: the whole sets only, and the
    paper's rows only beside its own splits).
    """
    lines = [
        f"# {title} (pair errors: means, medians in brackets)",
        "",
        f"Generated by `{command}`.",
        "",
    ]
    header = ["", "horiz. m", "vert. m", "3D m", "heading °", "tilt °", "recall@25 m", "recall@50 m", ""]
    rows: list[list[str]] = []
    ref, camera = results.get("reference", {}), results.get("camera", {})
    for set_key, label in SET_LABELS.items():
        if (sets is not None and set_key not in sets) or not any(set_key in by_set for by_set in (*camera.values(), *ref.values())):
            continue
        jitter = results.get("jitter_m", {}).get(set_key)
        label = f"{label}, up to {jitter:g} m" if set_key == "val_jitter" and jitter is not None else label
        for sub, sub_label in (("", ""), *(SUBSETS.items() if subsets else ())):
            key = f"{set_key}/{sub}" if sub else set_key
            here = f"{label}, {sub_label}" if sub else label
            counts = results.get("subset_counts", {}).get(key)
            if sub and counts is None:
                continue
            if sub:
                here += f" ({counts} pairs)"
            if key in ref.get("chance", {}):
                rows.append(_row(f"chance, {here}", ref["chance"][key], "centre, mean z and θ, uniform ψ"))
            if key in ref.get("classical", {}):
                c = ref["classical"][key]
                rows.append(_row(f"classical (SIFT + RANSAC), {here}", c, f"pose found for {100 * c['success_rate']:.0f} % (chance elsewhere)"))
            for name, by_set in camera.items():
                if key in by_set:
                    m = by_set[key]
                    note = f"matcher's pose for {100 * m['matcher_rate']:.0f} %" if "matcher_rate" in m else ""
                    rows.append(_row(f"{name} ({by_set['model']}), {here}", m, note))
            for (role, split), p in PAPER_TABLE_I.items():
                if split == (key.removeprefix("real_gap_").removeprefix("real_") if not sub else None) and (subsets or key == split):
                    rows.append([f"paper {role}, {'their ' + split + ' split' if key != split else here}", *(f"{v:.2f}" for v in p), "", "", "their data"])
    return "\n".join([*lines, markdown_table(header, rows)]) + "\n"


def scene_markdown(results: Mapping[str, Any], command: str, sets: tuple[str, ...] | None = None) -> str:
    """The scene network beside chance and the classical inlier count: ROC-AUC and Recall@K."""
    lines = [
        "# Scene localization — matching vs non-matching (≥ 100 m, same city) and retrieval among the city's crops",
        "",
        f"Generated by `{command}`.",
        "",
    ]
    table: list[list[str]] = []
    ref = results.get("scene_reference", {})
    for split, label in SET_LABELS.items():
        if sets is not None and split not in sets:
            continue
        rows = [
            ("chance", ref.get("chance", {}).get(split)),
            ("classical (SIFT + RANSAC inliers)", ref.get("classical", {}).get(split)),
            (f"scene ({results.get('scene_model', '')})", results.get("scene", {}).get(split)),
        ]
        for name, m in rows:
            if m is None:
                continue
            recalls = [f"{100 * m[f'recall@{k}']:.1f} %" if f"recall@{k}" in m else "—" for k in RETRIEVAL_K]
            table.append([f"{name}, {label}", f"{m['auroc']:.3f}", *recalls])
    lines += [
        markdown_table(["", "ROC-AUC", *(f"Recall@{k}" for k in RETRIEVAL_K)], table),
        "",
        "Paper: distance histograms only (Fig. 6); no ROC-AUC or recall.",
    ]
    return "\n".join(lines) + "\n"


def evaluate(cfg: Mapping[str, Any], out: Path, command: str = "python evaluate.py") -> dict[str, Any]:
    """Evaluate every checkpoint slot that is set, beside the chance and classical rows, on every evaluation set given.

    Writes metrics.json, table_i.md, scene.md, per-pair CSVs and histograms.
    The sets (:data:`EVAL_SETS`): ``data_dir``'s val and test splits;
    ``jitter_data_dir`` (optional), the camera networks on that dataset's val
    split, whose crops lie off their look point (DESIGN §2 centre jitter);
    ``real_data_dir`` and ``real_gap_data_dir`` (optional), the real tiles'
    val and test splits without and with the appearance gap. With the
    classical rows, each camera network also gets a row with the matcher: the
    matcher's pose where it passes ``matcher_min_inliers`` and
    ``matcher_max_error_px``, or ``matcher_confirm_min_inliers`` and agrees with
    the network (``matcher_confirm_heading_deg``, ``matcher_confirm_m``), the
    network's elsewhere.
    """
    code = code_version()  # as the run starts
    from torch.utils.tensorboard import SummaryWriter

    out.mkdir(parents=True, exist_ok=True)
    given = {slot: cfg.get(slot) for slot in SLOTS if cfg.get(slot)}
    if not given:
        raise ConfigError("give at least one of hybrid_ckpt=, regression_ckpt=, scene_ckpt=")
    models = {slot: load_checkpoint(path, SLOTS[slot], slot) for slot, path in given.items()}  # every slot is checked first
    from xview.evaluation.baselines import MatchRule

    MatchRule.from_config(cfg)  # the matcher's thresholds too, before any run
    sets = {key: (cfg[d], split) for key, (d, split, _) in EVAL_SETS.items() if cfg.get(d) and split in cfg["splits"]}
    indexes = {d: open_dataset(d) for d, _ in sets.values()}
    writer = SummaryWriter(str(out / "tensorboard"))
    results: dict[str, Any] = {
        "camera": {},
        "scene": {},
        "reference": {},
        "scene_reference": {},
        "jitter_m": {k: float(indexes[d].satellite.get("jitter_m", 0.0)) for k, (d, _) in sets.items()},
    }
    results["checkpoints"] = {slot: str(Path(path).resolve()) for slot, path in given.items()}  # which run each row is (python -m xview.results.compare)
    results["sets"] = {k: {"data_dir": str(d), "split": split} for k, (d, split) in sets.items()}
    subsets = {k: water_subsets(indexes[d].splits[split]) for k, (d, split) in sets.items()}
    results["subset_counts"] = {f"{k}/{sub}": int(mask.sum()) for k, by in subsets.items() for sub, mask in by.items()}
    classical_runs: dict[str, Any] = {}
    if cfg.get("baselines", True):
        classical_runs = _references(results, sets, indexes, subsets, cfg, bool(cfg.get("classical", True)), "scene_ckpt" in given)
    for slot, path in given.items():
        _evaluate_slot(results, slot, path, models[slot], sets, indexes, subsets, classical_runs, cfg, out, writer)
    writer.close()
    results["command"] = command
    results["code"] = code
    atomic_write_bytes(out / "metrics.json", (json.dumps(results, indent=2) + "\n").encode())
    if results["camera"]:
        atomic_write_bytes(out / "table_i.md", table_i_markdown(results, command).encode())
    if results["scene"]:
        atomic_write_bytes(out / "scene.md", scene_markdown(results, command).encode())
    return results


def _evaluate_slot(results, slot, path, model, sets, indexes, subsets, classical_runs, cfg, out: Path, writer) -> None:
    """One checkpoint slot on every evaluation set: its rows of ``results`` (with its water subsets and its matcher row)."""
    precision = str(cfg.get("precision") or checkpoint_dict(path).get("xview_precision", "32-true"))
    precision = effective_precision(precision, cpu=True, fallback=bool(cfg.get("bf16_fallback", True)))
    results.setdefault("precision", {})[slot.removesuffix("_ckpt")] = precision
    autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision.startswith("bf16"))
    for key, (data_dir, split) in sets.items():
        if slot == "scene_ckpt" and key == "val_jitter":
            continue
        dm = datamodule_for(path, data_dir, model.pair_mode, int(cfg["batch_size"]), int(cfg["num_workers"]))
        with autocast:
            if slot == "scene_ckpt":
                results["scene"][key] = evaluate_scene(model, dm, split, out, writer, key)
                results["scene_model"] = type(model).__name__
                log.info("scene %s: %s", key, results["scene"][key])
                continue
            name = ROW_NAMES[slot]
            row = results["camera"].setdefault(name, {"model": type(model).__name__})
            row[key], est = evaluate_camera(model, dm, split, out, name, key)
        s = indexes[data_dir].splits[split]
        for sub, mask in subsets[key].items():
            row[f"{key}/{sub}"] = estimate_metrics(s, est, mask)
        if key in classical_runs:
            _with_matcher(results, name, type(model).__name__, key, s, est, classical_runs[key], subsets[key], cfg)
        m = row[key]
        for k, v in m.items():
            writer.add_scalar(f"{name}/{key}/{k}", v)
        log.info(
            "%s %s: horizontal %.1f m, vertical %.1f m, heading %.1f°, tilt %.1f°",
            name,
            key,
            m["horizontal_m_mean"],
            m["vertical_m_mean"],
            m["heading_deg_mean"],
            m["tilt_deg_mean"],
        )


def water_subsets(split) -> dict[str, np.ndarray]:
    """Masks of a split's land and open-water pairs (:data:`WATER_SHARE`); none where its labels do not say, or all are land."""
    if split.water is None or np.isnan(split.water).all():
        return {}
    water = np.nan_to_num(split.water, nan=0.0) >= WATER_SHARE
    if not water.any():
        return {}
    return {"land": ~water, "water": water}


def estimate_metrics(split, est: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """The pair errors of estimates (N, 5): r̂ (3), ψ̂, θ̂, over the pairs of ``mask`` (all where None)."""
    from xview.evaluation.baselines import pair_metrics

    if mask is not None:
        split = _subset(split, mask)
        est = est[mask]
    return pair_metrics(split, est[:, :3], est[:, 3], est[:, 4])


def _subset(split, mask: np.ndarray):
    import dataclasses

    idx = np.nonzero(mask)[0]
    take = lambda a: None if a is None else a[idx]  # noqa: E731
    return dataclasses.replace(
        split,
        pair_ids=[split.pair_ids[i] for i in idx], cities=split.cities[idx],
        uav_paths=[split.uav_paths[i] for i in idx], sat_paths=[split.sat_paths[i] for i in idx],
        position=split.position[idx], heading_deg=split.heading_deg[idx], tilt_deg=split.tilt_deg[idx],
        sat_xy=split.sat_xy[idx], rel=split.rel[idx], water=take(split.water),
    )  # fmt: skip


def _with_matcher(
    results: dict, name: str, model_name: str, key: str, split, est: np.ndarray, run, subsets: Mapping[str, np.ndarray], cfg: Mapping[str, Any]
) -> None:
    """The network with the matcher: the matcher's pose where :class:`~xview.evaluation.baselines.MatchRule` takes it, the network's elsewhere."""
    from xview.evaluation.baselines import MatchRule

    matcher_est, ok = run.accepted(MatchRule.from_config(cfg), est)
    fused = np.where(ok[:, None], matcher_est, est)
    row = results["camera"].setdefault(f"{name} + matcher", {"model": f"{model_name} + SIFT"})
    for sub, mask in {"": None, **subsets}.items():
        m = estimate_metrics(split, fused, mask)
        m["matcher_rate"] = float(ok[mask].mean() if mask is not None else ok.mean())
        row[f"{key}/{sub}" if sub else key] = m


def _references(
    results: dict,
    sets: Mapping[str, tuple[str, str]],
    indexes: Mapping[str, Any],
    subsets: Mapping[str, Mapping[str, np.ndarray]],
    cfg: Mapping[str, Any],
    classical: bool,
    scene: bool,
) -> dict[str, Any]:
    """The chance and classical rows of every evaluation set (camera, with its land and open-water subsets), and of every set but the jittered one (scene).

    Returns each set's classical run (every pair's match), for the networks' rows with the matcher.
    """
    from xview import geometry as G
    from xview.data.datasets import SceneDataset
    from xview.evaluation.baselines import MAX_ROLL_DEG, CameraGeometry, ClassicalMatcher, chance_estimates, chance_recall, classical_scene, run_classical

    ref, scene_ref = results["reference"], results["scene_reference"]
    runs = {}
    for key, (data_dir, split) in sets.items():
        index = indexes[data_dir]
        s = index.splits[split]
        chance = np.column_stack(chance_estimates(s))
        for sub, mask in {"": None, **subsets[key]}.items():
            ref.setdefault("chance", {})[f"{key}/{sub}" if sub else key] = estimate_metrics(s, chance, mask)
        if scene and key != "val_jitter":
            scene_ref.setdefault("chance", {})[key] = {"auroc": 0.5, **chance_recall(s.cities, RETRIEVAL_K)}
        if not classical:
            continue
        cam, sat = index.camera, index.satellite
        geo = CameraGeometry(G.intrinsics(cam["hfov_deg"], cam["width_px"], cam["height_px"]), float(sat["side_m"]), int(sat["size_px"]))
        matcher = ClassicalMatcher(geo, max_roll_deg=float(cfg.get("matcher_max_roll_deg", MAX_ROLL_DEG)))
        runs[key] = run = run_classical(s, matcher, progress=bool(cfg.get("progress", True)))
        for sub, mask in {"": None, **subsets[key]}.items():
            m = estimate_metrics(s, run.estimates, mask)
            m["success_rate"] = float(run.ok[mask].mean() if mask is not None else run.ok.mean())
            ref.setdefault("classical", {})[f"{key}/{sub}" if sub else key] = m
        log.info(
            "classical %s: pose for %.0f %% of pairs, horizontal %.1f m, heading %.1f°",
            key,
            100 * ref["classical"][key]["success_rate"],
            ref["classical"][key]["horizontal_m_mean"],
            ref["classical"][key]["heading_deg_mean"],
        )
        if scene and key != "val_jitter":
            hp = checkpoint_dict(cfg["scene_ckpt"]).get("datamodule_hyper_parameters") or {}
            negatives = SceneDataset(
                s, None, min_distance_m=hp.get("min_negative_distance_m", 100.0), seed=hp.get("seed", 0)
            )  # the network's own non-matching pairs
            scene_ref.setdefault("classical", {})[key] = classical_scene(
                s, [negatives.negative(i, i) for i in range(len(s))], matcher, progress=bool(cfg.get("progress", True))
            )
    return runs
