"""Figures (matplotlib, headless ``Agg``): GDOP and loss maps, Monte-Carlo vs analytic curves.

Everything here takes metres and plots metres; nothing here computes numerics beyond
calling the library, so figures always show what the API returns.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Circle, Ellipse, Rectangle  # noqa: E402

from jaxuwb import fileio  # noqa: E402
from jaxuwb.geometry.anchors import FOOTPRINT  # noqa: E402

#: tick labels in thousands ("150 k")
_THOUSANDS = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v / 1000:g} k" if v else "0")


def _num(v: float, digits: int = 2) -> str:
    """``v`` to ``digits`` decimals, never "−0.00"."""
    return f"{round(float(v), digits) + 0.0:.{digits}f}"


def _plain_ticks(cbar, log: bool) -> None:
    """Colour-bar ticks as plain numbers (2, 5, 10 — not 2×10⁰) on log scales."""
    if log:
        lo, hi = cbar.mappable.norm.vmin, cbar.mappable.norm.vmax
        ticks = [t for t in (1, 1.2, 1.5, 2, 3, 5, 7, 10, 15, 20, 30, 50, 100, 200, 500) if lo <= t <= hi]
        cbar.set_ticks(ticks)
        cbar.set_ticklabels([f"{t:g}" for t in ticks])
        cbar.ax.minorticks_off()


def save(fig: plt.Figure, path, dpi: int = 120):
    """Write ``fig`` as PNG to ``path`` atomically (see :mod:`jaxuwb.fileio`) and close it."""
    try:
        return fileio.atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi))
    finally:
        plt.close(fig)


def draw_robot(ax, anchors: np.ndarray, d_min: float | None = 0.35, footprint: tuple[float, float] = FOOTPRINT) -> None:
    """Draw the AnchorBot footprint (m), heading arrow, anchors and (optionally) the collision disk."""
    lx, ly = footprint
    ax.add_patch(Rectangle((-lx / 2, -ly / 2), lx, ly, fill=False, lw=1.2, color="k"))
    ax.annotate("", xy=(0.22, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="k", lw=1.2))
    ax.plot(anchors[:, 0], anchors[:, 1], "o", ms=5, mfc="w", mec="r", mew=1.5, label="anchors")
    if d_min:
        ax.add_patch(Circle((0, 0), d_min, fill=False, ls="--", lw=0.8, color="0.3"))


def field_panel(
    ax, xs: np.ndarray, ys: np.ndarray, values: np.ndarray, anchors: np.ndarray, title: str, *, log: bool, label: str
):
    """One 2-D map of ``values[ix, iy]`` over the grid ``xs × ys`` (metres)."""
    v = np.where(np.isfinite(values), values, np.nan)
    norm = LogNorm(vmin=np.nanmin(v), vmax=np.nanpercentile(v, 99)) if log else None
    mesh = ax.pcolormesh(xs, ys, v.T, shading="auto", cmap="viridis_r", norm=norm)
    ax.contour(xs, ys, v.T, levels=np.nanpercentile(v, [5, 20, 50]), colors="w", linewidths=0.6)
    draw_robot(ax, anchors)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, forward)")
    ax.set_ylabel("y (m, left)")
    ax.set_title(title)
    _plain_ticks(ax.figure.colorbar(mesh, ax=ax, label=label, shrink=0.85), log)


def maps_figure(name: str, anchors: np.ndarray, xs, ys, gdop_values, loss_values, loss_argmin) -> plt.Figure:
    """GDOP (log scale) and ℓ side by side for one layout, with the ℓ minimum marked."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    field_panel(axes[0], xs, ys, gdop_values, anchors, f"GDOP — {name}", log=True, label="GDOP")
    field_panel(axes[1], xs, ys, loss_values, anchors, f"loss ℓ — {name}", log=True, label="ℓ")
    axes[1].plot(*loss_argmin, "r*", ms=12, label=f"ℓ min ({_num(loss_argmin[0])}, {_num(loss_argmin[1])}) m")
    axes[1].legend(loc="lower left", fontsize=8)
    return fig


