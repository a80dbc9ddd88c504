"""The rotation-aware networks: polar views, the rotation identity, heading from correlation, and that they learn."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from xview import geometry as G
from xview.models.camera_polar import CameraPolarHybrid
from xview.models.polar import (
    PolarHeadingHead,
    PolarSampler,
    align,
    circular_correlation,
    from_uav_frame,
    heading_bin,
    heading_from_logits,
    heading_targets,
    pairwise_circular_correlation,
    to_uav_frame,
)
from xview.models.scene_polar import ScenePolar


def _smooth_image(seed: int, size: int = 64) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 1, (size, size, 3)).astype(np.float32), (0, 0), 2.0)
    return torch.from_numpy(img.transpose(2, 0, 1).copy())[None]


def test_polar_sampler_is_cv2_warp_polar():
    img = _smooth_image(0)[0].numpy().transpose(1, 2, 0)
    a, r = 72, 32
    ref = cv2.warpPolar(img, (r, a), ((64 - 1) / 2, (64 - 1) / 2), 32, cv2.INTER_LINEAR | cv2.WARP_POLAR_LINEAR)
    ours = PolarSampler(a, r, 1.0, supersample=1)(torch.from_numpy(img.transpose(2, 0, 1).copy())[None])[0].numpy().transpose(1, 2, 0)
    np.testing.assert_allclose(ours[:, :-1], ref[:, :-1], atol=1e-4)  # (cv2's outermost ring reads its border differently)


@pytest.mark.parametrize("log_radius", [False, True])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_rot90_of_the_image_is_a_shift_of_its_polar_rows(k, log_radius):
    """DESIGN §2: a k·90° counter-clockwise rotation is np.roll(polar, −k·A/4) along the angle."""
    sampler = PolarSampler(72, 24, log_radius=log_radius, min_radius=0.1)
    x = _smooth_image(1)
    np.testing.assert_allclose(sampler(torch.rot90(x, k, dims=(2, 3))), torch.roll(sampler(x), -k * 72 // 4, dims=2), atol=1e-5)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_rotating_the_satellite_shifts_the_heading_peak_as_the_label_rule_says(k):
    """Rotating the satellite image by k·90° shifts the correlation by −k·A/4 bins, i.e. ψ' = wrap(ψ − k·90°) (DESIGN §2)."""
    torch.manual_seed(0)
    head = PolarHeadingHead(72, 24, widths=(8, 16), radial_strides=(1,)).eval()
    uav, sat = _smooth_image(2), _smooth_image(3)
    with torch.no_grad():
        u = head.uav_trunk(uav)
        logits = head.logits(u, head.sat_trunk(sat))
        rotated = head.logits(u, head.sat_trunk(torch.rot90(sat, k, dims=(2, 3))))
    np.testing.assert_allclose(rotated, torch.roll(logits, -k * 72 // 4, dims=1), atol=1e-4)
    psi = heading_from_logits(logits)
    _, psi_label = G.rotate_labels(np.zeros(2), float(psi), k)
    assert abs(float(G.angle_diff_deg(heading_from_logits(rotated), torch.tensor(psi_label)))) < 1e-3


def test_correlation_peaks_at_the_rotation_between_two_views():
    """A UAV image that is the satellite image turned by ψ (clockwise on screen, heading ψ) gives the peak at ψ."""
    sampler = PolarSampler(72, 24)
    sat = _smooth_image(4)
    psi = 100.0  # a multiple of the 5° bin
    m = cv2.getRotationMatrix2D(((64 - 1) / 2, (64 - 1) / 2), psi, 1.0)  # counter-clockwise by ψ: what the UAV sees of a north-up map
    uav = torch.from_numpy(cv2.warpAffine(sat[0].numpy().transpose(1, 2, 0), m, (64, 64), flags=cv2.INTER_LINEAR).transpose(2, 0, 1).copy())[None]
    u, v = sampler(uav).mean(1), sampler(sat).mean(1)  # (1, A, R) → correlate rows as channels
    corr = circular_correlation(u.transpose(1, 2), v.transpose(1, 2))
    assert abs(float(G.angle_diff_deg(heading_from_logits(50 * corr), torch.tensor(psi)))) < 2.5


def test_heading_targets_bins_and_alignment():
    h = torch.tensor([0.0, 2.5, 357.5 - 360.0, 90.0])
    t = heading_targets(h, 72)
    assert torch.allclose(t.sum(1), torch.ones(4)) and t[0, 0] == 1 and abs(float(t[1, 0]) - 0.5) < 1e-6 and abs(float(t[2, 71]) - 0.5) < 1e-6
    assert heading_bin(torch.tensor([90.0, -5.0]), 72).tolist() == [18, 71]
    feat = torch.arange(72.0).view(1, 1, 72, 1)
    assert align(feat, torch.tensor([18]))[0, 0, 0, 0] == 18  # row φ of the aligned map is row φ + shift
    rel = torch.tensor([[30.0, -40.0], [-5.0, 12.0]])
    psi = torch.tensor([35.0, -160.0])
    torch.testing.assert_close(from_uav_frame(to_uav_frame(rel, psi), psi), rel)
    # A camera behind its look point: forward offset −z·tanθ, no lateral offset (DESIGN §2).
    r = G.relative_position(np.array([150.0]), np.array([35.0]), np.array([30.0]))[0]
    fr = to_uav_frame(torch.as_tensor(r[None, :2], dtype=torch.float32), torch.tensor([35.0]))[0]
    assert abs(float(fr[0]) + 150 * np.tan(np.radians(30))) < 1e-3 and abs(float(fr[1])) < 1e-3


def test_pairwise_correlation_matches_the_pairs():
    torch.manual_seed(1)
    u, v = torch.randn(3, 4, 72), torch.randn(5, 4, 72)
    full = pairwise_circular_correlation(u, v)
    for i in range(3):
        torch.testing.assert_close(full[i], circular_correlation(u[i : i + 1].expand(5, -1, -1), v), atol=1e-4, rtol=1e-4)


def test_scene_polar_distance_is_rotation_invariant_and_starts_from_camera_trunks(tmp_path):
    torch.manual_seed(0)
    cam = CameraPolarHybrid(radii=16, widths=(8, 16), radial_strides=(1,), pose_widths=(16,), pose_hidden=16)
    path = tmp_path / "cam.ckpt"
    torch.save({"state_dict": cam.state_dict(), "xview_model": "CameraPolarHybrid"}, path)
    scene = ScenePolar(radii=16, widths=(8, 16), radial_strides=(1,), pretrained=str(path)).eval()
    for name, p in scene.trunks.state_dict().items():
        torch.testing.assert_close(p, cam.heading_head.state_dict()[name])
    uav, sat = _smooth_image(5), _smooth_image(6)
    with torch.no_grad():
        d = scene.distance(scene.uav_features(uav), scene.sat_features(sat))
        d_rot = scene.distance(scene.uav_features(uav), scene.sat_features(torch.rot90(sat, 1, dims=(2, 3))))
    assert 0 <= float(d) <= 2 and abs(float(d - d_rot)) < 1e-4
    with pytest.raises(ValueError, match="holds no polar trunks"):
        torch.save({"state_dict": {"x": torch.zeros(1)}, "xview_model": "SceneModel"}, tmp_path / "other.ckpt")
        ScenePolar(pretrained=str(tmp_path / "other.ckpt"))


def test_an_index_of_crops_ranks_them_by_the_same_distances_bit_for_bit():
    """index_codes / index_distance (a map's crops ranked at every re-localization): the spectra kept and the crops taken
    a chunk at a time give exactly ``distance``'s numbers, for the polar scene network and the paper's."""
    from xview.models.scene import SceneModel

    torch.manual_seed(0)
    polar = ScenePolar(radii=16, widths=(8, 16), radial_strides=(1,)).eval()
    with torch.no_grad():
        uav = polar.uav_features(_smooth_image(1))
        sats = polar.sat_features(torch.cat([_smooth_image(s) for s in range(2, 9)]))  # 7 crops
        direct = polar.distance(uav, sats)
        assert torch.equal(polar.index_distance(uav, polar.index_codes(sats), chunk=3), direct)  # chunks of 3, 3 and 1
        assert torch.equal(polar.index_distance(uav, polar.index_codes(sats)), direct)
        paper = SceneModel().eval()
        f, g = paper.uav_features(torch.rand(1, 3, 224, 224)), paper.sat_features(torch.rand(3, 3, 224, 224))
        assert torch.equal(paper.index_distance(f, paper.index_codes(g)), paper.distance(f, g))


def _small_rendered_pairs(tmp_path, train: int, tilt: str, rotations: str):
    """A small fixed dataset of 64 px pairs over two cities (64 val pairs), set up in RAM with batches of 32."""
    from tests.conftest import ROOT, dataset_cfg
    from xview.data.datamodule import PairDataModule
    from xview.sim import generate as gen

    cfg = dataset_cfg(
        f"dataset.counts.train={train}", "dataset.counts.val=64", "dataset.counts.test=1", "dataset.world.train=[boston,chicago]",
        "dataset.world.cuboid_m=400", "dataset.camera.width_px=64", "dataset.camera.height_px=64", "dataset.satellite.size_px=64",
        "dataset.satellite.side_m=160", "dataset.sampling.z_m=[80,120]", f"dataset.sampling.tilt_deg={tilt}",
    )  # fmt: skip
    data = gen.generate(cfg, tmp_path / "learn", root=ROOT, progress=False, num_workers=2)
    dm = PairDataModule(str(data), image_size=64, batch_size=32, num_workers=0, rotations=rotations, cache=True)
    dm.setup()
    return dm


@pytest.mark.slow  # a few minutes on 2 cores; the fast path (model, loss, steps) is covered by test_train's fast_dev_run of camera_polar_hybrid
def test_the_heading_head_learns_heading_well_below_chance(tmp_path):
    """The cpu_ hybrid's heading head on a small fixed dataset: a minute of training, then held-out pairs of unseen views."""
    dm = _small_rendered_pairs(tmp_path, train=320, tilt="[0,30]", rotations="random")
    torch.manual_seed(0)
    model = CameraPolarHybrid(log_radius=True, min_radius=0.0625)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3, weight_decay=1e-4)
    steps = 0
    while steps < 120:
        for batch in dm.train_dataloader():
            loss = model.loss(model.training_forward(batch), batch)["loss"]
            opt.zero_grad()
            loss.backward()
            opt.step()
            steps += 1
    model.eval()
    errors = []
    with torch.no_grad():
        for batch in dm.val_dataloader():
            _, heading, _ = model.pose(model(batch["uav"], batch["sat"]))
            errors.append(G.angle_diff_deg(heading, batch["heading"]).abs())
    err = torch.cat(errors)
    assert float(err.mean()) < 40.0 and float(err.median()) < 12.0, (float(err.mean()), float(err.median()))  # chance: 90°


def test_soft_heading_is_the_circular_mean_of_the_bins():
    from xview.models.camera_polar import soft_heading

    a = 72
    logits = torch.full((3, a), -30.0)
    logits[0, 10] = 0.0  # one bin: its angle
    logits[1, [71, 1]] = 0.0  # two bins either side of north: north, not 180°
    logits[2, [35, 37]] = 0.0  # either side of 180°: ±180°
    torch.testing.assert_close(soft_heading(logits)[:2], torch.tensor([50.0, 0.0]), atol=1e-3, rtol=0)
    assert abs(abs(float(soft_heading(logits)[2])) - 180.0) < 1e-3
    x = torch.zeros(1, a, requires_grad=True)
    soft_heading(x + torch.nn.functional.one_hot(torch.tensor([5]), a) * 3.0).sum().backward()
    assert x.grad.abs().sum() > 0  # differentiable: a regression target


def test_the_polar_regression_regresses_the_heading_the_hybrid_classifies():
    """Same network, same outputs; the regression's heading is the softmax's circular mean and its loss an L1 in degrees."""
    from xview.errors import ConfigError
    from xview.models.camera_polar import CameraPolarRegression, soft_heading

    torch.manual_seed(0)
    kw = dict(angles=8, radii=8, widths=(4, 4), radial_strides=(1,), pose_widths=(4,), pose_hidden=8, pose_angle_pool=2)
    reg, hyb = CameraPolarRegression(**kw), CameraPolarHybrid(**kw)
    reg.load_state_dict(hyb.state_dict())
    uav, sat = torch.rand(2, 3, 32, 32), torch.rand(2, 3, 32, 32)
    batch = {
        "uav": uav,
        "sat": sat,
        "heading": torch.tensor([30.0, -100.0]),
        "tilt": torch.tensor([10.0, 20.0]),
        "rel": torch.tensor([[5.0, -3.0, 120.0], [0.0, 40.0, 150.0]]),
    }
    out_r, out_h = reg(uav, sat), hyb(uav, sat)
    torch.testing.assert_close(out_r["heading_logits"], out_h["heading_logits"])
    torch.testing.assert_close(out_r["heading"], soft_heading(out_r["heading_logits"]))
    loss = reg.loss(out_r, batch)
    assert "heading_l1" in loss and "heading_ce" in hyb.loss(out_h, batch)
    torch.testing.assert_close(loss["heading_l1"], G.angle_diff_deg(out_r["heading"], batch["heading"]).abs().mean())
    with pytest.raises(ConfigError, match="heading_objective"):
        CameraPolarRegression(heading_objective="classify", **kw)
    with pytest.raises(ConfigError, match="heading_objective"):
        CameraPolarHybrid(heading_objective="guess", **kw)


def test_a_trained_scene_polar_loads_without_the_checkpoint_it_started_from(tmp_path):
    """Its weights are in its own checkpoint: model.pretrained may have moved since (a re-trained hybrid, another machine)."""
    import lightning as L

    from xview.models.base import load_checkpoint

    torch.manual_seed(0)
    small = dict(radii=16, widths=(8, 16), radial_strides=(1,))
    cam = CameraPolarHybrid(**small, pose_widths=(16,), pose_hidden=16)
    start = tmp_path / "cam.ckpt"
    torch.save({"state_dict": cam.state_dict(), "xview_model": "CameraPolarHybrid"}, start)
    scene = ScenePolar(**small, pretrained=str(start))
    with torch.no_grad():
        for p in scene.parameters():
            p.add_(0.01)  # trained: its weights are no longer the start's
    trainer = L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.strategy.connect(scene)
    trainer.save_checkpoint(tmp_path / "scene.ckpt")
    start.unlink()
    loaded = load_checkpoint(tmp_path / "scene.ckpt", ScenePolar, "scene_ckpt")
    for name, p in scene.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[name], p)


