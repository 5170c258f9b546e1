"""Goal configurations: the straight rope at 0, 45, 90 and 135 degrees (PAPER.md, CFM).

A goal is the rope laid straight through the table centre at the given angle (from image
right, counter-clockwise as seen in the image), at rest, without domain randomization; it
carries the link positions, the 64x64 image and the physics state. "random" goals come from
held-out trajectories and are drawn by `ropelab.eval.episodes`, not here.
"""

from __future__ import annotations

from dataclasses import dataclass
import json

import numpy as np

from ropelab.config import SimConfig, to_dict
from ropelab.task import GOAL_ANGLES_DEG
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
    """The straight-rope goal "0", "45", "90" or "135" (arrays are read-only, cached)."""
    if name not in GOAL_ANGLES_DEG:
        raise UserError(f"unknown goal {name!r}; known: {', '.join(GOAL_ANGLES_DEG)} "
                        "(random goals come from held-out trajectories)")
    sim = sim if sim is not None else SimConfig()
    key = (name, json.dumps(to_dict(sim), sort_keys=True))
    if key not in _CACHE:
        _CACHE[key] = _make_goal(name, sim)
    return _CACHE[key]


def straight_ropes(angles_deg: list[float], sim: SimConfig
                   ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(links, image, physics state) of the rope laid straight through the table centre at
    each angle, the way the named goals are made (one renderer for all of them)."""
    from ropelab.sim.world import RopeWorld  # late: world imports the renderer

    world = RopeWorld(sim)
    try:
        out = []
        for angle in angles_deg:
            world.set_links_straight(angle)
            out.append((world.links(), world.render(), world.get_state()))
    finally:
        world.close()
    return out


def _make_goal(name: str, sim: SimConfig) -> Goal:
    arrays = straight_ropes([GOAL_ANGLES_DEG[name]], sim)[0]
    for a in arrays:
        a.setflags(write=False)
    return Goal(name, *arrays)
