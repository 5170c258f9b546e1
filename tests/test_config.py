"""Config round trips, overrides and profile loading."""

from pathlib import Path

import pytest

from ropelab.config import (Config, PlanetConfig, TrainConfig, apply_overrides, config_hash,
                            default_method_config, field_docs,
                            from_dict, load_config, load_profile, save_config, to_dict)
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


PROFILES = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "src" / "ropelab"
                                   / "profiles").glob("*.yaml"))


def test_the_documented_profiles_are_there():
    assert {"smoke", "demo", "quick", "beyond", "scaling", "paper", "planning", "benchmark",
            "perception"} <= set(PROFILES)


@pytest.mark.parametrize("name", PROFILES)
def test_profiles_load(name):
    cfg = load_profile(name)
    assert cfg.data.trajectories > 0 and cfg.train.epochs > 0


def test_beyond_shares_every_quick_setting_so_a_copy_of_quick_is_reused():
    """beyond runs in a copy of a finished quick study: its no-DR stages are skipped only if
    every section that keys them is quick's."""
    quick, beyond = load_profile("quick"), load_profile("beyond")
    for section in ("sim", "data", "randomization", "train", "plan", "eval", "models"):
        assert getattr(beyond, section) == getattr(quick, section), section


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


def test_the_model_section_is_parsed_with_the_methods_own_config():
    cfg = apply_overrides(Config(), ["model.method=planet", "model.free_nats=2"])
    assert isinstance(cfg.model, PlanetConfig) and cfg.model.free_nats == pytest.approx(2.0)
    # a field of another method is an error that names the method's own fields
    with pytest.raises(UserError, match=r"unknown field\(s\) \['z_dim'\].*free_nats"):
        apply_overrides(cfg, ["model.z_dim=16"])
    with pytest.raises(UserError, match="unknown method 'nosuch'; known: ours, cfm"):
        apply_overrides(Config(), ["model.method=nosuch"])


def test_models_section_gives_settings_per_method(tmp_path):
    (tmp_path / "p.yaml").write_text("model:\n  z_dim: 16\nmodels:\n  planet: {free_nats: 1}\n")
    cfg = load_config(tmp_path / "p.yaml")
    assert cfg.model.method == "ours" and cfg.model.z_dim == 16
    assert cfg.method_config("ours") is cfg.model
    assert cfg.method_config("planet").free_nats == pytest.approx(1.0)
    assert cfg.method_config("autoencoder") == default_method_config("autoencoder")
    # --method (model.method) switches to that method's own settings, not ours'
    assert apply_overrides(cfg, ["model.method=planet"]).model == cfg.method_config("planet")
    # a models.* override of the run's own method is the run's setting too
    assert apply_overrides(cfg, ["models.ours.z_dim=4"]).model.z_dim == 4
    save_config(cfg, tmp_path / "back.yaml")
    assert to_dict(load_config(tmp_path / "back.yaml")) == to_dict(cfg)
    for bad in (["models.nosuch.z_dim=1"], ["models.planet=1"], ["models.planet.z_dim=1"]):
        with pytest.raises(UserError):
            apply_overrides(cfg, bad)
    (tmp_path / "q.yaml").write_text("models:\n  planet: {method: ours}\n")
    with pytest.raises(UserError, match="under 'planet'"):
        load_config(tmp_path / "q.yaml")


def test_smoke_profile_gives_planet_whole_trajectories():
    cfg = load_profile("smoke")
    assert cfg.method_config("planet").sequence_length == cfg.data.length == 3


def test_field_docs_are_the_field_comments():
    assert field_docs(TrainConfig)["epochs"] == "passes over the training split (paper: 30)"
    planet = field_docs(PlanetConfig)  # its own fields and MethodConfig's
    assert planet["method"].startswith("registry name") and "KL" in planet["free_nats"]


def test_scaling_rows_are_variants_on_the_first_transitions():
    from ropelab.study import StudyPlan, scaling_label

    cfg = load_profile("scaling")
    plan = StudyPlan(cfg)
    rows = plan.scaling_overrides()
    full = cfg.data.trajectories * cfg.data.length
    assert full == 32000 and list(rows)[:3] == ["ours n=2000", "cfm n=2000",
                                                 "visual_forward n=2000"]
    assert rows["cfm n=8000"] == ("model.method=cfm", "train.trajectories=800")
    # the whole data set is the method's own row, not a second run of it
    assert "ours n=32000" not in rows and scaling_label("ours", 32000, full) == "ours"
    assert set(rows) <= {r.label for r in plan.rows if r.kind == "scaling"}


@pytest.mark.parametrize("size", ["0", "15", "40000"])
def test_a_bad_scaling_size_is_one_clear_error(size):
    from ropelab.study import StudyPlan

    cfg = apply_overrides(load_profile("scaling"), [f"study.scaling=[{size}]"])
    with pytest.raises(UserError, match="study.scaling: .* positive multiple of data.length"):
        StudyPlan(cfg).rows


def test_a_key_neutral_field_at_its_default_keeps_the_old_key():
    """train.trajectories came after studies were keyed: at 0 the hash is the hash of the
    config without the field, so study directories made before it are reused."""
    import hashlib
    import json

    train = TrainConfig()
    old = to_dict(train)
    del old["trajectories"]
    before = hashlib.sha256(json.dumps([old], sort_keys=True).encode()).hexdigest()[:12]
    assert config_hash(train) == before
    assert config_hash(TrainConfig(trajectories=100)) != before
    assert config_hash(default_method_config("ours")) != config_hash(
        apply_overrides(Config(), ["model.method=ours", "model.own_negative=true"]).model)
