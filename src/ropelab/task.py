"""The task every stage shares: the action layout, the goals, and how near a rope is to a goal.

These facts sit below `sim`, `plan` and `eval` and need only numpy, so the simulator, the
planner and the evaluation read one definition (and the models and configs can import it
without loading MuJoCo).

- Geom error (docs/paper.md, "Evaluation"; CFM's rope evaluation) is the sum over links of
  the distance between a rope's link and the goal's link with the same index, taking the
  smaller of the two orderings, because a straight goal rope read from either end is the same
  shape (CFM compares both).
- IoU and XOR compare the rope masks of two images (`rope_mask`: CFM's rule, all three
  channels above 150; `ropelab.sim.actions` explains how rendering keeps the rule valid under
  domain randomization).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Iterable

import numpy as np

from ropelab.utils.registry import Registry

ACTION_DIM = 4  # (u, v, dx, dy): pick point and displacement, conventions in `ropelab.sim`

# ---- goal shapes ---------------------------------------------------------------------------
# A goal shape is registered with its builder, (n_links, link_spacing_m) -> (n_links, 2) link
# positions in metres, or None for "random" (a held-out state, drawn by eval.episodes). The
# straight goals also carry `angle_deg` (from image right, counter-clockwise in the image),
# which the simulator lays out exactly and the angle diagnostics read. `seed_key` keys a
# goal's episodes in child_seed: the built-ins keep the keys they always had, any other goal
# gets a key hashed from its name, so adding a goal moves no existing episode.
GOALS: Registry[Callable[[int, float], np.ndarray] | None] = Registry("goal", "ropelab.goals")
RANDOM_GOAL = "random"  # the final state of another held-out trajectory (eval.episodes)
PAPER_GOALS = ("90", "0", "135", "45", RANDOM_GOAL)  # the paper's column order (Tables 1-3)
FIGURE5_GOAL = "90"  # the paper's Figure 5: every method toward the vertical goal


def straight_links(angle_deg: float, n_links: int, spacing_m: float) -> np.ndarray:
    """(n_links, 2) centres of a straight rope through the origin at `angle_deg`."""
    t = (np.arange(n_links) - (n_links - 1) / 2) * spacing_m
    theta = np.radians(angle_deg)
    return np.stack([t * np.cos(theta), t * np.sin(theta)], axis=1)


for _key, _angle in enumerate((0.0, 45.0, 90.0, 135.0)):
    GOALS.add(f"{_angle:g}", angle_deg=_angle, seed_key=_key)(
        lambda n, s, a=_angle: straight_links(a, n, s))
GOALS.add(RANDOM_GOAL, seed_key=4)(None)


# ---- the shape goals: letters, arcs, lines off the centre, a zig-zag ------------------------
# A benchmark beyond the paper's four straight lines (docs/evaluation.md, "Shape goals"):
# SoftGym's rope letters and curves that tell planners apart. Each shape is a curve in the
# table plane (metres, image up = +y) that `laid_along` rescales to the rope's length and
# samples at the link spacing; the simulator lays the chain nearest those centres
# (RopeWorld.set_links, sim.chain.fit_chain) and the goal is that chain. Letters are read in
# the image: "S" is an S as seen from the camera. Sizes below are for the default rope
# (25 links, 0.48 m) and scale with its length; every shape's bounding box is centred on the
# table unless it is meant to sit off the centre. tests/sim/test_shapes.py checks each one
# settles in the real world where it was laid, inside the view with a margin.
SHAPES_SET = "shapes"  # eval.goals: [shapes] asks for every goal of this set
_DENSE = 2000  # points per curve before resampling at the link spacing


def _polyline(*points: tuple[float, float]) -> np.ndarray:
    """A dense (_DENSE, 2) polyline through `points` (its corners kept)."""
    p = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], _DENSE)
    return np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=1)


def _arc(center: tuple[float, float], radius: float, start_deg: float, end_deg: float
         ) -> np.ndarray:
    """A dense (_DENSE, 2) circular arc from `start_deg` to `end_deg` (either sense)."""
    a = np.radians(np.linspace(start_deg, end_deg, _DENSE))
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], axis=1)


def _chord_walk(curve: np.ndarray, n: int, step: float) -> tuple[np.ndarray, float]:
    """n points along the dense `curve` from its start, each `step` from the last (straight
    line distance), and the arc length left after the last one (< 0: the curve ran out)."""
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    points, j, p, t = [curve[0]], 0, curve[0], 0.0
    for _ in range(n - 1):
        while j < len(curve) - 1 and np.linalg.norm(curve[j + 1] - p) < step:
            j += 1
        if j == len(curve) - 1:
            return np.asarray(points), -1.0
        a, d = curve[j] - p, curve[j + 1] - curve[j]  # |a + t d| = step, t in [0, 1]
        qa, qb, qc = d @ d, 2 * a @ d, a @ a - step ** 2
        t = (-qb + np.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
        p = curve[j] + t * d
        points.append(p)
    return np.asarray(points), float(seg[j:].sum() - t * seg[j])


def laid_along(curve: np.ndarray, n_links: int, spacing_m: float, centre: bool = True,
               offset_m: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(n_links, 2) link centres along the dense `curve`, each `spacing_m` from the last
    (as the chain's own are, also across a corner, where the centres cut it) and the last at
    the curve's end: the curve is scaled (bisection) until the chain spans it exactly. Then
    its bounding box is centred on the origin (`centre`) and moved by `offset_m`."""
    curve = np.asarray(curve, dtype=np.float64)
    arc = np.linalg.norm(np.diff(curve, axis=0), axis=1).sum()
    lo, hi = 0.5 * (n_links - 1) * spacing_m / arc, 1.5 * (n_links - 1) * spacing_m / arc
    for _ in range(50):  # 50 halvings: the scale to ~1e-15 of itself
        mid = (lo + hi) / 2
        links, left = _chord_walk(curve * mid, n_links, spacing_m)
        lo, hi = (mid, hi) if left < 0 else (lo, mid)  # ran out: scale up, else down
    links, _ = _chord_walk(curve * hi, n_links, spacing_m)
    if centre:
        links = links - (links.min(axis=0) + links.max(axis=0)) / 2
    return links + np.asarray(offset_m)


