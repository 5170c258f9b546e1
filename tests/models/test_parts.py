"""The contrastive model as the paper's model plus registered parts (config.terms,
models/terms): the old flags fold into terms with a warning and key runs as they did, the
parts' order in a config changes nothing, and the model's checkpoints name the parts'
tensors as before."""

from __future__ import annotations

import logging

import pytest
import torch

from ropelab.config import (ContrastiveConfig, TrainConfig, apply_overrides, config_hash,
                            load_profile, parse_method_config, to_dict)
from ropelab.config import terms as term_configs
from ropelab.config.terms import TERMS, term_help
from ropelab.models.registry import build_method
from ropelab.utils.errors import UserError

CHANGE = {"info_nce": {}, "change": {"weight": 1.0, "head": 16}}


def _parsed(**data) -> ContrastiveConfig:
    return parse_method_config({"method": "ours", **data})


def test_the_papers_model_is_info_nce_alone():
    assert list(ContrastiveConfig().terms) == ["info_nce"]
    assert list(build_method("ours").parts) == ["info_nce"]


def test_old_flags_become_terms_with_one_warning_naming_the_new_spelling(caplog):
    term_configs._warned.clear()
    with caplog.at_level(logging.WARNING, logger="ropelab.config.terms"):
        old = _parsed(change_head=16, change_weight=1.0)
        _parsed(change_head=16, change_weight=1.0)
    assert old == _parsed(terms=CHANGE)
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == 2 and all("deprecated" in m and "model.terms" in m for m in warned)
    assert any("change: {head: 16}" in m for m in warned)


def test_flags_switch_terms_on_and_off_over_a_config_in_the_new_spelling():
    cfg = load_profile("smoke")
    cfg = apply_overrides(cfg, ["model.method=ours", f"model.terms={CHANGE}".replace("'", "")])
    assert set(cfg.model.terms) == {"info_nce", "change"}
    off = apply_overrides(cfg, ["model.change_weight=0"])
    assert set(off.model.terms) == {"info_nce"}
    wider = apply_overrides(cfg, ["model.change_head=64"])
    assert wider.model.terms["change"].head == 64


@pytest.mark.parametrize("flags", [
    {"change_head": 512, "change_weight": 1.0},
    {"metric_weight": 1.0, "metric_head": 128, "metric_mode": "descriptor", "change_weight": 1.0},
    {"change_head": 512, "change_weight": 1.0, "info_nce_weight": 0.0},
    {"rotation_negatives": 64, "own_negative": True},
    {"metric_weight": 0.5, "metric_cost": "blur4", "prediction_weight": 0.3},
    {"change_head": 32, "change_weight": 1.0, "branch_negatives": True}])
def test_a_row_keys_as_its_flags_did(flags):
    """The run key of a row spelled with flags is the flags' view (what keyed it before the
    parts); the same row in the parts spelling has the same key."""
    cfg = _parsed(**flags)
    expected = {**to_dict(ContrastiveConfig()), **flags}
    del expected["terms"]
    assert cfg.key_fields() == expected
    respelled = _parsed(terms=to_dict(cfg)["terms"])
    assert config_hash(respelled, TrainConfig()) == config_hash(cfg, TrainConfig())


def test_the_order_of_the_terms_changes_nothing():
    a = _parsed(terms={"info_nce": {}, "metric": {"head": 8}, "prediction": {}})
    b = _parsed(terms={"prediction": {}, "metric": {"head": 8}, "info_nce": {}})
    assert to_dict(a) == to_dict(b) and list(b.terms) == ["info_nce", "prediction", "metric"]


def test_a_checkpoint_names_the_parts_tensors_as_the_flags_did():
    """State-dict names and order are the model's before the parts (old checkpoints load)."""
    torch.manual_seed(0)
    model = build_method("ours", _parsed(terms={
        "info_nce": {}, "metric": {"head": 8, "mode": "descriptor"}, "change": {"head": 8}}))
    names = list(model.state_dict())
    assert names[0] == "metric_log_scale"
    heads = [n.split(".")[0] for n in names if n.split(".")[0] in ("metric_head", "change_head")]
    assert heads == sorted(heads, key=["metric_head", "change_head"].index) and heads


@pytest.mark.parametrize("terms, message", [
    ({"change": {}}, "every contrastive model has the term info_nce"),
    ({"info_nce": {}, "nosuch": {}}, "unknown term 'nosuch'; known: info_nce"),
    ({"info_nce": {}, "metric": {"heads": 3}}, r"unknown field\(s\) \['heads'\]"),
    ({"info_nce": "on"}, "expected a mapping of info_nce's fields")])
def test_bad_terms_say_what_to_do(terms, message):
    with pytest.raises(UserError, match=message):
        _parsed(terms=terms)


@pytest.mark.parametrize("terms, message", [
    ({"info_nce": {}, "change": {"weight": 0}}, "leave it out of model.terms"),
    ({"info_nce": {}, "change": {}}, "needs a head"),
    ({"info_nce": {}, "metric": {"cost": "sw"}, "change": {"head": 8, "cost": "blur4"}},
     "two image costs"),
    ({"info_nce": {"weight": 0}, "metric": {}}, "leaves the latent untrained"),
    ({"info_nce": {}, "branch_negatives": {}, "rotation_negatives": {}}, "branch batches")])
def test_bad_combinations_of_parts_say_what_to_do(terms, message):
    with pytest.raises(UserError, match=message):
        build_method("ours", _parsed(terms=terms))


def test_every_built_in_term_has_a_help_line_with_its_fields():
    lines = term_help().splitlines()[1:]
    assert [line.split(":")[0].strip() for line in lines][:6] == TERMS.names()[:6]
    assert "change: " in term_help() and "[weight, head, cost]" in term_help()