def test_radial_correlation_peaks_at_the_scale_shift_and_feeds_the_pose_head():
    """A map shifted outward by m radial bins (a zoom in log-polar) peaks at column shifts + m, in every direction."""
    from xview.errors import ConfigError
    from xview.models.polar import AlignedPoseHead, radial_correlation

    torch.manual_seed(0)
    u = torch.randn(2, 6, 8, 16)
    for m in (-2, 0, 3):
        v = torch.roll(u, m, dims=-1)  # v[r + m] = u[r]: v is u seen m bins farther out
        c = radial_correlation(u, v, 3)
        assert c.shape == (2, 8, 7)
        assert (c.argmax(-1) == 3 + m).all()
        assert float(c.max()) <= 1 + 1e-5
        # A window centred 2 bins lower (model.scale_offset=-2) finds the same peak 2 columns higher.
        low = radial_correlation(u, v, 3, offset=-2)
        if m - (-2) <= 3:
            assert (low.argmax(-1) == 3 + m + 2).all()
            torch.testing.assert_close(low[..., 3 + m + 2], c[..., 3 + m])
    with torch.autocast("cpu", dtype=torch.bfloat16):  # a bf16-mixed run computes it in fp32 all the same
        bf = radial_correlation(u, torch.roll(u, 1, dims=-1), 3)
    assert bf.dtype == torch.float32
    torch.testing.assert_close(bf, radial_correlation(u, torch.roll(u, 1, dims=-1), 3))
    head = AlignedPoseHead(12, 8, widths=(8,), angle_pool=2, hidden=16, scale_shifts=2)
    out = head(u[:1], u)
    assert out.shape == (2, 4) and torch.isfinite(out).all()
    assert head.mlp[0].in_features == 8 * 4 + 4 * 5
    with pytest.raises(ConfigError, match="scale_shifts"):
        AlignedPoseHead(12, 8, widths=(8,), angle_pool=2, scale_shifts=-1)


