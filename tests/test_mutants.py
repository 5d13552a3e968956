"""The mutation check (``benchmarks.mutants``) stays current as the tree moves: each mutant's line
occurs exactly once in its file, and the tests it names exist (running the mutants is the
benchmark's job, not the suite's)."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.mutants import MUTANTS

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_each_mutant_edits_one_line_that_exists_and_names_tests_that_exist(mutant):
    source = (ROOT / mutant.path).read_text()
    assert source.count(mutant.old) == 1, f"{mutant.path} must hold {mutant.old!r} exactly once"
    for test in mutant.tests:
        path, _, name = test.partition("::")
        text = (ROOT / path).read_text()
        assert not name or f"def {name}(" in text, test
