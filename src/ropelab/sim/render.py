"""Headless rendering: choose the GL backend, own the renderers, and `doctor()`.

MuJoCo reads `MUJOCO_GL` once, when `mujoco` is first imported, so `choose_backend()` runs on
import of `ropelab.sim` (this module is imported before anything that imports mujoco):

1. `MUJOCO_GL` already set: respected as is.
2. else EGL, if a throw-away subprocess can create an EGL context within a timeout (Mesa's
   EGL renders on the CPU without a GPU or a display);
3. else OSMesa, with one warning.

The probe runs in a subprocess so that a broken driver can never hang or crash the caller;
the choice is written to `os.environ`, so worker processes (spawned) inherit it and skip the
probe. `LP_NUM_THREADS=0` is set too (unless set): Mesa's llvmpipe then rasterises in the
calling thread, which is faster for tiny images and does not oversubscribe cores when one
renderer runs per worker; with the scene settings below and in scene.py it makes rendering a
small part of collection (docs/benchmarks.md, "Collection", "Figures behind code comments").
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import warnings

_PROBE_TIMEOUT_S = 30.0  # a healthy EGL start takes < 2 s; anything slower counts as broken
_PROBE = (
    "import os; os.environ['MUJOCO_GL'] = 'egl'; import mujoco; "
    "c = mujoco.GLContext(8, 8); c.make_current(); c.free()"
)
_chosen: str | None = None


def choose_backend() -> str:
    """The GL backend for MuJoCo ('egl', 'osmesa', or the user's MUJOCO_GL); sets the env."""
    global _chosen
    if _chosen is not None:
        return _chosen
    os.environ.setdefault("LP_NUM_THREADS", "0")
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        backend = "egl" if _egl_works() else "osmesa"
        if backend == "osmesa":
            warnings.warn("ropelab: EGL is not usable here; rendering with OSMesa (slower). "
                          "Install libegl1 and libgl1-mesa-dri for EGL.", stacklevel=2)
        os.environ["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    _chosen = backend
    return backend


def _egl_works() -> bool:
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True,
                             timeout=_PROBE_TIMEOUT_S, env={**os.environ, "MUJOCO_GL": "egl"})
    except (subprocess.TimeoutExpired, OSError):
        return False
    return res.returncode == 0


choose_backend()

import mujoco  # noqa: E402  (after choose_backend: MuJoCo reads MUJOCO_GL on import)
import numpy as np  # noqa: E402

_OFF_FLAGS = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
              mujoco.mjtRndFlag.mjRND_SKYBOX)
_MAX_GEOMS = 256  # scene buffer: the rope scene has 30 geoms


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


class SceneRenderer:
    """One square offscreen renderer of the camera "top" at one size, fast settings applied.

    A thin version of `mujoco.Renderer` that owns its GL context (see `_gl_context_class`) and
    a small scene buffer. The offscreen buffer is sized to the request (MuJoCo sizes it from
    the model's `vis.global_.offwidth/offheight` at context creation), so any figure size works.
    """

    def __init__(self, model: mujoco.MjModel, size: int) -> None:
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), size)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), size)
        self.size = size
        self._model = model
        self._gl = _gl_context_class()(size, size)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=_MAX_GEOMS)
        for flag in _OFF_FLAGS:
            self._scene.flags[flag] = 0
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
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return self._pixels[::-1].copy()  # OpenGL's row 0 is the bottom

    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None


def doctor() -> dict:
    """Backend, versions, and whether (and how fast) a 64x64 rope render works here."""
    import gymnasium

    from ropelab.config import SimConfig
    from ropelab.sim.scene import build_model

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
