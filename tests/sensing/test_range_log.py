"""``jaxuwb.sensing.range_log``: the log reader and the checks the fit needs, before anything runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxuwb.sensing import range_log
from tests.helpers import ROOT

DATA = ROOT / "data" / "miluv" / "range_data.csv"


def test_the_fixture_reads_and_passes_its_checks():
    log = range_log.load_log(DATA)
    assert log.t.shape == (1052,) and log.t.min() == 0.0 and np.all(log.true > 0)
    range_log.check_log(log)
    np.testing.assert_array_equal(
        range_log.link_ids(log.initiator, log.responder), range_log.link_ids(log.responder, log.initiator)
    )


def test_each_check_says_what_is_wrong():
    log = range_log.load_log(DATA)
    cases = {
        "finite": dataclasses.replace(log, measured=np.where(np.arange(1052) == 3, np.inf, log.measured)),
        "positive": dataclasses.replace(log, true=np.where(np.arange(1052) == 3, -1.0, log.true)),
        "one length": dataclasses.replace(log, power=log.power[:-1]),
        "links": range_log.RangeLog(*(getattr(log, f.name)[:20] for f in dataclasses.fields(log))),
    }
    for says, bad in cases.items():
        with pytest.raises(ValueError, match=says):
            range_log.check_log(bad)
    with pytest.raises(ValueError, match="max_lag"):
        range_log.check_log(log, max_lag=0)


def test_a_log_past_the_row_bound_is_refused_before_it_is_parsed(tmp_path):
    header = DATA.read_text().splitlines()[0]
    big = tmp_path / "big.csv"
    big.write_text(header + "\n" + "x\n" * (range_log.MAX_LOG_ROWS + 1))  # not even numbers: never parsed
    with pytest.raises(ValueError, match=f"at most {range_log.MAX_LOG_ROWS} rows"):
        range_log.load_log(big)
