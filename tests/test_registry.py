"""Tests of ``jaxuwb.registry``: names in any case, each listed once, the providers a registry names."""

from __future__ import annotations

import pytest

from jaxuwb.control.methods import METHODS
from jaxuwb.estimation.estimators import ESTIMATORS
from jaxuwb.registry import Registry


def test_lookup_in_any_case_and_clear_errors():
    r = Registry("widget")
    a, b = object(), object()
    r.register("Foo-IS", a)
    r.register("bar", b)
    assert r.get("foo-is") == ("Foo-IS", a) and r.get("BAR") == ("bar", b)
    assert "FOO-is" in r and "baz" not in r and r.find(3) is None
    with pytest.raises(ValueError, match=r"unknown widget 'baz'; valid: bar, Foo-IS$"):
        r.get("baz")
    with pytest.raises(ValueError, match="registered twice"):
        r.register("FOO-IS", object())
    r.register("foo-is", a)  # the same entry again is harmless (a module imported twice)
    with pytest.raises(ValueError, match="non-empty string"):
        r.register("", a)


def test_the_providers_register_every_method_and_estimator_once():
    names = METHODS.names()
    assert len(names) == len({n.upper() for n in names})
    for m in ("SUL-IS", "SUL-EQ", "SUL-SQ", "GEO-IS", "GEO-RT", "AUL-IS", "AUL-EQ", "AUL-IS-robust", "SUL", "GEO"):
        assert m in names
    assert ESTIMATORS.names() == ("ekf", "nlls")


def test_a_registry_imports_only_the_providers_it_names(monkeypatch):
    import sys
    import types

    mod = types.ModuleType("jaxuwb_test_provider")
    r = Registry("gadget", providers=("jaxuwb_test_provider",))
    mod.__dict__["_"] = r.register("made-here", 1)
    monkeypatch.setitem(sys.modules, "jaxuwb_test_provider", mod)
    assert r.names() == ("made-here",) and r.providers == ("jaxuwb_test_provider",)
    with pytest.raises(ValueError, match="providers are module names"):
        Registry("gadget", providers="jaxuwb.control")  # a package name as a string: refused, not scanned
    missing = Registry("gizmo", providers=("jaxuwb.no_such_module",))
    with pytest.raises(ModuleNotFoundError):
        missing.names()