def bearing_figure(
    curves: Mapping[str, Mapping[float, tuple[np.ndarray, np.ndarray, np.ndarray]]],
    sigma: float,
    n_samples: int,
) -> plt.Figure:
    """Analytic vs Monte-Carlo GDOP against bearing: ``curves[layout][radius] = (bearing_rad, analytic, mc)``."""
    names: Sequence[str] = list(curves)
    cols = 2
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.6 * rows), constrained_layout=True, squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, name in zip(axes.flat, names):
        for c, (radius, (bearing, analytic, mc)) in zip(colors, curves[name].items()):
            deg = np.degrees(bearing)
            ax.plot(deg, analytic, "-", color=c, lw=1.5, label=f"analytic, r = {radius:.2f} m")
            ax.plot(deg, mc, ".", color=c, ms=3, label=f"Monte-Carlo, r = {radius:.2f} m")
        ax.set_title(name)
        ax.set_xlabel("bearing (deg)")
        ax.set_ylabel("GDOP")
        ax.set_xlim(-180, 180)
        ax.set_xticks(range(-180, 181, 60))
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"Analytic vs Monte-Carlo GDOP (σ = {sigma * 100:.0f} cm, {n_samples} draws per point)")
    return fig


def training_curve(steps, returns, stds, seconds, title: str = "training") -> plt.Figure:
    """Evaluation return (mean ± std over eval episodes) against env steps, wall-clock on top."""
    steps, returns, stds = np.asarray(steps), np.asarray(returns, float), np.asarray(stds, float)
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    ax.plot(steps, returns, "o-", ms=3)
    ax.fill_between(steps, returns - stds, returns + stds, alpha=0.25)
    ax.set_xlabel("env steps")
    ax.xaxis.set_major_formatter(_THOUSANDS)
    ax.set_ylabel("evaluation episode return")
    ax.set_title(title + " (band: ± std over evaluation episodes)")
    ax.grid(alpha=0.3)
    top = ax.secondary_xaxis(
        "top", functions=(lambda s: np.interp(s, steps, seconds), lambda t: np.interp(t, seconds, steps))
    )
    top.set_xlabel("wall-clock (s)")
    return fig


def seeds_training_curve(steps, returns_by_seed: dict, title: str = "training") -> plt.Figure:
    """Evaluation return of several seeds against env steps: the mean, the min–max band over
    seeds, and each seed thin. ``returns_by_seed`` maps seed → returns at ``steps``."""
    steps = np.asarray(steps)
    vals = np.array([np.asarray(v, float) for v in returns_by_seed.values()])
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for seed, v in returns_by_seed.items():
        ax.plot(steps, v, "-", lw=0.8, alpha=0.5, label=f"seed {seed}")
    ax.fill_between(steps, vals.min(0), vals.max(0), alpha=0.2, color="k", label="min–max over seeds")
    ax.plot(steps, vals.mean(0), "k-", lw=2, label=f"mean of {len(vals)} seeds")
    ax.set_xlabel("env steps")
    ax.xaxis.set_major_formatter(_THOUSANDS)
    ax.set_ylabel("evaluation episode return")
    ax.set_title(f"{title}: deterministic policy on fresh training-distribution episodes", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def _to_world(pose: np.ndarray, p_body: np.ndarray) -> np.ndarray:
    """Body-frame points (..., 2) → world, for AnchorBot poses (..., 3)."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x, y = p_body[..., 0], p_body[..., 1]
    return np.stack([pose[..., 0] + c * x - s * y, pose[..., 1] + s * x + c * y], -1)


def trajectories_figure(panels, gdop_fn, anchors_by_panel, extent: float = 3.5) -> plt.Figure:
    """One realization per panel: ``panels`` = [(title, tag (T, 2) in B, estimate (T, 2) in B, pose (T, 3))].

    Draws the TagBot's true path and the estimates in the world frame, the AnchorBot's path,
    and the GDOP field around the AnchorBot at its final pose (``gdop_fn(points_B, anchors)``).
    """
    n = len(panels)
    cols = 2
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 5 * rows), constrained_layout=True, squeeze=False)
    for ax, (title, tag, est, pose), anchors in zip(axes.flat, panels, anchors_by_panel):
        tag_w, est_w = _to_world(pose, tag), _to_world(pose, est)
        xs = np.linspace(-extent, extent, 141)
        grid_w = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
        final = pose[-1]
        c, s = np.cos(final[2]), np.sin(final[2])
        d = grid_w - final[:2]
        grid_b = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
        g = np.asarray(gdop_fn(grid_b, anchors))
        g = np.where(np.isfinite(g), g, np.nan)
        mesh = ax.pcolormesh(xs, xs, g.T, shading="auto", cmap="Greys", norm=LogNorm(vmin=1.2, vmax=20), alpha=0.55)
        ax.plot(est_w[:, 0], est_w[:, 1], ".", ms=2, color="tab:orange", alpha=0.6, label="estimates")
        ax.plot(tag_w[:, 0], tag_w[:, 1], "-", lw=2, color="tab:blue", label="TagBot (true)")
        ax.plot(pose[:, 0], pose[:, 1], "-", lw=2, color="tab:red", label="AnchorBot")
        ax.plot(*pose[0, :2], "o", color="tab:red")
        ax.plot(*tag_w[0], "o", color="tab:blue")
        aw = _to_world(np.broadcast_to(final, (len(anchors), 3)), np.asarray(anchors))
        ax.plot(aw[:, 0], aw[:, 1], "^", color="k", ms=5)
        ax.set_aspect("equal")
        ax.set_xlim(-extent, extent)
        ax.set_ylim(-extent, extent)
        ax.set_title(title)
        ax.set_xlabel("x (m, world)")
        ax.set_ylabel("y (m, world)")
        ax.legend(loc="lower left", fontsize=8)
        _plain_ticks(fig.colorbar(mesh, ax=ax, label="GDOP around the final AnchorBot pose", shrink=0.8), True)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig


def objective_figure(curves: dict, title: str = "trajectory optimisation") -> plt.Figure:
    """``curves[label]`` = an objective per iteration (m), on a log scale in cm."""
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for label, y in curves.items():
        ax.plot(np.arange(1, len(y) + 1), 100 * np.asarray(y), label=label)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective (cm: error + collision term)")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def paths_figure(panels: list) -> plt.Figure:
    """One panel per ``(title, {label: (pose (T, 3) in W, tag (T, 2) in B)})``: each label's
    AnchorBot path (solid) and the TagBot's (dotted) in the world frame."""
    n = len(panels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.2 * rows), constrained_layout=True, squeeze=False)
    colors = ("tab:red", "tab:gray", "tab:green", "tab:purple")
    for ax, (title, paths) in zip(axes.flat, panels):
        for color, (label, (pose, tag)) in zip(colors, paths.items()):
            pose, tag = np.asarray(pose), np.asarray(tag)
            tag_w = _to_world(pose, tag)
            ax.plot(pose[:, 0], pose[:, 1], "-", lw=1.5, color=color, label=f"AnchorBot, {label}")
            ax.plot(tag_w[:, 0], tag_w[:, 1], ":", lw=1.5, color="tab:blue")
        ax.plot([], [], ":", color="tab:blue", label="TagBot")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(title)
        ax.set_xlabel("x (m, world)")
        ax.set_ylabel("y (m, world)")
        ax.legend(fontsize=7, loc="best")
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig


