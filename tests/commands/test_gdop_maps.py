"""Tests of ``python -m experiments.gdop_maps``."""

from __future__ import annotations

import pytest

from jaxuwb.commands import gdop_maps


@pytest.mark.slow
def test_gdop_maps_writes_all_figures(tmp_path):
    written = gdop_maps.main(["--out", str(tmp_path), "--resolution", "0.1", "--bearings", "24", "--samples", "50"])
    assert set(written) == {"maps_IS", "maps_EQ", "mc_vs_analytic"}
    for path in written.values():
        assert path.stat().st_size > 20_000  # a real picture, not an empty canvas


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--resolution", "0"], "--resolution must be"),
        (["--bearings", "0"], "--bearings must be"),
        (["--extent", "nan"], "--extent must be"),
        (["--sigma", "-1"], "--sigma must be"),
        (["--maps", "XX"], "unknown layout"),
        (["--samples", "1"], "--samples"),
        (["--extent", "100", "--resolution", "0.001"], "grid points per map"),
        (["--samples", str(10**9)], "--samples"),
    ],
)
def test_gdop_maps_rejects_bad_arguments_up_front(argv, says, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        gdop_maps.main(argv + ["--out", str(tmp_path / "f")])
    assert e.value.code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "f").exists()


def test_figure_commands_never_write_over_results(tmp_path, capsys):
    from studies import choose_objective

    (tmp_path / "old.png").write_text("an earlier run's figure")
    for main in (gdop_maps.main, choose_objective.main):
        with pytest.raises(SystemExit) as e:
            main(["--out", str(tmp_path)])
        assert e.value.code == 2 and "--overwrite" in capsys.readouterr().err
    assert (tmp_path / "old.png").read_text() == "an earlier run's figure"
