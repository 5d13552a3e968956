from experiments import gdop_maps


def test_gdop_maps_writes_all_figures(tmp_path):
    written = gdop_maps.main(["--out", str(tmp_path), "--resolution", "0.1", "--bearings", "24", "--samples", "50"])
    assert set(written) == {"maps_IS", "maps_EQ", "mc_vs_analytic"}
    for path in written.values():
        assert path.stat().st_size > 20_000  # a real picture, not an empty canvas


def test_gdop_maps_rejects_unknown_layout(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="valid"):
        gdop_maps.main(["--out", str(tmp_path), "--maps", "XX"])
