"""Training through train.py's own config composition: every model, every experiment, sweeps, resume."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import partial
from pathlib import Path

import hydra
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf, open_dict

from tests.conftest import TRAIN_DATA, train_cfg
from xview import geometry as G
from xview.data.datamodule import PairDataModule
from xview.data.datasets import ImageLoader, PairDataset
from xview.data.format import open_dataset
from xview.errors import ConfigError, DataError
from xview.models.backbone import AlexNetFeatures, AlexNetTrunk, load_pretrained
from xview.models.base import load_checkpoint
from xview.models.camera import CameraHybrid
from xview.models.losses import angle_l1, contrastive_loss
from xview.models.metrics import PairErrors, pair_errors
from xview.models.scene import SceneModel
from xview.provenance import code_version
from xview.training.loop import train

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("camera_hybrid", "camera_regression", "scene", "camera_polar_hybrid", "camera_polar_regression", "scene_polar")
EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("model", MODELS)
def test_fast_dev_run_each_model(model, data_dir, tmp_path):
    result = train(train_cfg(data_dir, tmp_path, f"model={model}", "debug=fdr"))
    assert np.isfinite(result["metrics"]["train/loss"])
    assert any(k.startswith("test/") for k in result["metrics"])
    assert json.loads((tmp_path / "metrics.json").read_text())["metric"] == result["metric"]


def test_bf16_on_a_cpu_without_bf16_instructions_runs_as_float32(data_dir, tmp_path, monkeypatch):
    """``bf16_fallback``: emulated bf16 is ~9x slower than float32, so such a CPU runs 32-true, and says so in run_config.yaml."""
    import xview.training.precision as P

    assert P.effective_precision("bf16-mixed", cpu=True, has_bf16=False) == "32-true"
    assert P.effective_precision("bf16-mixed", cpu=True, has_bf16=True) == "bf16-mixed"
    assert P.effective_precision("bf16-mixed", cpu=True, fallback=False, has_bf16=False) == "bf16-mixed"
    assert P.effective_precision("bf16-mixed", cpu=False, has_bf16=False) == "bf16-mixed"  # a GPU's bf16 is its own matter
    assert P.effective_precision("32-true", cpu=True, has_bf16=False) == "32-true"
    monkeypatch.setattr(P, "cpu_has_bf16", lambda: False)
    result = train(train_cfg(data_dir, tmp_path, "model=camera_polar_hybrid", "trainer.precision=bf16-mixed", "debug=fdr"))
    assert np.isfinite(result["metrics"]["train/loss"])
    assert "precision: 32-true" in (tmp_path / "run_config.yaml").read_text()
    kept = tmp_path / "kept"
    train(train_cfg(data_dir, kept, "model=camera_polar_hybrid", "trainer.precision=bf16-mixed", "bf16_fallback=false", "debug=fdr"))
    assert "precision: bf16-mixed" in (kept / "run_config.yaml").read_text()


def test_fine_scale_correlation_through_hydra(data_dir, tmp_path):
    """``model.fine_scale_layer`` and its shifts are config keys of the polar camera networks: one fast_dev_run."""
    result = train(
        train_cfg(
            data_dir,
            tmp_path,
            "model=camera_polar_hybrid",
            "model.log_radius=true",
            "model.fine_scale_layer=1",
            "model.fine_scale_shifts=4",
            "model.fine_scale_offset=-4",
            "debug=fdr",
        )
    )
    assert np.isfinite(result["metrics"]["train/loss"])


def test_uav_tilt_head_through_hydra(data_dir, tmp_path):
    """``model.tilt_head=uav`` and ``model.xy_estimate=residual`` are config keys of the polar camera networks: one fast_dev_run each role."""
    for model, precision in (("camera_polar_hybrid", "bf16-mixed"), ("camera_polar_regression", "32-true")):
        keys = (
            f"model={model}",
            "model.tilt_head=uav",
            "model.tilt_widths=[8,16]",
            "model.xy_estimate=residual",
            f"trainer.precision={precision}",
            "bf16_fallback=false",
            "debug=fdr",
        )
        cfg = train_cfg(data_dir, tmp_path / model, *keys)
        result = train(cfg)
        assert np.isfinite(result["metrics"]["train/loss"])
        run_config = (tmp_path / model / "run_config.yaml").read_text()
        assert "tilt_head: uav" in run_config and "xy_estimate: residual" in run_config
        net = hydra.utils.instantiate(cfg.model)
        assert net.hparams.tilt_head == "uav" and len(net.tilt_net.features) == 2 * 2 * 3 + 2  # two stages of two conv-BN-ReLU, pool, flatten


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_composes_and_runs_one_step(experiment, data_dir, tmp_path):
    cfg = train_cfg(data_dir, tmp_path, f"experiment={experiment}", "debug=fdr", "trainer.precision=bf16-mixed", "trainer.max_time=null")
    with open_dict(cfg):
        cfg.trainer.devices = 1
    result = train(cfg)
    assert np.isfinite(result["metrics"]["train/loss"])  # a real step of the experiment's own network, loss and optimiser
    own = OmegaConf.load(ROOT / "conf" / "experiment" / f"{experiment}.yaml")
    ran = OmegaConf.load(tmp_path / "run_config.yaml")
    for key, value in (own.get("model") or {}).items():  # the recipe's model keys are the ones the run was made with
        if not str(key).startswith("_") and not OmegaConf.is_config(value) and key != "pretrained":
            assert ran.model[key] == value, (experiment, key)


def test_config_typo_is_an_error(data_dir, tmp_path):
    with pytest.raises(ConfigCompositionException, match="alpah"):
        train_cfg(data_dir, tmp_path, "model.alpah=3")


def test_num_cells_must_be_square(data_dir, tmp_path):
    with pytest.raises(ValueError, match="num_cells=15"):
        train(train_cfg(data_dir, tmp_path, "model.num_cells=15", "debug=fdr"))


def test_missing_dataset_says_what_to_do(tmp_path):
    cfg = train_cfg(tmp_path / "nowhere", tmp_path / "out", "debug=fdr", "data.generate=null")
    with pytest.raises(FileNotFoundError, match="xview.sim.generate"):
        train(cfg)


def test_missing_dataset_is_generated_when_configured(tmp_path):
    result = train(train_cfg(tmp_path / "data", tmp_path / "out", "debug=fdr"))
    assert (tmp_path / "data" / "tiny" / "manifest.json").exists() and np.isfinite(result["metrics"]["train/loss"])


def test_resume_continues_the_epoch_count_and_refuses_a_changed_config(data_dir, tmp_path):
    common = ("debug=limit", "trainer.limit_train_batches=1", "trainer.limit_val_batches=1", "test=false", "logger=csv")
    train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=1"), "python train.py first")
    assert torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["global_step"] == 1
    first = json.loads((tmp_path / "metrics.json").read_text())
    # The best epoch's checkpoint keeps the weights only (about half a full one under SGD with momentum, a third under Adam);
    # resuming from it is refused, naming last.ckpt.
    best, last = Path(first["best_ckpt"]), tmp_path / "checkpoints" / "last.ckpt"
    blob = torch.load(best, weights_only=False)
    assert "state_dict" in blob and "optimizer_states" not in blob and "optimizer_states" in torch.load(last, weights_only=False)
    assert best.stat().st_size < 0.6 * last.stat().st_size  # this model under SGD with momentum: 171 against 322 MB
    with pytest.raises(ConfigError, match=r"holds the model's weights only .*resume from the run's checkpoints/last\.ckpt"):
        train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=1", f"ckpt_path={best}"))
    (tmp_path / "broken.ckpt").write_bytes(last.read_bytes()[:1000])  # a truncated copy: named, not a traceback from deep in torch
    with pytest.raises(DataError, match=r"broken\.ckpt is not a readable checkpoint"):
        train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=1", f"ckpt_path={tmp_path / 'broken.ckpt'}"))
    torch.save({"weights": torch.zeros(2)}, tmp_path / "foreign.pth")  # readable, but no train.py checkpoint
    with pytest.raises(DataError, match=r"foreign\.pth is not a train\.py checkpoint"):
        train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=1", f"ckpt_path={tmp_path / 'foreign.pth'}"))
    # Resumed with the same budget: the epoch is already done, nothing more is trained.
    train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=1", "ckpt_path=last"), "python train.py again")
    assert torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["global_step"] == 1
    # metrics.json keeps the command that made the run, each resume's, and the sittings' summed fit time.
    record = json.loads((tmp_path / "metrics.json").read_text())
    assert record["command"] == "python train.py first" and record["resume_commands"] == ["python train.py again"]
    assert record["fit_wall_s"] > first["fit_wall_s"] > 0 and record["fit_wall_complete"]
    # ... and the code of each sitting (xview.provenance: this checkout's commit)
    assert record["code"] == first["code"] == code_version() and record["resume_codes"] == [code_version()] and len(record["code"]["commit"]) == 40
    # One more epoch: exactly one more step, and the epoch count continues.
    train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=2", "ckpt_path=last"))
    ckpt = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    # last.ckpt is written at the end of the epoch (callbacks.last_checkpoint), when Lightning counts it processed
    assert ckpt["global_step"] == 2 and ckpt["loops"]["fit_loop"]["epoch_progress"]["total"]["processed"] == 2
    with pytest.raises(ValueError, match=r"model\.alpha: 30\.0 -> 10"):
        train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=3", "ckpt_path=last", "model.alpha=10"))


def test_checkpoint_of_another_model_is_refused(data_dir, tmp_path):
    train(
        train_cfg(
            data_dir, tmp_path, "model=camera_regression", "debug=limit", "trainer.max_epochs=1", "trainer.limit_train_batches=1", "test=false", "logger=csv"
        )
    )
    with pytest.raises(ValueError, match="CameraRegression checkpoint, not a CameraHybrid"):
        load_checkpoint(tmp_path / "checkpoints" / "last.ckpt", CameraHybrid, "hybrid_ckpt")


def run_train_cli(data_dir: Path, tmp_path: Path, *args: str) -> Path:
    """``python train.py <args>`` on the tiny dataset, shrunk; returns the sweep folder."""
    env = {**os.environ, "XVIEW_ROOT": str(tmp_path)}
    cmd = [
        sys.executable,
        "train.py",
        *args,
        *TRAIN_DATA,
        f"paths.data_dir={data_dir}",
        "data.image_size=64",
        "data.batch_size=4",
        "data.num_workers=0",
        "logger=csv",
    ]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return next((tmp_path / "outputs" / "train" / "multiruns").iterdir())


def test_multirun_sweep_runs_both_jobs_and_writes_the_best(data_dir, tmp_path):
    sweep = run_train_cli(data_dir, tmp_path, "-m", "model.alpha=10,30", "debug=fdr")
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit())
    assert len(jobs) == 2 and all((j / "metrics.json").exists() for j in jobs)
    # Each job's metrics.json names the command that makes that job alone (python -m xview.results.compare reads it).
    commands = sorted(json.loads((j / "metrics.json").read_text())["command"] for j in jobs)
    assert all(c.startswith("python train.py ") and "model.alpha=10,30" not in c for c in commands)
    assert ["model.alpha=10" in commands[0].split(), "model.alpha=30" in commands[1].split()] == [True, True]
    best = OmegaConf.load(sweep / "best.yaml")
    assert best.metric == "val/horizontal_m_mean" and len(best.jobs) == 2 and best.best.overrides


def test_failed_job_does_not_stop_the_sweep(data_dir, tmp_path):
    sweep = run_train_cli(data_dir, tmp_path, "-m", "model.num_cells=15,16", "debug=fdr")
    failed = (sweep / "0" / "failed.txt").read_text()
    assert failed.startswith("error: model.num_cells=15") and "Traceback" not in failed  # a user error: one line
    assert (sweep / "1" / "metrics.json").exists()
    jobs = OmegaConf.load(sweep / "best.yaml").jobs  # the failed job is not counted as completed, though Hydra's status says so
    assert [(j.job, j.completed, j.failed) for j in jobs] == [("0", False, True), ("1", True, False)]


def test_tensorboard_shows_pairs_histograms_and_hparams(data_dir, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    for model, tag in (("camera_hybrid", "val/pairs"), ("scene", "val/distance_match")):
        out = tmp_path / model
        # Weights-only checkpoints, no last.ckpt: the scene model's full checkpoint is ~1.4 GB, and this test reads none.
        train(
            train_cfg(
                data_dir,
                out,
                f"model={model}",
                "debug=limit",
                "trainer.max_epochs=1",
                "trainer.limit_train_batches=1",
                "test=false",
                "~callbacks.last_checkpoint",
            )
        )
        events = EventAccumulator(str(out / "tensorboard"), size_guidance={"images": 0, "histograms": 0}).Reload()
        tags = events.Tags()
        assert tag in tags["images"] + tags["histograms"], tags
        assert "lr-AdamW" in tags["scalars"] or any(t.startswith("lr-") for t in tags["scalars"])
        assert any(t.startswith("val/") for t in tags["scalars"])
        assert (out / "tensorboard").glob("events.*")
    hp = [p for p in (tmp_path / "scene" / "tensorboard").rglob("events.*")]
    assert hp


# -- Places365 loader ------------------------------------------------------------
def _places365_state(rng_seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(rng_seed)
    state = {f"module.{k}": torch.randn(v.shape, generator=g) for k, v in AlexNetFeatures().state_dict().items()}
    state["module.classifier.6.weight"] = torch.randn(365, 4096, generator=g)
    state["module.classifier.6.bias"] = torch.randn(365, generator=g)
    return state


def test_places365_checkpoint_loads_into_both_backbones(tmp_path):
    state = _places365_state()
    path = tmp_path / "alexnet_places365.pth.tar"
    torch.save({"epoch": 90, "arch": "alexnet", "state_dict": state}, path)
    full, trunk = AlexNetFeatures(), AlexNetTrunk(last_pool=False)
    load_pretrained(full, path)
    load_pretrained(trunk, path)
    assert torch.equal(full.classifier[4].weight, state["module.classifier.4.weight"])
    assert torch.equal(trunk.features[10].weight, state["module.features.10.weight"])
    plain = tmp_path / "plain.pt"
    torch.save({k.removeprefix("module."): v for k, v in state.items()}, plain)
    load_pretrained(AlexNetFeatures(), plain)


def test_wrong_checkpoints_are_refused_with_key_names(tmp_path):
    state = _places365_state()
    del state["module.features.3.weight"]
    state["module.features.3.bias"] = torch.zeros(7)
    state["module.extra.weight"] = torch.zeros(1)
    path = tmp_path / "bad.pth.tar"
    torch.save({"state_dict": state}, path)
    with pytest.raises(ValueError, match=r"missing keys \['features.3.weight'\].*unexpected keys \['extra.weight'\].*features.3.bias"):
        load_pretrained(AlexNetFeatures(), path)
    with pytest.raises(FileNotFoundError, match="model.pretrained"):
        load_pretrained(AlexNetTrunk(), tmp_path / "none.pth")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load_pretrained(AlexNetTrunk(), tmp_path / "junk.pth")


# -- loss and metric identities ------------------------------------------------
def test_heading_error_across_the_seam():
    e = pair_errors(torch.zeros(2, 3), torch.zeros(2, 3), torch.tensor([179.0, -170.0]), torch.tensor([-179.0, 175.0]), torch.zeros(2), torch.zeros(2))
    assert torch.allclose(e["heading_deg"], torch.tensor([2.0, 15.0]))
    assert torch.allclose(angle_l1(torch.tensor([179.0]), torch.tensor([-179.0])), torch.tensor([2.0]))
    assert torch.allclose(angle_l1(torch.tensor([179.0]), torch.tensor([-179.0]), wrapped=False), torch.tensor([358.0]))


def test_pair_errors_metric_means_medians_recalls():
    m = PairErrors()
    rel = torch.zeros(4, 3)
    rel_hat = torch.tensor([[3.0, 4.0, 0.0], [30.0, 40.0, 2.0], [0.0, 10.0, -1.0], [0.0, 0.0, 0.0]])
    m.update(rel_hat[:2], rel[:2], torch.zeros(2), torch.zeros(2), torch.ones(2), torch.zeros(2))
    m.update(rel_hat[2:], rel[2:], torch.zeros(2), torch.zeros(2), torch.ones(2), torch.zeros(2))
    out = m.compute()
    assert torch.isclose(out["horizontal_m_mean"], torch.tensor((5 + 50 + 10 + 0) / 4))
    assert torch.isclose(out["vertical_m_mean"], torch.tensor(0.75))
    assert torch.isclose(out["recall_25m"], torch.tensor(0.75)) and torch.isclose(out["recall_50m"], torch.tensor(1.0))
    assert torch.isclose(out["tilt_deg_median"], torch.tensor(1.0))
    # The signed errors: their means are the biases (the altitude's +2 and -1 m do not cancel in the unsigned mean).
    assert torch.isclose(out["vertical_bias_m_mean"], torch.tensor((0 + 2 - 1 + 0) / 4)) and torch.isclose(out["tilt_bias_deg_mean"], torch.tensor(1.0))
    m.reset()
    m.update(rel_hat[2:], rel[2:], torch.zeros(2), torch.zeros(2), torch.zeros(2), torch.ones(2))
    assert torch.isclose(m.compute()["tilt_bias_deg_mean"], torch.tensor(-1.0))


def test_contrastive_loss_on_known_distances():
    d = torch.tensor([3.0, 50.0, 120.0, 0.0])
    l = torch.tensor([1, 0, 0, 1])
    expected = (9.0 + 50.0**2 + 0.0 + 0.0) / 4
    assert torch.isclose(contrastive_loss(d, l, 100.0), torch.tensor(expected))


def test_rotation_augmentation_keeps_labels_consistent(data_dir):
    split = open_dataset(data_dir / "tiny").splits["train"]
    ds = PairDataset(split, ImageLoader(32, (0, 0, 0), (1 / 255, 1 / 255, 1 / 255)), rotations="all4")
    assert len(ds) == 4 * len(split)
    for index in range(8):
        item = ds[index]
        i, k = index // 4, index % 4
        rel = G.relative_position(item["rel"][2].double(), item["heading"].double(), item["tilt"].double())
        assert torch.allclose(item["rel"].double(), rel, atol=1e-3)  # rel_xy = −z·tanθ·(sinψ, cosψ)
        raw = torch.from_numpy(np.rot90(ImageLoader(32, (0, 0, 0), (1 / 255, 1 / 255, 1 / 255))(split.sat_paths[i]).numpy(), k, axes=(1, 2)).copy())
        assert torch.allclose(item["sat"], raw)


def test_mirror_augmentation_flips_both_images_and_keeps_labels_consistent(data_dir):
    split = open_dataset(data_dir / "tiny").splits["train"]
    loader = ImageLoader(32, (0, 0, 0), (1 / 255, 1 / 255, 1 / 255))
    plain, mirrored = PairDataset(split, loader), PairDataset(split, loader, mirror=1.0)
    for i in range(4):
        a, b = plain[i], mirrored[i]
        assert torch.allclose(b["uav"], torch.flip(a["uav"], dims=(2,))) and torch.allclose(b["sat"], torch.flip(a["sat"], dims=(2,)))
        assert torch.allclose(b["rel"], a["rel"] * torch.tensor([-1.0, 1.0, 1.0]))
        assert abs(float(G.angle_diff_deg(b["heading"], -a["heading"]))) < 1e-4 and b["tilt"] == a["tilt"]
        rel = G.relative_position(b["rel"][2].double(), b["heading"].double(), b["tilt"].double())
        assert torch.allclose(b["rel"].double(), rel, atol=1e-3)  # still rel_xy = −z·tanθ·(sinψ, cosψ)
    with pytest.raises(ValueError, match="data.mirror"):
        PairDataset(split, loader, mirror=1.5)


def test_corrupt_image_and_missing_file_are_named(data_dir, tmp_path):
    import shutil

    copy = tmp_path / "tiny"
    shutil.copytree(data_dir / "tiny", copy)
    rows = (copy / "train" / "labels.csv").read_text().splitlines()
    first_uav = rows[1].split(",")[2]
    (copy / first_uav).write_bytes(b"garbage")
    ds = PairDataset(open_dataset(copy).splits["train"], ImageLoader(32, (0, 0, 0), (1, 1, 1)))
    with pytest.raises(ValueError, match=first_uav.split("/")[-1]):
        ds[0]
    (copy / first_uav).unlink()
    with pytest.raises(FileNotFoundError, match=r"row 2 .*uav_image"):
        open_dataset(copy)


def test_labels_that_disagree_with_poses_are_named(data_dir, tmp_path):
    import shutil

    copy = tmp_path / "tiny"
    shutil.copytree(data_dir / "tiny", copy)
    path = copy / "val" / "labels.csv"
    lines = path.read_text().splitlines()
    cells = lines[2].split(",")
    cells[-3] = str(float(cells[-3]) + 5.0)  # rel_x off by 5 m
    lines[2] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"labels.csv row 3 .*disagree"):
        open_dataset(copy)


def test_overfitting_a_handful_of_pairs(data_dir):
    """Cell accuracy 100 % and regressed errors near zero: catches label and frame mistakes."""
    torch.manual_seed(0)
    dm = PairDataModule(str(data_dir / "tiny"), image_size=64, batch_size=8, num_workers=0, rotations="none")
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    model = CameraHybrid(
        partial(torch.optim.AdamW, lr=3e-4), image_size=64, freeze_trunk_epochs=0, dropout=0.0, num_cells=16, hidden=(256,)
    )  # narrower heads: the same check, a quarter of the weights to update
    opt = model.configure_optimizers()
    with torch.no_grad():
        start = pair_errors(*_pose_and_truth(model, batch))
    decay = torch.optim.lr_scheduler.CosineAnnealingLR(opt, 300)  # settle at the end instead of hopping around the minimum
    for _ in range(300):
        loss = model.loss(model(batch["uav"], batch["sat"]), batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        decay.step()
    model.eval()
    with torch.no_grad():
        out = model(batch["uav"], batch["sat"])
        e = pair_errors(*_pose_and_truth(model, batch))
    assert (out["cell_logits"].argmax(1) == G.cell_index(batch["rel"][:, :2], 16)).all()
    assert e["vertical_m"].max() < 2.0 and e["heading_deg"].max() < 10.0 and e["tilt_deg"].max() < 2.0
    for name in ("vertical_m", "heading_deg", "tilt_deg"):
        assert e[name].mean() < 0.1 * start[name].mean(), name


def _pose_and_truth(model, batch):
    rel_hat, heading_hat, tilt_hat = model.pose(model(batch["uav"], batch["sat"]))
    return rel_hat, batch["rel"], heading_hat, batch["heading"], tilt_hat, batch["tilt"]


@pytest.mark.slow  # ~2.5 min: 150 AdamW steps on 110 M parameters; fast_dev_run and the loss identity cover the path
def test_scene_model_separates_a_handful_of_pairs(data_dir):
    """Matching pairs end up closer than every non-matching one (escaping the d = m/2 plateau)."""
    torch.manual_seed(0)
    dm = PairDataModule(str(data_dir / "tiny"), mode="scene", image_size=64, batch_size=8, num_workers=0, rotations="none")
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    model = SceneModel(partial(torch.optim.AdamW, lr=1e-4), margin=10.0, dropout=0.0)
    opt = model.configure_optimizers()
    for _ in range(150):
        loss, d, label = model._step(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        _, d, label = model._step(batch)
    assert d[label == 1].max() < d[label == 0].min()


@pytest.mark.parametrize(
    "search,key,experiment",
    [
        ("weights_grid", "model.alpha", "cpu_paper_camera_hybrid"),
        ("num_cells", "model.num_cells", "cpu_paper_camera_hybrid"),
        ("polar_weights", "model.tilt_weight", "cpu_camera_hybrid"),
        ("optuna", "model.optimizer.lr", "cpu_paper_camera_hybrid"),
    ],
)
def test_hparams_searches_compose_with_a_named_metric(search, key, experiment, data_dir, tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[f"hparams_search={search}", f"experiment={experiment}"], return_hydra_config=True)
    assert cfg.optimized_metric.startswith("val/") and cfg.hydra.mode.name == "MULTIRUN"
    assert key in cfg.hydra.sweeper.params


def test_optuna_search_launches(data_dir, tmp_path):
    sweep = run_train_cli(data_dir, tmp_path, "hparams_search=optuna", "hydra.sweeper.n_trials=2", "hydra.sweeper.sampler.n_startup_trials=2", "debug=fdr")
    assert (sweep / "optimization_results.yaml").exists() and (sweep / "best.yaml").exists()


def test_jittered_training_crop_is_the_render_at_its_new_centre(data_dir):
    """data.sat_jitter_m: a re-cut crop equals the satellite render at its (grid-snapped) centre, and its labels move with it."""
    from xview.data.jitter import SatelliteJitter
    from xview.sim.render import Camera, Renderer
    from xview.sim.world import World

    index = open_dataset(data_dir / "tiny")
    split = index.splits["train"]
    np.random.seed(0)
    jitter = SatelliteJitter(index, split, radius_m=6.0)
    side, size = index.satellite["side_m"], index.satellite["size_px"]
    moved = 0
    for i in range(len(split)):
        got = jitter.crop(i)
        if got is None:
            continue
        image, rel = got
        centre = split.position[i, :2] - rel[:2]
        assert np.hypot(*(centre - split.sat_xy[i])) <= 6.0 + side / size  # within the disc, up to the grid snap
        assert rel[2] == split.rel[i, 2]
        world = World.load(data_dir / "tiny" / index.manifest["worlds"][split.cities[i]]["world"])
        ref, _ = Renderer(world, Camera()).satellite(centre, side, size)
        assert np.abs(image.astype(int) - ref.astype(int)).max() <= 1
        moved += 1
    assert moved >= len(split) // 2
    with pytest.raises(ValueError, match="sat_jitter_fraction"):
        SatelliteJitter(index, split, radius_m=6.0, fraction=0.0)


def test_metrics_json_keeps_the_code_of_each_sitting(tmp_path):
    """The first sitting's code stays the run's; each resume adds its own, one for each resume command (None where not recorded)."""
    from xview.training.loop import _run_record

    a, b, c = ({"commit": x * 40, "code": x * 12, "modified": False} for x in "abc")
    first = _run_record(tmp_path, "python train.py first", False, 10.0, a)
    assert first["code"] == a and "resume_codes" not in first
    (tmp_path / "metrics.json").write_text(json.dumps(first))
    second = _run_record(tmp_path, "python train.py again", True, 5.0, b)
    assert second["code"] == a and second["resume_codes"] == [b] and second["resume_commands"] == ["python train.py again"]
    (tmp_path / "metrics.json").write_text(json.dumps(second))
    assert _run_record(tmp_path, "python train.py third", True, 5.0, c)["resume_codes"] == [b, c]
    # A run from before the code was recorded: its first sitting's code is unknown, its earlier resume's too.
    (tmp_path / "metrics.json").write_text(json.dumps({"command": "python train.py old", "resume_commands": ["python train.py old2"], "fit_wall_s": 1.0}))
    old = _run_record(tmp_path, "python train.py new", True, 1.0, c)
    assert old["code"] is None and old["resume_codes"] == [None, c] and old["command"] == "python train.py old"


def test_a_checkpoints_header_is_read_memory_mapped_and_in_the_legacy_format(tmp_path):
    """checkpoint_dict (what evaluate.py, the flights and ckpt_path read a checkpoint's marks with): the same dict in both of
    torch's formats, tensors memory-mapped where torch can; a file that is no checkpoint raises, for the caller to name."""
    from xview.models.base import checkpoint_dict

    blob = {"xview_model": "CameraPolarHybrid", "datamodule_hyper_parameters": {"image_size": 128}, "state_dict": {"w": torch.arange(6.0)}}
    for name, zipped in (("new.ckpt", True), ("legacy.ckpt", False)):
        torch.save(blob, tmp_path / name, _use_new_zipfile_serialization=zipped)
        got = checkpoint_dict(tmp_path / name)
        assert got["xview_model"] == "CameraPolarHybrid" and got["datamodule_hyper_parameters"] == {"image_size": 128}
        assert torch.equal(got["state_dict"]["w"], torch.arange(6.0))
    torch.save([1, 2], tmp_path / "list.ckpt")
    assert checkpoint_dict(tmp_path / "list.ckpt") == {}  # not a dict: no marks (load_checkpoint then names it non-xview)
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    import pickle

    with pytest.raises(pickle.UnpicklingError):
        checkpoint_dict(tmp_path / "junk.ckpt")
