"""`evaluate`: every output file, identical episodes across methods, the oracle cache, the
comparison report, and worker-count independence."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ropelab.config import Config, EvalConfig, PlanConfig
from ropelab.eval.evaluate import evaluate
from ropelab.eval.results import load_results
from ropelab.eval.report import compare, write_comparison
from ropelab.utils.errors import UserError

ACTIONS = 3


def small_config(**eval_fields) -> Config:
    fields = {"goals": ("90", "random"), "episodes": 2, "workers": 1, "oracle_candidates": 2,
              **eval_fields}
    return Config(plan=PlanConfig(candidates=8, actions=ACTIONS), eval=EvalConfig(**fields))


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory, tiny_dataset, untrained_run):
    root = tmp_path_factory.mktemp("eval")
    cfg = small_config()
    dirs = {"ours": evaluate(cfg, tiny_dataset, root / "ours", run=untrained_run,
                             progress=False)}
    for name in ("random", "noop"):
        dirs[name] = evaluate(cfg, tiny_dataset, root / name, controller=name, progress=False)
    dirs["oracle"] = evaluate(cfg, tiny_dataset, root / "oracle", controller="oracle",
                              episodes_file=dirs["ours"] / "episodes.json", progress=False)
    return dirs


def test_every_output_is_written(evaluated):
    out = evaluated["ours"]
    for name in ("results.json", "episodes.json", "episodes.csv", "summary.csv", "table.md",
                 "curves.png", "frames/90.npy", "frames/random.npy", "examples/90.png",
                 "examples/random.png"):
        assert (out / name).is_file(), name
    res = load_results(out)
    assert res["kind"] == "model" and res["method"] == "ours" and res["label"] == "ours"
    assert res["dr"] == {"episodes_under_dr": False, "model_trained_with_dr": False,
                         "test_split_dr": False, "episodes_level": "none",
                         "model_trained_level": "none"}
    assert len(res["episodes"]) == 4
    assert all(len(e["errors"]) == ACTIONS + 1 for e in res["episodes"])
    assert np.load(out / "frames" / "90.npy").shape == (ACTIONS + 1, 64, 64, 3)
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert [r["goal"] for r in rows] == ["90", "random"] and rows[0]["n"] == "2"
    assert "| ours |" in (out / "table.md").read_text()


def test_episode_list_identical_across_methods(evaluated):
    texts = {k: (d / "episodes.json").read_text() for k, d in evaluated.items()}
    assert len(set(texts.values())) == 1
    digests = {load_results(d)["episodes_digest"] for d in evaluated.values()}
    assert len(digests) == 1
    ids = [[e["id"] for e in load_results(d)["episodes"]] for d in evaluated.values()]
    assert all(i == ids[0] for i in ids)


def test_oracle_results_are_cached(evaluated, tiny_dataset, tmp_path):
    cache = evaluated["ours"] / "oracle_cache"  # beside the episodes file that was passed
    files = sorted(cache.glob("oracle-*.json"))
    assert len(files) == 1
    records = json.loads(files[0].read_text())
    records[0]["final_error"] = -1.0  # mark the cache: a rerun must read it, not recompute
    files[0].write_text(json.dumps(records))
    out = evaluate(small_config(), tiny_dataset, tmp_path / "again", controller="oracle",
                   episodes_file=evaluated["ours"] / "episodes.json", progress=False)
    # the marker itself (no geom error is negative), read back from JSON: abs 1e-12
    assert load_results(out)["episodes"][0]["final_error"] == pytest.approx(-1.0, abs=1e-12)
    # another K is another cache entry
    evaluate(small_config(oracle_candidates=3), tiny_dataset, tmp_path / "k3",
             controller="oracle", episodes_file=evaluated["ours"] / "episodes.json",
             progress=False)
    assert len(list(cache.glob("oracle-*.json"))) == 2


def test_oracle_on_a_sub_list_keeps_the_full_lists_digest(evaluated, tiny_dataset, tmp_path):
    full = load_results(evaluated["oracle"])
    out = evaluate(small_config(oracle_episodes=1), tiny_dataset, tmp_path / "sub",
                   controller="oracle", episodes_file=evaluated["ours"] / "episodes.json",
                   progress=False)
    sub = load_results(out)
    assert [e["id"] for e in sub["episodes"]] == ["90/0000", "random/0000"]  # first per goal
    assert sub["episodes_digest"] == full["episodes_digest"]  # still pairs with every row
    assert sub["config"]["eval"]["oracle_episodes"] == 1
    # the same episodes give the same oracle records (a deterministic search): abs 1e-12
    by_id = {e["id"]: e["final_error"] for e in full["episodes"]}
    for e in sub["episodes"]:
        assert e["final_error"] == pytest.approx(by_id[e["id"]], abs=1e-12)
    # a controller that is not an oracle runs every episode whatever oracle_episodes says
    noop = evaluate(small_config(oracle_episodes=1), tiny_dataset, tmp_path / "noop",
                    controller="noop", episodes_file=evaluated["ours"] / "episodes.json",
                    progress=False)
    assert len(load_results(noop)["episodes"]) == 4
    with pytest.raises(UserError, match="oracle_episodes must be >= 0"):
        evaluate(small_config(oracle_episodes=-1), tiny_dataset, tmp_path / "bad",
                 controller="noop", progress=False)


def test_comparison_report(evaluated, tmp_path):
    cmp = compare({k: evaluated[k] for k in ("random", "noop", "oracle", "ours")})
    diffs = cmp.differences("ours")
    assert set(diffs) == {"random − ours", "noop − ours", "oracle − ours"}
    d = diffs["random − ours"]["90"]
    a = cmp.final_errors("random", "90")
    b = cmp.final_errors("ours", "90")
    assert d.n == 2 and d.mean == pytest.approx(np.mean([a[k] - b[k] for k in a]))
    md = write_comparison(cmp, tmp_path, paper={"ours": {"90": 1.07}}, reference="ours")
    text = md.read_text()
    assert "(1.07)" in text and "Paired differences" in text
    assert (tmp_path / "curves.png").is_file() and (tmp_path / "figure5.png").is_file()


def test_unpaired_results_are_refused(evaluated, tiny_dataset, tmp_path):
    other = evaluate(small_config(seed=5), tiny_dataset, tmp_path / "other",
                     controller="noop", progress=False)
    with pytest.raises(UserError, match="different episode lists"):
        compare({"noop": evaluated["noop"], "other": other})


@pytest.mark.slow
def test_worker_count_does_not_change_results(evaluated, tiny_dataset, tmp_path):
    out = evaluate(small_config(workers=2), tiny_dataset, tmp_path / "w2", controller="random",
                   progress=False)
    one = [e["errors"] for e in load_results(evaluated["random"])["episodes"]]
    two = [e["errors"] for e in load_results(out)["episodes"]]
    assert one == two