def _line(angle_deg: float, offset_m: tuple[float, float]) -> Callable[[int, float], np.ndarray]:
    """A straight rope at `angle_deg` whose middle is at `offset_m`."""
    return lambda n, s: straight_links(angle_deg, n, s) + np.asarray(offset_m)


# name -> builder, (n_links, link_spacing_m) -> link centres; the order is the docs'
_SHAPES: dict[str, Callable[[int, float], np.ndarray]] = {
    # S: two half circles of opposite sense, the top one opening left, as drawn
    "S": lambda n, s: laid_along(np.concatenate([_arc((0.0, 1.0), 1.0, 20.0, 270.0),
                                                 _arc((0.0, -1.0), 1.0, 90.0, -160.0)]), n, s),
    # O: a circle with a gap at the bottom (the end links must not touch)
    "O": lambda n, s: laid_along(_arc((0.0, 0.0), 1.0, -70.0, 250.0), n, s),
    # M: two upright legs joined by a V that dips to mid-height
    "M": lambda n, s: laid_along(_polyline((-1.0, -1.0), (-1.0, 1.0), (0.0, 0.15),
                                           (1.0, 1.0), (1.0, -1.0)), n, s),
    # C: three quarters of a circle, open to the right
    "C": lambda n, s: laid_along(_arc((0.0, 0.0), 1.0, 45.0, 315.0), n, s),
    # U: two legs and a half circle at the bottom
    "U": lambda n, s: laid_along(np.concatenate([
        _polyline((-1.0, 2.4), (-1.0, 0.0)), _arc((0.0, 0.0), 1.0, 180.0, 360.0),
        _polyline((1.0, 0.0), (1.0, 2.4))]), n, s),
    # arcs of three curvatures (turning 60, 120 and 180 degrees over the rope's length)
    "arc60": lambda n, s: laid_along(_arc((0.0, 0.0), 1.0, 60.0, 120.0), n, s),
    "arc120": lambda n, s: laid_along(_arc((0.0, 0.0), 1.0, 30.0, 150.0), n, s),
    "arc180": lambda n, s: laid_along(_arc((0.0, 0.0), 1.0, 0.0, 180.0), n, s),
    # straight ropes off the centre, at angles the paper's goals do not have
    "line30_up": _line(30.0, (0.02, 0.09)),
    "line70_right": _line(70.0, (0.11, 0.0)),
    "line120_left": _line(120.0, (-0.1, 0.02)),
    # a zig-zag of five strokes at +-50 degrees
    "zigzag": lambda n, s: laid_along(_polyline(*[(k * np.cos(np.radians(50.0)),
                                                   (k % 2) * np.sin(np.radians(50.0)))
                                                  for k in range(6)]), n, s),
}


