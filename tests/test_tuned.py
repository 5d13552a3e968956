"""Tests of ``jaxuwb.tuned``: the shipped tunings' files, their provenance, and clear errors."""

from __future__ import annotations

import importlib
import json

import pytest

from jaxuwb import tuned
from jaxuwb.control import geometric
from jaxuwb.estimation import tracking
from jaxuwb.safety import barrier, monitor


def test_every_tuning_records_its_rule_runs_and_values():
    assert tuned.names() == ("filter", "geo", "ring", "safety")
    for name in tuned.names():
        record = tuned.record(name)
        assert all(record[k] for k in tuned.KEYS)
        rule = record["rule"].split(":")[0].split(" ")[0]  # the rule: a function of the library, named in full
        module, _, function = rule.rpartition(".")
        assert callable(getattr(importlib.import_module(module), function)), rule
        for run in record["runs"]:
            assert all(run[k] for k in tuned.RUN_KEYS)


def test_each_kind_is_chosen_by_exactly_one_run():
    for name in ("filter", "safety"):
        record = tuned.record(name)
        kinds = [k for run in record["runs"] for k in run["kinds"]]
        assert sorted(kinds) == sorted(record["values"]) == sorted(tracking.KINDS)


def test_the_modules_constants_are_the_files_values():
    assert tracking.TUNED == {k: tracking.Tracker(**v) for k, v in tuned.values("filter").items()}
    assert barrier.TUNED == {k: barrier.SafetyLayer(**v["any"]) for k, v in tuned.values("safety").items()}
    ring = tuned.values("ring")
    assert monitor.TUNED == {
        k: (barrier.SafetyLayer(**v["any"]["barrier"]), monitor.CollisionMonitor(**v["any"]["monitor"]))
        for k, v in ring.items()
    }
    assert set(ring) <= set(tracking.KINDS)
    geo = tuned.values("geo")
    assert geometric.TUNED_TURN_GAIN == geo["turn_gain"]
    assert geometric.TUNED_WEAVE == {k: tuple(v) for k, v in geo["weave"].items()}
    assert geometric.TUNED_TARGET_X == geo["target_x"]


def test_a_record_is_a_copy():
    tuned.record("geo")["values"]["target_x"] = -1.0
    assert tuned.values("geo")["target_x"] == geometric.TUNED_TARGET_X


def test_an_unknown_or_malformed_tuning_is_a_clear_error(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="unknown tuning 'gdop'; valid: filter, geo, ring, safety"):
        tuned.values("gdop")
    monkeypatch.setattr(tuned, "FOLDER", tmp_path)
    tuned._read.cache_clear()
    try:
        (tmp_path / "broken.json").write_text("{not json")
        with pytest.raises(ValueError, match="broken.json is not valid JSON"):
            tuned.values("broken")
        (tmp_path / "bare.json").write_text(json.dumps({"tuning": "x", "values": {}}))
        with pytest.raises(ValueError, match="bare.json lacks rule, runs"):
            tuned.values("bare")
        (tmp_path / "norun.json").write_text(json.dumps({"tuning": "x", "rule": "r", "runs": [{}], "values": {}}))
        with pytest.raises(ValueError, match="each run records command, commit, inputs"):
            tuned.values("norun")
    finally:
        tuned._read.cache_clear()
