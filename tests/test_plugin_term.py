"""A training term from another package: tests/plugins/ropelab_extra_term (group
`ropelab.terms`, a slowness penalty) pip-installed beside ropelab, trained into a model with
`--set model.terms=...` from outside src/, listed by `ropelab train --help`, and reloaded
from the run's checkpoint by the planner."""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

PLUGIN = Path(__file__).parent / "plugins" / "ropelab_extra_term"
TERMS = "model.terms={info_nce: {}, slowness: {weight: 0.5}}"


def _ropelab(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ropelab", *args], env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, tiny_dataset) -> dict:
    """The plugin installed into a temporary site directory, and a run of ours trained on the
    tiny data set with InfoNCE and the plugin's term."""
    root = tmp_path_factory.mktemp("term")
    source, site = root / PLUGIN.name, root / "site"
    shutil.copytree(PLUGIN, source)  # setuptools builds in the source tree: keep tests/ clean
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--target", str(site), str(source)],
                   check=True, capture_output=True, timeout=300)
    path = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    data, run = tiny_dataset, root / "run"
    r = _ropelab(env, "train", "--config", "smoke", "--data", str(data), "--out", str(run),
                 "--set", TERMS)
    assert r.returncode == 0, r.stderr[-4000:]
    return {"env": env, "root": root, "data": data, "run": run}


def test_the_plugin_term_trains_and_reports_its_metric(trained):
    with open(trained["run"] / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(math.isfinite(float(r["slowness"])) and float(r["slowness"]) > 0
                        for r in rows)
    ckpt = torch.load(trained["run"] / "checkpoints" / "last.pt", weights_only=True)
    assert ckpt["model_config"]["terms"] == {"info_nce": {"weight": 1.0, "own_negative": False},
                                             "slowness": {"weight": 0.5}}


def test_the_run_reloads_with_the_plugin_term(trained):
    out = trained["root"] / "plan"
    r = _ropelab(trained["env"], "plan", "--run", str(trained["run"]), "--goal", "90",
                 "--out", str(out), "--actions", "1", "--candidates", "4")
    assert r.returncode == 0, r.stderr[-4000:]


def test_train_help_lists_built_in_and_plugin_terms(trained):
    r = _ropelab(trained["env"], "train", "--help")
    assert r.returncode == 0, r.stderr[-4000:]
    assert "slowness: Consecutive frames' latents pulled together" in r.stdout
    assert "change: The error on the descriptor change" in r.stdout


def test_an_unknown_term_lists_the_known_ones(trained):
    r = _ropelab(trained["env"], "train", "--config", "smoke", "--data", str(trained["data"]),
                 "--out", str(trained["root"] / "bad"),
                 "--set", "model.terms={info_nce: {}, nosuch: {}}")
    assert r.returncode != 0
    assert "unknown term 'nosuch'; known: info_nce, prediction" in r.stderr
    assert "slowness" in r.stderr.splitlines()[-1]


def test_docs_show_exactly_the_plugin_term():
    """docs/architecture.md's example term and entry point are this plugin's code."""
    docs = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    blocks = docs.split("### Adding a term", 1)[1].split("### ", 1)[0]
    assert (PLUGIN / "ropelab_slowness_term.py").read_text() in blocks
    entry = (PLUGIN / "pyproject.toml").read_text().split("[project.entry-points", 1)[1]
    assert "[project.entry-points" + entry.split("\n\n")[0] in blocks
