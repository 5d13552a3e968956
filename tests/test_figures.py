import pytest

from experiments import gdop_maps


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
    ],
)
def test_gdop_maps_rejects_bad_arguments_up_front(argv, says, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        gdop_maps.main(argv + ["--out", str(tmp_path / "f")])
    assert e.value.code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "f").exists()