def test_tilt_bins_targets_expectation_and_the_classified_tilt():
    """``model.tilt_bins``: two-bin soft targets whose mean of centres is the value, the softmax mean as θ̂, a CE term."""
    from xview.errors import ConfigError
    from xview.models.polar import interval_bin_centres, interval_expectation, interval_targets

    lo, hi, n = 0.0, 45.0, 9  # centres 2.5, 7.5, ..., 42.5
    centres = interval_bin_centres(lo, hi, n)
    torch.testing.assert_close(centres, torch.arange(2.5, 45.0, 5.0))
    values = torch.tensor([2.5, 7.5, 10.0, 23.7, 42.5, 0.3, 44.9])
    t = interval_targets(values, lo, hi, n)
    torch.testing.assert_close(t.sum(1), torch.ones(len(values)))
    assert ((t > 0).sum(1) <= 2).all()
    torch.testing.assert_close((t * centres).sum(1), values.clamp(2.5, 42.5))  # the value itself between the end centres
    assert t[1, 1] == 1.0 and t[0, 0] == 1.0 and t[4, 8] == 1.0  # a centre is one bin
    sharp = torch.log(t.clamp_min(1e-12))  # logits whose softmax is the target
    torch.testing.assert_close(interval_expectation(sharp, lo, hi), values.clamp(2.5, 42.5), atol=1e-4, rtol=0)

    torch.manual_seed(0)
    kw = dict(angles=8, radii=8, widths=(4, 4), radial_strides=(1,), pose_widths=(4,), pose_hidden=8, pose_angle_pool=2)
    model = CameraPolarHybrid(tilt_bins=n, tilt_ce_weight=0.5, **kw)
    uav, sat = torch.rand(2, 3, 32, 32), torch.rand(2, 3, 32, 32)
    batch = {
        "uav": uav,
        "sat": sat,
        "heading": torch.tensor([30.0, -100.0]),
        "tilt": torch.tensor([10.0, 20.0]),
        "rel": torch.tensor([[5.0, -3.0, 120.0], [0.0, 40.0, 150.0]]),
    }
    out = model(uav, sat)
    assert out["tilt_logits"].shape == (2, n)
    torch.testing.assert_close(out["tilt"], interval_expectation(out["tilt_logits"], lo, hi))
    loss = model.loss(out, batch)
    ce = -(interval_targets(batch["tilt"], lo, hi, n) * torch.log_softmax(out["tilt_logits"], -1)).sum(-1).mean()
    torch.testing.assert_close(loss["tilt_ce"], ce)
    regressed = CameraPolarHybrid(**kw).loss(CameraPolarHybrid(**kw)(uav, sat), batch)
    assert "tilt_ce" not in regressed
    loss["loss"].backward()
    assert model.pose_head.mlp[-1].weight.grad[4:].abs().sum() > 0  # the bins' logits train
    with pytest.raises(ConfigError, match="tilt_bins"):
        CameraPolarHybrid(tilt_bins=1, **kw)


