"""``jaxuwb.assessment.plots``: figures are written headless, atomically, and closed."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

import jaxuwb as ju
from jaxuwb.assessment import plots

PNG = b"\x89PNG\r\n\x1a\n"


def test_a_training_curve_is_saved_as_png_and_closed(tmp_path):
    fig = plots.training_curve([0, 1000, 2000], [1.0, 5.0, 7.0], [0.5, 0.4, 0.3], [0.0, 10.0, 20.0], "smoke")
    before = len(plt.get_fignums())
    plots.save(fig, tmp_path / "curve.png", dpi=50)
    assert (tmp_path / "curve.png").read_bytes()[:8] == PNG
    assert len(plt.get_fignums()) == before - 1  # save closes what it wrote
    assert not list(tmp_path.glob("*.tmp*"))  # written through a temporary file renamed over the target


def test_gdop_and_loss_maps_draw_the_robot_and_both_fields(tmp_path):
    xs = ys = np.linspace(-2.0, 2.0, 21)
    grid = np.stack(np.meshgrid(xs, ys, indexing="xy"), -1)
    g, loss = np.asarray(ju.gdop(grid, ju.anchors.IS)), np.asarray(ju.loss(grid, ju.anchors.IS))
    fig = plots.maps_figure("IS", ju.anchors.IS, xs, ys, g, loss, (0.85, 0.0))
    assert len(fig.axes) >= 2
    plots.save(fig, tmp_path / "maps.png", dpi=40)
    assert (tmp_path / "maps.png").stat().st_size > 1000
