"""`ropelab plan`: plan one episode with a trained run toward a goal, and draw it.

Writes into `out`: `strip.png` (every frame, upsampled, with the executed action drawn as an
arrow, then the goal image framed in amber), `trajectory.gif` (the same frames, 256 px),
`frames.npy` (the raw 64x64 frames), `goal.png`, `plan.json` (run, goal, start, actions, final
mask IoU/XOR vs the goal image) and, when the goal state is known (named goals), the geom error
after every action in `errors.json` and `errors.png`.

Goal: a shaped goal ("0", "45", "90", "135" or a registered shape: sim.goal, rendered in the
episode's world) or a PNG file. A goal PNG must already be an RGB image of the observation size
(SimConfig.image_size, 64x64); any other size or mode (RGBA, grey, palette) is a UserError
rather than a silent resize or conversion, because the model and the rope mask threshold are
only meaningful on images rendered like the training data. A PNG goal has no known state, so
no geom error is written.

Start: "SEED" (an integer: a random initial shape from RopeWorld.reset with that seed, without
DR) or "DATASET:INDEX" (the first frame of test trajectory INDEX of a data set, with that
trajectory's DR parameters if the data set was collected with DR, and the data set's sim
config). The planner's candidates come from `make_rng(cfg.eval.seed)`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from ropelab.config import Config, SimConfig, to_dict
from ropelab.data.sim_version import check_dataset_simulator
from ropelab.plan.controllers import load_run_planner
from ropelab.plan.samplers import picks_on
from ropelab.sim.draw import error_plot, save_gif, save_png, strip
from ropelab.sim.world import RopeWorld
from ropelab.task import geom_error, mask_iou, mask_xor, shaped_goals
from ropelab.train.checkpoint import resolve
from ropelab.train.rundir import check_run_simulator
from ropelab.utils.device import resolve_device
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write, write_json
from ropelab.utils.seeding import make_rng

STRIP_PX = 128  # frame size in strip.png
GIF_PX = 256  # frame size in trajectory.gif


def read_goal_image(path: Path, size: int) -> np.ndarray:
    """A goal PNG as uint8 (size, size, 3); UserError for any other size or mode."""
    try:
        with Image.open(path) as im:
            im.load()
            mode, (w, h) = im.mode, im.size
            arr = np.asarray(im).copy()
    except OSError as e:
        raise UserError(f"goal image {path} is not a readable image ({e})") from None
    if mode != "RGB" or (w, h) != (size, size):
        raise UserError(f"goal image {path} is {w}x{h} {mode}; it must be a {size}x{size} RGB "
                        "PNG like the observations (convert it, e.g. PIL .convert('RGB')"
                        f".resize(({size}, {size})))")
    return arr


def parse_start(start: str, sim: SimConfig) -> tuple[SimConfig, np.ndarray, dict | None]:
    """(sim config, start state, DR params) for "SEED" or "DATASET:INDEX"."""
    if ":" in start:
        from ropelab.data.readers import open_dataset

        root, _, index_text = start.rpartition(":")
        try:
            index = int(index_text)
        except ValueError:
            raise UserError(f"--start {start!r}: INDEX must be an integer") from None
        ds = open_dataset(Path(root))
        if not ds.manifest.get("splits", {}).get("test", {}).get("shards"):
            raise UserError(f"{root} has no test split to start from")
        test = ds.split("test")
        if not 0 <= index < test.n_trajectories:
            raise UserError(f"--start {start!r}: INDEX must be in [0, {test.n_trajectories})")
        return ds.sim, test.states(index, 0)[0], test.dr(index)
    try:
        seed = int(start)
    except ValueError:
        raise UserError(f"--start {start!r}: expected SEED (an integer) or DATASET:INDEX") \
            from None
    world = RopeWorld(sim)
    try:
        world.reset(make_rng(seed))
        return sim, world.get_state(), None
    finally:
        world.close()


def plan_episode(cfg: Config, run: Path, goal: str, start: str, out: Path,
                 allow_sim_mismatch: bool = False) -> Path:
    """Plan `cfg.plan.actions` actions with `run`'s model from `start` toward `goal`."""
    from ropelab.sim import goal as named_goal

    run, out = Path(run), Path(out)
    resolve(run)  # before any simulation: a run without a checkpoint is a UserError
    check_run_simulator(run, allow_sim_mismatch)
    if ":" in start:
        check_dataset_simulator(Path(start.rpartition(":")[0]), allow_sim_mismatch)
    is_named = goal in shaped_goals()
    if not is_named and not (goal.lower().endswith(".png") or Path(goal).exists()):
        raise UserError(f"unknown goal {goal!r}: use {', '.join(shaped_goals())} or a path to "
                        "a PNG")
    if not is_named and not Path(goal).is_file():
        raise UserError(f"goal image not found: {goal}")
    sim, start_state, dr = parse_start(start, cfg.sim)
    goal_png = None if is_named else read_goal_image(Path(goal), sim.image_size)
    planner = load_run_planner(run, cfg.plan, resolve_device(cfg.train.device))

    world = RopeWorld(sim)
    try:
        world.apply_dr(dr)
        goal_links = None
        if is_named:
            g = named_goal(goal, sim)
            goal_links = np.asarray(g.links, dtype=np.float64)
            world.set_state(np.asarray(g.state))
            goal_image = world.render()  # in this world's visuals (DR if any)
        else:
            goal_image = goal_png
        world.set_state(start_state)
        planner.set_goal(goal_image)
        rng = make_rng(cfg.eval.seed)
        frames = [world.render()]
        actions, errors = [], []
        if goal_links is not None:
            errors.append(geom_error(world.links(), goal_links))
        for _ in range(cfg.plan.actions):
            with picks_on(world.pick_mask()):  # segmentation picks under the hard visuals
                action = planner.act(frames[-1], rng)
            world.step(action)
            actions.append(action)
            frames.append(world.render())
            if goal_links is not None:
                errors.append(geom_error(world.links(), goal_links))
    finally:
        world.close()

    stack = np.stack(frames)
    save_png(strip(stack, actions, sim, goal_image, size=STRIP_PX), out / "strip.png")
    save_gif(stack, actions, sim, out / "trajectory.gif", size=GIF_PX)
    save_png(goal_image, out / "goal.png")
    with atomic_write(out / "frames.npy") as f:
        np.save(f, stack)
    record = {"run": str(run.resolve()), "method": planner.model.cfg.method, "goal": goal,
              "start": start, "plan": to_dict(cfg.plan), "dr": dr,
              "actions": [a.tolist() for a in actions],
              "final_iou": float(mask_iou(frames[-1], goal_image)),
              "final_xor": int(mask_xor(frames[-1], goal_image))}
    if goal_links is not None:
        record["errors"] = [float(e) for e in errors]
        write_json(out / "errors.json", {"goal": goal, "errors": record["errors"]})
        error_plot(errors, out / "errors.png", title=f"toward {goal}°: geom error per action")
    write_json(out / "plan.json", record)
    return out
