"""ropelab.sim — the MuJoCo rope world (CFM's rope_dr scene, docs/paper.md).

Axis convention (the one place it is documented in code; `camera.py` does the conversions):

- World frame = MuJoCo's: the table is the plane z = 0, centred at the origin, walls at
  x, y = +-SimConfig.table_half_m; the camera "top" sits at (0, 0, camera_height_m) and looks
  straight down -z. **Image right is world +x, image down is world -y** (image up is +y).
- Images are uint8 (H, W, 3) RGB, row 0 at the top.
- Normalised image coordinates (u, v) in [-1, 1]: u runs left (-1) to right (+1) along
  columns, v runs top (-1) to bottom (+1) along rows; the centre of pixel (row r, column c)
  of a W x H image is u = (2c + 1) / W - 1, v = (2r + 1) / H - 1.
- Action a = (u, v, dx, dy), float32 in [-1, 1]: pick at (u, v); drag by (dx, dy) in the
  same image axes times SimConfig.drag_scale_m, i.e. by (dx, -dy) * drag_scale_m in the world.
  So +dx moves the picked link rightwards in the image, +dy downwards.
- Links: (25, 2) world x, y in metres, link 0 to link 24.
- Angles (goals): from image right, counter-clockwise as seen in the image (world +x towards +y).

Importing this package is cheap: the names below load on first use (PEP 562), so that numpy
helpers (`camera`, `actions`, `draw`) come without MuJoCo; the modules that need MuJoCo
(`world`, `scene`, `render`, `randomize`) import `backend` first, which chooses the GL backend
before MuJoCo loads. The gymnasium environment `ropelab/Rope-v0` is registered by `import ropelab`
(`sim.env`).
"""

import importlib
from typing import Any

_EXPORTS = {"RopeWorld": "ropelab.sim.world", "RopeEnv": "ropelab.sim.env",
            "goal": "ropelab.sim.goals", "Goal": "ropelab.sim.goals",
            "rope_mask": "ropelab.task", "sample_actions": "ropelab.sim.actions"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'ropelab.sim' has no attribute {name!r}")