def filter_trajectory_figure(title, tag, est, cov, pose, anchors, every: int = 20) -> plt.Figure:
    """One realization in the world frame: the TagBot's true path, the filtered estimate, its 2σ
    ellipses every ``every`` steps (``cov`` (T, 2, 2) m² in B, rotated into the world), and the
    AnchorBot's path; right, the error and its 2σ bound over time."""
    tag_w, est_w = _to_world(pose, tag), _to_world(pose, est)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True, width_ratios=(1.2, 1))
    ax.plot(tag_w[:, 0], tag_w[:, 1], "-", lw=2, color="tab:blue", label="TagBot (true)")
    ax.plot(est_w[:, 0], est_w[:, 1], "-", lw=1, color="tab:orange", label="filtered estimate")
    ax.plot(pose[:, 0], pose[:, 1], "-", lw=2, color="tab:red", label="AnchorBot")
    aw = _to_world(np.broadcast_to(pose[-1], (len(anchors), 3)), np.asarray(anchors))
    ax.plot(aw[:, 0], aw[:, 1], "^", color="k", ms=5)
    t_s = 0.1
    if cov is not None:
        for k in range(0, len(est), every):
            c, s = np.cos(pose[k, 2]), np.sin(pose[k, 2])
            rot = np.array([[c, -s], [s, c]])
            vals, vecs = np.linalg.eigh(rot @ cov[k] @ rot.T)
            angle = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
            w, h = 4 * np.sqrt(np.maximum(vals[::-1], 0))  # full axes of the 2σ ellipse: 2 × 2σ
            ax.add_patch(Ellipse(est_w[k], w, h, angle=angle, fill=False, color="tab:orange", lw=1))
        bound = 2 * np.sqrt(np.trace(cov, axis1=-2, axis2=-1))
        bx.plot(np.arange(len(est)) * t_s, 100 * bound, "--", color="tab:orange", label="2σ (√trace P)")
    err = np.linalg.norm(est - tag, axis=-1)
    bx.plot(np.arange(len(est)) * t_s, 100 * err, color="tab:orange", label="error")
    ax.set_aspect("equal")
    ax.set_title(title + " (2σ ellipses)")
    ax.set_xlabel("x (m, world)")
    ax.set_ylabel("y (m, world)")
    ax.legend(loc="best", fontsize=8)
    bx.set_xlabel("time (s)")
    bx.set_ylabel("cm")
    bx.set_title("filter error and its 2σ bound")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    return fig


