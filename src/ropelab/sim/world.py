"""`RopeWorld`: the MuJoCo rope with resets, pick-and-drag steps, state and rendering.

All randomness comes from the `numpy.random.Generator` passed to `reset` (initial shape and,
when enabled, the domain-randomization draw), so a world is a pure function of its seed.
"""

from __future__ import annotations

import math

from ropelab.sim import backend  # noqa: F401  (first: picks the GL backend before mujoco loads)

import mujoco
import numpy as np

from ropelab.config import RandomizationConfig, SimConfig
from ropelab.sim import camera, chain, randomize, render, scene
from ropelab.sim.actions import nearest_link

# Physics state: MuJoCo's full physics (qpos, qvel, act, time) plus the solver warm start, so
# that a restored state continues bit-for-bit like the original (the warm start changes the
# constraint solver's iterates).
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
# A reset shape counts as "in view" if every link centre lies this far inside the walls
# (a link pressed against a wall has its centre exactly one radius inside).
_IN_VIEW_MARGIN_M = 1e-3
_MAX_RESET_DRAWS = 20  # re-draw the reset forces at most this often (then it is a bug)
_BAD_QACC = mujoco.mjtWarning.mjWARN_BADQACC
_MAX_HEIGHT_FACTOR = 5.0  # above this many radii a link flies (one on a crossing: 3)


