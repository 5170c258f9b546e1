"""Every registered method honours the WorldModel interface the planner and trainer rely on.

Parametrized over `method_names()` (dm_control's suite_test.py style), so a new method is
covered by its registry line (or entry point). Only the WorldModel interface is used here.
"""

from __future__ import annotations

import io

import pytest
import torch

from ropelab.config import MethodConfig
from ropelab.models import WorldModel, build_method, method_names
from ropelab.config import default_method_config
from ropelab.models.registry import method_class
from ropelab.utils.errors import UserError

B = 3


def _images(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, 64, 64, 3), dtype=torch.uint8, generator=g)


def _built(name: str, seed: int = 0) -> WorldModel:
    torch.manual_seed(seed)
    return build_method(name).eval()


def test_registry_has_the_papers_methods():
    assert {"ours", "cfm"} <= set(method_names())
    with pytest.raises(UserError, match="known: ours, cfm"):
        build_method("no_such_method")


@pytest.mark.parametrize("name", method_names())
def test_each_method_carries_its_config(name):
    cls = method_class(name)
    cfg = default_method_config(name)
    assert isinstance(cfg, cls.config_class) and issubclass(cls.config_class, MethodConfig)
    assert cfg.method == name and build_method(name).cfg == cfg
    with pytest.raises(UserError, match="no_such_field"):  # names the valid fields too
        build_method(name, no_such_field=1)


@pytest.mark.parametrize("name", method_names())
def test_planning_interface_shapes(name):
    model = _built(name)
    assert isinstance(model, WorldModel)
    assert model.data_kind in ("transition", "sequence")
    action = torch.rand(B, 4) * 2 - 1
    with torch.no_grad():
        z = model.encode(_images(B, 1))
        assert z.shape[0] == B
        z_next = model.predict(z, action)
        assert z_next.shape == z.shape
        for goal in (z_next[:1], z_next):  # one goal row broadcast, or one per row
            d = model.distance(z_next, goal)
            assert d.shape == (B,) and torch.isfinite(d).all()


@pytest.mark.parametrize("name", method_names())
def test_distance_is_zero_for_the_same_image_and_positive_for_others(name):
    model = _built(name)
    with torch.no_grad():
        images = _images(B, 2)
        z = model.encode(images)
        z_again = model.encode(images.clone())
        assert torch.allclose(model.distance(z, z_again), torch.zeros(B), atol=1e-6)
        other = model.encode(_images(1, 3))
        assert (model.distance(z, other) > 0).all()


@pytest.mark.parametrize("name", method_names())
def test_state_dict_round_trip(name):
    model, fresh = _built(name, seed=0), _built(name, seed=1)
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    buf.seek(0)
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    images, action = _images(B, 4), torch.rand(B, 4)
    with torch.no_grad():
        z, z_fresh = model.encode(images), fresh.encode(images)
        assert torch.equal(z, z_fresh)
        assert torch.equal(model.predict(z, action), fresh.predict(z_fresh, action))


def test_plugin_entry_points_are_listed_and_loaded_lazily(monkeypatch):
    """An entry point is only a name until used; a broken one is a UserError naming it."""
    from importlib.metadata import EntryPoint

    from ropelab.config import base
    from ropelab.models import registry

    points = {"good": EntryPoint("good", "ropelab.models.contrastive:CFMModel", "ropelab.methods"),
              "broken": EntryPoint("broken", "no_such_module:Model", "ropelab.methods"),
              "not_a_model": EntryPoint("not_a_model", "ropelab.config:Config",
                                        "ropelab.methods")}
    monkeypatch.setattr(base, "plugin_entry_points", lambda: points)
    monkeypatch.setattr(base, "_METHOD_CONFIGS", dict(base._METHOD_CONFIGS))
    monkeypatch.setattr(registry, "_LOADED", dict(registry._LOADED))
    names = method_names()
    assert names[:5] == base.builtin_method_names() == list(registry.BUILTIN_METHODS)
    assert {"good", "broken", "not_a_model"} <= set(names)
    assert build_method("good").cfg.method == "good"
    with pytest.raises(UserError, match="no_such_module:Model.*failed to load"):
        method_class("broken")
    with pytest.raises(UserError, match="not a ropelab WorldModel"):
        method_class("not_a_model")
