"""ropelab.eval — the paired evaluation; the metrics are re-exported here."""

from ropelab.eval.metrics import geom_error, mask_iou, mask_xor

__all__ = ["geom_error", "mask_iou", "mask_xor"]
