"""Logged two-way ranges with ground truth (:class:`RangeLog`): the log, its CSV reader and the
checks the ranging fit (:mod:`jaxuwb.sensing.fitting`) needs before anything runs. numpy only."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from jaxuwb import _checks


def link_ids(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One integer per unordered link {a, b} (both directions of a two-way range are one link)."""
    lo, hi = np.minimum(a, b).astype(np.int64), np.maximum(a, b).astype(np.int64)
    return lo * 100_000 + hi


@dataclasses.dataclass(frozen=True)
class RangeLog:
    """Logged two-way ranges with ground truth: time (s), the two ids, true and measured range
    (m), and the first-path power (dBm, the mean of the two ends')."""

    t: np.ndarray
    initiator: np.ndarray
    responder: np.ndarray
    true: np.ndarray
    measured: np.ndarray
    power: np.ndarray

    @property
    def error(self) -> np.ndarray:
        return self.measured - self.true


def load_log(path, column: str = "range_raw") -> RangeLog:
    """A :class:`RangeLog` from a CSV with columns timestamp, from_id, to_id, gt_range, fpp1,
    fpp2 and the measured ``column`` (the fixture ``data/miluv/range_data.csv``: ``range_raw``
    uncalibrated, ``range`` after the dataset's own calibration), checked as the fit needs it
    (:func:`check_log`): ``ValueError`` saying what is wrong, before anything is fitted."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        rows = sum(1 for _ in itertools.islice(f, MAX_LOG_ROWS + 1))
    if rows > MAX_LOG_ROWS:
        raise ValueError(f"{path}: a log holds at most {MAX_LOG_ROWS} rows: split it into sessions")
    need = ["timestamp", "from_id", "to_id", "gt_range", "fpp1", "fpp2", column]
    missing = [c for c in need if c not in header]
    if missing:
        raise ValueError(f"{path}: missing columns {missing} (has {header})")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f"{path}: rows have {data.shape[1]} values for {len(header)} columns")
    col = {c: data[:, header.index(c)] for c in need}
    if not all(np.all(np.isfinite(col[c])) for c in ("timestamp", "from_id", "to_id")):
        raise ValueError(f"{path}: timestamps and ids must be finite")
    log = RangeLog(
        col["timestamp"] - col["timestamp"].min(),
        col["from_id"].astype(np.int64),
        col["to_id"].astype(np.int64),
        col["gt_range"],
        col[column],
        0.5 * (col["fpp1"] + col["fpp2"]),
    )
    try:
        check_log(log)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return log


#: The most rows a log may hold: the fit and its simulated replicas grow with it (a log of 315 000
#: rows ran past 300 s and 4.4 GB); split a longer log into sessions.
MAX_LOG_ROWS = 50_000


def check_log(log: "RangeLog", max_lag: int = 10) -> None:
    """What :func:`jaxuwb.sensing.fitting.fit` needs of a log, checked before anything runs: 1-D
    columns of one length, at most :data:`MAX_LOG_ROWS` rows, finite times, ranges and powers,
    positive true ranges, and at least 3 links with ``max_lag`` + 2 ranges each. ``ValueError``
    saying which."""
    max_lag = _checks.integer("max_lag", max_lag, minimum=1, maximum=1000)
    t, error, power, true = (np.asarray(x, np.float64) for x in (log.t, log.error, log.power, log.true))
    if len({np.shape(x) for x in (t, error, power, true, log.initiator, log.responder)}) != 1 or t.ndim != 1:
        raise ValueError("a RangeLog's columns must be 1-D and of one length")
    if t.size > MAX_LOG_ROWS:
        raise ValueError(f"a RangeLog holds at most {MAX_LOG_ROWS} rows, got {t.size}: split the log into sessions")
    if not all(np.all(np.isfinite(x)) for x in (t, error, power, true)):
        raise ValueError("a RangeLog's times, ranges and powers must be finite")
    if np.any(true <= 0):
        raise ValueError("a RangeLog's true ranges must be positive")
    names, counts = np.unique(link_ids(np.asarray(log.initiator), np.asarray(log.responder)), return_counts=True)
    if len(names) < 3 or counts.min() < max_lag + 2:
        raise ValueError(
            f"need >= 3 links with >= {max_lag + 2} ranges each, got {len(names)} links"
            + (f" (the fewest ranges on one: {counts.min()})" if len(names) else "")
        )