def _laid_once(build: Callable[[int, float], np.ndarray]) -> Callable[[int, float], np.ndarray]:
    """`build` computed once per (n_links, spacing): a shape is fixed, and laying it along a
    curve (laid_along's bisection) takes about a second each time. Callers get a copy."""
    laid = functools.lru_cache(maxsize=None)(build)
    return lambda n, s: laid(n, s).copy()


for _name, _build in _SHAPES.items():
    GOALS.add(_name)(_laid_once(_build))
GOAL_SETS = {SHAPES_SET: tuple(_SHAPES)}  # set name -> its goals, in order


def expand_goals(goals: Iterable[str]) -> tuple[str, ...]:
    """`goals` with every goal-set name (GOAL_SETS) replaced by its goals, duplicates
    dropped (first place kept): `("90", "shapes")` -> ("90", "S", "O", ...)."""
    out: list[str] = []
    for g in goals:
        out += GOAL_SETS.get(g, (g,))
    return tuple(dict.fromkeys(out))


def goal_seed_key(name: str) -> int:
    """The child_seed key of goal `name`'s episodes (see GOALS above)."""
    key = GOALS.get(name).meta.get("seed_key")
    if key is None:  # 2**32 and above: never one of the built-ins' small keys
        key = 2**32 + int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "big")
    return key


def shaped_goals() -> list[str]:
    """The goals with a builder (every goal but the held-out "random" one), in order."""
    return [g for g in GOALS.names() if GOALS.get(g).obj is not None]


def straight_goal_angles(goals: Iterable[str] | None = None) -> dict[str, float]:
    """name -> angle of the straight-rope goals among `goals` (default: every goal; only
    the goals asked about are looked up, so no other plugin is imported)."""
    goals = GOALS.names() if goals is None else [g for g in goals if g in GOALS]
    return {g: GOALS.get(g).angle_deg for g in goals
            if GOALS.get(g).meta.get("angle_deg") is not None}


def goal_label(goal: str) -> str:
    """Column header for a goal name: "90" -> "90°", "random" or a shape's name stays."""
    return f"{goal}°" if goal.isdigit() else goal


def goal_order(goals: Iterable[str]) -> list[str]:
    """`goals` in the paper's column order first, then the others as given."""
    goals = list(dict.fromkeys(goals))
    return [g for g in PAPER_GOALS if g in goals] + [g for g in goals if g not in PAPER_GOALS]


ROPE_RGB_THRESHOLD = 150  # rope pixels: every channel above this (CFM)


def rope_mask(image: np.ndarray, threshold: int = ROPE_RGB_THRESHOLD) -> np.ndarray:
    """bool (H, W): pixels whose three channels all exceed `threshold` (CFM's rule)."""
    return np.all(np.asarray(image)[..., :3] > threshold, axis=-1)


