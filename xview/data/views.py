"""What the networks see of a flight frame: their training camera's field of view, at their resolution.

Shared by the geolocalizer (xview/geoloc), which feeds flight frames to the networks, and the view check
(xview/evaluation/view_check.py), which measures how each way of bringing a frame down reads.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from xview.errors import ConfigError

#: How a flight frame is brought to the networks' camera resolution (``geoloc.view_interpolation``): ``area``
#: averages the frame's pixels over each network pixel (cv2.INTER_AREA); ``linear`` takes one bilinear sample
#: at each network pixel's centre (cv2.INTER_LINEAR), which the networks read like the renders they learned on
#: (``python -m xview.evaluation.view_check``: the area view reads higher and less tilted).
VIEW_INTERPOLATIONS = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}


def field_of_view_crop(frame: np.ndarray, frame_hfov_deg: float, hfov_deg: float, aspect: float) -> np.ndarray:
    """The centre of a frame (H, W, 3) with the horizontal field of view ``hfov_deg`` and width/height ``aspect``.

    A flight camera films at its own resolution (and may see wider); the
    networks learned on pairs of the dataset camera, so they get the part of
    the frame with that camera's field of view and aspect (then resized to
    their input): the geometry they learned still holds.
    """
    h, w = frame.shape[:2]
    f = 0.5 * w / math.tan(math.radians(frame_hfov_deg) / 2)
    crop_w = 2.0 * f * math.tan(math.radians(hfov_deg) / 2)
    crop_h = crop_w / aspect
    if crop_w > w + 1e-6 or crop_h > h + 1e-6:
        raise ConfigError(
            f"a {frame_hfov_deg}° frame of {w}x{h} px does not contain the networks' field of view ({hfov_deg}°, aspect {aspect:.3f}); widen flight.camera"
        )
    cw, ch = int(round(crop_w)), int(round(crop_h))
    x0, y0 = (w - cw) // 2, (h - ch) // 2
    return frame if (cw, ch) == (w, h) else np.ascontiguousarray(frame[y0 : y0 + ch, x0 : x0 + cw])


def network_view(frame: np.ndarray, frame_camera: dict, network_camera: dict, interpolation: str = "area") -> np.ndarray:
    """What the networks see of a flight frame (H, W, 3): their training camera's field of view and aspect
    (:func:`field_of_view_crop`), at that camera's resolution.

    The networks learned on views rendered at their own resolution; a flight
    camera films finer, and how its frame comes down to that resolution changes
    what the networks read from it (docs/notebook/training.md, "The flight's network
    view"): ``area`` averages the frame's pixels over each network pixel,
    ``linear`` takes a bilinear sample at each network pixel's centre.
    """
    n = network_camera
    flag = view_interpolation_flag(interpolation)
    view = field_of_view_crop(frame, float(frame_camera["hfov_deg"]), float(n["hfov_deg"]), n["width_px"] / n["height_px"])
    size = (int(n["width_px"]), int(n["height_px"]))
    return view if view.shape[1::-1] == size else cv2.resize(view, size, interpolation=flag)


def view_interpolation_flag(interpolation: str) -> int:
    """The cv2 flag of a ``geoloc.view_interpolation``, or a ConfigError naming the key."""
    if interpolation not in VIEW_INTERPOLATIONS:
        raise ConfigError(f"geoloc.view_interpolation={interpolation!r}: use one of {list(VIEW_INTERPOLATIONS)}")
    return VIEW_INTERPOLATIONS[interpolation]
