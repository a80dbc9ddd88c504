"""Table II: the errors of a fused flight, its Markdown table beside the paper's, and its plots."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from xview import geometry as G
from xview.fusion.flight import VO_OUTPUTS, Flight
from xview.fusion.kalman import (
    DEFAULT_PROCESS_NOISE,
    covariance_matrix,
)
from xview.geoloc.estimate import COMPONENTS
from xview.io import markdown_table

log = logging.getLogger(__name__)

#: Columns of a fusion's correction log (:func:`fuse`): one row per correction, metres and degrees; NaN where not measured.
CORRECTION_COLUMNS = (
    "frame", "t", "applied", "mahalanobis2",
    *(f"{c}_est" for c in COMPONENTS), *(f"{c}_sigma" for c in COMPONENTS),
    *(f"{c}_true" for c in COMPONENTS), *(f"{c}_prior" for c in COMPONENTS),
    "look_x_est", "look_y_est", "look_sigma", "look_x_true", "look_y_true",
)  # fmt: skip


LABELS = {
    "vo": "VO",
    "vo_scene": "VO + scene",
    "vo_matcher": "VO + matcher (SIFT on the scene network's best crops)",
    "vo_regression": "VO + camera regression",
    "vo_hybrid": "VO + camera hybrid",
    "vo_oracle": "VO + oracle (truth + Table I noise)",
}


def ring_label(radii: float | list[float]) -> str:
    """``a 15 m ring`` or ``rings of 10 and 20 m``."""
    r = [f"{float(v):g}" for v in np.atleast_1d(radii)]
    return f"a {r[0]} m ring" if len(r) == 1 else "rings of " + ", ".join(r[:-1]) + f" and {r[-1]} m"


def log_columns(log: np.ndarray) -> dict[str, np.ndarray]:
    """A correction log's columns by name (:data:`CORRECTION_COLUMNS`), with the derived ones: ``horizontal_m`` (the estimate's
    error), ``prior_m`` (the horizontal error of the prediction it corrected), ``sigma_m`` (√ of the mean of M's x and y
    variances) and ``look_point_m`` (the look point's error)."""
    col = {c: log[:, j] for j, c in enumerate(CORRECTION_COLUMNS)}
    col["horizontal_m"] = np.hypot(col["x_est"] - col["x_true"], col["y_est"] - col["y_true"])
    col["prior_m"] = np.hypot(col["x_prior"] - col["x_true"], col["y_prior"] - col["y_true"])
    col["sigma_m"] = np.sqrt(0.5 * (col["x_sigma"] ** 2 + col["y_sigma"] ** 2))
    col["look_point_m"] = np.hypot(col["look_x_est"] - col["look_x_true"], col["look_y_est"] - col["look_y_true"])
    return col


def correction_quality(log: np.ndarray) -> dict[str, float]:
    """What a correction log's corrections are worth: mean horizontal, look point and heading errors against the truth,
    and the mean σ that M claims (:func:`log_columns`); and against the predictions they corrected: the mean horizontal
    error of those (``correction_prior_m``) and the share of corrections that lay nearer the truth than their prediction
    (``correction_closer``: a correction that only repeats a filter that is off, as a search cut about a prediction tens of
    metres off does, lies as far off as the filter)."""
    col = log_columns(log)
    out: dict[str, float] = {}
    horizontal = np.isfinite(col["horizontal_m"])
    if horizontal.any():
        out["correction_horizontal_m"] = float(np.mean(col["horizontal_m"][horizontal]))
        out["correction_sigma_m"] = float(np.mean(col["sigma_m"][horizontal]))
        prior = horizontal & np.isfinite(col["prior_m"])  # every logged correction has its prediction: the mask is a guard
        out["correction_prior_m"] = float(np.mean(col["prior_m"][prior])) if prior.any() else float("nan")
        out["correction_closer"] = float(np.mean(col["horizontal_m"][prior] < col["prior_m"][prior])) if prior.any() else float("nan")
    look = np.isfinite(col["look_x_est"])
    if look.any():
        out["correction_look_point_m"] = float(np.mean(col["look_point_m"][look]))
    heading = np.isfinite(col["heading_est"])
    if heading.any():
        out["correction_heading_deg"] = float(np.mean(np.abs(G.angle_diff_deg(col["heading_est"][heading], col["heading_true"][heading]))))
    return out


def errors(flight: Flight, states: np.ndarray) -> dict[str, float]:
    """Table II figures: RMSE of position (m, % of length; and its horizontal and vertical parts), heading (wrapped) and tilt (°)."""
    d = states[:, :3] - flight.positions
    pos = np.sqrt(np.mean(np.sum(d**2, axis=1)))
    heading = np.sqrt(np.mean(G.angle_diff_deg(states[:, 3], flight.heading) ** 2))
    tilt = np.sqrt(np.mean((states[:, 4] - flight.tilt) ** 2))
    horizontal, vertical = np.sqrt(np.mean(np.sum(d[:, :2] ** 2, axis=1))), np.sqrt(np.mean(d[:, 2] ** 2))
    minute = flight.t <= flight.t[0] + 60.0, flight.t >= flight.t[-1] - 60.0  # whether the error stays bounded over a long flight
    first, last = (float(np.sqrt(np.mean(np.sum(d[m, :3] ** 2, axis=1)))) for m in minute)
    return {"position_rmse_m": float(pos), "position_rmse_pct": float(100 * pos / flight.length_m),
            "horizontal_rmse_m": float(horizontal), "vertical_rmse_m": float(vertical),
            "heading_rmse_deg": float(heading), "tilt_rmse_deg": float(tilt), "first_minute_rmse_m": first, "last_minute_rmse_m": last}  # fmt: skip


def relocalization(flight: Flight, states: np.ndarray, events: list[dict]) -> dict[str, float | None]:
    """How a lost filter found itself: the time of its first re-localization (s; None where it never did) and the horizontal
    RMSE and largest error after it (m)."""
    found = next((e for e in events if e["event"] == "relocalized"), None)
    if found is None:
        return {"relocalized_s": None, "after_horizontal_rmse_m": None, "after_horizontal_max_m": None, "relocalizations": 0, "kept": 0}
    after = np.hypot(*(states[found["frame"] :, :2] - flight.positions[found["frame"] :, :2]).T)
    return {"relocalized_s": float(found["t"]), "after_horizontal_rmse_m": float(np.sqrt(np.mean(after**2))), "after_horizontal_max_m": float(after.max()),
            "relocalizations": sum(e["event"] == "relocalized" for e in events),
            "kept": sum(e["event"] == "relocalized" and bool(e.get("kept")) for e in events)}  # fmt: skip


def rmse_cell(result: dict[str, float], unit: str = "") -> str:
    """A Table II cell from :func:`errors`' figures: ``position<unit> (horizontal / vertical)``, metres."""
    return f"{result['position_rmse_m']:.2f}{unit} ({result['horizontal_rmse_m']:.2f} / {result['vertical_rmse_m']:.2f})"


#: The paper's Table II (DESIGN §7): position RMSE m (% of length), heading and tilt RMSE °.
PAPER_TABLE_II = {"vo": (141.8, 5.5, 3.2, 10.9), "vo_scene": (97.6, 3.8, 3.2, 10.9), "vo_regression": (73.3, 2.8, 4.6, 7.5), "vo_hybrid": (36.0, 1.4, 4.0, 8.1)}


def process_noise_label(q) -> str | None:
    """``diag(0.1, 0.1, 0.01, …)`` for a ``fusion.process_noise`` (scalar, 6 variances or a 6 x 6 matrix); None where it is the paper's."""
    if q is None:
        return None
    q = covariance_matrix("fusion.process_noise", q, 6)  # what PoseKalman makes of it
    if not np.allclose(q, np.diag(np.diag(q))):
        return "a full 6 x 6 matrix"
    return None if np.allclose(np.diag(q), DEFAULT_PROCESS_NOISE) else f"diag({', '.join(f'{v:g}' for v in np.diag(q))})"


def _settings_text(summary: Mapping[str, Any]) -> str:
    """The clauses of Table II's title that say a simulation summary's camera and its settings beyond the paper's."""
    cam = summary.get("camera") or {}
    res = f", frames {cam['width_px']}x{cam['height_px']} px at {cam['hfov_deg']:g}°" if cam else ""
    if summary.get("max_offset_m"):
        res += f"; camera variants: the candidates within {summary['max_offset_m']:g} m"
    if summary.get("crops") == "map":
        crops = 1 + (int(summary["k"]) - 1) * int(np.size(summary["ring_m"]))
        res += f"; camera variants: crops cut from the map on the predicted look point and {ring_label(summary['ring_m'])} ({crops} crops)"
        if int(summary.get("search_passes") or 1) > 1:
            res += f", {summary['search_passes']} passes, each about the look point of the one before"
    if summary.get("weights") == "softmin":
        res += ", weighted by the softmin of the scene distances"
    if summary.get("look_point_from") == "centres":
        res += ", the look point among the crop centres"
    if summary.get("surface_height_m"):
        h = summary["surface_height_m"]
        res += f", on the surfaces {'of the true height map' if h == 'dsm' else 'of the DEM' if h == 'dem' else f'{float(h):g} m'} above the ground"
    if summary.get("scene_only") == "search" and summary.get("crops") == "map":
        res += "; the scene-only variant searches the same crops for the look point"
    if summary.get("position") == "look_point":
        res += "; the filter takes the camera variants' look point"
    if summary.get("components") and list(summary["components"]) != list(COMPONENTS):
        res += " and " + ", ".join(summary["components"])
    if summary.get("keep_look_offset"):
        res += ", its altitude moving the tilt (the look offset z·tanθ kept)"
    if process_noise_label(summary.get("process_noise")):
        res += f"; Q = {process_noise_label(summary['process_noise'])} a frame"
    if summary.get("vo_scale"):
        res += f"; the VO's scale a seventh state (σ {np.sqrt(summary['vo_scale'][0]) * 100:.1f} % at the start)"
    matcher = summary.get("matcher") or {}
    if matcher.get("kind"):
        res += (
            f"; the camera variants with the matcher ({matcher['kind']} on the {matcher['crops']} best crops, taken at ≥ {matcher['min_inliers']} inliers "
            f"within {matcher['max_error_px']:g} px"
            + (
                f", or ≥ {matcher['confirm_min_inliers']} where the network agrees within {matcher['confirm_heading_deg']:g}° and {matcher['confirm_m']:g} m)"
                if matcher.get("confirm_min_inliers") is not None
                else ")"
            )
        )
    if summary.get("view_interpolation", "area") != "area":
        res += f"; the networks see each frame brought down by `{summary['view_interpolation']}` interpolation"
    return res


def table_ii_markdown(summary: Mapping[str, Any]) -> str:
    """Table II from a simulation summary (``table_ii.json``), with the paper's rows beside ours."""
    res = _settings_text(summary)
    lines = [
        f"# Table II — simulated flight ({summary.get('city', '?')}, {summary['frames']} frames, {summary['length_m']:.0f} m{res}; k = {summary['k']})",
        "",
        f"Generated by `{summary['command']}`.",
        "",
    ]
    rows = []
    for v, r in summary["results"].items():
        p = PAPER_TABLE_II.get(v)
        paper = f"{p[0]:.1f} m ({p[1]:.1f} %), {p[2]:.1f}°, {p[3]:.1f}°" if p else "—"
        rows.append(
            [LABELS[v], f"{r['position_rmse_m']:.1f} m ({r['position_rmse_pct']:.1f} %)", f"{r['heading_rmse_deg']:.1f}°", f"{r['tilt_rmse_deg']:.1f}°", paper]
        )
    lines += [markdown_table(["method", "position RMSE", "heading RMSE", "tilt RMSE", "paper"], rows)]
    name = summary.get("vo_output", "final")  # runs made before vo.output existed read the final trajectory
    lines += [
        "",
        f"VO lost {summary['vo_lost_frames']} of {summary['frames']} frames; the filter read {VO_OUTPUTS.get(name, name)} (`vo.output={name}`). "
        "Paper: Detroit, Google Earth, ORB-SLAM2.",
    ]
    found = [(v, r) for v, r in summary["results"].items() if "relocalized_s" in r]
    if found:
        said = lambda r: (
            "never re-localized"
            if r["relocalized_s"] is None
            else f"re-localized at {r['relocalized_s']:.0f} s, then {r['after_horizontal_rmse_m']:.1f} m RMSE ({r['relocalizations']} times in all"
            + (f", {r['kept']} of them found where it was" if r.get("kept") else "")
            + ")"
        )  # noqa: E731
        lines += ["", "Lost and found (`fusion.relocalize`): " + "; ".join(f"{LABELS[v]} {said(r)}" for v, r in found) + "."]
    shares = [(v, st["matched"], st["attempted"]) for v, st in (summary.get("stats") or {}).items() if st.get("matched") or v == "vo_matcher"]
    if shares:
        lines += ["", "Corrections from the matcher: " + ", ".join(f"{m} of {n} ({LABELS[v]})" for v, m, n in shares) + "."]
    scales = [(v, st["vo_scale_final"]) for v, st in (summary.get("stats") or {}).items() if "vo_scale_final" in st]
    if scales:
        lines += ["", "The VO's travel scaled at the end of the flight by " + ", ".join(f"{k:.3f} ({LABELS[v]})" for v, k in scales) + "."]
    quality = [(v, st) for v, st in (summary.get("stats") or {}).items() if "correction_horizontal_m" in st]
    if quality:
        look = any("correction_look_point_m" in st for _, st in quality)
        lines += ["", "The corrections themselves (the filter weighs each by the σ its covariance M claims):", ""]
        prior = any("correction_prior_m" in st for _, st in quality)  # runs recorded before these two columns have neither
        header = [
            "method",
            "mean horizontal error",
            "σ claimed by M",
            "mean heading error",
            *(["mean look point error"] if look else []),
            *(["the predictions' mean horizontal error", "nearer the truth than the prediction"] if prior else []),
        ]
        rows = []
        for v, st in quality:
            heading = f"{st['correction_heading_deg']:.1f}°" if "correction_heading_deg" in st else "—"
            row = [LABELS[v], f"{st['correction_horizontal_m']:.1f} m", f"{st['correction_sigma_m']:.1f} m", heading]
            if look:
                row.append(f"{st['correction_look_point_m']:.1f} m" if "correction_look_point_m" in st else "—")
            if prior:
                row += [f"{st['correction_prior_m']:.1f} m", f"{100 * st['correction_closer']:.0f} %"] if "correction_prior_m" in st else ["—", "—"]
            rows.append(row)
        lines.append(markdown_table(header, rows))
    return "\n".join(lines) + "\n"


def trajectory_figure(flight: Flight, estimates: Mapping[str, np.ndarray], world_map: np.ndarray | None = None, extent=None):
    """Top view of every trajectory over the map, with the ground truth."""
    from xview.io.plots import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 7))
    if world_map is not None:
        ax.imshow(world_map, extent=extent, alpha=0.8)
    ax.plot(flight.positions[:, 0], flight.positions[:, 1], "k-", lw=2.5, label="ground truth")
    for v, s in estimates.items():
        ax.plot(s[:, 0], s[:, 1], lw=1.3, label=LABELS[v])
    ax.plot(*flight.positions[0, :2], "go", ms=8, label="start")
    pad = 150.0
    ax.set_xlim(flight.positions[:, 0].min() - pad, flight.positions[:, 0].max() + pad)
    ax.set_ylim(flight.positions[:, 1].min() - pad, flight.positions[:, 1].max() + pad)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def error_figure(flight: Flight, estimates: Mapping[str, np.ndarray]):
    """Position and heading error against time."""
    from xview.io.plots import pyplot

    plt = pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for v, s in estimates.items():
        a.plot(flight.t, np.linalg.norm(s[:, :3] - flight.positions, axis=1), label=LABELS[v])
        b.plot(flight.t, np.abs(G.angle_diff_deg(s[:, 3], flight.heading)), label=LABELS[v])
    a.set_ylabel("position error (m)")
    b.set_ylabel("heading error (°)")
    b.set_xlabel("time (s)")
    a.legend(fontsize=8)
    fig.tight_layout()
    return fig