def test_pose_head_keeping_the_radius_sees_where_along_it_a_feature_lies():
    """``model.pose_keep_radius``: the MLP takes each radial position; the mean over the radius cannot tell them apart."""
    from xview.models.polar import AlignedPoseHead

    torch.manual_seed(0)
    kept, pooled = AlignedPoseHead(4, 8, (3,), 2, 8, radii=6), AlignedPoseHead(4, 8, (3,), 2, 8)
    assert kept.mlp[0].in_features == 3 * 3 * 4 and pooled.mlp[0].in_features == 3 * 4  # 6 radii -> 3 after one conv
    kept.eval()
    pooled.convs.load_state_dict(kept.convs.state_dict())
    pooled.eval()
    with torch.no_grad():
        x = torch.zeros(1, 4, 8, 6)
        for conv in (kept.convs, pooled.convs):  # a 1x1-like conv: only the centre tap, so features stay where they are
            w = torch.zeros_like(conv[0].conv.weight)
            w[:, :, 1, 1] = torch.randn(3, 4).abs()
            conv[0].conv.weight.copy_(w)
        near, far = x.clone(), x.clone()
        near[..., 0, 0], far[..., 0, 4] = 1.0, 1.0  # the same feature at radius 0 and at radius 4 (both kept by stride 2)
        a, b = kept.convs(near), kept.convs(far)
        torch.testing.assert_close(a.mean(-1), b.mean(-1))  # the mean over the radius is the same for both
        fa = a.permute(0, 1, 3, 2).flatten(1, 2)
        fb = b.permute(0, 1, 3, 2).flatten(1, 2)
        assert not torch.allclose(fa, fb)  # what the kept head's MLP sees differs
        assert kept(near[:, :2], near[:, 2:]).shape == (1, 4)
    model = CameraPolarHybrid(angles=8, radii=8, widths=(4, 4), radial_strides=(1,), pose_widths=(4,), pose_hidden=8, pose_angle_pool=2, pose_keep_radius=True)
    out = model(torch.rand(2, 3, 32, 32), torch.rand(2, 3, 32, 32))
    assert out["z"].shape == (2,) and model.pose_head.keep_radius


