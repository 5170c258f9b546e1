"""Headless rendering: the renderers of the top camera, and `doctor()`.

The GL backend is chosen by `ropelab.sim.backend` (imported first, before MuJoCo loads);
`choose_backend` is re-exported here for the callers that probe it. Shadows, reflections and the
skybox are switched off per scene and the scene buffer is small, which makes rendering a small
part of collection (docs/benchmarks.md, "Collection", "Figures behind code comments").
"""

from __future__ import annotations

import functools
import os
import sys
import time

from ropelab.sim.backend import choose_backend  # first: MuJoCo reads MUJOCO_GL on import

import mujoco
import numpy as np

from ropelab.config import SimConfig
from ropelab.sim.scene import build_model

__all__ = ["SceneRenderer", "choose_backend", "doctor"]

_OFF_FLAGS = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
              mujoco.mjtRndFlag.mjRND_SKYBOX)
_MAX_GEOMS = 256  # scene buffer: the rope scene has 33 geoms
SHADOW_MAP_PX = 256  # shadow map of a shadow renderer (the hard visuals), texels a side: ~2 mm


def _gl_context_class() -> type:
    """The GLContext class for the chosen backend, imported directly.

    Going through `mujoco.GLContext` would use whatever MUJOCO_GL said when mujoco was first
    imported (GLFW, needing a display, if mujoco was imported before ropelab.sim).
    """
    backend = choose_backend()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


@functools.cache
def _shared_gl_context(pid: int):  # noqa: ARG001 (the cache key)
    """This process's one GL context, which every renderer draws in.

    Why one: on a software GL (Mesa's llvmpipe) a context's first `MjrContext` is a hundred
    times slower than the later ones, and a world makes a renderer per episode
    (docs/benchmarks.md, "Figures behind code comments"). Each renderer draws into its own
    offscreen framebuffer of its own size, so the context's nominal size does not matter.
    Keyed by `pid` so that a forked child never draws in its parent's context (ropelab starts
    its workers with "spawn" anyway).
    """
    return _gl_context_class()(64, 64)


class SceneRenderer:
    """One square offscreen renderer of the camera "top" at one size, fast settings applied.

    A thin version of `mujoco.Renderer` that draws in the process's shared GL context (see
    `_shared_gl_context`, `_gl_context_class`) and owns its MjrContext and a small scene
    buffer. The offscreen buffer is sized to the request (MuJoCo sizes it from the model's
    `vis.global_.offwidth/offheight` at context creation), so any figure size works.
    """

    def __init__(self, model: mujoco.MjModel, size: int, shadows: bool = False) -> None:
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), size)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), size)
        self.size = size
        self._model = model
        self._gl = _shared_gl_context(os.getpid())
        self._gl.make_current()
        # The shadow map is sized when the context is made; only a shadow renderer gets one.
        shadow_px = int(model.vis.quality.shadowsize)
        if shadows:
            model.vis.quality.shadowsize = SHADOW_MAP_PX
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        model.vis.quality.shadowsize = shadow_px
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=_MAX_GEOMS)
        for flag in _OFF_FLAGS:
            self._scene.flags[flag] = 0
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        self._segment: mujoco.MjvScene | None = None  # made on the first `segment`
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = model.camera("top").id
        self._rect = mujoco.MjrRect(0, 0, size, size)
        self._pixels = np.empty((size, size, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """uint8 (size, size, 3) RGB, row 0 at the top of the image (a new array)."""
        self._gl.make_current()
        mujoco.mjv_updateScene(self._model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)  # its own
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return self._pixels[::-1].copy()  # OpenGL's row 0 is the bottom

    def segment(self, data: mujoco.MjData) -> np.ndarray:
        """int64 (size, size): the geom id seen at each pixel, -1 where no geom is (MuJoCo's
        segmentation render: each geom drawn unlit in a colour that encodes its index)."""
        self._gl.make_current()
        if self._segment is None:
            self._segment = mujoco.MjvScene(self._model, maxgeom=_MAX_GEOMS)
            for flag in _OFF_FLAGS:
                self._segment.flags[flag] = 0
            for flag in (mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR):
                self._segment.flags[flag] = 1
        mujoco.mjv_updateScene(self._model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._segment)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        mujoco.mjr_render(self._rect, self._segment, self._context)
        pixels = np.empty((self.size, self.size, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(pixels, None, self._rect, self._context)
        code = pixels[::-1].astype(np.int64)
        index = code[..., 0] + (code[..., 1] << 8) + (code[..., 2] << 16) - 1  # scene geom
        geom_ids = np.full(self._segment.ngeom + 1, -1, dtype=np.int64)  # [-1] = background
        for i in range(self._segment.ngeom):
            g = self._segment.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                geom_ids[i] = g.objid
        return geom_ids[np.where(index < 0, -1, np.minimum(index, self._segment.ngeom))]

    def close(self) -> None:
        """Free this renderer's GL resources (idempotent); the shared context stays."""
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl = None


def doctor() -> dict:
    """Backend, versions, and whether (and how fast) a 64x64 rope render works here."""
    import gymnasium

    report: dict = {
        "backend": choose_backend(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "python": sys.version.split()[0],
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
    }
    try:
        model = build_model(SimConfig())
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer = SceneRenderer(model, 64)
        image = renderer.render(data)  # the first frame pays for shader compilation
        n = 20
        start = time.perf_counter()
        for _ in range(n):
            image = renderer.render(data)
        ms = (time.perf_counter() - start) / n * 1e3
        renderer.close()
        report["render_ok"] = bool(image.shape == (64, 64, 3) and image.max() > 0)
        report["render_ms_64"] = round(ms, 3)
    except Exception as e:  # doctor reports any failure instead of raising
        report["render_ok"] = False
        report["render_error"] = f"{type(e).__name__}: {e}"
    return report
