"""Goal configurations: every shaped goal of the registry (`ropelab.task.GOALS`), laid out in
the simulator: the straight ropes at 0, 45, 90 and 135 degrees (docs/paper.md, CFM) and any
shape a package registers.

A goal is the rope at rest without domain randomization: a straight goal through the table
centre at its angle (from image right, counter-clockwise as seen in the image), any other
shape along its builder's link positions (`RopeWorld.set_links`). It carries the link
positions, the 64x64 image and the physics state. "random" goals come from held-out
trajectories and are drawn by `ropelab.eval.episodes`, not here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ropelab.config import SimConfig, to_dict
from ropelab.task import GOALS, shaped_goals
from ropelab.utils.errors import UserError

_CACHE: dict[tuple[str, str], "Goal"] = {}  # (name, SimConfig as JSON) -> Goal


@dataclass(frozen=True)
class Goal:
    """A goal: name, links (n_links, 2) metres, image uint8 (H, W, 3), physics state."""

    name: str
    links: np.ndarray
    image: np.ndarray
    state: np.ndarray


def goal(name: str, sim: SimConfig | None = None) -> Goal:
    """The shaped goal `name` ("0", "45", "90", "135" or a registered shape); arrays are
    read-only and cached per sim config."""
    if name not in GOALS or GOALS.get(name).obj is None:
        raise UserError(f"unknown goal {name!r}; known: {', '.join(shaped_goals())} "
                        "(random goals come from held-out trajectories)")
    sim = sim if sim is not None else SimConfig()
    key = (name, json.dumps(to_dict(sim), sort_keys=True))
    if key not in _CACHE:
        _CACHE[key] = _make_goal(name, sim)
    return _CACHE[key]


def straight_ropes(angles_deg: list[float], sim: SimConfig
                   ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(links, image, physics state) of the rope laid straight through the table centre at
    each angle, the way the straight goals are made (one renderer for all of them)."""
    return _lay_out([("straight", a) for a in angles_deg], sim)


def _lay_out(shapes: list[tuple[str, object]], sim: SimConfig
             ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    from ropelab.sim.world import RopeWorld  # late: world imports the renderer

    world = RopeWorld(sim)
    try:
        out = []
        for kind, arg in shapes:
            if kind == "straight":
                world.set_links_straight(float(arg))
            else:
                world.set_links(np.asarray(arg, dtype=np.float64))
            out.append((world.links(), world.render(), world.get_state()))
    finally:
        world.close()
    return out


def _make_goal(name: str, sim: SimConfig) -> Goal:
    entry = GOALS.get(name)
    angle = entry.meta.get("angle_deg")
    shape = ("straight", angle) if angle is not None else \
        ("links", entry.obj(sim.n_links, sim.link_spacing_m))
    arrays = _lay_out([shape], sim)[0]
    for a in arrays:
        a.setflags(write=False)
    return Goal(name, *arrays)
