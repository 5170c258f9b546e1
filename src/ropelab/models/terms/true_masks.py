"""The true-masks part: privileged targets. A model with it reads the data set's stored rope
masks (data.masks), and every descriptor target its parts regress (`Step.targets`, the metric
term's pairs) is the image cost's descriptor of the frame's true mask instead of its
colour-threshold mask. It adds no loss and no module; at planning the model still sees pixels
only (the metric head's φ̂, or a segmenter's mask). The segmenter part reads the masks too, so
a model with a segmenter has these targets without it."""

from __future__ import annotations

from ropelab.models.terms.base import Term


class TrueMasks(Term):
    """Asks for the masks; the model hands them to every part (`Encoded.masks`)."""

    needs = ("mask",)
