"""The one trainer (`ropelab train`) and the checkpoint loader the planner uses."""

from ropelab.train.checkpoint import load_model
from ropelab.train.loop import train

__all__ = ["load_model", "train"]
