"""The contact sheet: a real PNG with samples and goal images."""

from __future__ import annotations

import numpy as np
from PIL import Image

from ropelab.cli import main


def test_show_writes_a_png(tiny_dataset_dr, tmp_path):
    out = tmp_path / "sheet.png"
    assert main(["show", str(tiny_dataset_dr), "--out", str(out), "--samples", "6"]) == 0
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape[0] > 200 and image.shape[1] > 400
    assert image.std() > 10  # not blank
