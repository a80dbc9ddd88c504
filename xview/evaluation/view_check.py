"""Does a flight's network view read like the renders the networks learned on? ``python -m xview.evaluation.view_check``.

The networks learned on views rendered at their own camera's resolution; a
flight films finer, and ``geoloc.view_interpolation`` says how each frame comes
down to that resolution (:func:`xview.data.views.network_view`). For frames of a
flight this renders the networks' own camera at the frame's true pose, as the
dataset was rendered, and runs a camera network on that render and on the
flight frame brought down by each interpolation, each against the satellite
crop centred on the true look point (the pairs it was trained on). The table
gives, per view, the signed mean errors of altitude and tilt (a bias there is a
view the network reads differently), their spread, and the mean heading and
look point errors:

    python -m xview.evaluation.view_check --flight data/cpu/flights/paper_val --ckpt outputs/results/train_camera_hybrid/checkpoints/epoch_020.ckpt

Choose on a validation flight (a seen city), never on the test city's.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from xview import geometry as G
from xview.data.views import VIEW_INTERPOLATIONS, network_view
from xview.errors import DataNotFoundError, UserError
from xview.io import command_line, markdown_table, print_or_write, read_image, read_json
from xview.sim.generate import with_added_defaults

#: The view rendered at the networks' own resolution, as the dataset's pairs were: the reference row.
RENDERED = "rendered at the networks' resolution (as the dataset)"


def render_settings(flight_dir: Path) -> dict:
    """The dataset's ``render`` settings (flat, antialias, noise_std, supersample) from the manifest two folders above a flight."""
    manifest = flight_dir.parent.parent / "manifest.json"
    if not manifest.exists():
        raise DataNotFoundError(f"{manifest}: no dataset manifest above the flight {flight_dir}; the check renders the networks' views as that dataset did")
    return dict(with_added_defaults(read_json(manifest)["config"])["render"])  # a dataset made before render.supersample reads as 1


def view_errors(flight_dir: str | Path, ckpt: str | Path, every: int = 80, first: int = 100, seed: int = 0) -> dict[str, dict[str, float]]:
    """The camera network's errors on each view of every ``every``-th frame from ``first`` (see the module's doc).

    Returns ``{view: {frames, altitude_bias_m, altitude_std_m, tilt_bias_deg, tilt_std_deg, heading_deg, look_point_m}}``,
    the views being :data:`RENDERED` and ``flight frame, <interpolation>`` for each of :data:`VIEW_INTERPOLATIONS`.
    """
    from xview.fusion.flight import load_flight, loader_from_checkpoint
    from xview.models.base import load_checkpoint
    from xview.models.metrics import pair_errors
    from xview.models.slots import SLOT_CLASSES
    from xview.sim.render import Camera, Renderer
    from xview.sim.world import World

    if every < 1 or first < 0:
        raise UserError(f"--every={every}, --first={first}: need every >= 1 and first >= 0")
    flight = load_flight(flight_dir)
    frames = range(first, len(flight.t), every)
    if not len(frames):
        raise UserError(f"{flight.folder} has {len(flight.t)} frames: none from --first={first}")
    model = load_checkpoint(ckpt, SLOT_CLASSES["hybrid_ckpt"] + SLOT_CLASSES["regression_ckpt"], "--ckpt").eval()
    loader = loader_from_checkpoint(ckpt)
    render = render_settings(flight.folder)
    cam, sat = flight.meta["network_camera"], flight.meta["satellite"]
    renderer = Renderer(
        World.load((flight.folder / flight.meta["world"]).resolve()),
        Camera(float(cam["hfov_deg"]), int(cam["width_px"]), int(cam["height_px"])),
        flat=bool(render["flat"]),
        antialias=bool(render["antialias"]),
        supersample=render["supersample"],
    )
    rng = np.random.default_rng(seed)
    est: dict[str, list[torch.Tensor]] = {}
    for i in frames:
        p, heading, tilt = flight.positions[i], float(flight.heading[i]), float(flight.tilt[i])
        crop, _ = renderer.satellite(G.ground_point(p, heading, tilt), float(sat["side_m"]), int(sat["size_px"]))
        frame = read_image(flight.frames[i])
        views = {RENDERED: renderer.uav(p, heading, tilt, noise_std=float(render["noise_std"]), rng=rng)[0]}
        views |= {f"flight frame, {k}": network_view(frame, flight.meta["camera"], cam, k) for k in VIEW_INTERPOLATIONS}
        with torch.no_grad():
            uav = torch.stack([loader.tensor(v) for v in views.values()])
            rel, h, t = model.pose(model(uav, loader.tensor(crop)[None].expand(len(views), -1, -1, -1)))
        for j, n in enumerate(views):
            est.setdefault(n, []).append(torch.cat([rel[j].double(), h[j : j + 1].double(), t[j : j + 1].double()]))
    # The labels of crops centred on the true look point (DESIGN §2), and the project's pair errors (Table I's, and the look point's).
    idx = np.asarray(frames)
    heading, tilt = torch.as_tensor(flight.heading[idx], dtype=torch.float64), torch.as_tensor(flight.tilt[idx], dtype=torch.float64)
    rel = G.relative_position(torch.as_tensor(flight.positions[idx, 2], dtype=torch.float64), heading, tilt)
    out = {}
    for n, rows in est.items():
        e = torch.stack(rows)
        errs = pair_errors(e[:, :3], rel, e[:, 3], heading, e[:, 4], tilt)
        dz, dt = errs["vertical_bias_m"], errs["tilt_bias_deg"]
        out[n] = {
            "frames": len(e),
            "altitude_bias_m": float(dz.mean()),
            "altitude_std_m": float(dz.std(unbiased=False)),
            "tilt_bias_deg": float(dt.mean()),
            "tilt_std_deg": float(dt.std(unbiased=False)),
            "heading_deg": float(errs["heading_deg"].mean()),
            "look_point_m": float(errs["look_point_m"].mean()),
        }
    return out


def markdown(errors: dict[str, dict[str, float]], command: str) -> str:
    header = ["the network's view", "frames", "altitude bias (σ)", "tilt bias (σ)", "heading", "look point"]
    rows = [
        [
            n,
            e["frames"],
            f"{e['altitude_bias_m']:+.2f} m ({e['altitude_std_m']:.2f})",
            f"{e['tilt_bias_deg']:+.2f}° ({e['tilt_std_deg']:.2f})",
            f"{e['heading_deg']:.2f}°",
            f"{e['look_point_m']:.2f} m",
        ]
        for n, e in errors.items()
    ]
    return "\n".join([f"Generated by `{command}`.", "", markdown_table(header, rows)]) + "\n"


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(prog="python -m xview.evaluation.view_check", description=__doc__.split("\n\n")[0])
    p.add_argument("--flight", type=Path, required=True, help="a flight folder (python -m xview.sim.flight), e.g. data/cpu/flights/paper_val")
    p.add_argument("--ckpt", type=Path, required=True, help="a camera network checkpoint (model=camera_hybrid or camera_regression)")
    p.add_argument("--every", type=int, default=80, help="every how many frames (default 80: from frame 100, 49 of the paper flight's 4000)")
    p.add_argument("--first", type=int, default=100, help="the first frame checked")
    p.add_argument("--out", type=Path, default=None, help="write the markdown here (default: print it)")
    args = p.parse_args(argv)
    return print_or_write(
        markdown(view_errors(args.flight, args.ckpt, args.every, args.first), command_line("python -m xview.evaluation.view_check", argv)), args.out
    )


if __name__ == "__main__":
    from xview.cli import run_task

    run_task(lambda _: main(), None, None)
