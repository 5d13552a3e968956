"""Tests of ``experiments.tune_safety``: the grid, and that the stored tunings are the rule's
recorded choices for every ranging kind (the rule itself runs in tests/assessment; the full run
takes 14 minutes)."""

from __future__ import annotations

import re

import pytest

from experiments import tune_safety
from jaxuwb.deploy import shield
from tests.helpers import ROOT


@pytest.mark.parametrize("kind", shield.KINDS)
def test_the_stored_tuning_is_the_grid_member_the_rule_chose(kind):
    assert set(shield.TUNED) == set(shield.TUNED_FOR) == set(shield.KINDS)
    sections = {}
    for out in ("safety-tuning", "safety-tuning-miluv"):  # the white and realistic kinds' run, and miluv's
        text = (ROOT / "docs" / out / "tuning.md").read_text()
        sections.update(re.findall(r"^## (\w+) ranging\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M))
    assert set(sections) == set(shield.KINDS)
    section = sections[kind]
    assert shield.TUNED[kind] in tune_safety.candidates(kind)
    chosen = re.search(r"Chosen: `(SafetyLayer\([^`]*\))`", section).group(1)
    assert chosen == repr(shield.TUNED[kind])
    assert section.count("**(chosen)**") == 1
    for method, layer in shield.TUNED_FOR[kind].items():
        assert layer in tune_safety.candidates(kind) and shield.tuned(method, kind) == layer
        own = re.search(rf"- {re.escape(method)}'s own: `(SafetyLayer\([^`]*\))`", section).group(1)
        assert own == repr(layer) and section.count(f"({method}'s own)") == 1
    assert shield.tuned("a policy the rule never saw", kind) == shield.TUNED[kind]


def test_an_unknown_ranging_kind_is_an_error():
    with pytest.raises(ValueError, match="unknown ranging kind 'ideal'; valid: paper, realistic, miluv"):
        shield.tuned("GEO-IS", "ideal")
    with pytest.raises(SystemExit):
        tune_safety.main(["--kinds", "ideal", "--out", "unused"])
