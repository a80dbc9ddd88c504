"""Pair-level evaluation (Table I) and scene-network evaluation, behind ``evaluate.py``.

Camera checkpoints: the SPEC §7 pair errors (means, medians, recall at 25 and
50 m) on the validation (seen cities) and test (unseen cities) splits, with
the very :class:`~xview.models.metrics.PairErrors` objects the model validates
with. Scene checkpoints: matching vs non-matching distance histograms, ROC-AUC,
and retrieval Recall@1/5/10 of the true satellite image among its city's crops.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
from torchmetrics.classification import BinaryAUROC

from xview.errors import ConfigError
from xview.data.datamodule import PairDataModule
from xview.io import atomic_write_bytes, write_csv
from xview.models.base import load_checkpoint
from xview.models.camera import CameraHybrid, CameraModel, CameraRegression
from xview.models.metrics import ERROR_NAMES
from xview.models.scene import SceneModel

log = logging.getLogger(__name__)

SLOTS = {"hybrid_ckpt": CameraHybrid, "regression_ckpt": CameraRegression, "scene_ckpt": SceneModel}
ROW_NAMES = {"hybrid_ckpt": "hybrid", "regression_ckpt": "regression"}
RETRIEVAL_K = (1, 5, 10)


def datamodule_for(ckpt: str | Path, data_dir: str | Path, mode: str, batch_size: int, num_workers: int) -> PairDataModule:
    """A data module over ``data_dir`` with the image size and normalisation the checkpoint trained with."""
    hp = torch.load(ckpt, map_location="cpu", weights_only=False).get("datamodule_hyper_parameters") or {}
    dm = PairDataModule(str(data_dir), mode=mode, image_size=int(hp.get("image_size", 224)), batch_size=batch_size, num_workers=num_workers, rotations="none", mean=hp.get("mean", (0.485, 0.456, 0.406)), std=hp.get("std", (0.229, 0.224, 0.225)), min_negative_distance_m=hp.get("min_negative_distance_m", 100.0), seed=hp.get("seed", 0))
    dm.setup()
    return dm


@torch.no_grad()
def evaluate_camera(model: CameraModel, dm: PairDataModule, split: str, out: Path, name: str) -> dict[str, float]:
    """Pair errors of one split; writes ``pairs_<name>_<split>.csv`` with every pair's errors."""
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
    rows = [{"pair_id": s.pair_ids[i], "city": s.cities[i], "rel_x_hat": p[i, 0], "rel_y_hat": p[i, 1], "rel_z_hat": p[i, 2], "heading_hat": p[i, 3], "tilt_hat": p[i, 4], **{n: per_pair[n][i] for n in ERROR_NAMES}} for i in range(len(s))]
    write_csv(out / f"pairs_{name}_{split}.csv", list(rows[0]), rows)
    return metrics


@torch.no_grad()
def evaluate_scene(model: SceneModel, dm: PairDataModule, split: str, out: Path, writer=None) -> dict[str, float]:
    """ROC-AUC, retrieval Recall@K within each city, and the distance histograms (PNG, TensorBoard)."""
    from xview.viz import distance_histogram_figure, save_figure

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
        d = torch.cdist(fu[idx].float(), fs[idx].float())
        true = d[torch.arange(len(idx)), torch.arange(len(idx))]
        ranks[idx] = (d < true[:, None]).sum(1).numpy()
    for k in RETRIEVAL_K:
        metrics[f"recall@{k}"] = float((ranks < k).mean())
    fig = distance_histogram_figure(match_d.numpy(), non_d.numpy(), f"scene network, {split} (AUC {metrics['auroc']:.3f})")
    save_figure(fig, out / f"scene_distances_{split}.png", close=writer is None)
    if writer is not None:
        writer.add_figure(f"scene/{split}/distance_histograms", fig)
        writer.add_histogram(f"scene/{split}/distance_match", match_d)
        writer.add_histogram(f"scene/{split}/distance_non_match", non_d)
    return metrics


def table_i_markdown(camera: Mapping[str, Mapping[str, Mapping[str, float]]], command: str) -> str:
    lines = [
        "# Table I — camera localization (pair errors, means; medians in brackets)",
        "",
        f"Generated by `{command}`.",
        "",
        "| | horiz. m | vert. m | 3D m | heading ° | tilt ° | recall@25 m | recall@50 m |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for split, label in (("val", "validation (seen cities)"), ("test", "test (unseen cities)")):
        for name, by_split in camera.items():
            m = by_split.get(split)
            if m is None:
                continue
            cells = [f"{m[f'{e}_mean']:.2f} ({m[f'{e}_median']:.2f})" for e in ERROR_NAMES]
            lines.append(f"| {name}, {label} | " + " | ".join(cells) + f" | {100 * m['recall_25m']:.1f} % | {100 * m['recall_50m']:.1f} % |")
    lines += ["", "Paper (Google Earth/Maps, GTX 1050): hybrid val 33.23 / 15.72 / 36.81 m / 32.07° / 6.08°; test 33.86 / 16.05 / 37.55 m / 31.68° / 6.28°; regression test 68.06 / 17.32 / 70.70 m / 70.64° / 7.94°."]
    return "\n".join(lines) + "\n"


def evaluate(cfg: Mapping[str, Any], out: Path, command: str = "python evaluate.py") -> dict[str, Any]:
    """Evaluate every checkpoint slot that is set; write metrics.json, table_i.md and per-pair CSVs."""
    from torch.utils.tensorboard import SummaryWriter

    out.mkdir(parents=True, exist_ok=True)
    given = {slot: cfg.get(slot) for slot in SLOTS if cfg.get(slot)}
    if not given:
        raise ConfigError("give at least one of hybrid_ckpt=, regression_ckpt=, scene_ckpt=")
    writer = SummaryWriter(str(out / "tensorboard"))
    results: dict[str, Any] = {"camera": {}, "scene": {}}
    for slot, path in given.items():
        model = load_checkpoint(path, SLOTS[slot], slot)
        dm = datamodule_for(path, cfg["data_dir"], model.pair_mode, int(cfg["batch_size"]), int(cfg["num_workers"]))
        precision = str(cfg.get("precision") or torch.load(path, map_location="cpu", weights_only=False).get("xview_precision", "32-true"))
        autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision.startswith("bf16"))
        for split in cfg["splits"]:
            with autocast:
                if slot == "scene_ckpt":
                    results["scene"][split] = evaluate_scene(model, dm, split, out, writer)
                else:
                    results["camera"].setdefault(ROW_NAMES[slot], {})[split] = evaluate_camera(model, dm, split, out, ROW_NAMES[slot])
            if slot == "scene_ckpt":
                log.info("scene %s: %s", split, results["scene"][split])
            else:
                m = results["camera"][ROW_NAMES[slot]][split]
                for k, v in m.items():
                    writer.add_scalar(f"{ROW_NAMES[slot]}/{split}/{k}", v)
                log.info("%s %s: horizontal %.1f m, vertical %.1f m, heading %.1f°, tilt %.1f°", ROW_NAMES[slot], split, m["horizontal_m_mean"], m["vertical_m_mean"], m["heading_deg_mean"], m["tilt_deg_mean"])
    writer.close()
    results["command"] = command
    atomic_write_bytes(out / "metrics.json", (json.dumps(results, indent=2) + "\n").encode())
    if results["camera"]:
        atomic_write_bytes(out / "table_i.md", table_i_markdown(results["camera"], command).encode())
    return results
