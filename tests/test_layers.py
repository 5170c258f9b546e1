"""The layers hold where it matters to a user: configs, collection and the report load no
torch (and so no model, and no plugin method), and the package imports only downwards (the
`lint-imports` contract in pyproject.toml, which `make test` runs)."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter has loaded after running `code`."""
    r = subprocess.run([sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sys.modules))"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return set(r.stdout.strip().splitlines()[-1].split())


@pytest.mark.parametrize("code", [
    "import ropelab.config",
    "from ropelab.config import Config, load_profile; Config(); load_profile('quick')",
    "import ropelab.cli; ropelab.cli.build_parser()",
    "import ropelab.report",
    "import ropelab.data.collect, ropelab.sim.draw, ropelab.plan.controllers",
])
def test_no_torch(code):
    loaded = _modules_after(code)
    assert "torch" not in loaded and not any(m.startswith("ropelab.models.") for m in loaded)


def test_config_loads_no_simulator():
    loaded = _modules_after("import ropelab.config; ropelab.config.Config()")
    assert "mujoco" not in loaded and "ropelab.config.base" in loaded  # the probe sees modules
