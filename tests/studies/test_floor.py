"""``python -m studies.floor``'s page: the floor beside each baseline, and the ratio to the weave."""

from __future__ import annotations

from studies import floor


def test_the_floor_page_has_each_method_the_ratio_and_the_start():
    scenarios = ("line", "circle")
    rows = [
        dict(noise="paper", scenario=s, method=m, mu_cm=mu, distance_m=0.5, bearing_sd_deg=3.0)
        | dict(collision_fraction=0.0, start="weave")
        for s in scenarios
        for m, mu in (("floor", 2.0), *((b, 4.0) for b in floor.BASELINES))
    ]
    lines = [line for line in floor.summarize(rows, ["paper"], scenarios).splitlines() if line.startswith("| ")]
    assert lines[0] == "| method | line | circle |"
    assert lines[1] == "| floor | 2.00 (0.50 m, 3°) | 2.00 (0.50 m, 3°) |"
    assert f"| floor ÷ {floor.BASELINES[0]} | 0.50 | 0.50 |" in lines
    assert lines[-1] == "| the floor's start | weave | weave |"