class RopeWorld:
    """The rope world of docs/paper.md (CFM's rope_dr scene), headless.

    `RopeWorld(sim, randomization)` builds the model once; `reset(rng)` draws a new initial
    shape (and DR parameters unless `randomization` is None), `step(action)` executes one drag.
    """

    def __init__(self, sim: SimConfig | None = None,
                 randomization: RandomizationConfig | None = None) -> None:
        self.sim = sim if sim is not None else SimConfig()
        self.randomization = randomization
        self.model = scene.build_model(self.sim)
        self.base_model = scene.build_model(self.sim)  # untouched copy: DR draws are relative
        self.data = mujoco.MjData(self.model)
        self.link_body_ids = np.array(
            [self.model.body(f"B{i}").id for i in range(self.sim.n_links)], dtype=np.int64)
        self.rope_geom_ids = np.array(
            [self.model.geom(f"G{i}").id for i in range(self.sim.n_links)], dtype=np.int64)
        self._cam_id = self.model.camera("top").id
        self._dr: dict | None = None
        self._renderers: dict[tuple[int, bool], render.SceneRenderer] = {}  # (size, shadows)
        mujoco.mj_forward(self.model, self.data)

    # -- episodes -------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Draw DR (if enabled) and a random initial shape (CFM: random pushes, then settle).

        CFM pushes links `reset_force_links` with planar forces U(-f, f) for
        `reset_force_steps` steps, then lets the rope settle for `reset_settle_steps`.
        About 1 draw in 200 makes the solver blow up (the rope slams into a wall; MuJoCo then
        resets the data by itself, with a warning) and a shape could in principle leave the
        view; either way the forces are re-drawn from the same generator, starting again from
        the straight rope, so the result stays a pure function of the generator.
        """
        if self.randomization is not None:
            self.apply_dr(randomize.draw_dr(self.randomization, rng, self.sim.n_links,
                                            self.sim.table_half_m))
        else:
            self.apply_dr(None)
        sim = self.sim
        bodies = self.link_body_ids[list(sim.reset_force_links)]
        for _ in range(_MAX_RESET_DRAWS):
            mujoco.mj_resetData(self.model, self.data)  # also clears the warning counters
            forces = rng.uniform(-sim.reset_force_n, sim.reset_force_n, size=(len(bodies), 2))
            self.data.xfrc_applied[bodies, :2] = forces
            mujoco.mj_step(self.model, self.data, sim.reset_force_steps)
            self.data.xfrc_applied[:] = 0.0
            mujoco.mj_step(self.model, self.data, sim.reset_settle_steps)
            mujoco.mj_forward(self.model, self.data)
            if self.in_view() and not self.unstable():
                return
        raise RuntimeError(f"no usable initial rope shape in {_MAX_RESET_DRAWS} draws")

    def unstable(self) -> bool:
        """Whether the solver blew up (and MuJoCo auto-reset the data) since the last reset."""
        return bool(self.data.warning[_BAD_QACC].number > 0)

    def in_view(self) -> bool:
        """Every link inside the walls, on the table plane, and the state finite."""
        xyz = self.data.xpos[self.link_body_ids]
        inside = np.all(np.abs(xyz[:, :2]) <= self.sim.table_half_m - _IN_VIEW_MARGIN_M)
        low = np.all(xyz[:, 2] <= _MAX_HEIGHT_FACTOR * self.sim.link_radius_m)
        return bool(inside and low and np.all(np.isfinite(self.data.qpos)))

    def step(self, action: np.ndarray) -> dict:
        """Execute one pick-and-drag (see `execute_drag`).

        info: `link` (picked index), `physics_steps`, and `unstable` (True if the solver blew
        up during this drag and MuJoCo reset the rope to its straight rest pose; rare, the
        caller decides whether to keep such a transition).
        """
        action = np.asarray(action, dtype=np.float64).reshape(4)
        before = self.data.warning[_BAD_QACC].number
        mujoco.mj_kinematics(self.model, self.data)  # xpos of the current qpos, not one step old
        link, steps = execute_drag(self.model, self.data, self.sim, action,
                                           self.link_body_ids, self.camera_position())
        mujoco.mj_forward(self.model, self.data)
        unstable = bool(self.data.warning[_BAD_QACC].number > before)
        return {"link": link, "physics_steps": steps, "unstable": unstable}

    # -- observation and state --------------------------------------------------------------
    def links(self) -> np.ndarray:
        """(n_links, 2) float64 world x, y of the link centres in metres."""
        return self.data.xpos[self.link_body_ids, :2].copy()

    def links_xyz(self) -> np.ndarray:
        """(n_links, 3) link centres in metres (z shows sinking or hopping)."""
        return self.data.xpos[self.link_body_ids].copy()

    def camera_position(self) -> np.ndarray:
        """The camera's actual position (DR may jitter it), metres."""
        return self.model.cam_pos[self._cam_id].copy()

    def get_state(self) -> np.ndarray:
        """float64 1-D physics state (see STATE_SPEC); `set_state` restores it exactly."""
        size = mujoco.mj_stateSize(self.model, STATE_SPEC)
        state = np.empty(size, dtype=np.float64)
        mujoco.mj_getState(self.model, self.data, state, STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from `get_state` (same model); forces are cleared."""
        state = np.asarray(state, dtype=np.float64)
        size = mujoco.mj_stateSize(self.model, STATE_SPEC)
        if state.shape != (size,):
            raise ValueError(f"state has shape {state.shape}, this world expects ({size},)")
        self.data.xfrc_applied[:] = 0.0
        self.data.warning[_BAD_QACC].number = 0
        mujoco.mj_setState(self.model, self.data, state, STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    def render(self, size: int | None = None) -> np.ndarray:
        """uint8 (size, size, 3) RGB from the top camera (default: SimConfig.image_size); with
        a shadow pass where the randomization asks for shadows (the hard level)."""
        return self._renderer(size).render(self.data)

    def rope_pixels(self, size: int | None = None) -> np.ndarray:
        """bool (size, size): the pixels where the top camera sees a rope geom, from MuJoCo's
        segmentation render of the same view as `render` (what a grasp module that finds the
        rope would report; distractors and the table are other geoms)."""
        return np.isin(self.segmentation(size), self.rope_geom_ids)

    def segmentation(self, size: int | None = None) -> np.ndarray:
        """int64 (size, size): the geom id the top camera sees at each pixel, -1 for none."""
        return self._renderer(size).segment(self.data)

    def pick_mask(self, size: int | None = None) -> np.ndarray | None:
        """Where picks are drawn now: the rope's segmentation under the hard visuals
        (docs/evaluation.md, "Hard visuals"), else None: the image's threshold mask, CFM's
        rule, which the none and dr levels keep valid (sim.actions)."""
        return self.rope_pixels(size) if randomize.segmented_picks(self._dr) else None

    def _renderer(self, size: int | None) -> render.SceneRenderer:
        size = self.sim.image_size if size is None else int(size)
        key = (size, randomize.casts_shadows(self._dr))
        if key not in self._renderers:
            self._renderers[key] = render.SceneRenderer(self.model, *key)
        return self._renderers[key]

    # -- domain randomization ----------------------------------------------------------------
    def dr_params(self) -> dict | None:
        """The current DR parameters (JSON-able), or None when the world is not randomized."""
        return self._dr

    def apply_dr(self, params: dict | None) -> None:
        """Apply DR parameters (from `dr_params` or `randomize.draw_dr`); None restores."""
        randomize.apply_dr(self.model, self.base_model, params)
        self._dr = params
        mujoco.mj_forward(self.model, self.data)

    # -- goals -------------------------------------------------------------------------------
    def set_links_straight(self, angle_deg: float, center: tuple[float, float] = (0.0, 0.0)
                           ) -> None:
        """Place the rope straight at `angle_deg` (from image right, counter-clockwise as seen
        in the image, i.e. from world +x towards world +y) through `center`, at rest."""
        mujoco.mj_resetData(self.model, self.data)
        theta = math.radians(angle_deg)
        rest = scene.link_rest_positions(self.sim)
        self.data.qpos[0] = center[0] + rest[0, 0] * math.cos(theta)
        self.data.qpos[1] = center[1] + rest[0, 0] * math.sin(theta)
        self.data.qpos[2] = self.sim.link_radius_m
        self.data.qpos[3:7] = [math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)]
        mujoco.mj_forward(self.model, self.data)

    def set_links(self, links: np.ndarray) -> None:
        """Lay the rope flat, at rest, along the link centres `links` (n_links, 2) metres, link
        0 at the start: the chain whose centres are nearest `links` in least squares
        (`chain.fit_chain`; a bent chain cannot match centres that are all one spacing
        apart exactly), so `links()` afterwards is the shape the goal really has."""
        links = np.asarray(links, dtype=np.float64)
        if links.shape != (self.sim.n_links, 2):
            raise ValueError(f"set_links needs ({self.sim.n_links}, 2) positions, got "
                             f"{links.shape}")
        origin, heading = chain.fit_chain(links, self.sim.link_spacing_m)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[0:2] = origin
        self.data.qpos[2] = self.sim.link_radius_m
        self.data.qpos[3:7] = [math.cos(heading[0] / 2), 0.0, 0.0, math.sin(heading[0] / 2)]
        for i in range(1, self.sim.n_links):  # the z hinge of joint i turns link i
            address = self.model.jnt_qposadr[self.model.joint(f"J{i}z").id]
            self.data.qpos[address] = heading[i] - heading[i - 1]
        mujoco.mj_forward(self.model, self.data)

    def close(self) -> None:
        """Free the renderers' GL contexts."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()


def execute_drag(model: mujoco.MjModel, data: mujoco.MjData, sim: SimConfig,
                 action: np.ndarray, link_body_ids: np.ndarray,
                 cam_pos: np.ndarray | None = None) -> tuple[int, int]:
    """Drag the link nearest the pick by (dx, -dy) * drag_scale_m; return (link, steps).

    CFM (rope_dr.py): the target is fixed at the link's start position plus the displacement;
    each physics step applies the planar force gain * (target - pos) to the link, until it is
    within drag_tolerance_m or drag_max_steps have passed. Then `settle_steps` steps with no
    force let the rope come (nearly) to rest before the next image. `steps` counts both.
    """
    action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    link = nearest_link(action[:2], data.xpos[link_body_ids], sim, cam_pos)
    body = int(link_body_ids[link])
    target = data.xpos[body, :2] + camera.displacement_to_world(action[2:], sim)
    steps = 0
    for _ in range(sim.drag_max_steps):
        error = target - data.xpos[body, :2]
        if np.linalg.norm(error) <= sim.drag_tolerance_m:
            break
        data.xfrc_applied[body, :2] = sim.drag_gain_n_per_m * error
        mujoco.mj_step(model, data)
        steps += 1
    data.xfrc_applied[body, :] = 0.0
    mujoco.mj_step(model, data, sim.settle_steps)
    return link, steps + sim.settle_steps