def correction_figure(logs: Mapping[str, np.ndarray]):
    """Each variant's corrections against the truth: their east/north errors (a bias shows as an off-centre cloud),
    horizontal error over time beside the σ that M claims (and the look point's, for the camera networks), and each
    correction's error against the error of the prediction it corrected (below the diagonal: nearer the truth than the
    prediction; on it: as far off, where corrections cut about a prediction too far off lie)."""
    from xview.io.plots import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(3, len(logs), figsize=(3.6 * len(logs), 9.9), squeeze=False)
    for j, (v, log) in enumerate(logs.items()):
        col = log_columns(log)
        ex, ey = col["x_est"] - col["x_true"], col["y_est"] - col["y_true"]
        top, bottom, capture = axes[0, j], axes[1, j], axes[2, j]
        applied = col["applied"] > 0.5
        rejected = ~applied & np.isfinite(col["mahalanobis2"])  # gated out; the rest were not taken (fusion.components)
        untaken = ~applied & ~rejected
        top.scatter(ex[applied], ey[applied], s=6, alpha=0.6, label="applied")
        if rejected.any():
            top.scatter(ex[rejected], ey[rejected], s=6, alpha=0.6, c="tab:red", label="rejected by the gate")
        if untaken.any():
            top.scatter(ex[untaken], ey[untaken], s=6, alpha=0.6, c="0.5", label="not taken (fusion.components)")
        top.plot(np.nanmean(ex), np.nanmean(ey), "k+", ms=14, mew=2, label=f"mean ({np.nanmean(ex):.1f}, {np.nanmean(ey):.1f}) m")
        top.axhline(0, c="0.7", lw=0.8)
        top.axvline(0, c="0.7", lw=0.8)
        top.set_aspect("equal", adjustable="datalim")
        top.set_title(LABELS[v], fontsize=9)
        top.set_xlabel("east error (m)")
        top.set_ylabel("north error (m)")
        top.legend(fontsize=7)
        bottom.plot(col["t"], col["horizontal_m"], lw=0.9, label="horizontal error")
        bottom.plot(col["t"], col["sigma_m"], lw=0.9, label="σ claimed by M")
        if np.isfinite(col["look_x_est"]).any():  # camera networks: where they put the look point, what fusion.position=look_point takes
            bottom.plot(col["t"], col["look_point_m"], lw=0.9, label="look point error")
            bottom.plot(col["t"], col["look_sigma"], lw=0.9, ls="--", label="look point σ")
        bottom.set_xlabel("time (s)")
        bottom.set_ylabel("m")
        bottom.legend(fontsize=7)
        prior, fix = col["prior_m"], col["horizontal_m"]
        capture.scatter(prior[applied], fix[applied], s=6, alpha=0.6, label="applied")
        if rejected.any():
            capture.scatter(prior[rejected], fix[rejected], s=6, alpha=0.6, c="tab:red", label="rejected by the gate")
        top_m = float(np.nanmax(np.r_[prior, fix, 1.0]))
        capture.plot([0.0, top_m], [0.0, top_m], c="0.5", lw=0.8, ls="--", label="as far off as the prediction")
        if untaken.any():
            capture.scatter(prior[untaken], fix[untaken], s=6, alpha=0.6, c="0.5", label="not taken (fusion.components)")
        capture.set_xlabel("the prediction's horizontal error (m)")
        capture.set_ylabel("the correction's horizontal error (m)")
        capture.legend(fontsize=7)
    fig.tight_layout()
    return fig
