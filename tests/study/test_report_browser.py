"""The HTML report opens in a real browser: headless Chromium renders it, not blank.

Slow (a browser start, and the tiny study where no other module of the process built it)
and needs Debian's chromium (`make test-slow` installs it), so it runs outside the default
suite.
"""

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_report_html_renders_in_headless_chromium(tiny_study, tmp_path):
    png = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,2000",
                    f"--screenshot={png}", (tiny_study / "report.html").as_uri()],
                   check=True, capture_output=True, timeout=120)
    shot = np.asarray(Image.open(png).convert("RGB")).astype(float)
    assert shot.std() > 10, "the screenshot is blank"
    # The table background is white and the inlined figures are green (the table plane).
    green = (shot[..., 1] > shot[..., 0] + 40) & (shot[..., 1] > shot[..., 2] + 20)
    assert green.mean() > 0.002, "no inlined figure visible"
