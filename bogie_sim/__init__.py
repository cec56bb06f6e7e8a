"""bogie-sim: a MuJoCo testbed for camera-based weld seam detection on bogie side frames."""

import os

# Offscreen rendering on a machine without a display: EGL (Mesa llvmpipe on CPU).
# Must be set before mujoco is first imported; a user's own choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
