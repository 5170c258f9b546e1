"""The GL backend for headless MuJoCo, chosen before `mujoco` is first imported.

MuJoCo reads `MUJOCO_GL` once, when `mujoco` is first imported, so `choose_backend()` runs on
import of this module, which every module of `ropelab.sim` that needs MuJoCo imports first:

1. `MUJOCO_GL` already set: respected as is.
2. else EGL, if a throw-away subprocess can create an EGL context within a timeout (Mesa's
   EGL renders on the CPU without a GPU or a display);
3. else OSMesa, with one warning.

The probe runs in a subprocess so that a broken driver can never hang or crash the caller;
the choice is written to `os.environ`, so worker processes (spawned) inherit it and skip the
probe. `LP_NUM_THREADS=0` is set too (unless set): Mesa's llvmpipe then rasterises in the
calling thread, which is faster for tiny images and does not oversubscribe cores when one
renderer runs per worker (render.py and scene.py hold the other speed settings).

It imports nothing of MuJoCo or of ropelab, so both the scene (scene.py) and the renderers
(render.py) can import it first without importing each other.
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
