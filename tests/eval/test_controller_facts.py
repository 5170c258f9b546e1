"""Facts of the controller registry that evaluate and the report read instead of names: which
config fields an oracle's records depend on (its cache key), and which rows are ends of G."""

from __future__ import annotations

import pytest

from ropelab.config import Config, EvalConfig, PlanConfig, config_hash
from ropelab.eval.evaluate import cache_key
from ropelab.plan.controllers import CONTROLLERS


class _Episodes:
    digest = "0123456789abcdef"


CFG = Config(plan=PlanConfig(candidates=100, actions=20, cem_elites=7),
             eval=EvalConfig(oracle_candidates=20, oracle_cem_horizon=3,
                             oracle_cem_iterations=2))


def test_the_oracle_cache_keys_on_what_the_entry_names_as_it_always_did():
    # the keys the caches of earlier studies were written under: they must still be found
    greedy = config_hash({"digest": _Episodes.digest, "k": 20, "actions": 20})
    cem = config_hash({"digest": _Episodes.digest, "k": 20, "actions": 20, "horizon": 3,
                       "cem": [2, 7]})
    assert cache_key(CFG, _Episodes(), "oracle") == greedy
    assert cache_key(CFG, _Episodes(), "oracle_sw") == greedy
    assert cache_key(CFG, _Episodes(), "oracle_cem") == cem
    wider = Config(plan=CFG.plan, eval=EvalConfig(oracle_candidates=40))
    assert cache_key(wider, _Episodes(), "oracle") != greedy


def test_a_search_without_depends_on_keys_on_every_plan_and_eval_field():
    # noop names nothing: any plan or eval field moves its key
    a = cache_key(CFG, _Episodes(), "noop")
    b = cache_key(Config(plan=PlanConfig(candidates=100, actions=20, cem_elites=8),
                         eval=CFG.eval), _Episodes(), "noop")
    assert a != b


@pytest.mark.parametrize("name, reference", [("noop", True), ("oracle", True),
                                             ("random", False), ("oracle_cem", False),
                                             ("oracle_sw", False), ("latent_oracle", False)])
def test_only_the_ends_of_g_are_references(name, reference):
    assert bool(CONTROLLERS.get(name).meta.get("reference", False)) is reference
