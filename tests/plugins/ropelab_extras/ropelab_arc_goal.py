"""A goal shape: the rope bent into a half circle, opening downwards in the image."""

import numpy as np

from ropelab.task import GOALS


@GOALS.add("arc")
def arc(n_links: int, spacing_m: float) -> np.ndarray:
    """(n_links, 2) link centres on a half circle whose length is the rope's."""
    radius = (n_links - 1) * spacing_m / np.pi
    theta = np.linspace(np.pi, 0.0, n_links)
    return np.stack([radius * np.cos(theta), radius * np.sin(theta) - radius / 2], axis=1)
