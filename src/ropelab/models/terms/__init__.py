"""The contrastive model's parts: training terms and the planning costs they serve.

A part is one module here (or in another package) and its settings in `config.terms`,
registered by name with the part's class. `ContrastiveModel` builds `model.terms`' parts in
registration order and calls only the hooks of `base.Term`, so neither it nor the trainer
knows any part by name. The planning costs: `latent_distance` (the model's `distance`) and
`anchored` (`plan.anchor_cost`). docs/architecture.md, "Adding a term".
"""

from __future__ import annotations

import importlib

from ropelab.config.terms import TERMS
from ropelab.models.terms.base import Term
from ropelab.utils.errors import UserError


def part_class(name: str) -> type[Term]:
    """The part class registered for term `name` (its module imported on first use)."""
    part = TERMS.get(name).part
    if isinstance(part, str):
        module, _, attr = part.partition(":")
        part = getattr(importlib.import_module(module), attr)
    if not (isinstance(part, type) and issubclass(part, Term)):
        raise UserError(f"term {name!r}: its part {part!r} is not a ropelab Term subclass")
    return part
