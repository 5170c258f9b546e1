"""Pixel <-> world conversion for the fixed top-down camera: the one place that converts.

The convention (also in `ropelab.sim`'s docstring): normalised image coordinates (u, v) in
[-1, 1], u along columns left -> right, v along rows top -> bottom; pixel centre of column c
in a W-wide image is u = (2c + 1) / W - 1. The camera looks down -z with image right = world
+x and image down = world -y, so a point at height z projects as

    u = (x - cx) / ((cz - z) tan(fovy / 2)),   v = -(y - cy) / ((cz - z) tan(fovy / 2))

for a camera at (cx, cy, cz). Links lie on the table, so the default height of a world point
is the link radius (the capsule axis); pass `z_m` for anything else.
"""

from __future__ import annotations

import math

import numpy as np

from ropelab.config import SimConfig


def _camera(sim: SimConfig, cam_pos: np.ndarray | None) -> tuple[float, float, float]:
    if cam_pos is None:
        return 0.0, 0.0, sim.camera_height_m
    return float(cam_pos[0]), float(cam_pos[1]), float(cam_pos[2])


def _half_extent(sim: SimConfig, depth_m: np.ndarray | float) -> np.ndarray | float:
    """Half the visible width (m) at `depth_m` below the camera."""
    return depth_m * math.tan(math.radians(sim.camera_fovy_deg) / 2)


def world_to_image(xy: np.ndarray, sim: SimConfig, z_m: np.ndarray | float | None = None,
                   cam_pos: np.ndarray | None = None) -> np.ndarray:
    """World x, y (..., 2) in metres at height `z_m` -> normalised image (u, v) (..., 2).

    `cam_pos` is the actual camera position (DR jitters it); None means the nominal camera.
    """
    xy = np.asarray(xy, dtype=np.float64)
    cx, cy, cz = _camera(sim, cam_pos)
    z = sim.link_radius_m if z_m is None else np.asarray(z_m, dtype=np.float64)
    half = _half_extent(sim, cz - z)
    return np.stack([(xy[..., 0] - cx) / half, -(xy[..., 1] - cy) / half], axis=-1)


def image_to_world(uv: np.ndarray, sim: SimConfig, z_m: float | None = None,
                   cam_pos: np.ndarray | None = None) -> np.ndarray:
    """Normalised image (u, v) (..., 2) -> world x, y (..., 2) on the plane at height `z_m`."""
    uv = np.asarray(uv, dtype=np.float64)
    cx, cy, cz = _camera(sim, cam_pos)
    z = sim.link_radius_m if z_m is None else z_m
    half = _half_extent(sim, cz - z)
    return np.stack([cx + uv[..., 0] * half, cy - uv[..., 1] * half], axis=-1)


def uv_to_pixel(uv: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised (u, v) (..., 2) -> integer (row, col) of the containing pixel, clipped."""
    uv = np.asarray(uv, dtype=np.float64)
    col = np.clip(np.floor((uv[..., 0] + 1) * size / 2), 0, size - 1).astype(np.int64)
    row = np.clip(np.floor((uv[..., 1] + 1) * size / 2), 0, size - 1).astype(np.int64)
    return row, col


def pixel_to_uv(row: np.ndarray | int, col: np.ndarray | int, size: int) -> np.ndarray:
    """Pixel centre (row, col) -> normalised (u, v) (..., 2)."""
    row = np.asarray(row, dtype=np.float64)
    col = np.asarray(col, dtype=np.float64)
    return np.stack([(2 * col + 1) / size - 1, (2 * row + 1) / size - 1], axis=-1)


def displacement_to_world(dxdy: np.ndarray, sim: SimConfig) -> np.ndarray:
    """Action displacement (dx, dy) (..., 2) in image axes -> world (dx, -dy) * drag_scale_m."""
    dxdy = np.asarray(dxdy, dtype=np.float64)
    return np.stack([dxdy[..., 0], -dxdy[..., 1]], axis=-1) * sim.drag_scale_m
