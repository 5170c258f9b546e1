"""The hard visuals (randomization.level hard): seeded, beyond CFM's threshold mask on
purpose, and picked through the simulator's segmentation of the rope."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import RandomizationConfig, SimConfig
from ropelab.config.loading import apply_overrides
from ropelab.config.sections import Config
from ropelab.data.collect import collect_shard
from ropelab.plan.samplers import picks_on, sample_candidates
from ropelab.sim import RopeWorld, camera, randomize, scene
from ropelab.sim.actions import sample_actions
from ropelab.task import rope_mask
from ropelab.utils.errors import UserError

SEEDS = range(8)


@pytest.fixture(scope="module")
def hard_world():
    w = RopeWorld(randomization=RandomizationConfig(level="hard"))
    yield w
    w.close()


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def test_levels_combine_with_the_dr_switch():
    base = RandomizationConfig()
    assert base.applied(False) is None and base.applied(True).level == "dr"
    hard = RandomizationConfig(level="hard")
    assert hard.applied(False).level == hard.applied(True).level == "hard"
    cfg = apply_overrides(Config(), ["randomization.level=hard"])
    assert cfg.randomization.level == "hard"
    with pytest.raises(UserError, match="randomization.level"):
        RandomizationConfig(level="harder")


def test_dr_level_draws_todays_dr():
    for seed in SEEDS:
        today = randomize.draw_dr(RandomizationConfig(), np.random.default_rng(seed))
        named = randomize.draw_dr(RandomizationConfig(level="dr"), np.random.default_rng(seed))
        assert today == named and "level" not in today


def test_same_seed_same_bytes_other_seed_other_picture(hard_world):
    frames = []
    for seed in (3, 3, 4):
        hard_world.reset(np.random.default_rng(seed))
        frames.append((hard_world.render(), hard_world.get_state(), hard_world.dr_params()))
    (a, sa, pa), (b, sb, pb), (c, _, pc) = frames
    assert a.tobytes() == b.tobytes() and sa.tobytes() == sb.tobytes() and pa == pb
    assert a.tobytes() != c.tobytes() and pa != pc
    # replaying stored parameters in a world made without randomization gives the same bytes
    other = RopeWorld()
    try:
        other.apply_dr(pa)
        other.set_state(sa)
        assert other.render().tobytes() == a.tobytes()
        assert np.array_equal(other.pick_mask(), hard_world_mask(pa, sa, hard_world))
    finally:
        other.close()


def hard_world_mask(params: dict, state: np.ndarray, world: RopeWorld) -> np.ndarray:
    world.apply_dr(params)
    world.set_state(state)
    return world.pick_mask()


def test_colours_keep_the_contrast_floor_and_cover_the_range():
    rng = np.random.default_rng(0)
    draws = [randomize.draw_dr(RandomizationConfig(level="hard"), rng) for _ in range(200)]
    contrast = [randomize.rope_table_delta_e(d["rope_rgb"], d["table_rgb"]) for d in draws]
    assert min(contrast) >= randomize.MIN_ROPE_TABLE_DELTA_E
    lum = np.array([0.2126, 0.7152, 0.0722])
    darker = [np.dot(d["rope_rgb"], lum) < np.dot(d["table_rgb"], lum) for d in draws]
    assert 0.2 < np.mean(darker) < 0.8  # ropes darker than their table are common
    assert max(min(d["table_rgb"]) for d in draws) > 0.7  # bright tables, every channel
    assert {len(d["distractors"]) for d in draws} == set(range(scene.MAX_DISTRACTORS + 1))
    assert all(d["shadows"] and d["table_texture"] >= 0 for d in draws)


def test_threshold_mask_fails_where_segmentation_picks_land_on_the_rope(hard_world):
    sim = hard_world.sim
    ious = []
    for seed in SEEDS:
        hard_world.reset(np.random.default_rng(seed))
        image, mask = hard_world.render(), hard_world.pick_mask()
        assert mask is not None and mask.sum() > 40
        ious.append(_iou(rope_mask(image), mask))
        picks = sample_actions(image, np.random.default_rng(seed), 64, mask=mask)[:, :2]
        rows, cols = camera.uv_to_pixel(picks, sim.image_size)
        assert mask[rows, cols].all()
        # each pick is on a link: within the capsule's radius, give or take half a pixel's
        # diagonal (the pick's jitter in its pixel) and the perspective of the rope's height
        # (the ray hits the top of the capsule, the pick is read at its axis); threshold picks
        # on these frames land a median of several centimetres off the rope
        cam = hard_world.camera_position()
        xy = camera.image_to_world(picks, sim, cam_pos=cam)
        pixel_m = 2 * sim.table_half_m / sim.image_size
        parallax_m = sim.link_radius_m * sim.table_half_m / sim.camera_height_m
        tolerance = sim.link_radius_m + pixel_m / np.sqrt(2) + parallax_m  # ~1.8 cm
        assert _distance_to_rope(hard_world, xy).max() < tolerance
    assert np.mean(ious) < 0.3  # CFM's rule is broken on purpose (docs: "Hard visuals")


def _distance_to_rope(world: RopeWorld, xy: np.ndarray) -> np.ndarray:
    """Planar distance from each point (N, 2) to the nearest capsule axis of the rope."""
    ids = world.rope_geom_ids
    centre = world.data.geom_xpos[ids, :2]
    axis = world.data.geom_xmat[ids].reshape(-1, 3, 3)[:, :2, 2]  # capsule axis: local z
    half = world.sim.link_half_length_m
    rel = xy[:, None, :] - centre[None]
    t = np.clip((rel * axis[None]).sum(-1), -half, half)
    return np.linalg.norm(rel - t[..., None] * axis[None], axis=-1).min(axis=1)


def test_distractors_are_seen_never_picked_and_touch_nothing(hard_world):
    model = hard_world.model
    ids = [model.geom(f"D{k}").id for k in range(scene.MAX_DISTRACTORS)]
    assert (model.geom_contype[ids] == 0).all() and (model.geom_conaffinity[ids] == 0).all()
    seen = 0
    for seed in range(16):
        hard_world.reset(np.random.default_rng(seed))
        segment = hard_world.segmentation()
        shown = np.isin(segment, ids)
        seen += int(shown.any())
        mask = hard_world.pick_mask()
        assert not (mask & shown).any()
        picks = sample_actions(hard_world.render(), np.random.default_rng(seed), 200, mask=mask)
        rows, cols = camera.uv_to_pixel(picks[:, :2], hard_world.sim.image_size)
        assert np.isin(segment[rows, cols], hard_world.rope_geom_ids).all()
    assert seen >= 4  # distractors do appear in view
    hard_world.apply_dr(None)  # restored: hidden again
    assert (model.geom_group[ids] == scene.DISTRACTOR_HIDDEN_GROUP).all()


def test_shadows_change_the_picture(hard_world):
    hard_world.reset(np.random.default_rng(1))
    params, state = hard_world.dr_params(), hard_world.get_state()
    lit = hard_world.render()
    hard_world.apply_dr({**params, "shadows": False})
    hard_world.set_state(state)
    assert not np.array_equal(hard_world.render(), lit)


def test_every_sampler_draws_on_the_world_mask_not_the_pixels(hard_world):
    hard_world.reset(np.random.default_rng(2))
    image, mask = hard_world.render(), hard_world.pick_mask()
    other = np.zeros_like(image)
    with picks_on(mask):
        a = sample_candidates(image, np.random.default_rng(0), 32)
        b = sample_candidates(other, np.random.default_rng(0), 32)
    np.testing.assert_array_equal(a, b)  # the same candidates whatever the image shows
    outside = sample_candidates(image, np.random.default_rng(0), 32)  # back to the threshold
    np.testing.assert_array_equal(outside, sample_actions(image, np.random.default_rng(0), 32))


def test_plain_and_dr_worlds_keep_threshold_picks(world, dr_world):
    for w in (world, dr_world):
        w.reset(np.random.default_rng(0))
        assert w.pick_mask() is None


def test_hard_collection_is_seeded_and_picks_on_the_rope(hard_world):
    sim = SimConfig()
    a, dr_a, _, _ = collect_shard(hard_world, sim, 3, 2, seed=7)
    b, dr_b, _, _ = collect_shard(hard_world, sim, 3, 2, seed=7)
    assert dr_a == dr_b and all(d["level"] == "hard" for d in dr_a)
    for key in ("obs", "actions", "states"):
        assert a[key].tobytes() == b[key].tobytes()
    for j in range(2):
        for t in range(3):
            hard_world.apply_dr(dr_a[j])
            hard_world.set_state(a["states"][j, t])
            rows, cols = camera.uv_to_pixel(a["actions"][j, t, :2], sim.image_size)
            assert hard_world.pick_mask()[rows, cols]
