"""The task's metrics: geom error (ordering-symmetric), mask IoU and XOR; the public names."""

from __future__ import annotations

import numpy as np
import pytest

import ropelab.eval
from ropelab.task import geom_error, mask_iou, mask_xor

ROPE = (255, 222, 173)  # CFM's rope colour, above the mask threshold
TABLE = (46, 139, 87)  # CFM's table colour, below it


def _image(mask: np.ndarray) -> np.ndarray:
    image = np.empty(mask.shape + (3,), dtype=np.uint8)
    image[:] = TABLE
    image[mask] = ROPE
    return image


def test_geom_error_symmetric_and_additive():
    rng = np.random.default_rng(0)
    links = rng.uniform(-0.2, 0.2, size=(25, 2))
    # identical links give exact zeros; 1e-12 m only guards against a future float path
    assert geom_error(links, links) == pytest.approx(0.0, abs=1e-12)
    assert geom_error(links[::-1], links) == pytest.approx(0.0, abs=1e-12)  # same rope reversed
    shifted = links + np.array([0.01, 0.0])
    assert geom_error(shifted, links) == pytest.approx(25 * 0.01)
    other = rng.uniform(-0.2, 0.2, size=(25, 2))
    assert geom_error(other, links) == pytest.approx(geom_error(links, other))
    forward = np.linalg.norm(other - links, axis=1).sum()
    assert geom_error(other, links) <= forward


def test_geom_error_rejects_bad_shapes():
    with pytest.raises(ValueError, match="geom_error"):
        geom_error(np.zeros((25, 2)), np.zeros((24, 2)))


def test_eval_reexports_the_task_metrics():
    assert ropelab.eval.geom_error is geom_error  # a public name: ropelab.eval.geom_error
    assert ropelab.eval.mask_iou is mask_iou and ropelab.eval.mask_xor is mask_xor


def test_mask_iou_and_xor():
    a = np.zeros((8, 8), dtype=bool)
    b = np.zeros((8, 8), dtype=bool)
    a[2, 1:5] = True  # 4 pixels
    b[2, 3:7] = True  # 4 pixels, 2 shared
    assert mask_iou(_image(a), _image(b)) == pytest.approx(2 / 6)
    assert mask_xor(_image(a), _image(b)) == 4
    # ratios of small pixel counts: exact in float64 up to one rounding
    assert mask_iou(_image(a), _image(a)) == pytest.approx(1.0, abs=1e-12)
    assert mask_xor(_image(a), _image(a)) == 0
    empty = _image(np.zeros((8, 8), dtype=bool))
    assert mask_iou(empty, empty) == pytest.approx(1.0, abs=1e-12)
    assert mask_iou(_image(a), empty) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("goal", ["0", "45", "90", "135"])
def test_rope_axis_of_the_straight_goals(goal):
    """The named goals are straight ropes at their angle: the axis must say so."""
    from ropelab.sim import goal as named_goal
    from ropelab.task import rope_axis, straight_goal_angles

    angle, elongation = rope_axis(named_goal(goal).links)
    # an axis angle is defined mod 180; 0.5 degrees covers the settled rope's small sag
    want = straight_goal_angles()[goal]
    assert min(abs(angle - want), 180 - abs(angle - want)) < 0.5
    assert elongation > 10  # straight: one singular value dominates


def test_rope_axis_of_a_crumpled_rope_is_not_elongated():
    from ropelab.task import rope_axis

    t = np.linspace(0, 4 * np.pi, 25)
    spiral = np.stack([np.cos(t), np.sin(t)], axis=1) * np.linspace(0.02, 0.1, 25)[:, None]
    assert rope_axis(spiral)[1] < 4
