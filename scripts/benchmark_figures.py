"""Draw the benchmark's goal and visuals figures for docs/evaluation.md.

    PYTHONPATH=src python scripts/benchmark_figures.py [--out docs/figures]

writes `shape-goals.png` (every goal of the `shapes` set: its 64x64 goal image, nearest-
upsampled, over a 256 px render of the same state, and its name) and `hard-visuals.png`
(start states under the hard visuals, seeds 0-5: the 64x64 observation, CFM's threshold mask
of it, and the simulator's segmentation of the rope that the picks are drawn on), and prints
the shape goals' table of docs/evaluation.md, "Shape goals" (laid, settled, margin, pixels).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from ropelab.config import RandomizationConfig, SimConfig
from ropelab.sim import RopeWorld, goal
from ropelab.sim.draw import save_png, upsample
from ropelab.task import GOAL_SETS, GOALS, SHAPES_SET, geom_error, rope_mask

TILE_PX = 128  # each panel
LABEL_PX = 16  # a row of text under each column
GAP_PX = 4
HARD_SEEDS = range(6)
SETTLE_STEPS = 200  # 0.4 s of free physics from the goal state (tests/sim/test_shapes.py)


def _grid(columns: list[list[Image.Image]], labels: list[str]) -> Image.Image:
    """Columns of equal tiles, each with its label below, on white."""
    rows = len(columns[0])
    width = len(columns) * (TILE_PX + GAP_PX) - GAP_PX
    height = rows * (TILE_PX + GAP_PX) + LABEL_PX
    canvas = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for c, (tiles, label) in enumerate(zip(columns, labels)):
        x = c * (TILE_PX + GAP_PX)
        for r, tile in enumerate(tiles):
            canvas.paste(tile.resize((TILE_PX, TILE_PX), Image.Resampling.LANCZOS)
                         if tile.size[0] > TILE_PX else tile, (x, r * (TILE_PX + GAP_PX)))
        draw.text((x + 4, rows * (TILE_PX + GAP_PX)), label, fill=(0, 0, 0))
    return canvas


def shape_goals_figure(out: Path) -> Path:
    """The shape goals: 64x64 image over a larger render, per goal."""
    names = GOAL_SETS[SHAPES_SET]
    world = RopeWorld()
    try:
        columns = []
        for name in names:
            g = goal(name)
            world.set_state(np.asarray(g.state))
            columns.append([upsample(g.image, TILE_PX), Image.fromarray(world.render(256))])
    finally:
        world.close()
    return save_png(_grid(columns, list(names)), out / "shape-goals.png")


def hard_visuals_figure(out: Path) -> Path:
    """Hard starts: observation, threshold mask, rope segmentation."""
    world = RopeWorld(randomization=RandomizationConfig(level="hard"))
    try:
        columns, labels = [], []
        for seed in HARD_SEEDS:
            world.reset(np.random.default_rng(seed))
            image = world.render()
            masks = [rope_mask(image), world.rope_pixels()]
            columns.append([upsample(image, TILE_PX)] +
                           [upsample(np.repeat(m[..., None], 3, axis=2).astype(np.uint8) * 255,
                                     TILE_PX) for m in masks])
            labels.append(f"seed {seed}, {len(world.dr_params()['distractors'])} distractors")
    finally:
        world.close()
    return save_png(_grid(columns, labels), out / "hard-visuals.png")


def shape_table() -> str:
    """The markdown table of how closely each shape goal is laid, at rest and in view."""
    sim = SimConfig()
    rows = ["| goal | laid (mm) | settled (mm) | margin (cm) | pixels |", "|---|---|---|---|---|"]
    world = RopeWorld(sim)
    try:
        for name in GOAL_SETS[SHAPES_SET]:
            g = goal(name, sim)
            laid = geom_error(g.links, GOALS.get(name).obj(sim.n_links, sim.link_spacing_m))
            world.set_state(np.asarray(g.state))
            pixels = int(world.rope_pixels().sum())
            mujoco.mj_step(world.model, world.data, SETTLE_STEPS)
            settled = geom_error(world.links(), g.links)
            margin = sim.table_half_m - float(np.abs(g.links).max())
            rows.append(f"| `{name}` | {laid * 1e3:.1f} | {settled * 1e3:.2f} | "
                        f"{margin * 1e2:.1f} | {pixels} |")
    finally:
        world.close()
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args()
    for path in (shape_goals_figure(args.out), hard_visuals_figure(args.out)):
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
    print(shape_table())


if __name__ == "__main__":
    main()
