"""Monocular VO (xview.vo) on a rendered flight over a procedural city.

Sequence: 128 px, 60° FOV, 20 Hz, 15 m/s, 140 m altitude, 25° tilt, sensor
noise 2 grey levels; 140 frames (~105 m) of pure translation, then a 12°/s
turn of ~36° with a 10 m descent and 5° more tilt. Measured on this sequence
(defaults, 2026-12-24): direction of travel within ~0.5°, turn within ~1.4°,
end position error ~1.5 m = 1.0 % of the ~150 m flown, tilt within ~0.7°,
descent within ~0.6 m; with 6 or 16 bad frames at frame 100: 1.0 % and 1.4 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from xview import geometry as G
from xview.errors import ConfigError
from xview.sim.cities import generate_city
from xview.sim.render import Camera, Renderer
from xview.sim.world import World
from xview.vo import MonocularVO, VOTrajectory, align_to_ground_truth, apply_similarity, ground_truth_similarity, noise_model_vo

RATE_HZ, SPEED, STRAIGHT, TURN = 20.0, 15.0, 140, 60


def _path_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@pytest.fixture(scope="module")
def flight() -> dict:
    layers = generate_city("detroit", 1600, 1.0, 0)
    world = World("detroit", 1.0, -800, 800, layers.map_rgb, layers.earth_rgb, layers.dsm_m)
    renderer = Renderer(world, Camera(60.0, 128, 128))
    n, dt = STRAIGHT + TURN, 1.0 / RATE_HZ
    rate = np.where(np.arange(n) >= STRAIGHT, 12.0, 0.0)
    heading = 30.0 + np.concatenate([[0.0], np.cumsum(rate[:-1] * dt)])
    ramp = np.clip((np.arange(n) - STRAIGHT) / TURN, 0.0, 1.0)
    tilt = 25.0 + 5.0 * ramp
    step = SPEED * dt * np.column_stack([np.sin(np.radians(heading)), np.cos(np.radians(heading))])
    xy = np.array([-200.0, -200.0]) + np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
    pos = np.column_stack([xy, 140.0 - 10.0 * ramp])
    rng = np.random.default_rng(0)
    frames = [renderer.uav(pos[i], heading[i], tilt[i], noise_std=2.0, rng=rng)[0] for i in range(n)]
    return {"frames": frames, "pos": pos, "heading": heading, "tilt": tilt, "rot": G.rotation_wc(heading, tilt), "k": renderer.camera.k}


@pytest.fixture(scope="module")
def aligned(flight) -> VOTrajectory:
    vo = MonocularVO(flight["k"]).run(iter(flight["frames"]))
    return align_to_ground_truth(vo, flight["pos"], flight["rot"], distance_m=100.0)


def test_vo_recovers_direction_turn_and_position(flight, aligned):
    pos, traj = flight["pos"], aligned
    assert not traj.lost.any() and len(traj.keyframes) >= 8
    d_vo, d_gt = traj.positions[-1] - traj.positions[0], pos[-1] - pos[0]
    angle = np.degrees(np.arccos(d_vo @ d_gt / np.linalg.norm(d_vo) / np.linalg.norm(d_gt)))
    assert angle < 5.0  # measured ~0.5°
    heading, tilt, _ = G.heading_tilt_roll(traj.rotations)
    turn_vo = G.angle_diff_deg(heading[-1], heading[STRAIGHT])
    turn_gt = flight["heading"][-1] - flight["heading"][STRAIGHT]
    assert turn_gt > 30.0 and abs(turn_vo - turn_gt) < 5.0  # measured ~1.4°
    assert np.abs(tilt - flight["tilt"]).max() < 3.0  # measured ~0.7°
    end_err = np.linalg.norm(traj.positions[-1] - pos[-1])
    assert end_err < 0.05 * _path_length(pos)  # measured ~1.0 %
    # The descent through the turn is seen (scale carried by the ground plane).
    assert abs((traj.positions[-1, 2] - traj.positions[STRAIGHT, 2]) - (pos[-1, 2] - pos[STRAIGHT, 2])) < 3.0


def test_increments_reproduce_the_trajectory(aligned):
    dp, dr = aligned.increments()
    n = len(aligned.positions)
    assert dp.shape == (n - 1, 3) and dr.shape == (n - 1, 3, 3)
    np.testing.assert_allclose(aligned.positions[0] + np.cumsum(dp, axis=0), aligned.positions[1:], atol=1e-9)
    r = aligned.rotations[0]
    for k in range(n - 1):
        r = dr[k] @ r
    np.testing.assert_allclose(r, aligned.rotations[-1], atol=1e-9)
    np.testing.assert_allclose(dr @ np.swapaxes(dr, -1, -2), np.broadcast_to(np.eye(3), dr.shape), atol=1e-9)


@pytest.mark.parametrize("use_rotations", [True, False])
def test_alignment_of_a_similar_trajectory_is_exact(flight, use_rotations):
    pos, rot = flight["pos"], flight["rot"]
    if not use_rotations:
        # Positions alone fix the rotation only off a straight line: bend the path from the start.
        pos = pos + np.column_stack([np.zeros(len(pos)), 0.002 * (pos[:, 0] - pos[0, 0]) ** 2, np.zeros(len(pos))])
    q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    scale, shift = 0.037, np.array([3.0, -1.0, 0.5])
    vo = VOTrajectory((pos - shift) @ q / scale, q.T @ rot, np.zeros(len(pos), bool), np.arange(len(pos)))
    out = align_to_ground_truth(vo, pos, rot if use_rotations else None)
    np.testing.assert_allclose(out.positions, pos, atol=1e-6)
    np.testing.assert_allclose(out.rotations, rot, atol=1e-9)


def test_alignment_needs_the_distance(flight):
    vo = VOTrajectory(flight["pos"][:50], flight["rot"][:50], np.zeros(50, bool), np.arange(50))
    with pytest.raises(ValueError, match="distance_m"):
        align_to_ground_truth(vo, flight["pos"][:50], distance_m=100.0)


def test_every_landmark_is_observed_from_the_keyframe_it_was_born_in(flight):
    """The refinement sees each track from its birth keyframe on: a keyframe whose older tracks all die before the next
    would otherwise leave the window in two parts, one of them held by no fixed keyframe (its scale collapses)."""
    seen: list[int] = []

    class Checked(MonocularVO):
        def _refine(self, cur, i, poses, plane):
            born = cur.kf0 >= 0
            for t, k0 in zip(cur.ids[born], cur.kf0[born]):
                if int(k0) in self._map.observations:
                    assert int(t) in set(self._map.observations[int(k0)][0].tolist()), f"track {t} not observed at its keyframe {k0}"
                    seen.append(int(t))
            super()._refine(cur, i, poses, plane)

    Checked(flight["k"]).run(iter(flight["frames"]))
    assert len(set(seen)) > 200  # tracks of many keyframes were checked, not only the first pair's


def test_the_vo_runs_its_numerics_on_one_blas_thread_and_gives_the_pool_back(flight):
    """A BLAS pool's threads spin after each small product of the window adjustment and take the cores from KLT's: the VO
    limits BLAS to one thread while it runs, and the caller's pool is as it was after it, a failing run too."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads() -> set[int]:
        return {int(pool["num_threads"]) for pool in threadpool_info() if pool["user_api"] == "blas"}

    during: list[set[int]] = []

    class Watched(MonocularVO):
        def _refine(self, cur, i, poses, plane):
            during.append(blas_threads())
            super()._refine(cur, i, poses, plane)

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        Watched(flight["k"]).run(iter(flight["frames"][:60]))
        with pytest.raises(RuntimeError):
            MonocularVO(flight["k"]).run(np.zeros((2, 128, 128), np.uint8))
        assert blas_threads() == before == {2}
    assert during and all(t == {1} for t in during)


