"""Rendering: backend choice, any image size, and `doctor()`."""

from __future__ import annotations

import os

import numpy as np

from ropelab.sim import render


def test_backend_is_headless_and_exported():
    backend = render.choose_backend()
    assert backend == os.environ["MUJOCO_GL"]
    assert os.environ.get("LP_NUM_THREADS") is not None


def test_any_size_and_same_picture(world):
    world.set_links_straight(0.0)
    small = world.render()
    big = world.render(200)
    assert small.shape == (64, 64, 3) and big.shape == (200, 200, 3)
    assert np.array_equal(world.render(), small)  # switching renderers changes nothing
    # The rope is in the middle row band of both images.
    assert big[100, 100].min() > 150 and big[20, 100].max() < 150


def test_doctor_reports_a_working_render():
    report = render.doctor()
    assert report["render_ok"], report
    assert report["backend"] in ("egl", "osmesa", os.environ["MUJOCO_GL"])
    for key in ("mujoco", "numpy", "gymnasium", "render_ms_64"):
        assert key in report
