"""`ropelab show DIR --out FILE.png`: a contact sheet of data samples and the goal images.

Top: `n` random training transitions, each as o_t (with the action drawn: a dot at the pick
point, an arrow to the commanded target) beside o_{t+1}, like the paper's Figure 4 samples.
Bottom: the four straight-rope goals 0/45/90/135 degrees (the paper's Figure 2), rendered
with the data set's own simulator config. A quick visual check that collection worked.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ropelab.config import SimConfig
from ropelab.data.readers import open_dataset
from ropelab.task import PAPER_GOALS, goal_label, shaped_goals
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write

PAIRS_PER_ROW = 8  # sample pairs per row (16 image columns)
GAP, PAIR_GAP, TITLE = 2, 10, 12  # pixels between the frames of a pair, between pairs, above
GOAL_SCALE = 2  # the goal images, drawn at twice the samples' size
DPI = 100


def _action_pixels(action: np.ndarray, sim: SimConfig, size: int) -> tuple[np.ndarray, ...]:
    """Pick point and drag target of `action` in pixel coordinates (x right, y down)."""
    from ropelab.sim.draw import action_endpoints

    return tuple((uv + 1) * size / 2 - 0.5 for uv in action_endpoints(action, sim))  # centres


def show(root: Path, out_png: Path, n: int = 32, seed: int = 0) -> Path:
    """Write the contact sheet of data set `root` to `out_png`; returns `out_png`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ropelab.sim import goal

    if n <= 0:
        raise UserError(f"number of samples must be positive, got {n}")
    out_png = Path(out_png)
    if out_png.suffix.lower() != ".png":
        raise UserError(f"--out {out_png}: expected a .png file name")
    dataset = open_dataset(root)
    train = dataset.split("train")
    sim = dataset.sim
    rng = np.random.default_rng(seed)
    traj = rng.integers(0, train.n_trajectories, size=n)
    t = rng.integers(0, train.length, size=n)
    frames = train.obs(traj, np.stack([t, t + 1], axis=1))
    actions = train.actions(traj, t)

    # One image of all the panels and one axes over it: a figure of 60-odd axes took seconds
    # to draw, and the report draws one per data set.
    size = train.image_size
    rows, cols = math.ceil(n / PAIRS_PER_ROW), min(n, PAIRS_PER_ROW)
    pair_w = 2 * size + GAP
    width = cols * pair_w + (cols - 1) * PAIR_GAP
    shown = [g for g in shaped_goals() if g in PAPER_GOALS]  # the paper's: one row fits them
    goal_size = GOAL_SCALE * size
    goal_step = max(goal_size + PAIR_GAP, width // len(shown))
    width = max(width, goal_step * len(shown))
    goal_top = rows * (size + TITLE) + TITLE
    canvas = np.full((goal_top + goal_size + 2, width, 3), 255, dtype=np.uint8)
    labels: list[tuple[float, float, str, int]] = []  # x, y, text, font size
    arrows: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for k in range(n):
        r, c = divmod(k, PAIRS_PER_ROW)
        y0 = r * (size + TITLE) + TITLE
        for j in range(2):
            x0 = c * (pair_w + PAIR_GAP) + j * (size + GAP)
            canvas[y0:y0 + size, x0:x0 + size] = frames[k, j]
            labels.append((x0 + size / 2, y0 - 2, f"#{traj[k]} t={t[k] + j}", 5))
            if j == 0:
                (px, py), (tx, ty) = _action_pixels(actions[k], sim, size)
                arrows.append(((x0 + px, y0 + py), (x0 + tx, y0 + ty)))
    for g, name in enumerate(shown):
        x0 = g * goal_step + (goal_step - goal_size) // 2
        image = goal(name, sim).image.repeat(GOAL_SCALE, axis=0).repeat(GOAL_SCALE, axis=1)
        canvas[goal_top:goal_top + goal_size, x0:x0 + goal_size] = image
        labels.append((x0 + goal_size / 2, goal_top - 2, f"goal {goal_label(name)}", 8))

    scale = 1.6  # screen pixels per canvas pixel
    fig = Figure(figsize=(canvas.shape[1] * scale / DPI, (canvas.shape[0] * scale + 40) / DPI),
                 dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, canvas.shape[0] * scale / (canvas.shape[0] * scale + 40)))
    ax.imshow(canvas, interpolation="nearest")
    ax.set_axis_off()
    for x, y, text, fontsize in labels:
        ax.text(x, y, text, fontsize=fontsize, ha="center", va="bottom")
    for (px, py), (tx, ty) in arrows:
        ax.plot(px, py, "o", color="red", markersize=2)
        ax.annotate("", xy=(tx, ty), xytext=(px, py),
                    arrowprops={"arrowstyle": "->", "color": "red", "lw": 0.8})
    ax.set_xlim(-0.5, canvas.shape[1] - 0.5)
    ax.set_ylim(canvas.shape[0] - 0.5, -0.5)
    dr = "with DR" if dataset.manifest["config"]["data"]["dr"] else "no DR"
    counts = dataset.manifest["counts"]["train"]
    fig.suptitle(f"{Path(root).name}: {counts['trajectories']} train trajectories, "
                 f"{counts['transitions']} transitions, {dr}; samples o_t (action in red) "
                 "and o_t+1; goal images", fontsize=8)
    try:
        with atomic_write(out_png, "wb") as f:
            fig.savefig(f, format="png")
    except OSError as e:
        raise UserError(f"cannot write {out_png}: {e.strerror or e}") from None
    return out_png
