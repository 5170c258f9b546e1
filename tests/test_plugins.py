"""Extensions from other packages: pip-installed beside ropelab, found through their entry
points, used by the whole smoke study and by train, eval and plan, with no file of ropelab's
src/ changed. tests/plugins/ropelab_mlp_method adds a method (group `ropelab.methods`; the
example of docs/architecture.md, a test below checks that the two are the same code);
tests/plugins/ropelab_extras adds a goal shape, a controller and a planner optimizer, one
module each (groups `ropelab.goals`, `ropelab.controllers`, `ropelab.optimizers`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = Path(__file__).parent / "plugins" / "ropelab_mlp_method"
EXTRAS = Path(__file__).parent / "plugins" / "ropelab_extras"
NAME = "mlp_contrastive"  # its entry point's name
GOAL, CONTROLLER, OPTIMIZER = "arc", "nudge", "best_of_two"  # the extras' names
SMOKE = ["--set", "eval.workers=1", "--set", "data.workers=1"]  # spawn costs more than it saves


def _src_status() -> str | None:
    """`git status` of src/ (None outside a git checkout): the install must not touch it."""
    try:
        r = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
    except OSError:
        return None
    return r.stdout if r.returncode == 0 else None


def _ropelab(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ropelab", *args], env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> dict:
    """The plugin installed into a temporary site directory, and the smoke study run with it."""
    root = tmp_path_factory.mktemp("plugin")
    before = _src_status()
    site = root / "site"
    for package in (PLUGIN, EXTRAS):
        source = root / package.name  # setuptools builds in the source tree: keep tests/ clean
        shutil.copytree(package, source)
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                        "--no-build-isolation", "--no-index", "--target", str(site),
                        str(source)], check=True, capture_output=True, timeout=300)
    path = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    study = root / "study"
    # the plugin method is the study's only trained method: the extras' optimizer plans with it
    variant = f'study.variants={{"{NAME} {OPTIMIZER}": [model.method={NAME}, plan.horizon=2, ' \
              f'plan.optimizer={OPTIMIZER}]}}'
    r = _ropelab(env, "reproduce", "--profile", "smoke", "--out", str(study), *SMOKE,
                 "--set", f"study.methods=[{NAME}]",
                 "--set", f"study.controllers=[noop,{CONTROLLER}]",
                 "--set", f"eval.goals=[90,{GOAL},random]", "--set", variant)
    assert r.returncode == 0, r.stderr[-4000:]
    return {"env": env, "study": study, "root": root, "src_before": before}


def test_the_report_shows_the_plugin_in_every_table(plugin):
    md = (plugin["study"] / "report.md").read_text()
    tables = {m.group(1): m.group(2) for m in re.finditer(r"## (Table \d)[^\n]*\n(.*?)(?=\n## )",
                                                          md, re.S)}
    assert set(tables) == {"Table 1", "Table 2", "Table 3"}
    for section in tables.values():
        row = next(line for line in section.splitlines() if line.startswith(f"| {NAME} |"))
        assert "(—)" in row  # the paper has no number for it
    assert f"| {NAME} − noop |" in tables["Table 1"] and f"| {NAME} − noop |" in tables["Table 2"]
    stages = json.loads((plugin["study"] / "stages.json").read_text())
    assert {f"train/{NAME}/nodr", f"train/{NAME}/dr", f"eval/{NAME}/dr"} <= set(stages)


def test_train_eval_and_plan_find_the_plugin(plugin):
    env, root = plugin["env"], plugin["root"]
    data = next((plugin["study"] / "data").glob("nodr-*"))
    run = root / "run"
    r = _ropelab(env, "train", "--method", NAME, "--config", "smoke", "--data", str(data),
                 "--out", str(run), "--set", "model.width=32")
    assert r.returncode == 0, r.stderr[-4000:]
    r = _ropelab(env, "eval", "--run", str(run), "--data", str(data), "--out", str(root / "ev"),
                 "--config", "smoke", "--goals", "90", "--workers", "1")
    assert r.returncode == 0, r.stderr[-4000:]
    assert json.loads((root / "ev" / "results.json").read_text())["method"] == NAME
    r = _ropelab(env, "plan", "--run", str(run), "--goal", "90", "--out", str(root / "plan"),
                 "--actions", "1", "--candidates", "4")
    assert r.returncode == 0, r.stderr[-4000:]
    assert json.loads((root / "plan" / "plan.json").read_text())["method"] == NAME


def test_an_unknown_method_lists_built_in_and_plugin_methods(plugin):
    r = _ropelab(plugin["env"], "train", "--method", "nosuch", "--data", "d", "--out", "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "unknown method 'nosuch'" in r.stderr and "ours" in r.stderr and NAME in r.stderr


def test_no_file_under_src_changed(plugin):
    if plugin["src_before"] is None:
        pytest.skip("not a git checkout")
    assert _src_status() == plugin["src_before"]


def test_docs_show_exactly_the_plugin():
    """docs/architecture.md's example method and entry point are this plugin's code."""
    docs = (ROOT / "docs" / "architecture.md").read_text()
    blocks = re.findall(r"```(?:python|toml)\n(.*?)```", docs, re.S)
    assert (PLUGIN / "ropelab_mlp_method.py").read_text() in blocks
    entry = (PLUGIN / "pyproject.toml").read_text().split("[project.entry-points", 1)[1]
    assert any("[project.entry-points" + entry.split("\n\n")[0] in b for b in blocks)


def test_the_goal_controller_and_optimizer_of_another_package_run_in_the_study(plugin):
    md = (plugin["study"] / "report.md").read_text()
    table1 = md.split("## Table 1", 1)[1].split("\n## ", 1)[0]
    assert f"| random | {GOAL} |" in table1.splitlines()[2]  # a column of its own, last
    assert f"| {CONTROLLER} |" in table1 and f"| {NAME} {OPTIMIZER} |" in table1
    stages = json.loads((plugin["study"] / "stages.json").read_text())
    assert {f"eval/{CONTROLLER}/nodr", f"eval/{NAME} {OPTIMIZER}/nodr"} <= set(stages)
    result = next((plugin["study"] / "results" / "nodr").glob(f"{CONTROLLER}-*/results.json"))
    goals = {e["goal"] for e in json.loads(result.read_text())["episodes"]}
    assert goals == {"90", GOAL, "random"}


PROBE = ("import sys\nfrom ropelab.cli import main\nrc = main(sys.argv[1:])\n"
         "names = ('torch', 'ropelab_mlp_method', 'ropelab_arc_goal', "
         "'ropelab_nudge_controller', 'ropelab_best_of_two')\n"
         "print('LOADED', [n for n in names if n in sys.modules])\nsys.exit(rc)")


def _loaded(env: dict[str, str], *args: str) -> str:
    """The watched modules a `ropelab ARGS` process had loaded when it finished."""
    r = subprocess.run([sys.executable, "-c", PROBE, *args], env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.strip().splitlines()[-1]


def test_collect_and_report_load_no_torch_and_no_plugin_method(plugin, tmp_path):
    """`ropelab collect` loads neither torch nor any plugin; `ropelab report` of a study with
    a plugin method loads neither torch nor that method, only the registry entries (goal,
    controller) the study ran, to describe them. A broken method plugin breaks neither."""
    assert _loaded(plugin["env"], "collect", "--out", str(tmp_path / "d"), "--trajectories",
                   "2", "--length", "2", "--test-trajectories", "1", "--workers", "1") \
        == "LOADED []"
    assert _loaded(plugin["env"], "report", str(plugin["study"])) == \
        "LOADED ['ropelab_arc_goal', 'ropelab_nudge_controller']"


# ---- the one entry-point loader (ropelab.utils.registry), without installing anything -------
def _points(group: str, *values: tuple[str, str]) -> list:
    from importlib.metadata import EntryPoint

    return [EntryPoint(name, value, group) for name, value in values]


def test_every_group_reports_a_broken_plugin_the_same_way(monkeypatch):
    """The registries of controllers, optimizers and goals, and the method registry of the
    config layer, load through one loader: a plugin that fails to import is one UserError
    naming the kind, the name and the entry point, and saying why."""
    from ropelab.config import base
    from ropelab.utils import registry
    from ropelab.utils.errors import UserError

    group = "ropelab.test_broken_widgets"  # a group of its own: the loader caches by group
    monkeypatch.setattr(registry, "entry_points", lambda g: {
        ep.name: ep for ep in _points(g, ("broken", "no_such_module"),
                                      ("silent", "json"))} if g == group else {})
    widgets = registry.Registry("widget", group)
    assert widgets.names() == ["broken", "silent"]  # listed, none imported
    message = (f"widget 'broken' (entry point {group} broken = no_such_module) failed to load: "
               "No module named 'no_such_module'")
    with pytest.raises(UserError) as broken:
        widgets.get("broken")
    assert str(broken.value) == message
    with pytest.raises(UserError, match="widget 'silent': module json did not register it"):
        widgets.get("silent")  # it imports, but registers nothing
    points = {ep.name: ep for ep in _points(base.ENTRY_POINT_GROUP,
                                            ("broken", "no_such_module:Model"))}
    monkeypatch.setattr(base, "plugin_entry_points", lambda: points)
    with pytest.raises(UserError) as method:
        base.load_plugin("broken")
    assert str(method.value) == (
        f"method 'broken' (entry point {base.ENTRY_POINT_GROUP} broken = no_such_module:Model) "
        "failed to load: No module named 'no_such_module'")


def test_of_two_plugins_with_one_name_the_first_wins_and_the_other_is_logged(
        monkeypatch, caplog):
    from importlib import metadata

    from ropelab.utils import registry

    group = "ropelab.test_twice_named"
    found = _points(group, ("twice", "first_module"), ("twice", "second_module"),
                    ("once", "third_module"))
    monkeypatch.setattr(metadata, "entry_points", lambda group: [
        ep for ep in found if ep.group == group])
    with caplog.at_level("WARNING", logger="ropelab"):
        points = registry.entry_points(group)
    assert {name: ep.value for name, ep in points.items()} == {"twice": "first_module",
                                                              "once": "third_module"}
    assert f"ignoring entry point {group} twice = second_module: the name is taken" \
        in caplog.text


def test_an_optional_fact_has_its_default_unless_given():
    """`Registry(defaults=...)`: every entry answers for an optional fact, so callers read it
    without asking whether it was given."""
    from ropelab.utils.registry import Registry

    def default() -> str:
        return "default"

    widgets = Registry("widget", "ropelab.test_defaults", required=("size",),
                       defaults={"check": default})
    widgets.add("plain", size=1)("a")
    widgets.add("own", size=2, check=str.upper)("b")
    assert widgets.get("plain").check is default and widgets.get("own").check is str.upper
    assert widgets.get("plain").size == 1
    with pytest.raises(TypeError, match="register it with size"):
        widgets.add("no_size")
