"""Figures: trajectory strips and GIFs with the action drawn, error-vs-action curves, and the
paper's Figure-5 grid (rows = methods/controllers, columns = actions 0, 4, ..., 20 toward 90°).

Frames are 64x64 observations; for visibility they are upsampled (nearest neighbour, so pixels
stay honest) before the action is drawn: a red arrow from the pick point to where the picked
link is dragged (pick + displacement, converted with sim.camera), and a dot at the pick.
Matplotlib is used through `Figure` objects (no pyplot global state); PNGs are written atomically.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from ropelab.config import SimConfig
from ropelab.eval.tables import goal_label
from ropelab.sim import camera
from ropelab.utils.io import atomic_write

FIGURE5_STEPS = (0, 4, 8, 12, 16, 20)  # paper Figure 5: a frame every 4 actions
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


def _save_figure(fig: Figure, path: Path) -> Path:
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
    return _save_figure(fig, path)


Curve = tuple[np.ndarray, np.ndarray, np.ndarray]  # mean, low, high per action


def curves_by_goal(curves: Mapping[str, Curve], path: Path, title: str = "") -> Path:
    """One axes: geom error vs action, one line (mean with its 95% CI band) per goal."""
    fig = Figure(figsize=(5.5, 3.5))
    ax = fig.add_subplot()
    for goal, (mean, low, high) in curves.items():
        x = np.arange(len(mean))
        (line,) = ax.plot(x, mean, label=goal_label(goal))
        ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("action")
    ax.set_ylabel("geom error (m)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save_figure(fig, path)


def curves_by_method(curves: Mapping[str, Mapping[str, Curve]], goals: Sequence[str],
                     path: Path) -> Path:
    """One panel per goal; in each, one line (mean, 95% CI band) per method/controller.

    curves: method label -> goal -> (mean, low, high).
    """
    fig = Figure(figsize=(3.2 * len(goals), 3.2))
    axes = fig.subplots(1, len(goals), sharey=True, squeeze=False)[0]
    for ax, goal in zip(axes, goals):
        for label, per_goal in curves.items():
            if goal not in per_goal:
                continue
            mean, low, high = per_goal[goal]
            x = np.arange(len(mean))
            (line,) = ax.plot(x, mean, label=label)
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.15, linewidth=0)
        ax.set_title(goal_label(goal))
        ax.set_xlabel("action")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("geom error (m)")
    axes[-1].legend(fontsize=7)
    return _save_figure(fig, path)


def figure5_grid(rows: Mapping[str, np.ndarray], path: Path,
                 goal_image: np.ndarray | None = None,
                 steps: Sequence[int] = FIGURE5_STEPS) -> Path:
    """The Figure-5 grid: rows = labels, columns = the frames at `steps` (+ the goal).

    rows: label -> frames (A+1, H, W, 3) of the same episode; steps beyond a row's length
    are left blank.
    """
    n_cols = len(steps) + (goal_image is not None)
    fig = Figure(figsize=(1.3 * n_cols, 1.35 * len(rows)))
    axes = fig.subplots(len(rows), n_cols, squeeze=False)
    for r, (label, frames) in enumerate(rows.items()):
        for c, step in enumerate(steps):
            ax = axes[r][c]
            if step < len(frames):
                ax.imshow(frames[step], interpolation="nearest")
            if r == 0:
                ax.set_title(f"action {step}", fontsize=8)
        if goal_image is not None:
            axes[r][-1].imshow(goal_image, interpolation="nearest")
            if r == 0:
                axes[r][-1].set_title("goal", fontsize=8)
        axes[r][0].set_ylabel(label, fontsize=8, rotation=0, ha="right", va="center")
        for ax in axes[r]:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.subplots_adjust(wspace=0.04, hspace=0.06)
    return _save_figure(fig, path)
