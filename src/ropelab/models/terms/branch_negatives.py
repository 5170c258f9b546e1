"""Branch negatives: batches of same-state drags (data collected with --branches), each row's
siblings' next frames as its negatives besides the batch's: the outcomes a planner must tell
apart from one state (docs/training.md, "Branches")."""

from __future__ import annotations


import torch
from torch import Tensor

from ropelab.models.terms.base import Encoded, Host, Term
from ropelab.utils.errors import UserError


class BranchNegatives(Term):
    """Reads branch batches: obs (B, ...), action (B, NB, 4), next_obs (B, NB, ...)."""

    needs = ("obs", "action", "next_obs")
    data_kind = "branch"

    def check(self, parts: list[Term], model: Host) -> None:
        """Branch batches are read whole: no sequence batches, no extra frames of others."""
        if model.cfg.encode_once or any(type(p).extra_frames is not Term.extra_frames
                                        for p in parts):
            raise UserError("branch_negatives reads branch batches: set encode_once=false and "
                            "leave rotation_negatives out")

    def encode(self, model: Host, batch: dict[str, Tensor]) -> Encoded:
        """B states, each with NB drags (branch 0 the recorded one): B NB transitions from
        one encoder call on [obs; every next_obs]; frame ids: state b, next B + b NB + k.
        With negatives=current the other branches' next frames of the same state are negatives
        of a row (with next they are candidates anyway)."""
        obs, next_obs, action = batch["obs"], batch["next_obs"], batch["action"]
        B, NB = action.shape[:2]
        z = model.encode(torch.cat((obs, next_obs.flatten(0, 1))))
        ids = torch.arange(B + B * NB, device=z.device)
        state = torch.arange(B, device=z.device).repeat_interleave(NB)
        z_next = z[B:]
        negatives = []
        if model.cfg.negatives == "current":
            # a drag shorter than the tolerance moves nothing: two such siblings have the same
            # frame, which must not be a negative of the other
            flat = next_obs.flatten(2)
            same = (flat[:, :, None] == flat[:, None, :]).all(-1)  # (B, NB, NB)
            sibling = torch.block_diag(*(~s for s in same))
            negatives.append((z_next, sibling))
        return Encoded(z[:B], z_next, action.flatten(0, 1), ids[:B], ids[B:], state, z,
                       torch.cat((obs, next_obs.flatten(0, 1))), negatives)
