"""VO stage 6, local refinement: a small bundle adjustment over the last keyframes.

PnP against landmarks born from the previous keyframe's pose passes that
pose's error on: over a 2.5 km flight the attitude drifts by tens of degrees.
The attitude relative to the ground is observable, though, from several views
of the same ground points. At each keyframe this jointly refines the poses of
the last ``window`` keyframes (the oldest held fixed: it fixes the frame) and
the landmarks seen in at least two of them, minimising the reprojection
errors (robust, soft-L1 with a scale of ``pixel_scale`` px) plus a prior
that the landmarks marked as ground lie on the VO ground plane ``n·X = d``
(σ = ``plane_sigma`` of the camera height). The plane does not hold the
scale: a similarity about any point of it maps it onto itself. The scale is
held by the tracks that link each keyframe to the fixed one, which is why
every landmark is observed from the keyframe it was born in (a window split
in two had a part held by nothing, and its scale collapsed: boston's long
flight, 100 m to 11 m in 4 s), and why a landmark's distance to the plane is
measured in the height of its own camera in the adjustment
(``plane_prior=relative``): over a constant height, a smaller world pays less
for the ground's relief, and each adjustment gave a little scale away.
Levenberg–Marquardt with analytic
Jacobians and the landmarks eliminated (the Schur complement: a 6·(W−1)
system per step, formed as one matrix product over the landmarks) does it in
milliseconds, where a general sparse solver (scipy's ``least_squares``, tried
first) took a third of a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xview.errors import ConfigError
from xview.vo.trajectory import exp_so3

Pose = tuple[np.ndarray, np.ndarray]


class WindowAdjustment:
    """Bundle adjustment of the last ``window`` keyframes and their landmarks.

    Args:
        k: (3, 3) intrinsics.
        window: keyframes refined together (the oldest fixed); < 2 turns it off.
        pixel_scale: reprojection error (px) where the robust loss starts to flatten.
        plane_sigma: σ of a ground landmark's distance to the plane, in camera heights.
        max_evaluations: cost evaluations per adjustment.
        plane_prior: ``relative``: that distance over the height, in the adjustment, of the first keyframe of the window
            that sees the landmark; ``fixed``: over the newest keyframe's height before it. A fixed height prefers a
            smaller world: shrinking the window about a point of the plane shrinks every distance to it and no
            reprojection, so each adjustment gave a little scale away (the long flights' VO travelled 0.61 of the
            truth after 15 min). Over a relative height that shrinking costs nothing, and only the tracks hold the scale.
    """

    def __init__(
        self, k: np.ndarray, window: int = 10, pixel_scale: float = 1.0, plane_sigma: float = 0.1, max_evaluations: int = 30, plane_prior: str = "relative"
    ):
        if plane_prior not in ("relative", "fixed"):
            raise ConfigError(f"vo.params.plane_prior={plane_prior!r}: use relative (over each landmark's camera height in the adjustment) or fixed")
        self.k, self.window, self.pixel_scale, self.plane_sigma, self.max_evaluations = k, window, pixel_scale, plane_sigma, max_evaluations
        self.relative = plane_prior == "relative"

    def adjust(
        self,
        poses: dict[int, Pose],
        observations: dict[int, tuple[np.ndarray, np.ndarray]],
        landmarks: dict[int, np.ndarray],
        ground: set[int],
        plane: tuple[np.ndarray, float],
    ) -> tuple[dict[int, Pose], dict[int, np.ndarray]]:
        """Refined poses of the window's keyframes and positions of its landmarks.

        Args:
            poses: every keyframe's (position, R_wc) in the VO frame.
            observations: keyframe → (track ids (M,), pixels (M, 2)).
            landmarks: track id → (3,) position in the VO frame.
            ground: ids of the landmarks on the ground.
            plane: (n, d) of the ground plane ``n·X = d``.
        Returns:
            The keyframes and landmarks that changed, as new dicts.
        """
        window = self._window(poses, observations, landmarks)
        if window is None:
            return {}, {}
        frames, ids, col, obs_f, obs_l, obs_uv = window
        free = frames[1:]
        n, d = plane
        height = abs(d - n @ poses[frames[-1]][0])
        side = 1.0 if d - n @ poses[frames[0]][0] > 0 else -1.0  # the cameras' side of the plane: height = side·(d − n·C)
        on_plane = np.array([t in ground for t in ids])
        fixed = poses[frames[0]]
        # Parameters: a rotation perturbation δ (R_cw = exp(δ)·R_cw,0) and the centre of each free keyframe, then the landmarks.
        r0 = np.stack([poses[f][1].T for f in frames])
        x0 = np.concatenate([np.concatenate([np.zeros(3), poses[f][0]]) for f in free] + [np.array([landmarks[t] for t in ids]).ravel()])
        n_pose, n_obs = 6 * len(free), len(obs_f)
        fx, fy, cx, cy = self.k[0, 0], self.k[1, 1], self.k[0, 2], self.k[1, 2]
        w_plane = self.pixel_scale / self.plane_sigma  # a plane residual is (n·X − d) / h · w_plane, in pixels
        moving = obs_f > 0
        plane_idx = np.flatnonzero(on_plane)
        first = np.full(len(ids), -1)
        first[obs_l[::-1]] = np.arange(n_obs)[::-1]  # each landmark's first observation (the window's oldest keyframe that sees it)
        anchor = first[plane_idx] if self.relative else np.full(len(plane_idx), -1)  # -1: the height is the constant below

        def unpack(x: np.ndarray):
            deltas = np.vstack([np.zeros(3), x[:n_pose].reshape(-1, 6)[:, :3]])
            centres = np.vstack([fixed[0], x[:n_pose].reshape(-1, 6)[:, 3:]])
            r_cw = np.stack([exp_so3(dl) for dl in deltas]) @ r0
            return deltas, centres, r_cw, x[n_pose:].reshape(-1, 3)

        def project(x: np.ndarray):
            deltas, centres, r_cw, pts = unpack(x)
            pc = np.einsum("nij,nj->ni", r_cw[obs_f], pts[obs_l] - centres[obs_f])
            return deltas, r_cw, pts, pc, np.maximum(pc[:, 2], 1e-6)

        n_free = len(free)
        # Each landmark's observations, padded: (L, W) indices into the observations (−1: none).
        by_point = np.full((len(ids), len(frames)), -1)
        by_point[obs_l, obs_f] = np.arange(n_obs)

        def inverse_heights(x: np.ndarray) -> np.ndarray:
            """1 / the height over the plane each ground landmark's distance to it is measured in."""
            if not self.relative:
                return np.full(len(plane_idx), 1.0 / height)
            centres = np.vstack([fixed[0], x[:n_pose].reshape(-1, 6)[:, 3:]])
            return 1.0 / np.maximum(side * (d - centres[obs_f[anchor]] @ n), 1e-6 * height)

        def evaluate(x: np.ndarray, with_jacobian: bool):
            deltas, r_cw, pts, pc, z = project(x)
            r = np.column_stack([fx * pc[:, 0] / z + cx - obs_uv[:, 0], fy * pc[:, 1] / z + cy - obs_uv[:, 1]])
            inv_h = inverse_heights(x)
            plane_r = (pts[plane_idx] @ n - d) * w_plane * inv_h
            if not with_jacobian:
                return r, plane_r, None, None
            dproj = np.zeros((n_obs, 2, 3))  # ∂(u, v)/∂pc
            dproj[:, 0, 0], dproj[:, 0, 2] = fx / z, -fx * pc[:, 0] / z**2
            dproj[:, 1, 1], dproj[:, 1, 2] = fy / z, -fy * pc[:, 1] / z**2
            j_point = dproj @ r_cw[obs_f]  # ∂/∂X = ∂/∂pc·R_cw; ∂/∂C is its negative
            jl = np.stack([_left_jacobian(dl) for dl in deltas])[obs_f]
            j_pose = np.concatenate([-dproj @ _skew(pc) @ jl, -j_point], axis=2)  # ∂pc/∂δ = −[pc]×·J_l(δ)
            return r, plane_r, j_pose, (j_point, inv_h)

        def cost(r: np.ndarray, plane_r: np.ndarray) -> float:
            e = np.linalg.norm(r, axis=1) / self.pixel_scale
            return float(np.sum(2 * (np.sqrt(1 + e**2) - 1))) * self.pixel_scale**2 + float(plane_r @ plane_r)

        prob = _Problem(obs_f, obs_l, moving, plane_idx, anchor, by_point, n, side, w_plane, self.pixel_scale, n_free, len(frames), len(ids))
        x = _minimise(x0, evaluate, cost, prob, self.max_evaluations)
        _, centres, r_cw, pts = unpack(x)
        new_poses = {f: (centres[i + 1].copy(), r_cw[i + 1].T.copy()) for i, f in enumerate(free)}
        return new_poses, {t: pts[j].copy() for t, j in col.items()}

    def _window(self, poses, observations, landmarks):
        """The window's keyframes, the landmarks two of them see (ids, id → column) and their observations
        (keyframe index, landmark column, pixel); None where there is too little to adjust."""
        frames = [f for f in sorted(observations) if f in poses][-self.window :]
        if self.window < 2 or len(frames) < 3:
            return None
        tids = [observations[f][0] for f in frames]
        all_t = np.concatenate(tids).astype(np.int64)
        known = np.fromiter((t in landmarks for t in all_t.tolist()), dtype=bool, count=len(all_t))
        seen, counts = np.unique(all_t[known], return_counts=True)
        ids_arr = seen[counts >= 2]  # sorted: the landmarks two of the window's keyframes see
        if len(ids_arr) < 20:
            return None
        keep = np.isin(all_t, ids_arr)  # in keyframe order, each keyframe's in its own order
        obs_f = np.repeat(np.arange(len(frames)), [len(t) for t in tids])[keep]
        obs_uv = np.concatenate([observations[f][1] for f in frames]).astype(np.float64)[keep]
        ids = ids_arr.tolist()
        return frames, ids, dict(zip(ids, range(len(ids)))), obs_f, np.searchsorted(ids_arr, all_t[keep]), obs_uv


