"""Figures of an evaluation: error-vs-action curves and the paper's Figure-5 grid (rows =
methods/controllers, columns = actions 0, 4, ..., 20 toward the 90° goal).

Frames of single episodes (strips, GIFs) are drawn by `ropelab.sim.draw`; these are the plots
across episodes and methods. Matplotlib is used through `Figure` objects (no pyplot global
state); PNGs are written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ropelab.eval.tables import goal_label
from ropelab.sim.draw import save_figure
from ropelab.utils.images import image_grid, tile_centres

FIGURE5_STEPS = (0, 4, 8, 12, 16, 20)  # paper Figure 5: a frame every 4 actions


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
    return save_figure(fig, path)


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
    return save_figure(fig, path)


def figure5_grid(rows: Mapping[str, np.ndarray], path: Path,
                 goal_image: np.ndarray | None = None,
                 steps: Sequence[int] = FIGURE5_STEPS) -> Path:
    """The Figure-5 grid: rows = labels, columns = the frames at `steps` (+ the goal).

    rows: label -> frames (A+1, H, W, 3) of the same episode; steps beyond a row's length
    are left blank.
    """
    # One image of all the frames and one axes over it (a figure of an axes per frame took
    # about a second to draw); a step beyond a row's frames is left white.
    columns = [f"action {step}" for step in steps] + ["goal"] * (goal_image is not None)
    size = next(iter(rows.values())).shape[1]
    blank = np.full((size, size, 3), 255, dtype=np.uint8)
    canvas = image_grid([np.stack([frames[s] if s < len(frames) else blank for s in steps]
                                  + [goal_image] * (goal_image is not None))
                         for frames in rows.values()])
    fig = Figure(figsize=(1.3 * len(columns), 1.35 * len(rows)))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(canvas, interpolation="nearest")
    ax.set_xticks(tile_centres(len(columns), size), columns, fontsize=8)
    ax.set_yticks(tile_centres(len(rows), size), list(rows), fontsize=8)
    ax.tick_params(length=0, top=True, labeltop=True, bottom=False, labelbottom=False)
    for spine in ax.spines.values():
        spine.set_visible(False)
    return save_figure(fig, path)
