"""The segmenter part: privileged perception. A small U-Net maps the RGB frame to rope-mask
logits and trains with BCE on the simulator's segmentation stored in the data set
(`data.masks`); it is the model's eye at planning time, where the descriptor of a frame
(`ContrastiveModel.head_targets`, the anchored cost's φ(o_t) and φ(goal)) is the image cost's
descriptor of the segmenter's mask instead of the colour threshold's, which the hard visuals
break. It reads the frames, not the latent: the encoder's gradients and its own never meet.
The evidence: docs/training.md, "Parts", the segmenter.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional

from ropelab.config.terms import SegmenterConfig
from ropelab.models.base import obs_to_float
from ropelab.models.terms.base import Host, Step, Term, weight_of
from ropelab.utils.errors import UserError

GROUPS = 4  # GroupNorm groups: batch-size free, so planning's single frames see the same net


def _block(cin: int, cout: int) -> nn.Sequential:
    """Two 3x3 convolutions, each normalised and rectified, at one resolution."""
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.GroupNorm(GROUPS, cout),
                         nn.ReLU(), nn.Conv2d(cout, cout, 3, padding=1),
                         nn.GroupNorm(GROUPS, cout), nn.ReLU())


class UNetLite(nn.Module):
    """Three levels (w, 2w, 4w channels at 64, 32, 16 px) and skip connections: a rope is a
    few pixels wide, so the full-resolution skip carries where it is and the coarse levels
    what it is (rope, not a distractor of the same colour)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        w = width
        self.down1, self.down2, self.down3 = _block(3, w), _block(w, 2 * w), _block(2 * w, 4 * w)
        self.up2 = nn.ConvTranspose2d(4 * w, 2 * w, 2, stride=2)
        self.dec2 = _block(4 * w, 2 * w)
        self.up1 = nn.ConvTranspose2d(2 * w, w, 2, stride=2)
        self.dec1 = _block(2 * w, w)
        self.out = nn.Conv2d(w, 1, 1)

    def forward(self, x: Tensor) -> Tensor:
        """float (N, 3, H, W) in [0, 1], H and W multiples of 4 -> logits (N, H, W)."""
        e1 = self.down1(x)
        e2 = self.down2(functional.max_pool2d(e1, 2))
        e3 = self.down3(functional.max_pool2d(e2, 2))
        d2 = self.dec2(torch.cat((self.up2(e3), e2), dim=1))
        d1 = self.dec1(torch.cat((self.up1(d2), e1), dim=1))
        return self.out(d1)[:, 0]


def mask_iou(predicted: Tensor, true: Tensor) -> Tensor:
    """Intersection over union of two bool mask batches (N, H, W), pooled over the batch's
    pixels (1 where both are empty)."""
    union = (predicted | true).sum()
    return torch.where(union > 0, (predicted & true).sum() / union.clamp_min(1),
                       torch.ones((), device=union.device))


class Segmenter(Term):
    """The segmenter (the module `segmenter`); its metrics are its BCE and the batch's IoU."""

    needs = ("mask",)
    adds = ("segmenter", "mask_iou")
    perceives = True
    cfg: SegmenterConfig

    def __init__(self, cfg: SegmenterConfig, model: Host) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "segmenter")
        if cfg.width < GROUPS or cfg.width % GROUPS:
            raise UserError(f"model.terms.segmenter.width must be a positive multiple of "
                            f"{GROUPS}, got {cfg.width}")
        if cfg.pos_weight <= 0:
            raise UserError(f"model.terms.segmenter.pos_weight must be > 0, got "
                            f"{cfg.pos_weight}")
        self.net = UNetLite(cfg.width)
        model.add_module("segmenter", self.net)

    def check(self, parts: list[Term], model: Host) -> None:
        """Its mask feeds the descriptor: without a part that regresses one it serves
        nothing."""
        if model.descriptor is None:
            raise UserError("the segmenter part's mask feeds an image cost's descriptor: add "
                            "a part that regresses one (change or metric)")

    def logits(self, images: Tensor) -> Tensor:
        """Rope-mask logits (N, H, W) of uint8 frames (N, H, W, 3), float32, autocast off."""
        with torch.autocast(images.device.type, enabled=False):
            return self.net(obs_to_float(images).float())

    @torch.no_grad()
    def segment(self, images: Tensor) -> Tensor:
        """The rope mask it sees: probability above one half (logit > 0)."""
        return self.logits(images) > 0

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc = step.enc
        logits = self.logits(enc.images)
        true = enc.masks.float()
        bce = functional.binary_cross_entropy_with_logits(
            logits, true, pos_weight=torch.tensor(self.cfg.pos_weight, device=logits.device))
        # soft Dice: the rope is a few percent of the pixels, and BCE alone first settles on
        # "no rope anywhere"; the overlap term pays for every rope pixel found from the start
        p = torch.sigmoid(logits)
        dice = 1 - 2 * (p * true).sum() / (p.sum() + true.sum()).clamp_min(1.0)
        loss = bce + dice
        return self.weight * loss, {"segmenter": loss.detach(),
                                    "mask_iou": mask_iou(logits.detach() > 0, enc.masks)}
