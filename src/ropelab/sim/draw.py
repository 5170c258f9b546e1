"""Drawing rope episodes: frames with the pick-and-drag drawn on them, strips, GIFs, plots.

Both `ropelab plan` (one planned episode) and `ropelab eval` (an example episode per goal)
draw episodes, so the drawing lives here, below both. Frames are 64x64 observations; for
visibility they are upsampled (nearest neighbour, so pixels stay honest) before the action is
drawn: a red arrow from the pick point to where the picked link is dragged (pick +
displacement, converted with sim.camera), and a dot at the pick. Matplotlib is used through
`Figure` objects (no pyplot global state); images are written atomically.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from ropelab.config import SimConfig
from ropelab.sim import camera
from ropelab.utils.io import atomic_write

ARROW_RGB = (230, 20, 20)
GOAL_BORDER_RGB = (255, 200, 0)  # amber: stands out on the green table


def upsample(image: np.ndarray, size: int) -> Image.Image:
    """uint8 HWC -> PIL image of size x size, nearest neighbour."""
    return Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).resize(
        (size, size), Image.Resampling.NEAREST)


def action_endpoints(action: np.ndarray, sim: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image (u, v) of the pick point and of the drag target of `action`."""
    pick = np.asarray(action[:2], dtype=np.float64)
    target_xy = camera.image_to_world(pick, sim) + camera.displacement_to_world(action[2:], sim)
    return pick, camera.world_to_image(target_xy, sim)


def draw_action(im: Image.Image, action: np.ndarray, sim: SimConfig) -> Image.Image:
    """A copy of `im` with the pick-and-drag `action` drawn as an arrow."""
    im = im.convert("RGB").copy()
    size = im.size[0]
    pick, target = action_endpoints(action, sim)
    p = (pick + 1) * size / 2
    q = (target + 1) * size / 2
    draw = ImageDraw.Draw(im)
    width = max(1, size // 96)
    draw.line([tuple(p), tuple(q)], fill=ARROW_RGB, width=width)
    d = q - p
    length = float(np.hypot(*d))
    if length > 1e-6:
        head = min(size / 16, 0.5 * length + size / 64)
        u = d / length
        n = np.array([-u[1], u[0]])
        tip = [tuple(q), tuple(q - head * u + 0.5 * head * n), tuple(q - head * u - 0.5 * head * n)]
        draw.polygon(tip, fill=ARROW_RGB)
    r = max(2, size // 48)
    draw.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], outline=ARROW_RGB, width=width)
    return im


def annotated_frames(frames: np.ndarray, actions: Sequence[np.ndarray] | None, sim: SimConfig,
                     size: int = 256) -> list[Image.Image]:
    """Upsampled frames; frame t shows action t (the one executed from it), if any."""
    out = []
    for t, frame in enumerate(frames):
        im = upsample(frame, size)
        if actions is not None and t < len(actions):
            im = draw_action(im, np.asarray(actions[t]), sim)
        out.append(im)
    return out


def strip(frames: np.ndarray, actions: Sequence[np.ndarray] | None, sim: SimConfig,
          goal_image: np.ndarray | None = None, size: int = 128, gap: int = 4) -> np.ndarray:
    """One row: the annotated frames, then the goal image with an amber border (if given)."""
    ims = annotated_frames(frames, actions, sim, size)
    if goal_image is not None:
        goal = upsample(goal_image, size)
        ImageDraw.Draw(goal).rectangle([0, 0, size - 1, size - 1], outline=GOAL_BORDER_RGB,
                                       width=max(2, size // 32))
        ims.append(goal)
    canvas = Image.new("RGB", (len(ims) * (size + gap) - gap, size), (255, 255, 255))
    for i, im in enumerate(ims):
        canvas.paste(im, (i * (size + gap), 0))
    return np.asarray(canvas)


def save_png(image: np.ndarray | Image.Image, path: Path) -> Path:
    """Write an image as PNG atomically."""
    im = image if isinstance(image, Image.Image) else Image.fromarray(image)
    with atomic_write(path) as f:
        im.save(f, "PNG")
    return Path(path)


def save_gif(frames: np.ndarray, actions: Sequence[np.ndarray] | None, sim: SimConfig,
             path: Path, size: int = 256, frame_ms: int = 500) -> Path:
    """An animated GIF of the annotated frames (loops forever), written atomically."""
    ims = annotated_frames(frames, actions, sim, size)
    buf = io.BytesIO()
    ims[0].save(buf, "GIF", save_all=True, append_images=ims[1:], duration=frame_ms, loop=0)
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return Path(path)


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a matplotlib figure as PNG atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return Path(path)


def error_plot(errors: Sequence[float], path: Path, title: str = "") -> Path:
    """A small plot of geom error vs action for one episode."""
    fig = Figure(figsize=(4, 2.6))
    ax = fig.add_subplot()
    ax.plot(range(len(errors)), errors, marker="o", ms=3)
    ax.set_xlabel("action")
    ax.set_ylabel("geom error (m)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