def test_fine_scale_correlation_reads_an_earlier_layer_at_its_finer_radius():
    """``model.fine_scale_layer``: the trunk's maps after that layer (finer along the radius) feed a second radial correlation."""
    from xview.errors import ConfigError

    torch.manual_seed(0)
    kw = dict(
        angles=8,
        radii=16,
        widths=(4, 6, 6),
        radial_strides=(1, 2),
        pose_widths=(4,),
        pose_hidden=8,
        pose_angle_pool=2,
        log_radius=True,
        min_radius=0.0625,
        scale_shifts=1,
    )
    model = CameraPolarHybrid(fine_scale_layer=0, fine_scale_shifts=3, fine_scale_offset=-2, **kw).eval()
    uav, sat = torch.rand(2, 3, 32, 32), torch.rand(2, 3, 32, 32)
    trunk = model.heading_head.uav_trunk
    out, fine = trunk.forward_with(uav, 0)
    torch.testing.assert_close(out, trunk(uav))  # the same output map, the earlier one beside it
    assert fine.shape == (2, 4, 8, 16) and out.shape == (2, 6, 8, 4)
    assert trunk.radial_size(0) == 16 and trunk.radial_size(1) == 8 and trunk.radial_size() == 4
    code = model.encode_sat(sat)
    assert set(code) == {"map", "fine"}
    # the MLP takes the pooled conv features, the coarse correlation (±1) and the fine one (±3), per angle pool of 2
    assert model.pose_head.mlp[0].in_features == 4 * 4 + 4 * 3 + 4 * 7
    batch = {
        "uav": uav,
        "sat": sat,
        "heading": torch.tensor([30.0, -100.0]),
        "tilt": torch.tensor([10.0, 20.0]),
        "rel": torch.tensor([[5.0, -3.0, 120.0], [0.0, 40.0, 150.0]]),
    }
    model.train()
    model.loss(model.training_forward(batch), batch)["loss"].backward()
    assert model.pose_head.fine_norm.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="fine radial correlation"):
        model.pose_head(out, out)
    with pytest.raises(ConfigError, match="fine_scale_layer=3"):
        CameraPolarHybrid(fine_scale_layer=3, fine_scale_shifts=2, **kw)
    with pytest.raises(ConfigError, match="set both"):
        CameraPolarHybrid(fine_scale_layer=1, **kw)
    with pytest.raises(ConfigError, match="last layer"):
        CameraPolarHybrid(fine_scale_layer=-1, fine_scale_shifts=1, **kw)
    with pytest.raises(ConfigError, match="reaches past the 16 radial bins"):
        CameraPolarHybrid(fine_scale_layer=0, fine_scale_shifts=10, fine_scale_offset=-6, **kw)
    off = CameraPolarHybrid(**kw)
    assert off.fine_layer is None and set(off.encode_uav(uav)) == {"map"}


