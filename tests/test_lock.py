"""The installed environment is the lock: every package requirements.lock pins is installed at
exactly that version. A fresh `make test` that resolved a newer MuJoCo (or anything else) fails
here, by name, instead of in a golden-trajectory test far away."""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def locked() -> dict[str, str]:
    """Package name -> version, from the lock's requirement lines."""
    pins = {}
    for line in LOCK.read_text().splitlines():
        m = PIN.match(line)
        if m:
            pins[m.group(1).lower().replace("_", "-")] = m.group(2)
    return pins


def torch_override() -> str:
    """The TORCH_SPEC that scripts/setup.sh installed instead of the lock's torch, if any."""
    spec = Path(sys.prefix) / ".ropelab-torch-spec"
    return spec.read_text().strip() if spec.is_file() else ""


def test_lock_pins_the_simulator_and_torch():
    pins = locked()
    assert pins.get("mujoco") == "4.0.1", "published results were made with MuJoCo 4.0.1"
    assert "torch" in pins and "numpy" in pins and "pytest" in pins


def test_installed_versions_equal_the_lock():
    wrong = []
    for name, want in locked().items():
        if name == "torch" and torch_override():
            continue  # setup.sh installed TORCH_SPEC on purpose
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}: not installed (lock: {want})")
            continue
        if have != want:
            wrong.append(f"{name}: installed {have}, lock {want}")
    if wrong:
        pytest.fail("the environment differs from requirements.lock (rerun scripts/setup.sh): "
                    + "; ".join(wrong))
