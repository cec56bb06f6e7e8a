"""Offscreen renderers kept between scenes: the GL context outlives the trial that made it.

Making a ``mujoco.Renderer`` costs far more than a frame (about 0.5 s on a
software GL: EGL context, multisampled offscreen buffers, shadow maps, every
texture and mesh uploaded), and compiling a scene costs about 10 ms. So a
trial compiles its scene afresh (a fresh model is the same model bytes for
the same config and seed, whatever ran before), and the rendering context is
taken over from the previous trial of this thread: only the textures, meshes
and height fields of the new model are uploaded in place
(``mjr_uploadTexture``, ``mjr_uploadMesh``, ``mjr_uploadHField``). Materials,
lights and cameras are read from the model at every ``mjv_updateScene``, so
they need nothing. A model whose context would be laid out differently
(another count of textures or meshes, offscreen size, shadow map size,
multisampling) gets a new renderer.

Renderers are kept per thread (a GL context is current in one thread) and
per image size, at most :data:`MAX_IDLE` idle ones per thread.
"""

from __future__ import annotations

import atexit
import threading

import mujoco
import numpy as np

__all__ = ["ReusableRenderer", "take", "give_back", "free_idle", "context_layout", "MAX_IDLE"]

# Idle renderers kept per thread: a sweep renders one size, a test session a few.
MAX_IDLE = 2

_local = threading.local()
_all_idle: list[list] = []  # every thread's idle list, for free_idle at exit


def context_layout(model: mujoco.MjModel) -> tuple:
    """What ``mjr_makeContext`` and ``mjv_makeScene`` size from a model: equal layouts share a renderer."""
    glob, quality = model.vis.global_, model.vis.quality
    return (model.ntex, model.nmesh, model.nhfield, model.nskin, model.nflex, int(model.skin_vertnum.sum()),
            int(glob.offwidth), int(glob.offheight), int(quality.offsamples), int(quality.shadowsize),
            int(quality.numslices), int(quality.numstacks), int(quality.numquads))


class ReusableRenderer(mujoco.Renderer):
    """A ``mujoco.Renderer`` that can be bound to another model of the same :func:`context_layout`.

    It sets the attributes that ``mujoco.Renderer`` (4.0) renders from,
    ``_model`` (depth range, camera names), and keeps its ``_scene`` and
    ``_mjr_context``; tests/test_render.py checks that a rebound renderer
    gives the same bytes as a fresh one.
    """

    def __init__(self, model: mujoco.MjModel, height: int, width: int) -> None:
        super().__init__(model, height=height, width=width)
        self.layout = context_layout(model)

    def bind(self, model: mujoco.MjModel) -> None:
        """Render ``model`` from now on: upload its textures, meshes and height fields into this context."""
        if model is self._model:
            return
        if context_layout(model) != self.layout:
            raise ValueError("bind: the model's rendering context is laid out differently; make a new renderer")
        if self._gl_context:
            self._gl_context.make_current()
        for texture in range(model.ntex):
            mujoco.mjr_uploadTexture(model, self._mjr_context, texture)
        for mesh in range(model.nmesh):
            mujoco.mjr_uploadMesh(model, self._mjr_context, mesh)
        for field in range(model.nhfield):
            mujoco.mjr_uploadHField(model, self._mjr_context, field)
        self._model = model

    def segmentation_and_depth(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's segmentation and depth passes from one frame drawn: the arrays ``render()`` gives in each mode.

        ``mujoco.Renderer`` draws both with the same flags (segmented, in ID
        colours), so the depth buffer behind its segmentation image is the
        depth pass's: it is read with it (``mjr_readPixels`` of the same
        frame) instead of drawing the scene once more (a 1280x960 canvas on
        the CPU renderer: about 0.15 s). The depth is linearised as
        ``render()`` does it (reversed Z, float64, then float32);
        tests/test_render.py checks both against two ``render()`` calls.
        """
        self.enable_segmentation_rendering()
        try:
            segmentation = self.render()
        finally:
            self.disable_segmentation_rendering()
        if self._gl_context:
            self._gl_context.make_current()
        depth = np.empty((self._height, self._width), np.float32)
        mujoco.mjr_readPixels(None, depth, self._rect, self._mjr_context)
        extent = self._model.stat.extent
        zfar = np.float32(self._model.vis.map.zfar * extent)
        znear = np.float32(self._model.vis.map.znear * extent)
        window = depth.astype(np.float64)
        if self._scene.camera[0].orthographic:
            metric = zfar - window * (zfar - znear)
        else:
            c_coef = np.float32(-0.5) * (-(zfar + znear) / (zfar - znear)) - np.float32(0.5)
            d_coef = np.float32(-0.5) * (-(np.float32(2) * zfar * znear) / (zfar - znear))
            metric = d_coef / (window + c_coef)
        depth[:] = metric.astype(np.float32)
        if self._gl_context:  # EGL and OSMesa images come bottom row first, as render() flips them
            depth[:] = np.flipud(depth)
        return segmentation, depth


def _idle() -> list:
    idle = getattr(_local, "idle", None)
    if idle is None:
        idle = _local.idle = []
        _all_idle.append(idle)
    return idle


def take(model: mujoco.MjModel, width: int, height: int) -> ReusableRenderer:
    """A renderer of ``width x height`` bound to ``model``: an idle one of this thread when one fits, else new."""
    idle, layout = _idle(), context_layout(model)
    for index, renderer in enumerate(idle):
        if (renderer.width, renderer.height) == (width, height) and renderer.layout == layout:
            del idle[index]
            renderer.bind(model)
            return renderer
    return ReusableRenderer(model, height=height, width=width)


def give_back(renderer: mujoco.Renderer) -> None:
    """Keep ``renderer`` for the next scene of this thread; the oldest idle one beyond :data:`MAX_IDLE` is freed."""
    if not isinstance(renderer, ReusableRenderer):
        renderer.close()
        return
    idle = _idle()
    idle.append(renderer)
    while len(idle) > MAX_IDLE:
        idle.pop(0).close()


def free_idle() -> None:
    """Free this thread's idle renderers (their GL contexts) now."""
    idle = _idle()
    while idle:
        idle.pop().close()


@atexit.register
def _free_all() -> None:
    # Contexts freed in order before the interpreter tears the EGL display down.
    for idle in _all_idle:
        while idle:
            try:
                idle.pop().close()
            except Exception:  # noqa: BLE001: at exit, a context another thread made may not bind here
                pass