def _skew(v: np.ndarray) -> np.ndarray:
    """(N, 3) → (N, 3, 3) cross-product matrices ``[v]×``."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    """SO(3)'s left Jacobian: d(exp(w)·q)/dw = −[exp(w)·q]×·J_l(w)."""
    theta = float(np.linalg.norm(w))
    k = _skew(w)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * k
    return np.eye(3) + (1 - np.cos(theta)) / theta**2 * k + (theta - np.sin(theta)) / theta**3 * (k @ k)


def _lm_step(prob: "_Problem", r: np.ndarray, plane_r: np.ndarray, j_pose: np.ndarray, j_point, lam: float) -> tuple[np.ndarray, np.ndarray] | None:
    """One Levenberg-Marquardt step on the soft-L1 cost by reweighting, the landmarks eliminated (Schur complement):
    the free keyframes' step (6 a keyframe) and the landmarks' (L, 3); None where the reduced system is singular.

    ``j_point`` is the reprojections' landmark Jacobian and each plane residual's inverse height. A plane residual
    ρ = w·(n·X − d)/h, h = side·(d − n·C) of its anchor keyframe, has ∂ρ/∂X = w·n/h and ∂ρ/∂C = side·ρ·n/h: it couples its
    landmark with that keyframe as an observation does, so it enters that observation's pose–landmark block."""
    j_point, inv_h = j_point
    obs_f, obs_l, moving, plane_idx, n, w_plane = prob.obs_f, prob.obs_l, prob.moving, prob.plane_idx, prob.n, prob.w_plane
    n_free, n_obs, n_frames, by_point = prob.n_free, len(prob.obs_f), prob.n_frames, prob.by_point
    n_ids = prob.n_ids
    e2 = np.sum(r**2, axis=1) / prob.pixel_scale**2
    w = 1.0 / np.sqrt(1.0 + e2)  # soft_l1's IRLS weight
    jw_p, jw_x = j_pose * w[:, None, None], j_point * w[:, None, None]
    jw_pt = jw_p.transpose(0, 2, 1)
    # Sums over each keyframe's observations (a product with their one-hot rows) and over each landmark's (its own
    # observation in each keyframe, by_point): the blocks of the normal equations.
    per_frame = (obs_f[None, :] == np.arange(1, n_frames)[:, None]).astype(np.float64)
    h_pp = (per_frame @ (jw_pt @ j_pose).reshape(n_obs, 36)).reshape(n_free, 6, 6)
    g_p = per_frame @ (jw_pt @ r[:, :, None])[:, :, 0]
    seen = by_point >= 0
    at = np.maximum(by_point, 0)

    def per_landmark(v: np.ndarray) -> np.ndarray:
        """(n_obs, …) values summed over each landmark's observations: (n_ids, …)."""
        return np.where(seen.reshape(seen.shape + (1,) * (v.ndim - 1)), v[at], 0.0).sum(1)

    jw_xt = jw_x.transpose(0, 2, 1)
    h_ll = per_landmark(jw_xt @ j_point)
    g_l = per_landmark((jw_xt @ r[:, :, None])[:, :, 0])
    jx = (w_plane * inv_h)[:, None] * n  # (L_g, 3): ∂ρ/∂X
    h_ll[plane_idx] += np.einsum("li,lj->lij", jx, jx)
    g_l[plane_idx] += plane_r[:, None] * jx
    h_pl = jw_pt @ j_point  # (n_obs, 6, 3): pose–landmark blocks
    coupled = (prob.anchor >= 0) & (obs_f[np.maximum(prob.anchor, 0)] > 0)  # anchored to a free keyframe's height
    if coupled.any():
        jc = np.zeros((int(coupled.sum()), 6))
        jc[:, 3:] = (prob.side * plane_r[coupled] * inv_h[coupled])[:, None] * n  # ∂ρ/∂C (the rotation does not enter)
        o = prob.anchor[coupled]
        f = obs_f[o] - 1
        np.add.at(h_pp, f, np.einsum("li,lj->lij", jc, jc))
        np.add.at(g_p, f, plane_r[coupled][:, None] * jc)
        np.add.at(h_pl, o, np.einsum("li,lj->lij", jc, jx[coupled]))
    h_pp_d = h_pp + lam * np.einsum("nii->ni", h_pp)[:, :, None] * np.eye(6) + 1e-9 * np.eye(6)
    h_ll_d = h_ll + lam * np.einsum("nii->ni", h_ll)[:, :, None] * np.eye(3) + 1e-9 * np.eye(3)
    inv_ll = np.linalg.inv(h_ll_d)
    # The reduced system S = H_pp − Σ_l H_pl·H_ll⁻¹·H_lp, b = g_p − Σ_l H_pl·H_ll⁻¹·g_l, as one product over the landmarks:
    # each landmark's blocks in each free keyframe (zero where it is not seen there), keyframe-major.
    y = h_pl @ inv_ll[obs_l]  # H_pl·H_ll⁻¹ per observation

    def by_free_keyframe(v: np.ndarray) -> np.ndarray:
        """(n_obs, 6, 3) blocks as the (6·free keyframes, 3·landmarks) matrix they tile, zero where a landmark is unseen."""
        return np.where(seen[:, 1:, None, None], v[at[:, 1:]], 0.0).transpose(1, 2, 0, 3).reshape(6 * n_free, 3 * n_ids)

    y_m = by_free_keyframe(y)
    s_mat = y_m @ -by_free_keyframe(h_pl).T
    for f in range(n_free):
        s_mat[6 * f : 6 * f + 6, 6 * f : 6 * f + 6] += h_pp_d[f]
    b = g_p.ravel() - y_m @ g_l.ravel()
    try:
        dp = np.linalg.solve(s_mat, -b)
    except np.linalg.LinAlgError:
        return None
    dp_obs = np.zeros((n_obs, 6))
    dp_obs[moving] = dp.reshape(-1, 6)[obs_f[moving] - 1]
    back = (h_pl.transpose(0, 2, 1) @ dp_obs[:, :, None])[:, :, 0]  # H_lp·δp per observation
    rhs = -g_l - per_landmark(back)
    dx = (inv_ll @ rhs[:, :, None])[:, :, 0]
    return dp, dx