def geom_errors(links: np.ndarray, goal_links: np.ndarray) -> np.ndarray:
    """`geom_error` of many pairs at once: (N, L, 2) and (N, L, 2) (or (L, 2), shared) ->
    (N,) metres."""
    a = np.asarray(links, dtype=np.float64)
    b = np.broadcast_to(np.asarray(goal_links, dtype=np.float64), a.shape)
    if a.ndim != 3 or a.shape[-1] != 2:
        raise ValueError(f"geom_errors needs (N, n, 2) links, got {a.shape}")
    forward = np.linalg.norm(a - b, axis=-1).sum(-1)
    backward = np.linalg.norm(a - b[:, ::-1], axis=-1).sum(-1)
    return np.minimum(forward, backward)


def geom_error(links: np.ndarray, goal_links: np.ndarray) -> float:
    """Sum of per-link distances (m) to the goal, min over the goal's two orderings."""
    links, goal_links = np.asarray(links), np.asarray(goal_links)
    if links.shape != goal_links.shape or links.ndim != 2 or links.shape[1] != 2:
        raise ValueError(f"geom_error needs two (n, 2) arrays, got {links.shape} and "
                         f"{goal_links.shape}")
    return float(geom_errors(links[None], goal_links[None])[0])


def rope_axis(links: np.ndarray) -> tuple[float, float]:
    """(angle in degrees in [0, 180), elongation) of a rope's principal axis.

    Why: the geom error mixes orientation, straightness and position; this separates "laid
    straight, but which way?". The angle uses the goals' convention (`straight_goal_angles`: the
    world x axis is 0 degrees, counter-clockwise); the elongation is the ratio of the two
    singular values of the centred link positions, about 20+ for a straight rope of 25 links
    and 1-4 for a crumpled one.
    """
    centred = np.asarray(links, dtype=np.float64) - np.mean(links, axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    angle = float(np.degrees(np.arctan2(vt[0, 1], vt[0, 0])) % 180.0)
    return angle, float(sv[0] / max(sv[1], 1e-12))


def mask_iou(image_a: np.ndarray, image_b: np.ndarray) -> float:
    """Intersection over union of the two images' rope masks (1.0 when both are empty)."""
    a, b = rope_mask(image_a), rope_mask(image_b)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def mask_xor(image_a: np.ndarray, image_b: np.ndarray) -> int:
    """Number of pixels in exactly one of the two rope masks."""
    return int(np.logical_xor(rope_mask(image_a), rope_mask(image_b)).sum())


# ---- image costs: how near a rope image is to a goal image, from the pixels alone -----------
# A planner that sees only images needs a cost between two images; the true dynamics with
# each cost give its ceiling (the `oracle_<cost>` controllers) and the diagnostics' ranking
# check measures how each ranks drags (docs/evaluation.md, "Image costs"). Every cost maps
# K candidate images (K, H, W, 3) uint8 and one goal image (H, W, 3) to (K,) float64, smaller
# is nearer. A rope is a thin curve: a per-pixel cost is flat once the rope does not overlap
# the goal, so the costs that stay informative far from the goal compare the rope pixels as
# point sets (blurred masks, and best the sliced Wasserstein distance).
IMAGE_COSTS: Registry[Callable[[np.ndarray, np.ndarray], np.ndarray]] = Registry(
    "image cost", "ropelab.image_costs")
SW_DIRECTIONS = 16  # sliced Wasserstein: projection directions pi k / P, k < P
SW_QUANTILES = 32  # ... and quantile levels (j + 0.5) / Q per direction


def _pixel_uv(size: int) -> np.ndarray:
    """(size * size, 2) normalised (u, v) of the pixel centres, row-major (ropelab.sim)."""
    c = (2 * np.arange(size) + 1) / size - 1.0
    u, v = np.meshgrid(c, c)
    return np.stack([u.ravel(), v.ravel()], axis=1)


def sliced_quantiles(images: np.ndarray, directions: int = SW_DIRECTIONS,
                     quantiles: int = SW_QUANTILES) -> np.ndarray:
    """(K, P Q) float64 descriptor φ with ||φ(a) − φ(b)||² = SW₂²(a, b), the sliced
    Wasserstein-2 distance between the rope-mask pixels of two images as uniform point sets:
    `sliced_mask_quantiles` of the images' threshold masks."""
    return sliced_mask_quantiles(rope_mask(np.asarray(images)), directions, quantiles)


def sliced_mask_quantiles(masks: np.ndarray, directions: int = SW_DIRECTIONS,
                          quantiles: int = SW_QUANTILES) -> np.ndarray:
    """`sliced_quantiles` of bool rope masks (K, H, W) themselves, whoever drew them (the
    threshold, the simulator's segmentation, a learned segmenter): per direction
    θ_k = π k / P, the Q quantiles (levels (j + ½) / Q, the empirical quantile function) of
    the mask pixels' projections u cos θ + v sin θ (normalised image units), divided by
    √(P Q). A mask without pixels is the point mass at the centre (zeros). A rope covers a
    few hundred pixels, so sorting them per mask is cheap."""
    masks = np.asarray(masks, dtype=bool)
    uv = _pixel_uv(masks.shape[-1])
    theta = np.pi * np.arange(directions) / directions
    axes = np.stack([np.cos(theta), np.sin(theta)])  # (2, P)
    levels = (np.arange(quantiles) + 0.5) / quantiles
    flat = masks.reshape(len(masks), -1)
    phi = np.zeros((len(masks), quantiles, directions))
    for k, mask in enumerate(flat):
        points = uv[mask]
        if len(points):
            projected = np.sort(points @ axes, axis=0)  # (n, P)
            phi[k] = projected[np.ceil(levels * len(points)).astype(int) - 1]
    return phi.transpose(0, 2, 1).reshape(len(masks), -1) / np.sqrt(directions * quantiles)


def blurred_masks(images: np.ndarray, sigma_px: float) -> np.ndarray:
    """(K, H W) rope masks blurred by a Gaussian of `sigma_px` (zero outside the image)."""
    return blur_masks(rope_mask(np.asarray(images)), sigma_px)


def blur_masks(masks: np.ndarray, sigma_px: float) -> np.ndarray:
    """`blurred_masks` of bool rope masks (K, H, W) themselves."""
    masks = np.asarray(masks, dtype=np.float64)
    i = np.arange(masks.shape[-1])
    g = np.exp(-(i[:, None] - i[None, :]) ** 2 / (2 * sigma_px ** 2))
    g /= np.sqrt(2 * np.pi) * sigma_px
    return (g @ masks @ g.T).reshape(len(masks), -1)


def add_descriptor_cost(name: str, phi: Callable[[np.ndarray], np.ndarray],
                        of_masks: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
    """Register the image cost ||φ(candidate) − φ(goal)||² of a per-image descriptor φ
    ((K, H, W, 3) uint8 -> (K, D)); the entry keeps φ as `descriptor` (a Euclidean cost, so a
    latent distance can be trained to regress it: the metric term, config.terms) and, for a
    cost that reads the image only through its rope mask, `mask_descriptor`: the same φ of
    bool masks (K, H, W), so that φ can be computed on a mask from elsewhere than the
    colour threshold (the stored segmentation, a learned segmenter)."""
    def cost(images: np.ndarray, goal_image: np.ndarray) -> np.ndarray:
        a, b = phi(np.asarray(images)), phi(np.asarray(goal_image)[None])
        return ((a - b) ** 2).sum(axis=1)

    IMAGE_COSTS.add(name, descriptor=phi, mask_descriptor=of_masks)(cost)


add_descriptor_cost("sw", sliced_quantiles, sliced_mask_quantiles)
add_descriptor_cost("blur4", lambda images: blurred_masks(images, 4.0),
                    lambda masks: blur_masks(masks, 4.0))
add_descriptor_cost("blur8", lambda images: blurred_masks(images, 8.0),
                    lambda masks: blur_masks(masks, 8.0))
add_descriptor_cost("pixel", lambda images: images.reshape(len(images), -1).astype(np.float64))
IMAGE_COSTS.add("xor", descriptor=None)(  # not Euclidean: no descriptor
    lambda images, goal: (rope_mask(np.asarray(images)) != rope_mask(goal)[None])
    .reshape(len(images), -1).sum(axis=1).astype(np.float64))
