"""The layers hold where it matters to a user: configs, collection and the report load no
torch (and so no model, and no plugin method), and the package imports only downwards (the
`lint-imports` contract in pyproject.toml, which `make test` runs)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

CONFIG = "import ropelab.config; ropelab.config.Config()"
# Run in this order in one fresh interpreter, the modules loaded recorded after each: sys.modules
# only grows, so a snippet that loaded torch (or the simulator) shows it in its own record,
# and the snippets that load the simulator come last.
SNIPPETS = [
    CONFIG,
    "import ropelab.config",
    "from ropelab.config import Config, load_profile; Config(); load_profile('quick')",
    "import ropelab.cli; ropelab.cli.build_parser()",
    "import ropelab.report",
    "import ropelab.data.collect, ropelab.sim.draw, ropelab.plan.controllers",
]
PROBE = """import json, sys
loaded = []
for code in json.loads(sys.argv[1]):
    exec(code, {})
    loaded.append(sorted(sys.modules))
print(json.dumps(loaded))"""


@pytest.fixture(scope="module")
def modules_after() -> dict[str, set[str]]:
    """Snippet -> the modules a fresh interpreter has loaded after running it (and the
    snippets before it)."""
    r = subprocess.run([sys.executable, "-c", PROBE, json.dumps(SNIPPETS)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    loaded = json.loads(r.stdout.strip().splitlines()[-1])
    return {code: set(modules) for code, modules in zip(SNIPPETS, loaded)}


@pytest.mark.parametrize("code", SNIPPETS[1:])
def test_no_torch(modules_after, code):
    loaded = modules_after[code]
    assert "torch" not in loaded and not any(m.startswith("ropelab.models.") for m in loaded)


def test_config_loads_no_simulator(modules_after):
    loaded = modules_after[CONFIG]
    assert "mujoco" not in loaded and "ropelab.config.base" in loaded  # the probe sees modules
    assert "torch" not in loaded
