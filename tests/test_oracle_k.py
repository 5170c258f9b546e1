"""The oracle-K rule (study.plan): G's oracle searches at least as wide as every planner, or the
study is refused, or (eval.oracle_match) a row is normalised by an oracle of its own K."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ropelab.eval import stats
from ropelab.report import sections
from ropelab.report.loaders import Evaluations
from ropelab.report.paper import TABLES
from ropelab.study.plan import StudyPlan
from ropelab.study.run import resolve_profile
from ropelab.utils.errors import UserError

PROFILES = ("smoke", "demo", "quick", "beyond", "planning", "scaling", "paper")
WIDE = 'study.variants={"ours wide": [model.method=ours, plan.candidates=12]}'
EXACT = 1e-12  # ratios of means of O(1) values


def _plan(*overrides: str) -> StudyPlan:
    return StudyPlan(resolve_profile("smoke", ["study.methods=[ours]", *overrides]))


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_passes_the_rule(profile):
    plan = StudyPlan(resolve_profile(profile))
    widest = max(plan.row_candidates().values())
    oracles = [s for s in plan.stages if s.controller == "oracle"]
    # each row's G is normalised by an oracle that searches at least its K
    for label, k in plan.row_candidates().items():
        stage = next(s for s in oracles if s.label == plan.gap_oracle(label))
        assert stage.cfg.eval.oracle_candidates >= k
    assert max(s.cfg.eval.oracle_candidates for s in oracles) >= widest


def test_the_oracle_k_rule_refuses_a_narrower_oracle():
    with pytest.raises(UserError, match=r"eval.oracle_candidates=4 is below plan.candidates=12 "
                                         r"of row 'ours wide'.*set eval.oracle_candidates=12"):
        _ = _plan("eval.oracle_candidates=4", WIDE).stages
    # without the oracle among the controllers there is no G to protect
    _ = _plan("eval.oracle_candidates=4", WIDE, "study.controllers=[noop,random]").stages


def test_k_zero_takes_the_widest_row_and_keys_stages_as_that_k_would():
    auto = _plan("eval.oracle_candidates=0", WIDE)
    assert auto.oracle_candidates == 12
    explicit = _plan("eval.oracle_candidates=12", WIDE)
    # the stages resolve 0 before hashing: the same directories as the explicit K
    assert [s.path for s in auto.stages] == [s.path for s in explicit.stages]
    assert {s.cfg.eval.oracle_candidates for s in auto.stages if s.kind == "eval"} == {12}


def test_the_oracle_k_rule_matches_when_the_profile_opts_in():
    plan = _plan("eval.oracle_candidates=4", "eval.oracle_match=true", WIDE)
    assert plan.matched_oracles() == {"oracle K=8": 8, "oracle K=12": 12}
    assert (plan.gap_oracle("ours"), plan.gap_oracle("ours wide")) == ("oracle K=8",
                                                                       "oracle K=12")
    stage = next(s for s in plan.stages if s.name == "eval/oracle K=12/nodr")
    assert (stage.controller, stage.cfg.eval.oracle_candidates) == ("oracle", 12)
    assert stage.episodes  # runs the noop's episode list, so its rows pair
    base = next(s for s in plan.stages if s.name == "eval/oracle/nodr")
    assert base.cfg.eval.oracle_candidates == 4 and base.path != stage.path
    # an oracle as wide as every row needs no match, opted in or not
    assert _plan("eval.oracle_candidates=12", "eval.oracle_match=true", WIDE
                 ).matched_oracles() == {}


def _table(plan: StudyPlan, errors: dict[str, dict[str, np.ndarray]]) -> sections.Table:
    kinds = {"ours": "model", "ours wide": "model", "noop": "controller",
             "oracle": "controller", "oracle K=8": "controller", "oracle K=12": "controller"}
    result = {"config": {"sim": {"n_links": 25}}, "episodes": []}
    rows = {label: Evaluations(kind, [result]) for label, kind in kinds.items()}
    starts = {g: np.arange(len(v)) for g, v in errors["noop"].items()}
    return sections.Table(Path("."), TABLES["table1"], plan, rows, list(errors["noop"]), errors,
                          Path("."), starts=starts)


def test_a_matched_row_is_normalised_by_its_own_oracle_and_says_so():
    plan = _plan("eval.oracle_candidates=4", "eval.oracle_match=true", WIDE)
    rng = np.random.default_rng(0)
    noop = {"90": 4.0 + rng.normal(0, 0.2, 6)}
    errors = {"noop": noop, "ours": {"90": noop["90"][None] - 1.0},
              "ours wide": {"90": noop["90"][None] - 2.0},
              "oracle": {"90": np.full(6, 2.0)}, "oracle K=8": {"90": np.full(6, 1.0)},
              "oracle K=12": {"90": np.full(6, 0.5)}}
    t = _table(plan, errors)
    gaps = t.gaps
    noop_mean = noop["90"].mean()
    # G = (noop - row) / (noop - its oracle): 1 / (noop - 1.0) and 2 / (noop - 0.5)
    assert gaps["ours"][stats.POOLED].mean == pytest.approx(1.0 / (noop_mean - 1.0), abs=EXACT)
    assert gaps["ours wide"]["90"].mean == pytest.approx(2.0 / (noop_mean - 0.5), abs=EXACT)
    assert all(t.is_reference(c) for c in ("noop", "oracle", "oracle K=12"))
    text = "".join(sections.gap_section(t) + sections.absolute_section(t))
    assert "ours wide (vs oracle K=12)" in text and "eval.oracle_match" in text
    assert "all 6 from 6 starts" in text
    # "− oracle" against the oracle that normalises the row's G
    pairs = sections.difference_pairs(t)
    assert ("ours wide", "oracle K=12") in pairs and ("ours", "oracle K=8") in pairs
    assert ("ours", "noop") in pairs and not any(ref == "oracle" for _, ref in pairs)
