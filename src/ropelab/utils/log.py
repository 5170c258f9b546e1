"""Logging set-up: one format for every stage, quiet by default for libraries."""

from __future__ import annotations

import logging
import sys


def get_logger(name: str) -> logging.Logger:
    """A module logger writing `ropelab: message` to stderr."""
    logger = logging.getLogger(name)
    root = logging.getLogger("ropelab")
    if not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        root.addHandler(handler)
        root.setLevel(logging.INFO)
    return logger
