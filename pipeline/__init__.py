"""Seam detection and weld path planning on camera images (no simulator imports).

>>> import pipeline
>>> detection = pipeline.detect(rgb)                  # doctest: +SKIP
>>> path = pipeline.plan(detection.seams[0], camera, plane_z_m=0.01)  # doctest: +SKIP
"""

from .camera import CameraFileError, CameraModel
from .debug import save_debug
from .detect import detect
from .evaluate import evaluate_seam
from .io import ImageReadError, read_image
from .methods import available_methods, register_method
from .methods.classic import OtsuParams, RoiThresholdParams
from .methods.paper import PaperParams
from .methods.robust import RobustParams
from .planner import WeldPath, plan
from .types import Detection, Seam

__all__ = [
    "CameraFileError",
    "CameraModel",
    "Detection",
    "ImageReadError",
    "OtsuParams",
    "PaperParams",
    "RoiThresholdParams",
    "RobustParams",
    "Seam",
    "WeldPath",
    "available_methods",
    "detect",
    "evaluate_seam",
    "plan",
    "read_image",
    "register_method",
    "save_debug",
]