@pytest.mark.parametrize("gap", [(100, 4, 2), (100, 14, 2)], ids=["short-bridged", "long-reinitialised"])
def test_tracking_loss_is_detected_and_survived(flight, gap):
    start, black, noise = gap
    frames = list(flight["frames"])
    rng = np.random.default_rng(2)
    bad = range(start, start + black + noise)
    for i in bad:
        frames[i] = np.zeros_like(frames[i]) if i < start + black else rng.integers(0, 256, frames[i].shape, dtype=np.uint8)
    vo = MonocularVO(flight["k"], max_gap=10).run(frames)
    assert vo.lost[list(bad)].all()
    assert not vo.lost[:start].any() and vo.lost.sum() <= len(bad) + 2
    assert np.isfinite(vo.positions).all() and np.isfinite(vo.rotations).all()
    assert (vo.keyframes > bad[-1]).sum() >= 3  # tracking resumed after the gap
    traj = align_to_ground_truth(vo, flight["pos"], flight["rot"])
    err = np.linalg.norm(traj.positions - flight["pos"], axis=1)
    assert err[-1] < 0.10 * _path_length(flight["pos"])


def test_the_online_trajectory_is_causal_and_never_revised(flight):
    """vo.output=online: each frame's pose from that frame and those before it only. A run stopped at frame m gave the
    same first m poses, to the bit, as the full run did, while the full run's final trajectory revised them."""
    m = 120
    full = MonocularVO(flight["k"]).trajectories(iter(flight["frames"]))
    short = MonocularVO(flight["k"]).trajectories(iter(flight["frames"][:m]))
    assert np.array_equal(short.online.positions, full.online.positions[:m])
    assert np.array_equal(short.online.rotations, full.online.rotations[:m])
    kf = short.final.keyframes  # the short run's keyframes, as its end left them: the full run's later adjustments moved them
    assert not np.allclose(short.final.positions[kf], full.final.positions[kf], atol=1e-6)
    assert np.array_equal(full.final.positions, MonocularVO(flight["k"]).run(iter(flight["frames"])).positions)
    assert np.array_equal(full.online.lost, full.final.lost) and np.array_equal(full.online.keyframes, full.final.keyframes)
    similarity = ground_truth_similarity(full.final, flight["pos"], flight["rot"], distance_m=100.0)  # as the flights' VO
    err = np.linalg.norm(apply_similarity(full.online, similarity).positions - flight["pos"], axis=1)
    assert err[-1] < 0.03 * _path_length(flight["pos"])  # causal, and still a VO: measured 1.8 m (final: 1.5 m)
    held = full.final.keyframes[1] - 1  # the start held until the VO initialised (a VO has no motion before): off by the way flown
    assert err[held] > 0.8 * _path_length(flight["pos"][: held + 1])
    assert not np.allclose(full.online.positions, full.final.positions)


