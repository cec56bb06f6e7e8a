"""One image pixel's size on the table, for the trial figures and the report's table, without matplotlib.

The report (``reproduce``'s parent process) reads it; importing the figures'
module for it would load matplotlib there (about a second before the
workers start).
"""

from __future__ import annotations

import math

from pipeline.units import MM

__all__ = ["pixel_footprint_mm"]


def pixel_footprint_mm(result) -> float:
    """Size of one image pixel on the seam's plane (mm): the finest detail the camera can resolve.

    From the frame's calibrated camera when the result holds it, else from the
    experiment's camera (height over the table and vertical field of view).
    """
    frame = getattr(result, "frame", None)
    if frame is not None and getattr(frame, "camera", None) is not None:
        try:
            value = frame.camera.footprint_m(result.truth.surface_z_m) / MM
            if math.isfinite(value) and value > 0:
                return value
        except (ValueError, AttributeError):
            pass
    camera = result.config.camera
    return 2.0 * camera.height_mm * math.tan(math.radians(camera.fovy_deg) / 2.0) / camera.height
