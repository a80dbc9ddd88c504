"""Which model classes fill each checkpoint slot of evaluate.py and simulate_flight.py.

A slot is a row of the paper's tables: the paper's network, or xview's
rotation-aware one trained for the same role.
"""

from __future__ import annotations

from xview.models.camera import CameraHybrid, CameraRegression
from xview.models.camera_polar import CameraPolarHybrid, CameraPolarRegression
from xview.models.scene import SceneModel
from xview.models.scene_polar import ScenePolar

SLOT_CLASSES = {
    "hybrid_ckpt": (CameraHybrid, CameraPolarHybrid),
    "regression_ckpt": (CameraRegression, CameraPolarRegression),
    "scene_ckpt": (SceneModel, ScenePolar),
}