def test_without_the_window_the_online_keyframes_are_the_final_ones(flight):
    """With no window adjustment nothing revises a keyframe: the online trajectory is the final one there, and between
    keyframes it is the constant-velocity prediction where the final one interpolates."""
    run = MonocularVO(flight["k"], window=0).trajectories(iter(flight["frames"]))
    kf = run.final.keyframes
    assert np.array_equal(run.online.positions[kf], run.final.positions[kf])
    assert np.array_equal(run.online.rotations[kf], run.final.rotations[kf])
    between = np.setdiff1d(np.arange(kf[0], kf[-1]), kf)
    assert len(between) and not np.allclose(run.online.positions[between], run.final.positions[between])


def test_total_failure_raises(flight):
    blank = [np.zeros_like(f) for f in flight["frames"][:30]]
    with pytest.raises(RuntimeError, match="failed on all 30 frames"):
        MonocularVO(flight["k"]).run(blank)


def test_noise_model_vo_drifts(flight):
    pos, rot = flight["pos"], flight["rot"]
    exact = noise_model_vo(pos, rot, np.random.default_rng(0), sigma_p=0.0, sigma_deg=0.0, scale_bias=0.0)
    np.testing.assert_allclose(exact.positions, pos, atol=1e-9)
    np.testing.assert_allclose(exact.rotations, rot, atol=1e-9)
    errs = np.array([np.linalg.norm(noise_model_vo(pos, rot, np.random.default_rng(s)).positions - pos, axis=1) for s in range(20)])
    assert errs.shape == (20, len(pos))
    mean = errs.mean(0)
    assert mean[0] == 0.0 and mean[len(pos) // 4] < mean[len(pos) // 2] < mean[-1]
    assert mean[-1] > 0.5  # metres: the default noise drifts visibly over ~150 m


def test_window_adjustment_recovers_perturbed_keyframes():
    """Exact observations of ground points from five keyframes; perturbed poses and points come back to the truth."""
    from xview.vo.refinement import WindowAdjustment
    from xview.vo.trajectory import exp_so3, log_so3

    rng = np.random.default_rng(0)
    k = G.intrinsics(60.0, 256, 256)
    plane = (np.array([0.0, 0.0, 1.0]), 0.0)  # the ground z = 0 of a world-like VO frame
    truth = {f: (np.array([12.0 * f, 2.0 * f, 100.0 + f]), G.rotation_wc(80.0 + 2 * f, 25.0)) for f in range(5)}
    points = np.column_stack([rng.uniform(-20, 160, 400), rng.uniform(-40, 60, 400), np.zeros(400)])
    observations = {}
    for f, (c, r) in truth.items():
        uv, depth = G.project(points, c, r, k)
        seen = (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < 256) & (uv[:, 1] >= 0) & (uv[:, 1] < 256)
        observations[f] = (np.flatnonzero(seen), uv[seen])
    noisy = {f: (c + (f > 0) * rng.normal(0, 1.0, 3), exp_so3(np.radians(rng.normal(0, 0.5, 3)) * (f > 0)) @ r) for f, (c, r) in truth.items()}
    landmarks = {i: points[i] + rng.normal(0, 1.5, 3) for i in range(len(points))}
    new_poses, new_points = WindowAdjustment(k, window=5).adjust(noisy, observations, landmarks, set(landmarks), plane)
    assert set(new_poses) == {1, 2, 3, 4}  # the oldest keyframe holds the frame
    for f, (c, r) in new_poses.items():
        assert np.linalg.norm(c - truth[f][0]) < 0.05
        assert np.degrees(np.linalg.norm(log_so3(r @ truth[f][1].T))) < 0.02
    assert np.median([np.linalg.norm(new_points[i] - points[i]) for i in new_points]) < 0.05


def _window_views(rng, frames: int, n: int, xs: tuple, ys: tuple, keep, pixel_sigma: float):
    """A window's keyframes on a straight pass at 256 px over ``n`` points of a rough ground (σ 3 m): their true poses, the
    points, and each keyframe's observations (ids, pixels with Gaussian noise of ``pixel_sigma``) of a share ``keep(f)``
    of the points in its view."""
    k = G.intrinsics(60.0, 256, 256)
    truth = {f: (np.array([12.0 * f, 2.0 * f, 100.0 + f]), G.rotation_wc(80.0 + 2 * f, 25.0)) for f in range(frames)}
    points = np.column_stack([rng.uniform(*xs, n), rng.uniform(*ys, n), rng.normal(0, 3.0, n)])
    observations = {}
    for f, (c, r) in truth.items():
        uv, depth = G.project(points, c, r, k)
        seen = (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < 256) & (uv[:, 1] >= 0) & (uv[:, 1] < 256) & (rng.random(n) < keep(f))
        observations[f] = (np.flatnonzero(seen), uv[seen] + rng.normal(0, pixel_sigma, (int(seen.sum()), 2)))
    return k, truth, points, observations


@pytest.mark.parametrize("prior", ["relative", "fixed"])
def test_the_plane_prior_keeps_the_scale_where_only_its_height_is_relative(prior):
    """Ground with relief (σ 3 m) seen from six keyframes, the fixed one seeing 2 % of it, from the true poses, under a
    prior of σ 0.02 camera heights (the default before 2026-12-24, where the bias is plainest). Over a
    fixed height the plane prior pays for a smaller world (the shrunk distances to the plane) and the window shrinks;
    over each landmark's camera height in the adjustment it does not."""
    from xview.vo.refinement import WindowAdjustment

    k, truth, points, observations = _window_views(np.random.default_rng(0), 6, 600, (-20, 200), (-60, 80), lambda f: 0.02 if f == 0 else 1.0, 0.3)
    landmarks = {i: points[i].copy() for i in range(len(points))}
    plane = (np.array([0.0, 0.0, 1.0]), 0.0)
    new_poses, _ = WindowAdjustment(k, window=6, plane_sigma=0.02, plane_prior=prior).adjust(truth, observations, landmarks, set(landmarks), plane)
    ratio = np.array([new_poses[f][0][2] / truth[f][0][2] for f in sorted(new_poses)])
    if prior == "relative":
        assert np.abs(ratio - 1).max() < 0.015  # measured 0.6 %
    else:
        assert ratio.mean() < 0.98  # measured 3.7 % smaller in one adjustment


def test_an_unknown_plane_prior_is_refused():
    with pytest.raises(ConfigError, match="vo.params.plane_prior='flat'"):
        MonocularVO(G.intrinsics(60.0, 128, 128), plane_prior="flat")


def test_prefetched_keeps_the_order_raises_at_the_failing_item_and_stops_when_closed():
    import threading

    from xview.io import prefetched

    assert list(prefetched(lambda x: x * x, range(50), depth=3)) == [x * x for x in range(50)]

    def fail_at_3(x):
        if x == 3:
            raise ValueError("item 3")
        return x

    got = []
    with pytest.raises(ValueError, match="item 3"):
        for x in prefetched(fail_at_3, range(10)):
            got.append(x)
    assert got == [0, 1, 2]
    it = prefetched(lambda x: x, iter(range(10**9)), depth=2)  # endless: closing must stop the thread
    assert next(it) == 0
    it.close()
    assert not any(t.name == "prefetch" and t.is_alive() for t in threading.enumerate())
    short = prefetched(lambda x: x, range(3), depth=2)  # all read ahead, the queue full, the end still to be said: closing stops it too
    assert next(short) == 0
    closer = threading.Thread(target=short.close)
    closer.start()
    closer.join(timeout=10)
    assert not closer.is_alive() and not any(t.name == "prefetch" and t.is_alive() for t in threading.enumerate())


def test_the_flights_vo_reads_its_frames_ahead_as_the_vo_would_and_caches_or_reruns_it(flight, tmp_path):
    """visual_odometry decodes the frames to grey on a thread of its own: the VO is the same as over the RGB frames; a
    second call reads the cache (and its wall time), ``cache: false`` runs it again, timed, with the same poses."""
    from types import SimpleNamespace

    from xview.fusion.flight import visual_odometry
    from xview.io import read_image, write_image

    paths = [tmp_path / f"{i:06d}.png" for i in range(len(flight["frames"]))]
    for p, frame in zip(paths, flight["frames"]):
        write_image(p, frame)
    fl = SimpleNamespace(
        folder=tmp_path, meta={"camera": {"hfov_deg": 60.0, "width_px": 128, "height_px": 128}}, frames=paths, positions=flight["pos"], rotations=flight["rot"]
    )
    cfg = {"kind": "opencv", "align_distance_m": 100.0}
    vo, wall = visual_odometry(fl, cfg)
    rgb = align_to_ground_truth(MonocularVO(flight["k"]).run(read_image(p) for p in paths), flight["pos"], flight["rot"], distance_m=100.0)
    assert np.array_equal(vo.positions, rgb.positions) and np.array_equal(vo.rotations, rgb.rotations)
    cached, cached_wall = visual_odometry(fl, cfg)
    assert cached_wall == wall and np.array_equal(cached.positions, vo.positions)
    again, again_wall = visual_odometry(fl, {**cfg, "cache": False})
    assert np.array_equal(again.positions, vo.positions)
    assert visual_odometry(fl, cfg)[1] == again_wall  # the rerun's time is the cache's now
    with pytest.raises(ConfigError, match="vo.cache"):
        visual_odometry(fl, {**cfg, "cache": "no"})
    online, online_wall = visual_odometry(fl, {**cfg, "output": "online"})  # the same run's other trajectory, from the cache
    run = MonocularVO(flight["k"]).trajectories(iter(flight["frames"]))  # one similarity, the final trajectory's
    expected = apply_similarity(run.online, ground_truth_similarity(run.final, flight["pos"], flight["rot"], distance_m=100.0))
    assert online_wall == again_wall and np.array_equal(online.positions, expected.positions) and np.array_equal(online.rotations, expected.rotations)
    assert np.array_equal(visual_odometry(fl, {**cfg, "output": "online", "cache": False})[0].positions, expected.positions)
    with pytest.raises(ConfigError, match="vo.output"):
        visual_odometry(fl, {**cfg, "output": "causal"})
    assert np.array_equal(visual_odometry(fl, cfg)[0].positions, vo.positions)  # the online run's cache serves final too
    noise = {"kind": "noise_model", "align_distance_m": 100.0}  # a model of increments: its two outputs are one
    assert np.array_equal(visual_odometry(fl, {**noise, "output": "online"})[0].positions, visual_odometry(fl, noise)[0].positions)


def test_the_reduced_step_is_the_full_damped_gauss_newton_step(monkeypatch):
    """The landmarks eliminated (the Schur complement, one product over them) and back-substituted, a step equals the
    solution of the whole damped, reweighted system of poses and landmarks, built densely from the same Jacobians: the
    reprojections, the plane residuals and their coupling to the anchor keyframes (relative heights over relief)."""
    from xview.vo import refinement

    rng = np.random.default_rng(1)
    k, truth, points, observations = _window_views(rng, 5, 300, (-20, 160), (-40, 60), lambda f: 0.7, 2.0)  # some past the robust scale
    landmarks = {i: points[i] + rng.normal(0, 1.0, 3) for i in range(len(points))}
    calls = []
    step = refinement._lm_step
    monkeypatch.setattr(refinement, "_lm_step", lambda *a: calls.append((a, step(*a))) or calls[-1][1])
    refinement.WindowAdjustment(k, window=5, max_evaluations=3).adjust(truth, observations, landmarks, set(range(0, 300, 2)), (np.array([0.0, 0.0, 1.0]), 0.0))
    assert calls
    for (prob, r, plane_r, j_pose, (j_point, inv_h), lam), (dp, dx) in calls:
        n_p, n_obs = 6 * prob.n_free, len(prob.obs_f)
        rows = np.zeros((2 * n_obs + len(plane_r), n_p + 3 * prob.n_ids))
        for o in range(n_obs):
            f, lm = prob.obs_f[o], prob.obs_l[o]
            if f > 0:
                rows[2 * o : 2 * o + 2, 6 * (f - 1) : 6 * f] = j_pose[o]
            rows[2 * o : 2 * o + 2, n_p + 3 * lm : n_p + 3 * lm + 3] = j_point[o]
        for g, lm in enumerate(prob.plane_idx):
            rows[2 * n_obs + g, n_p + 3 * lm : n_p + 3 * lm + 3] = prob.w_plane * inv_h[g] * prob.n
            f = prob.obs_f[prob.anchor[g]] if prob.anchor[g] >= 0 else 0
            if f > 0:
                rows[2 * n_obs + g, 6 * (f - 1) + 3 : 6 * f] = prob.side * plane_r[g] * inv_h[g] * prob.n
        w = np.concatenate([np.repeat(1.0 / np.sqrt(1.0 + np.sum(r**2, axis=1) / prob.pixel_scale**2), 2), np.ones(len(plane_r))])
        h = rows.T @ (w[:, None] * rows)
        grad = rows.T @ (w * np.concatenate([r.ravel(), plane_r]))
        full = np.linalg.solve(h + lam * np.diag(np.diag(h)) + 1e-9 * np.eye(len(h)), -grad)
        np.testing.assert_allclose(dp, full[:n_p], rtol=1e-6, atol=1e-9 * np.abs(full[:n_p]).max())
        np.testing.assert_allclose(dx.ravel(), full[n_p:], rtol=1e-6, atol=1e-9 * np.abs(full[n_p:]).max())
