"""Domain randomization: per-trajectory draws change the image, the rope mask still works,
parameters are JSON-able and re-applicable."""

from __future__ import annotations

import json

import numpy as np

from ropelab.config import SimConfig
from ropelab.sim import RopeWorld, camera, rope_mask, sample_actions


def _mask_checks(world: RopeWorld) -> tuple[float, float]:
    """(fraction of the links in view whose pixel neighbourhood holds mask pixels,
        fraction of mask pixels within 2 cm of a link centre).

    A link pressed against a wall can lie (partly) outside a DR-jittered view; those are
    not counted.
    """
    sim = world.sim
    mask = rope_mask(world.render())
    cam = world.camera_position()
    uv = camera.world_to_image(world.links(), sim, cam_pos=cam)
    rows, cols = camera.uv_to_pixel(uv[np.all(np.abs(uv) < 1 - 2 / 64, axis=1)], 64)
    found = np.mean([mask[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2].any()
                     for r, c in zip(rows, cols)])
    mrows, mcols = np.nonzero(mask)
    xy = camera.image_to_world(camera.pixel_to_uv(mrows, mcols, 64), sim, cam_pos=cam)
    dist = np.min(np.linalg.norm(xy[:, None, :] - world.links()[None], axis=2), axis=1)
    return float(found), float(np.mean(dist < 0.02)) if dist.size else 0.0


def test_dr_changes_image_but_mask_finds_rope(dr_world, world):
    images = []
    for seed in range(8):
        dr_world.reset(np.random.default_rng(seed))
        found, precise = _mask_checks(dr_world)
        assert found > 0.9, f"seed {seed}: mask found {found:.0%} of the links"
        # a fraction of pixels: one pixel off the rope of ~100 moves it by ~1e-2
        assert precise > 1 - 1e-6, f"seed {seed}: {1 - precise:.0%} of mask pixels off the rope"
        images.append(dr_world.render())
        # Picks sampled on the mask land on the rope.
        actions = sample_actions(images[-1], np.random.default_rng(seed), 50)
        picks = camera.image_to_world(actions[:, :2], dr_world.sim,
                                      cam_pos=dr_world.camera_position())
        dist = np.min(np.linalg.norm(picks[:, None] - dr_world.links()[None], axis=2), axis=1)
        assert np.all(dist < 0.025)
    # Same initial shape with and without DR: the images differ (colours, light, texture).
    world.reset(np.random.default_rng(0))
    dr_world.reset(np.random.default_rng(0))
    assert np.abs(world.render().astype(int) - dr_world.render().astype(int)).mean() > 5
    table_colours = {tuple(im[2, 2]) for im in images}
    assert len(table_colours) == len(images)


def test_dr_params_json_round_trip_and_reapply(dr_world):
    dr_world.reset(np.random.default_rng(11))
    params = json.loads(json.dumps(dr_world.dr_params()))
    state, image = dr_world.get_state(), dr_world.render()
    fresh = RopeWorld()
    try:
        fresh.apply_dr(params)
        fresh.set_state(state)
        assert np.array_equal(fresh.render(), image)
        assert np.array_equal(fresh.model.body_mass, dr_world.model.body_mass)
        fresh.apply_dr(None)  # back to the base model exactly
        assert np.array_equal(fresh.model.body_mass, fresh.base_model.body_mass)
        assert np.array_equal(fresh.model.geom_friction, fresh.base_model.geom_friction)
    finally:
        fresh.close()


def test_dr_physics_within_ranges(dr_world):
    sim = SimConfig()
    rcfg = dr_world.randomization
    dr_world.reset(np.random.default_rng(2))
    m, b = dr_world.model, dr_world.base_model
    links = [m.body(f"B{i}").id for i in range(sim.n_links)]
    assert np.all(np.abs(m.body_mass[links] - sim.link_mass_kg) <= rcfg.mass_jitter_kg + 1e-12)
    assert not np.array_equal(m.body_mass, b.body_mass)
    g0 = m.geom("G0").id
    assert np.all(np.abs(m.geom_friction[g0] - np.array(sim.friction))
                  <= np.array(rcfg.friction_jitter) + 1e-12)