@dataclass(frozen=True)
class _Problem:
    """A window's observations as the normal equations index them."""

    obs_f: np.ndarray  # each observation's keyframe (0: the fixed one)
    obs_l: np.ndarray  # each observation's landmark
    moving: np.ndarray  # observations by a free keyframe
    plane_idx: np.ndarray  # the landmarks on the ground plane
    anchor: np.ndarray  # each one's observation whose keyframe's height its plane residual is over (−1: a constant height)
    by_point: np.ndarray  # (L, W) each landmark's observation in each keyframe (−1: none)
    n: np.ndarray  # the plane's normal
    side: float  # +1 where the cameras' height over the plane is d − n·C, −1 where it is n·C − d
    w_plane: float  # pixels per camera height of distance to the plane
    pixel_scale: float
    n_free: int
    n_frames: int
    n_ids: int


def _minimise(x0: np.ndarray, evaluate, cost, prob: "_Problem", max_evaluations: int) -> np.ndarray:
    """Levenberg-Marquardt from ``x0``: a step (:func:`_lm_step`) is taken where it lowers the cost, and the damping
    shrinks; else the damping grows. Ends on a relative decrease below 1e-6, after ``max_evaluations`` steps, or when
    the damping passes 1e4."""
    x = x0.copy()
    r, plane_r, j_pose, j_point = evaluate(x, True)
    current, lam = cost(r, plane_r), 1e-3
    for _ in range(max_evaluations):
        step = _lm_step(prob, r, plane_r, j_pose, j_point, lam)
        if step is None:
            break
        dp, dx = step
        trial = x + np.concatenate([dp, dx.ravel()])
        r_t, plane_t, _, _ = evaluate(trial, False)
        new = cost(r_t, plane_t)
        if new < current:
            converged = current - new < 1e-6 * current
            x, current, lam = trial, new, max(lam / 3, 1e-7)
            if converged:
                break
            r, plane_r, j_pose, j_point = evaluate(x, True)
        else:
            lam *= 4
            if lam > 1e4:
                break
    return x