def test_the_uav_only_tilt_head_and_the_residual_offset():
    """``model.tilt_head=uav``: θ̂ from the UAV image alone, cached with the UAV code, given to the pose head;
    ``model.xy_estimate=residual``: −ẑ·tanθ̂ forward plus the regressed offset (with no offset: the geometric estimate)."""
    from xview.errors import ConfigError
    from xview.models.tilt import UavTiltNet

    torch.manual_seed(0)
    kw = dict(angles=8, radii=8, widths=(4, 4), radial_strides=(1,), pose_widths=(4,), pose_hidden=8, pose_angle_pool=2, tilt_widths=(4, 6), tilt_hidden=8)
    model = CameraPolarHybrid(tilt_head="uav", xy_estimate="residual", **kw).eval()
    uav, sat = torch.rand(1, 3, 32, 32), torch.rand(3, 3, 32, 32)
    code = model.encode_uav(uav)
    assert set(code) == {"map", "tilt"} and code["tilt"].shape == (1,)
    assert model.pose_head.mlp[0].in_features == 4 * 4 + 1  # the pooled conv features and θ̂
    with torch.no_grad():
        cached = model.decode(code, model.encode_sat(sat))  # one UAV code against three crops, as geolocalization does
        pairs = model(uav.expand(3, -1, -1, -1), sat)
        for key in ("tilt", "z", "rel_fr", "heading"):
            torch.testing.assert_close(cached[key], pairs[key])
        torch.testing.assert_close(pairs["tilt"], 22.5 + 22.5 * model.tilt_net(uav).expand(3))  # the view's own θ̂, whatever the crop
        model.pose_head.mlp[-1].weight.zero_()
        model.pose_head.mlp[-1].bias.zero_()  # no regressed offset: z = its mean, the offset −z·tanθ̂ forward, nothing right
        out = model(uav.expand(3, -1, -1, -1), sat)
        geometric = CameraPolarHybrid(tilt_head="uav", xy_estimate="geometric", **kw).eval()
        geometric.load_state_dict(model.state_dict())
        rel_residual, _, _ = model.pose(out)
        rel_geometric, _, _ = geometric.pose(geometric(uav.expand(3, -1, -1, -1), sat))
    torch.testing.assert_close(rel_residual, rel_geometric)
    reach = 150.0 * torch.tan(torch.deg2rad(out["tilt"].clamp(0.0, 89.0)))
    torch.testing.assert_close(out["rel_fr"], torch.stack([-reach, torch.zeros(3)], -1))
    with torch.no_grad():  # with an offset: residual = regressed + (−ẑ·tanθ̂, 0), the regressed offset kept
        model.pose_head.mlp[-1].bias.copy_(torch.tensor([0.1, 0.2, 0.3, -0.4]))
        regressed = CameraPolarHybrid(tilt_head="uav", xy_estimate="regressed", **kw).eval()
        regressed.load_state_dict(model.state_dict())
        a, b = model(uav.expand(3, -1, -1, -1), sat), regressed(uav.expand(3, -1, -1, -1), sat)
    torch.testing.assert_close(b["rel_fr"], torch.tensor([30.0, -40.0]).expand(3, 2))
    reach = a["z"] * torch.tan(torch.deg2rad(a["tilt"].clamp(0.0, 89.0)))
    torch.testing.assert_close(a["rel_fr"] - b["rel_fr"], torch.stack([-reach, torch.zeros(3)], -1))

    model.train()
    batch = {
        "uav": torch.rand(2, 3, 32, 32),
        "sat": torch.rand(2, 3, 32, 32),
        "heading": torch.tensor([30.0, -100.0]),
        "tilt": torch.tensor([10.0, 20.0]),
        "rel": torch.tensor([[5.0, -3.0, 120.0], [0.0, 40.0, 150.0]]),
    }
    model = CameraPolarHybrid(tilt_head="uav", **kw)
    model.loss(model.training_forward(batch), batch)["loss"].backward()
    assert model.tilt_net.head[-1].weight.grad.abs().sum() > 0  # the tilt's L1 trains the UAV-only network
    assert model.pose_head.mlp[-1].weight.grad[1].abs().sum() == 0  # the pose head's own tilt output is unused
    quiet = CameraPolarHybrid(tilt_head="uav", tilt_weight=0.0, **kw)  # the pose head's θ̂ input is detached: only the tilt term trains the net
    quiet.loss(quiet.training_forward(batch), batch)["loss"].backward()
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in quiet.tilt_net.parameters())
    assert quiet.pose_head.mlp[0].weight.grad.abs().sum() > 0
    with pytest.raises(ConfigError, match="tilt_head='nadir'"):
        CameraPolarHybrid(tilt_head="nadir", **kw)
    with pytest.raises(ConfigError, match="tilt_bins=9"):
        CameraPolarHybrid(tilt_head="uav", tilt_bins=9, **kw)
    with pytest.raises(ConfigError, match="tilt_widths"):
        UavTiltNet(widths=())
    with pytest.raises(ConfigError, match="tilt_widths"):
        UavTiltNet(widths=8)
    with pytest.raises(ConfigError, match="tilt_hidden=0"):
        UavTiltNet(hidden=0)
    assert CameraPolarHybrid(**kw).tilt_net is None


