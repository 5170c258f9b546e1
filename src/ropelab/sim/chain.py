"""The planar kinematics of the link chain: which headings lay it along given link centres.

Numpy only. Link i is a capsule of length `spacing` whose centre is half a spacing past the
joint it shares with link i - 1, so in the table plane the centres follow from the first
centre c_0 and the headings theta_i as

    c_i = c_{i-1} + spacing / 2 * (u(theta_{i-1}) + u(theta_i)),   u(t) = (cos t, sin t).

A bent chain's neighbouring centres are therefore closer than one spacing (by cos of half the
bend), so no heading rule read off the centres alone reproduces a curve exactly; `fit_chain`
instead finds the (c_0, theta) whose centres are nearest the targets in least squares, by
Gauss-Newton from the headings of the centred differences. `RopeWorld.set_links` lays the
chain with them; goals built from curves (task.py, "shape goals") go through it.
"""

from __future__ import annotations

import numpy as np

_ITERATIONS = 50  # Gauss-Newton steps at most (with backtracking)
_TOLERANCE_M = 1e-12  # stop once a step moves no centre by more than this


def chain_centres(origin: np.ndarray, headings: np.ndarray, spacing: float) -> np.ndarray:
    """(n, 2) link centres of the chain with first centre `origin` and `headings` (n,)."""
    u = np.stack([np.cos(headings), np.sin(headings)], axis=1)
    steps = spacing / 2 * (u[:-1] + u[1:])
    return np.asarray(origin, dtype=np.float64) + np.concatenate(
        [np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def fit_chain(targets: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(first centre (2,), headings (n,)) whose chain centres are nearest `targets` (n, 2)."""
    targets = np.asarray(targets, dtype=np.float64)
    n = len(targets)
    tangent = np.gradient(targets, axis=0)
    headings = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    origin = targets[0].copy()
    # weight[i, k]: how often u_k enters c_i (1 for k = 0 and k = i, 2 in between)
    weight = np.zeros((n, n))
    for i in range(1, n):
        weight[i, :i + 1] = 2.0
        weight[i, 0] = weight[i, i] = 1.0
    def cost(o: np.ndarray, h: np.ndarray) -> float:
        return float(((chain_centres(o, h, spacing) - targets) ** 2).sum())

    for _ in range(_ITERATIONS):
        residual = (chain_centres(origin, headings, spacing) - targets).reshape(-1)
        perp = np.stack([-np.sin(headings), np.cos(headings)], axis=1)  # d u / d theta
        jac = np.zeros((n, 2, 2 + n))
        jac[:, :, 0], jac[:, :, 1] = [1.0, 0.0], [0.0, 1.0]
        jac[:, :, 2:] = spacing / 2 * weight[:, None, :] * perp.T[None, :, :]
        step = np.linalg.lstsq(jac.reshape(2 * n, 2 + n), -residual, rcond=None)[0]
        now = cost(origin, headings)
        while cost(origin + step[:2], headings + step[2:]) > now and \
                np.abs(step).max() * spacing > _TOLERANCE_M:
            step /= 2  # backtrack: a full Gauss-Newton step can overshoot on a sharp bend
        if np.abs(step).max() * spacing <= _TOLERANCE_M:
            break
        origin, headings = origin + step[:2], headings + step[2:]
    return origin, headings
