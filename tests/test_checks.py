"""Tests of ``jaxuwb._checks``."""

from __future__ import annotations

import numpy as np
import pytest

from jaxuwb import _checks


def test_number_helper():
    assert _checks.number("x", np.float32(0.5), minimum=0.0, strict=True) == 0.5
    for bad in (None, "1", 1 + 2j, True, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="x must"):
            _checks.number("x", bad)
    with pytest.raises(ValueError, match=r"\(0, inf\)"):
        _checks.number("x", 0.0, minimum=0.0, strict=True)
    assert _checks.integer("n", np.int64(3), minimum=1) == 3


def test_seed_helper_takes_what_jax_and_numpy_both_take():
    assert _checks.seed(0) == 0 and _checks.seed(np.uint32(2**32 - 1)) == 2**32 - 1
    for bad in (1.5, True, "3", -1, 2**32, 2**70, None):
        with pytest.raises(ValueError, match="seed must"):
            _checks.seed(bad)


def test_bad_seeds_are_usage_errors_before_anything_is_written(tmp_path):
    import argparse

    from jaxuwb.commands import _cli

    assert _cli.seed("7") == 7
    for bad in ("-1", str(2**70), "1.5", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            _cli.seed(bad)
    import importlib

    for module in ("train", "campaign"):  # every CLI's --seed and --seeds take this type
        with pytest.raises(SystemExit) as e:
            importlib.import_module(f"experiments.{module}").main(
                ["--seed", str(2**70), "--out", str(tmp_path / module)]
            )
        assert e.value.code == 2 and not (tmp_path / module).exists()