def test_the_uav_only_tilt_net_reads_the_tilt_of_rendered_views(tmp_path):
    """Half a minute of training on a small fixed dataset: θ̂ of held-out views well below chance (the mean absolute deviation)."""
    from xview.models.tilt import UavTiltNet

    dm = _small_rendered_pairs(tmp_path, train=2400, tilt="[0,40]", rotations="none")
    torch.manual_seed(0)
    net = UavTiltNet(widths=(16, 32, 64), hidden=64)
    total, steps = 500, 0
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-4)
    decay = torch.optim.lr_scheduler.LambdaLR(opt, lambda i: max(0.0, 1.0 - i / total))  # without a decay the estimate swings
    while steps < total:
        for batch in dm.train_dataloader():
            loss = (20.0 + 20.0 * net(batch["uav"]) - batch["tilt"]).abs().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            decay.step()
            steps += 1
            if steps == total:
                break
    net.eval()
    with torch.no_grad():
        batches = list(dm.val_dataloader())
        tilt = torch.cat([b["tilt"] for b in batches])
        err = torch.cat([(20.0 + 20.0 * net(b["uav"]) - b["tilt"]).abs() for b in batches])
    chance = float((tilt - tilt.mean()).abs().mean())  # about 10° for a uniform [0, 40]
    assert float(err.mean()) < 0.6 * chance, (float(err.mean()), chance)  # measured: 4.5° against 10.0°


def test_a_camera_network_starts_from_another_fit_of_the_same_network(tmp_path):
    """model.pretrained: every weight of a camera_polar checkpoint (e.g. a fit on the procedural cities before one on the mixed data)."""
    from xview.models.camera_polar import CameraPolarRegression

    torch.manual_seed(0)
    small = dict(radii=16, widths=(8, 16), radial_strides=(1,), pose_widths=(16,), pose_hidden=16, tilt_head="uav", tilt_widths=(8, 8), tilt_hidden=8)
    first = CameraPolarHybrid(**small)
    path = tmp_path / "first.ckpt"
    torch.save({"state_dict": first.state_dict(), "xview_model": "CameraPolarHybrid"}, path)
    for second in (CameraPolarHybrid(**small, pretrained=str(path)), CameraPolarRegression(**small, pretrained=str(path))):
        for name, p in first.state_dict().items():
            torch.testing.assert_close(second.state_dict()[name], p)
    with pytest.raises(ValueError, match="its network differs"):
        CameraPolarHybrid(**{**small, "widths": (8, 24)}, pretrained=str(path))
    torch.save({"state_dict": {}, "xview_model": "ScenePolar"}, tmp_path / "scene.ckpt")
    with pytest.raises(ValueError, match="holds a ScenePolar checkpoint"):
        CameraPolarHybrid(**small, pretrained=str(tmp_path / "scene.ckpt"))
    with pytest.raises(FileNotFoundError, match="missing.ckpt"):
        CameraPolarHybrid(**small, pretrained=str(tmp_path / "missing.ckpt"))


