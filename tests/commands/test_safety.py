"""Tests of ``experiments.safety``'s table (the runs themselves are evaluation rollouts, tested
in tests/safety/test_shielding.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxuwb.commands import safety
from jaxuwb.sensing.proximity import ProximityRing
from tests.helpers import ROOT


def _rows(conditions=safety.CONDITIONS):
    rows = []
    for cond in conditions:
        for shield in ("off", "on"):
            for name, distances in safety.cells():
                for d in distances:
                    hit = shield == "off" and name == "approach" and d == 85
                    rows.append(
                        dict(
                            condition=cond,
                            method="GEO-IS",
                            shield=shield,
                            scenario=name,
                            distance_cm=d,
                            n_realizations=10,
                            collision_fraction=0.01 if hit else 0.0,
                            mu_cm=20.0 if shield == "off" else 21.0,
                        )
                    )
    return rows


def test_every_table_i_and_heldout_cell_is_measured():
    names = [n for n, _ in safety.cells()]
    assert len(names) == 11 and "approach" in names and "front" in names
    assert sum(len(d) for _, d in safety.cells()) == 6 * 5 + 5 * 2


def test_the_summary_counts_cells_with_a_collision(tmp_path):
    md = safety.markdown(_rows(), ["GEO-IS"])
    off = next(line for line in md.splitlines() if line.startswith("| GEO-IS | off"))
    on = next(line for line in md.splitlines() if line.startswith("| GEO-IS | on"))
    assert off.count("1 · 0.0100 · 20.0") == len(safety.CONDITIONS)
    assert on.count("0 · 0.0000 · 21.0") == len(safety.CONDITIONS)
    assert md.rstrip().endswith("- none")  # no cell collides with the layer on
    safety.figure(_rows(), tmp_path / "safety.png")
    assert (tmp_path / "safety.png").stat().st_size > 10_000


def test_the_table_under_the_fitted_ranging_has_its_own_conditions():
    """``--miluv``'s conditions: the fitted ranging under the same three drive trains as the
    realistic ranging's, and the table and figure show those and no others."""
    assert [d for _, d in safety.MILUV_CONDITIONS.values()] == [
        d for n, d in safety.CONDITIONS.values() if n == "realistic"
    ]
    assert {n for n, _ in safety.MILUV_CONDITIONS.values()} == {"miluv"}
    md = safety.markdown(_rows(safety.MILUV_CONDITIONS), ["GEO-IS"])
    header = next(line for line in md.splitlines() if line.startswith("| method |"))
    assert header.count("miluv ranging") == 3 and "paper ranging" not in header


def test_bad_arguments_are_usage_errors():
    with pytest.raises(SystemExit):
        safety.main(["--realizations", "0"])
    with pytest.raises(SystemExit):
        safety.main(["--methods", "nope"])


def test_a_missing_checkpoint_is_a_usage_error_before_out_is_claimed(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        safety.main(["--methods", str(tmp_path / "missing" / "policy.npz"), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "no policy checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_ring_table_runs_on_realistic_and_fitted_ranging_with_both_lagging_drive_trains():
    assert [(n, d) for n, d in safety.RING_CONDITIONS.values()] == [
        ("realistic", "realistic"),
        ("realistic", safety.SAFETY_TUNING_ACTUATION),
        ("miluv", "realistic"),
        ("miluv", safety.SAFETY_TUNING_ACTUATION),
    ]


def test_a_false_stop_is_a_stop_with_the_tag_beyond_its_distance():
    col = np.zeros((2, 4), bool)
    err = np.full((2, 4), 0.1)
    zone = np.array([[0, 3, 4, 1], [5, 3, 0, 2]])
    dist = np.array([[0.5, 0.5, 0.9, 0.9], [0.7, 0.59, 0.7, 0.4]])
    m = safety.cell_metrics("line", 85, col, err, zone, dist)
    assert m["false_stop_steps"] == 2 and m["false_stop_fraction"] == 2 / 8  # (timeout at 0.9, invalid at 0.7)
    assert m["stopped_fraction"] == 4 / 8 and m["mu_cm"] == pytest.approx(10.0)
    plain = safety.cell_metrics("line", 85, col, err)
    assert plain["false_stop_steps"] == 0 and plain["stopped_fraction"] == 0.0


def test_each_fault_degrades_the_ring_it_names():
    ring = ProximityRing()
    assert safety.faulty(ring, "none") == ring
    assert safety.faulty(ring, "dropout").dropout_prob == 0.01
    assert safety.faulty(ring, "dead").dead == (0,)
    assert safety.faulty(ring, "latency").latency_steps == 1
    assert safety.faulty(dataclasses.replace(ring, latency_steps=2), "latency").latency_steps == 4
    with pytest.raises(ValueError, match="unknown fault 'fire'"):
        safety.faulty(ring, "fire")


def test_with_a_ring_the_states_are_off_the_barrier_and_the_barrier_with_the_monitor():
    from jaxuwb.assessment import evaluation

    plain = evaluation.controller("GEO-IS-tracking", "realistic", "realistic")
    ring = ProximityRing()
    (s0, off), (s1, barrier), (s2, both) = safety.states(plain, ring)
    assert (s0, s1, s2) == ("off", "barrier", "barrier+monitor")
    assert off.shield is None and off.env.proximity == ring
    assert barrier.shield is not None and barrier.env.proximity is None
    assert both.shield == barrier.shield and both.env.proximity == ring
    assert [s for s, _ in safety.states(plain, None)] == ["off", "on"]


def test_the_ring_table_refuses_a_robot_it_cannot_run(tmp_path, capsys):
    body = (ROOT / "robots" / "anchorbot-tof.toml").read_text()
    cases = [
        (body.split("[proximity]")[0], "has no [proximity] table"),
        (body.replace("v_max = 0.5", "v_max = 0.8"), "is not the paper's robot"),
    ]
    for k, (text, says) in enumerate(cases):
        path = tmp_path / f"r{k}.toml"
        path.write_text(text)
        with pytest.raises(SystemExit) as e:
            safety.main(["--robot", str(path), "--out", str(tmp_path / "o")])
        assert e.value.code == 2 and says in capsys.readouterr().err
    with pytest.raises(SystemExit):
        safety.main(["--fault", "dead", "--out", str(tmp_path / "o")])
    assert "give --robot" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_the_ring_table_reports_false_stops_and_stopped_time():
    rows = []
    for shield in ("off", "barrier", "barrier+monitor"):
        for name, distances in safety.cells():
            for d in distances:
                rows.append(
                    dict(condition="c", method="GEO-IS-tracking", shield=shield, seed=0, fault="dead", scenario=name,
                         distance_cm=d, n_realizations=10, collision_fraction=0.0, mu_cm=9.0,
                         false_stop_fraction=0.002 if shield == "barrier+monitor" else 0.0,
                         stopped_fraction=0.01 if shield == "barrier+monitor" else 0.0)
                )  # fmt: skip
    md = safety.markdown(rows, ["GEO-IS-tracking"])
    assert "| GEO-IS-tracking | barrier+monitor | 0 · 0.0000 · 9.0 · 0.0020 · 0.0100 |" in md
    assert "ring fault: dead" in md and "with the layer on (barrier+monitor)" in md
