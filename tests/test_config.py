"""Config round trips, overrides and profile loading."""

import pytest

from ropelab.config import (Config, apply_overrides, config_hash, from_dict, load_config,
                            load_profile, save_config, to_dict)
from ropelab.utils.errors import UserError


def test_round_trip_through_yaml(tmp_path):
    cfg = apply_overrides(Config(), ["train.epochs=3", "eval.goals=90,0", "data.dr=true"])
    save_config(cfg, tmp_path / "c.yaml")
    back = load_config(tmp_path / "c.yaml")
    assert to_dict(back) == to_dict(cfg)
    assert back.eval.goals == ("90", "0") and back.data.dr is True and back.train.epochs == 3


@pytest.mark.parametrize("value, goals", [("90", ("90",)), ("0", ("0",)), ("random", ("random",)),
                                          ("[45, random]", ("45", "random"))])
def test_a_single_goal_is_a_one_item_tuple(value, goals):
    # YAML reads `90` as an int; a tuple field still gets ("90",), as `ropelab eval --goals 90`
    assert apply_overrides(Config(), [f"eval.goals={value}"]).eval.goals == goals


def test_hash_changes_with_any_field():
    a, b = Config(), apply_overrides(Config(), ["sim.settle_steps=3"])
    assert config_hash(a.sim) != config_hash(b.sim)
    assert config_hash(a.train) == config_hash(b.train)


@pytest.mark.parametrize("bad", ["train.epochs", "nosuch.field=1", "train.nosuch=1",
                                 "train.epochs=abc", "data.dr=maybe", "train.epochs=1.5"])
def test_bad_overrides_are_user_errors(bad):
    with pytest.raises(UserError):
        apply_overrides(Config(), [bad])


def test_unknown_field_in_file(tmp_path):
    (tmp_path / "c.yaml").write_text("train:\n  epoch: 3\n")
    with pytest.raises(UserError, match="unknown field"):
        load_config(tmp_path / "c.yaml")


@pytest.mark.parametrize("name", ["smoke", "demo", "quick", "paper"])
def test_profiles_load(name):
    cfg = load_profile(name)
    assert cfg.data.trajectories > 0 and cfg.train.epochs > 0


def test_paper_profile_has_the_papers_numbers():
    cfg = load_profile("paper")
    assert (cfg.data.trajectories, cfg.data.length) == (20000, 10)
    assert (cfg.train.epochs, cfg.train.batch_size, cfg.train.lr) == (30, 128, 1e-3)
    assert cfg.train.weight_decay == 1e-6 and cfg.plan.candidates == 100
    assert cfg.plan.actions == 20 and cfg.eval.episodes == 1000


def test_unknown_profile():
    with pytest.raises(UserError, match="unknown profile"):
        load_profile("nosuch")


def test_from_dict_rejects_non_mapping():
    with pytest.raises(UserError):
        from_dict(Config, {"train": 3})