def error_over_time_figure(curves, t_s: float, title: str) -> plt.Figure:
    """``curves[scenario][method] = mean error (T,) in metres``; plotted in cm against seconds."""
    names = list(curves)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.6), constrained_layout=True, squeeze=False)
    for ax, name in zip(axes.flat, names):
        for method, err in curves[name].items():
            ax.plot(np.arange(len(err)) * t_s, 100 * np.asarray(err), lw=1.4, label=method)
        ax.set_title(name)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("mean localization error (cm)")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title)
    return fig


def reduction_figure(reductions, title: str) -> plt.Figure:
    """``reductions[pair][scenario] = %`` error reduction of an active method over its static twin."""
    pairs = list(reductions)
    scen = list(next(iter(reductions.values())))
    fig, ax = plt.subplots(figsize=(9, 3.8), constrained_layout=True)
    width = 0.8 / len(pairs)
    for k, pair in enumerate(pairs):
        ax.bar(
            np.arange(len(scen)) + (k - (len(pairs) - 1) / 2) * width,
            [reductions[pair][s] for s in scen],
            width,
            label=pair,
        )
    ax.set_xticks(range(len(scen)), scen)
    ax.set_ylabel("error reduction (%)")
    ax.axhline(0, color="k", lw=0.8)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def layouts_figure(panels, xs, ys, footprint, region_points, title: str) -> plt.Figure:
    """GDOP (top) and ℓ (bottom) maps of several layouts side by side, on one colour scale per row:
    ``panels`` maps a layout name → (anchors (N, 2), GDOP (X, Y), ℓ (X, Y)); the region a layout
    objective averages over is drawn as dots (m)."""
    names = list(panels)
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 7.4), constrained_layout=True, squeeze=False)
    for row, (label, k) in enumerate((("GDOP", 1), ("loss ℓ", 2))):
        vals = np.concatenate([np.ravel(panels[n][k]) for n in names])
        vals = vals[np.isfinite(vals)]
        norm = LogNorm(vmin=vals.min(), vmax=np.percentile(vals, 99))
        for ax, name in zip(axes[row], names):
            anchors, v = panels[name][0], np.where(np.isfinite(panels[name][k]), panels[name][k], np.nan)
            mesh = ax.pcolormesh(xs, ys, v.T, shading="auto", cmap="viridis_r", norm=norm)
            ax.contour(xs, ys, v.T, levels=np.percentile(vals, [5, 20, 50]), colors="w", linewidths=0.6)
            draw_robot(ax, np.asarray(anchors), None, footprint)
            ax.plot(region_points[:, 0], region_points[:, 1], ".", ms=1.5, color="orange")
            ax.set_aspect("equal")
            ax.set_title(f"{label} — {name}")
            ax.set_xlabel("x (m, forward)")
            ax.set_ylabel("y (m, left)")
        _plain_ticks(fig.colorbar(mesh, ax=axes[row].tolist(), label=label, shrink=0.85), True)
    fig.suptitle(title)
    return fig


def seed_bars_figure(
    panels: Mapping[str, Mapping[str, np.ndarray]], scenarios: Sequence[str], ylabel: str
) -> plt.Figure:
    """Bars per scenario, one panel per key of ``panels`` (its title), one bar per method in it.
    A method's values are (scenarios,) for one run, or (seeds, scenarios) for a multi-seed run:
    then the bar is the seeds' mean and its whisker their min–max."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.6), squeeze=False)
    for ax, (title, methods) in zip(axes[0], panels.items()):
        x, width = np.arange(len(scenarios)), 0.8 / len(methods)
        for i, (label, v) in enumerate(methods.items()):
            v = np.asarray(v, float)
            at = x + (i - len(methods) / 2 + 0.5) * width
            if v.ndim == 2:
                err = np.stack([v.mean(0) - v.min(0), v.max(0) - v.mean(0)])
                ax.bar(at, v.mean(0), width, yerr=err, capsize=3, label=f"{label} ({len(v)} seeds)")
            else:
                ax.bar(at, v, width, label=label)
        ax.set_xticks(x, scenarios)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    return fig
