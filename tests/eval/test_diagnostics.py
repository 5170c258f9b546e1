"""Representation diagnostics: Spearman, the ridge probe, and the `diagnose` verb end to end."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from ropelab.cli import main
from ropelab.eval.diagnostics import (DiagnoseOptions, diagnose, fit_probe, fit_ridge,
                                      random_pairs, r2_pooled,
                                      spearman)
from ropelab.eval.stats import rank_average
from ropelab.task import geom_error, geom_errors
from ropelab.utils.errors import UserError

FILES = ("diagnostics.json", "diagnostics.md", "scatter.png", "angle_sweep.png")


def test_spearman_with_ties_by_hand():
    x, y = [1, 2, 2, 3, 5], [2, 1, 4, 4, 6]
    assert rank_average(x).tolist() == [1, 2.5, 2.5, 4, 5]
    assert rank_average(y).tolist() == [2, 1, 3.5, 3.5, 5]
    # centred ranks (-2, -.5, -.5, 1, 2) and (-1, -2, .5, .5, 2): 7.25 / sqrt(9.5 * 9.5)
    assert spearman(x, y) == pytest.approx(29 / 38, abs=1e-12)


def test_spearman_is_rank_based_and_nan_when_constant():
    x = np.linspace(0.1, 3, 50)
    assert spearman(x, np.exp(x)) == pytest.approx(1.0, abs=1e-12)
    assert spearman(x, -x ** 3) == pytest.approx(-1.0, abs=1e-12)
    assert np.isnan(spearman(x, np.ones(50)))
    with pytest.raises(ValueError):
        spearman([1, 2], [1, 2, 3])


def test_geom_errors_is_task_geom_error_batched():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(30, 25, 2)), rng.normal(size=(30, 25, 2))
    b[:10] = a[:10, ::-1] + 1e-3  # the reversed ordering wins for these
    expected = [geom_error(p, q) for p, q in zip(a, b)]
    assert geom_errors(a, b) == pytest.approx(expected, rel=1e-12)  # same sums, same order


def test_random_pairs_are_distinct_and_never_a_frame_with_itself():
    i, j = random_pairs(6, 6, 1000, np.random.default_rng(0))
    pairs = set(zip(i.tolist(), j.tolist()))
    assert len(i) == len(pairs) == 30 and all(a != b for a, b in pairs)  # all 6 * 5
    i, j = random_pairs(3, 4, 5, np.random.default_rng(0))
    assert len(set(zip(i.tolist(), j.tolist()))) == 5 and i.max() < 3 and j.max() < 4


def test_probe_recovers_a_linear_map_and_finds_nothing_in_noise():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(600, 12))
    y = x @ rng.normal(size=(12, 50)) + rng.normal(size=50) + 1e-3 * rng.normal(size=(600, 50))
    probe, scores = fit_probe(x[:400], y[:400], np.random.default_rng(2))
    assert r2_pooled(y[400:], probe.predict(x[400:])) > 0.9999  # noise 1e-3 of a unit signal
    assert len(scores) > 1
    noise = rng.normal(size=(600, 50))
    probe, _ = fit_probe(x[:400], noise[:400], np.random.default_rng(2))
    # Ridge on 12 inputs for 400 samples: test R2 ~ -12/400 at worst, about 0 after alpha
    assert abs(r2_pooled(noise[400:], probe.predict(x[400:]))) < 0.05


def test_ridge_dual_form_equals_the_primal_solution():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(20, 60)), rng.normal(size=(20, 4))  # D > N: the dual branch
    probe, other = fit_ridge(x, y, (0.5, 2.0))
    xs = (x - x.mean(0)) / x.std(0)
    primal = np.linalg.solve(xs.T @ xs + 0.5 * 20 * np.eye(60), xs.T @ (y - y.mean(0)))
    np.testing.assert_allclose(probe.weights, primal, rtol=1e-8, atol=1e-10)
    assert other.alpha == 2.0 and not np.allclose(other.weights, primal)


def test_r2_pooled():
    y = np.arange(12.0).reshape(6, 2)
    assert r2_pooled(y, y) == 1.0
    assert r2_pooled(y, np.broadcast_to(y.mean(0), y.shape)) == pytest.approx(0.0, abs=1e-12)


# The ranking check at 4 candidates (its code is the same at 32); its states as many as the
# tiny test split holds (4 trajectories x steps 1..3): the default 120 is capped to 12.
RANKING_CANDIDATES, TINY_STATES = 4, 12
FLAGS = ["--pairs", "50", "--ranking-candidates", str(RANKING_CANDIDATES)]


def _diagnose_cli(run, data, out, *extra: str) -> dict:
    assert main(["diagnose", "--run", str(run), "--data", str(data), "--out", str(out),
                 *FLAGS, *extra]) == 0
    return json.loads((out / "diagnostics.json").read_text())


@pytest.fixture(scope="module")
def diagnosed(untrained_run, tiny_dataset, tmp_path_factory):
    """`ropelab diagnose` of the untrained `ours` run at seed 0: its directory, which also
    caches the ranking check's simulations for the module's other calls with the same data,
    sizes and seed (they are the same simulations: keyed by those)."""
    out = tmp_path_factory.mktemp("diagnosed")
    _diagnose_cli(untrained_run, tiny_dataset, out)
    return out


@pytest.mark.parametrize("method, dim", [("ours", 8), ("visual_forward", 3 * 64 * 64),
                                         ("planet", 200 + 30 + 1024)])
def test_diagnose_writes_its_files(tiny_dataset, tmp_path, diagnosed, untrained_run_of, method,
                                   dim):
    if method == "ours":
        out = diagnosed
    else:
        run = untrained_run_of(tmp_path / "run", tiny_dataset, method)
        out = diagnose(run, tiny_dataset, tmp_path / "diag",
                       DiagnoseOptions(pairs=50, ranking_candidates=RANKING_CANDIDATES),
                       cache_dir=diagnosed)
    assert all((out / name).is_file() for name in FILES)
    result = json.loads((out / "diagnostics.json").read_text())
    assert result["method"] == method and result["latent_dim"] == dim
    ranking = result["action_ranking"]
    assert (ranking["states"], ranking["candidates"]) == (TINY_STATES, RANKING_CANDIDATES)
    assert len(list(diagnosed.glob("ranking-*.npz"))) == 1  # simulated once, then read
    for key in ("model", "true_dynamics", *ranking["image_costs"]):
        scores = ranking.get(key) or ranking["image_costs"][key]
        assert -1 <= scores["rho"] <= 1 and scores["regret"] >= 0
        assert scores["far"]["states"] + scores["near"]["states"] == TINY_STATES
    # tiny: 12 train and 4 test trajectories of 5 actions (6 frames)
    assert result["frames"] == {"probe_train": 72, "test": 24, "test_trajectories": 4,
                                "test_transitions": 20}
    a = result["distance_vs_geom_error"]
    assert a["random"]["n"] == 50 and 0 < a["near"]["n"] <= 50
    assert result["one_step"]["n_pairs"] == 50 and result["probe"]["outputs"] == 50
    assert -1 <= a["random"]["spearman"] <= 1
    errors = result["one_step"]["error"]
    assert set(errors) == {"predicted", "projected", "no_move"}
    assert all(v >= 0 for v in errors.values())  # mean distances
    if method != "ours":  # only the contrastive latent has a set to project on
        assert errors["projected"] == pytest.approx(errors["predicted"], rel=1e-12)
    assert "| linear probe R²" in (out / "diagnostics.md").read_text()
    sweep = result["angle_sweep"]
    assert sweep["angles_deg"] == list(range(0, 180, 15)) and sweep["n_test"] == 24
    assert set(sweep["goals"]) == {"0", "45", "90", "135"}
    for name, g in sweep["goals"].items():
        own = sweep["angles_deg"].index(int(name))
        # the goal against itself: the same rendered image, so the same latent
        assert g["latent_distance"][own] == pytest.approx(0.0, abs=1e-6)
        assert g["geom_error_m"][own] == 0.0 and min(g["geom_error_m"]) == 0.0
        assert -1 <= g["spearman"] <= 1 and -1 <= g["test_frames_spearman"] <= 1
        assert 0 <= g["perpendicular_rank_latent"] <= 1 and 0 <= g["perpendicular_rank_true"] <= 1
        # straight ropes through one centre: each link moves 2 r sin(d/2), so the 15° step
        # over the perpendicular is sin(7.5°) / sin(45°) for every goal (to the links' rounding)
        assert g["step_over_perpendicular_true"] == pytest.approx(
            np.sin(np.radians(7.5)) / np.sin(np.radians(45)), rel=1e-3)


def test_verb_is_deterministic_given_the_seed(untrained_run, tiny_dataset, tmp_path, diagnosed):
    """A second run simulates its own ranking check (in its --out): the same seed, the same
    bytes, the simulations included; another seed, other pairs and other ranking states."""
    a = json.loads((diagnosed / "diagnostics.json").read_text())
    b = _diagnose_cli(untrained_run, tiny_dataset, tmp_path / "b")
    c = _diagnose_cli(untrained_run, tiny_dataset, tmp_path / "c", "--seed", "1")
    assert a == b and list((tmp_path / "b").glob("ranking-*.npz"))
    assert a["distance_vs_geom_error"] != c["distance_vs_geom_error"]
    assert a["action_ranking"]["model"] != c["action_ranking"]["model"]


def _copy_without_test(src, dst, empty: bool):
    shutil.copytree(src, dst)
    manifest = json.loads((dst / "manifest.json").read_text())
    if empty:
        manifest["splits"]["test"]["shards"] = []
    else:
        del manifest["splits"]["test"]
    (dst / "manifest.json").write_text(json.dumps(manifest))
    return dst


@pytest.mark.parametrize("case", ["no checkpoint", "no test split", "empty test split",
                                  "not a data set", "too few probe frames"])
def test_bad_input_exits_2_and_writes_nothing(untrained_run, tiny_dataset, tmp_path, capsys,
                                              case):
    run, data, extra = untrained_run, tiny_dataset, []
    if case == "no checkpoint":
        run = tmp_path / "empty_run"
        run.mkdir()
    elif case in ("no test split", "empty test split"):
        data = _copy_without_test(tiny_dataset, tmp_path / "data", case == "empty test split")
    elif case == "not a data set":
        data = tmp_path
    else:
        extra = ["--probe-frames", "3"]
    out = tmp_path / "out"
    code = main(["diagnose", "--run", str(run), "--data", str(data), "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "error" in err
    assert not out.exists()


def test_options_are_checked():
    with pytest.raises(UserError, match="--pairs"):
        DiagnoseOptions(pairs=1).check()
