"""ropelab.eval — the paired evaluation; the task's metrics are re-exported here."""

from ropelab.task import geom_error, mask_iou, mask_xor

__all__ = ["geom_error", "mask_iou", "mask_xor"]
