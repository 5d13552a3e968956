"""Tests of ``experiments.safety``'s table (the runs themselves are evaluation rollouts, tested
in tests/control/test_safety.py)."""

from __future__ import annotations

import pytest

from jaxuwb.commands import safety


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
