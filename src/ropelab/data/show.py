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
PANEL_IN = 0.8  # inches per image panel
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

    rows = math.ceil(n / PAIRS_PER_ROW)
    cols = 2 * min(n, PAIRS_PER_ROW)
    fig = Figure(figsize=(cols * PANEL_IN, (rows + 1.6) * PANEL_IN * 1.25), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.9, wspace=0.05, hspace=0.35)
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[1] * rows + [1.6])
    size = train.image_size
    for k in range(n):
        r, c = divmod(k, PAIRS_PER_ROW)
        for j in range(2):
            ax = fig.add_subplot(grid[r, 2 * c + j])
            ax.imshow(frames[k, j], interpolation="nearest")
            ax.set_axis_off()
            ax.set_title(f"#{traj[k]} t={t[k] + j}", fontsize=5)
            if j == 0:
                (px, py), (tx, ty) = _action_pixels(actions[k], sim, size)
                ax.plot(px, py, "o", color="red", markersize=2)
                ax.annotate("", xy=(tx, ty), xytext=(px, py),
                            arrowprops={"arrowstyle": "->", "color": "red", "lw": 0.8})
                ax.set_xlim(-0.5, size - 0.5)
                ax.set_ylim(size - 0.5, -0.5)
    shown = [g for g in shaped_goals() if g in PAPER_GOALS]  # the paper's: one row fits them
    span = cols // len(shown)
    for g, name in enumerate(shown):
        ax = fig.add_subplot(grid[rows, g * span:(g + 1) * span])
        ax.imshow(goal(name, sim).image, interpolation="nearest")
        ax.set_axis_off()
        ax.set_title(f"goal {goal_label(name)}", fontsize=8)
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
