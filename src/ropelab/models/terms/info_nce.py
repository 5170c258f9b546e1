"""InfoNCE, the paper's loss (docs/paper.md §5): the prediction z_pred = f(g(o_t), a_t) must be
nearer (squared L2) to its own z_{t+1} than to the candidates, the batch's other latents
(`model.negatives`: their current encodings z_t as in CFM's train_cfm.py, the row's own z_t
excluded unless `own_negative`, or their next ones), plus the extra negatives other parts add.
Under DDP the candidates are gathered from every rank with gradients, so each row keeps
128 W - 1 negatives."""

from __future__ import annotations


import torch
from torch import Tensor

from ropelab.config.terms import InfoNCEConfig
from ropelab.models.losses import info_nce_with_accuracy
from ropelab.models.terms.base import Encoded, Host, Step, Term
from ropelab.utils import distributed
from ropelab.utils.errors import UserError



class InfoNCE(Term):
    """The contrastive term; its metric is the rows' accuracy (positive scored highest)."""

    adds = ("accuracy",)
    cfg: InfoNCEConfig

    def __init__(self, cfg: InfoNCEConfig, model: Host) -> None:
        super().__init__(cfg, model)
        if cfg.weight < 0:
            raise UserError(f"model.terms.info_nce.weight must be >= 0, got {cfg.weight}")
        if cfg.own_negative and model.cfg.negatives != "current":
            raise UserError("own_negative needs negatives=current (the candidates that hold "
                            "the row's own current latent)")
        self.trains_latent = cfg.weight > 0

    def check(self, parts: list[Term], model: Host) -> None:
        """Weight 0 leaves the latent untrained: only as the control of a term that trains
        something else (a change head), with no term that trains the latent."""
        others = [p for p in parts if p is not self]
        if self.cfg.weight == 0 and (not any(p.adds for p in others)
                                     or any(p.trains_latent for p in others)):
            raise UserError("info_nce weight 0 (info_nce_weight=0 in the old spelling) leaves "
                            "the latent untrained: it needs a change term with a head and no "
                            "metric or prediction term")

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc, negatives = step.enc, step.model.cfg.negatives
        if negatives == "current":
            cand, cand_frame = enc.z_t, enc.frame_t
        else:
            cand, cand_frame = enc.z_next, enc.frame_next
        # Candidates from every rank (identity without DDP). Frame ids are unique within a
        # rank; offset by rank * n_frames they are unique across ranks too.
        n_local = cand.shape[0]
        cand = distributed.gather_with_grad(cand)
        ranks = torch.arange(cand.shape[0] // n_local, device=cand.device)
        cand_frame = (ranks[:, None] * n_frames_of(enc) + cand_frame[None, :]).flatten()
        own = distributed.rank() * n_frames_of(enc)
        mask = cand_frame[None, :] != (enc.frame_next + own)[:, None]  # (rows, candidates)
        if not self.cfg.own_negative:
            mask &= cand_frame[None, :] != (enc.state_of_rows(enc.frame_t) + own)[:, None]
        for extra, extra_mask in enc.negatives:  # local: rotations, same-state branches
            cand = torch.cat((cand, extra))
            mask = torch.cat((mask, extra_mask), dim=1)
        nce, accuracy = info_nce_with_accuracy(step.z_pred, enc.z_next, cand, mask)
        return self.cfg.weight * nce, {"accuracy": accuracy}


def n_frames_of(enc: Encoded) -> int:
    """Frames per rank: the span of the frame ids."""
    return len(enc.z_frames)