def test_the_pair_corrects_the_uav_only_tilt_by_the_pose_heads_residual():
    torch.manual_seed(0)
    small = dict(radii=16, widths=(8, 16), radial_strides=(1,), pose_widths=(16,), pose_hidden=16, tilt_widths=(8, 8), tilt_hidden=8)
    uav_only = CameraPolarHybrid(**small, tilt_head="uav").eval()
    pair = CameraPolarHybrid(**small, tilt_head="uav_pair").eval()
    pair.load_state_dict(uav_only.state_dict())  # the same weights
    u, s = _smooth_image(1), _smooth_image(2)
    with torch.no_grad():
        a, b = uav_only(u, s), pair(u, s)
        from xview.models.polar import align, heading_bin

        code = pair.encode_uav(u)
        aligned = align(pair.encode_sat(s)["map"], heading_bin(b["heading"], pair.hparams.angles))
        residual = pair.pose_head(code["map"], aligned, cond=code["tilt"][:, None])[:, 1]
    torch.testing.assert_close(b["tilt"] - a["tilt"], pair.hparams.tilt_scale_deg * residual, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(a["z"], b["z"])


def test_the_polar_camera_settings_check_their_keys_as_they_are_built():
    """CameraPolarSettings: an unknown key names itself and the model; a bad value names its key; the model keeps them."""
    from xview.errors import ConfigError
    from xview.models.camera_polar import CameraPolarHybrid, CameraPolarRegression, CameraPolarSettings

    with pytest.raises(ConfigError, match=r"model\.no_such_key: not a key of model=camera_polar_regression; its keys: .*angles"):
        CameraPolarRegression(no_such_key=1)
    with pytest.raises(ConfigError, match=r"model\.tilt_head='sideways'"):
        CameraPolarSettings(tilt_head="sideways")
    with pytest.raises(ConfigError, match=r"model\.tilt_bins=1: 0 \(regress the tilt\) or >= 2 bins"):
        CameraPolarSettings(tilt_bins=1)
    net = CameraPolarHybrid(angles=8, radii=4, widths=(4, 4), radial_strides=(1,), pose_widths=(8,), pose_hidden=8)
    assert net.settings.angles == 8 and net.hparams.angles == 8 and net.hparams.pretrained is None  # what a checkpoint keeps


def test_a_kept_tilt_net_is_what_the_pretrained_fit_left(tmp_path):
    """model.freeze_tilt_net: the UAV-only tilt network keeps model.pretrained's weights and BatchNorm statistics through
    training steps, while the pose head (and with uav_pair its correction of θ̂) trains; without a start it is a ConfigError."""
    from xview.errors import ConfigError
    from xview.models.camera_polar import CameraPolarSettings

    torch.manual_seed(0)
    small = dict(radii=16, widths=(8, 16), radial_strides=(1,), pose_widths=(16,), pose_hidden=16, tilt_widths=(8, 8), tilt_hidden=8)
    first = CameraPolarHybrid(**small, tilt_head="uav")
    path = tmp_path / "first.ckpt"
    torch.save({"state_dict": first.state_dict(), "xview_model": "CameraPolarHybrid"}, path)
    net = CameraPolarHybrid(**small, tilt_head="uav_pair", freeze_tilt_net=True, pretrained=str(path), optimizer=torch.optim.AdamW)
    kept = {k: v.clone() for k, v in net.tilt_net.state_dict().items()}
    head = net.pose_head.mlp[-1].weight.detach().clone()
    opt = net.configure_optimizers()
    net.train()
    assert not net.tilt_net.training and net.pose_head.training
    batch = {
        "uav": torch.rand(4, 3, 32, 32),
        "sat": torch.rand(4, 3, 32, 32),
        "heading": torch.tensor([30.0, -100.0, 5.0, 170.0]),
        "tilt": torch.tensor([10.0, 20.0, 30.0, 0.0]),
        "rel": torch.tensor([[5.0, -3.0, 120.0], [0.0, 40.0, 150.0], [-10.0, 2.0, 110.0], [3.0, 3.0, 180.0]]),
    }
    for _ in range(3):
        opt.zero_grad()
        net.loss(net.training_forward(batch), batch)["loss"].backward()
        opt.step()
    for k, v in net.tilt_net.state_dict().items():
        torch.testing.assert_close(v, kept[k], msg=k)  # weights and running statistics alike
    assert (net.pose_head.mlp[-1].weight[1] - head[1]).abs().sum() > 0  # the pair's correction of θ̂ trains
    with pytest.raises(ConfigError, match=r"model\.freeze_tilt_net=true keeps the tilt network model\.pretrained gives"):
        CameraPolarHybrid(**small, tilt_head="uav", freeze_tilt_net=True).on_fit_start()  # a fit without a start to keep
    path = tmp_path / "kept.ckpt"
    import lightning

    blob = {"state_dict": net.state_dict(), "xview_model": "CameraPolarHybrid", "hyper_parameters": dict(net.hparams)}
    torch.save({**blob, "pytorch-lightning_version": lightning.__version__}, path)
    from xview.models.base import load_checkpoint

    loaded = load_checkpoint(path, CameraPolarHybrid)  # evaluated: its own weights, no start needed
    torch.testing.assert_close(loaded.tilt_net.state_dict()["head.2.weight"], kept["head.2.weight"])
    with pytest.raises(ConfigError, match=r"model\.freeze_tilt_net=true with model\.tilt_head=pose"):
        CameraPolarSettings(freeze_tilt_net=True)


def test_the_pose_head_convolves_one_uav_map_once_against_many_crops():
    """In eval mode one UAV map against n crops takes its half of the first convolution once (it is linear in its input):
    the same output as the concatenation of n copies, and the first convolution's module never runs on it."""
    from xview.models.polar import AlignedPoseHead

    torch.manual_seed(0)
    head = AlignedPoseHead(2 * 6, 8, widths=(10, 7), angle_pool=2, hidden=16, scale_shifts=1, radii=8)
    head.train()
    head(torch.randn(5, 6, 8, 8), torch.randn(5, 6, 8, 8))  # running statistics away from 0 and 1
    head.eval()
    calls = []
    head.convs[0].conv.register_forward_hook(lambda *_: calls.append(1))
    uav, sat = torch.randn(1, 6, 8, 8), torch.randn(7, 6, 8, 8)
    with torch.no_grad():
        once = head(uav, sat)
        assert not calls  # the UAV half computed once, through the weights' halves
        copies = head(uav.expand(7, -1, -1, -1).contiguous(), sat)  # n UAV maps: the concatenation, as in training
        assert calls == [1]
    torch.testing.assert_close(once, copies, rtol=1e-5, atol=1e-5)
    assert not torch.allclose(once[0], once[1])  # the crops differ, and so do their outputs
