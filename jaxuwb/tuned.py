"""The shipped tunings as package data: one small JSON file per tuning in ``jaxuwb/tunings/``,
each recording where it came from (the rule, the command and commit that ran it, its inputs)
beside its values. The modules that ship a tuning build their constants from it
(:data:`jaxuwb.estimation.tracking.config.TUNED`, :data:`jaxuwb.safety.barrier.TUNED`,
:data:`jaxuwb.control.geometric.TUNED_WEAVE`, …), and a test re-runs each rule on a small case.
This module imports the standard library only."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

#: the folder of the tuning files, inside the installed package
FOLDER = Path(__file__).resolve().parent / "tunings"
#: the keys every tuning file has, and the keys of each run its provenance lists
KEYS = ("tuning", "rule", "runs", "values")
RUN_KEYS = ("command", "commit", "inputs")


def names() -> tuple[str, ...]:
    """The tunings the package ships (the files' stems), sorted."""
    return tuple(sorted(p.stem for p in FOLDER.glob("*.json")))


@lru_cache(maxsize=None)
def _read(name: str) -> dict[str, Any]:
    path = FOLDER / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"unknown tuning {name!r}; valid: {', '.join(names())}")
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"the tuning file {path} is not valid JSON: {e}") from None
    missing = [k for k in KEYS if not isinstance(record, dict) or k not in record]
    if missing:
        raise ValueError(f"the tuning file {path} lacks {', '.join(missing)}")
    for run in record["runs"]:
        if not isinstance(run, dict) or any(k not in run for k in RUN_KEYS):
            raise ValueError(f"the tuning file {path}: each run records {', '.join(RUN_KEYS)}")
    return record


def record(name: str) -> dict[str, Any]:
    """The whole record of tuning ``name``: ``tuning`` (what it tunes), ``rule`` (the function that
    chose it), ``runs`` (each with ``command``, ``commit`` and ``inputs``) and ``values``
    (``ValueError`` for an unknown name or a malformed file)."""
    return json.loads(json.dumps(_read(name)))  # a copy: the cached record stays as read


def values(name: str) -> Any:
    """Tuning ``name``'s values (:func:`record`'s ``values``)."""
    return record(name)["values"]
