"""Fit the ranging model to real DW1000 ranges, and hold both models to the data.

    python -m experiments.fit_ranging [--data data/miluv/range_data.csv] [--replicas 200] [--out DIR]

Fits :func:`jaxuwb.sensing.fitting.fit` (constant bias, per-link offsets, white noise, a
Gauss–Markov drift and a positive tail) to the log, prints the fitted numbers beside the shipped
``noise="miluv"`` model (:data:`jaxuwb.sensing.noise.MILUV`), and simulates both the shipped
fitted model and ``noise="realistic"`` at the log's own times, links and distances
(``--replicas`` times) to compare what the data show: robust σ, the tail above +30 cm, the 95th
percentile, gross errors beyond 2 m and the variogram (how fast the error changes). Writes
``fit.md``, ``fit.csv`` and ``fit.png`` (error histograms, variograms). Exits 1 if the shipped
numbers are not the fit's, rounded.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxuwb import fileio, tables  # noqa: E402
from jaxuwb.commands import _cli  # noqa: E402
from jaxuwb.sensing import fitting  # noqa: E402
from jaxuwb.sensing.noise import MILUV, NOISE_MODELS  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data" / "miluv" / "range_data.csv"
#: the fitted fields and the decimals the shipped model keeps of each
SHIPPED = {
    "bias": 3,
    "offset_sigma": 3,
    "sigma": 3,
    "drift_sigma": 3,
    "drift_tau": 1,
    "burst_prob": 2,
    "burst_mean": 2,
    "burst_tau": 2,
}
COLUMNS = (
    "source",
    "robust_sigma_cm",
    "above_30cm_pct",
    "p95_cm",
    "beyond_2m_pct",
    "tail_persistence",
    "lag1_gamma_cm2",
    "lag10_gamma_cm2",
)


def shipped_mismatches(fit: fitting.RangeFit) -> list[str]:
    """The fields where :data:`MILUV` is not the fit rounded to its decimals."""
    out = []
    for name, digits in SHIPPED.items():
        want = round(getattr(fit, name), digits)
        if not math.isclose(getattr(MILUV, name), want, abs_tol=0.6 * 10**-digits):
            out.append(f"{name}: shipped {getattr(MILUV, name)}, fit {want}")
    return out


def compare(log: fitting.RangeLog, fit: fitting.RangeFit, replicas: int, seed: int) -> tuple[list[dict], dict]:
    """Rows of data-vs-model statistics and, for the figure, each source's variogram (lag s → γ m²),
    its 5–95 % band and the simulated errors (``None`` for the data); the
    core and the tail are the fit's (|r − μ| < 2.5 σ_core, r > μ + 3 σ_core)."""
    link = fitting.link_ids(log.initiator, log.responder)

    def stats(err: np.ndarray) -> tuple[dict, np.ndarray]:
        st = fitting.tail_stats(err)
        r = fitting.link_residuals(log, err)
        core = np.abs(r - fit.core_location) < 2.5 * fit.core_sigma
        st["persistence"] = fitting.persistence(log.t, r, link, fit.core_location + 3 * fit.core_sigma)
        lags, gam = fitting.variogram(log.t, r, link, core, 10)
        return st, np.stack([lags, gam])

    rows, curves = [], {}
    st, vg = stats(log.error)
    rows.append(_row("MILUV data", st, vg[1]))
    curves["MILUV data"] = (vg, None, None)
    for name in ("miluv", "realistic"):
        sims = fitting.simulate_log(log, NOISE_MODELS[name], jax.random.PRNGKey(seed), replicas)
        per = [stats(e) for e in sims]
        mean = {k: float(np.mean([p[0][k] for p in per])) for k in per[0][0]}
        vgs = np.stack([p[1] for p in per])
        rows.append(_row(f'noise="{name}" (mean of {replicas})', mean, vgs[:, 1].mean(0)))
        curves[f'noise="{name}"'] = (vgs.mean(0), np.percentile(vgs[:, 1], [5, 95], axis=0), sims)
    return rows, curves


def _row(source: str, st: dict, gamma: np.ndarray) -> dict:
    return dict(
        source=source,
        robust_sigma_cm=100 * st["robust_sigma"],
        above_30cm_pct=100 * st["above_30cm"],
        p95_cm=100 * st["p95"],
        beyond_2m_pct=100 * st["beyond_2m"],
        tail_persistence=st["persistence"],
        lag1_gamma_cm2=1e4 * float(gamma[0]),
        lag10_gamma_cm2=1e4 * float(gamma[-1]),
    )


def figure(log: fitting.RangeLog, curves: dict, path: Path) -> None:
    """Error histograms (the data, and the first 50 of each model's simulated logs) and variograms."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    bins = np.linspace(-0.4, 1.0, 71)
    ax1.hist(log.error, bins, density=True, histtype="stepfilled", alpha=0.4, label="MILUV data", color="k")
    for (name, (_, _, sims)), color in zip(list(curves.items())[1:], ("C0", "C3")):
        ax1.hist(sims[:50].ravel(), bins, density=True, histtype="step", lw=1.5, color=color, label=name)
    ax1.set(xlabel="range error, measured − true (m)", ylabel="density", yscale="log", title="Range errors, 1.4–5.3 m")
    ax1.legend()
    for (name, (vg, band, _)), color in zip(curves.items(), ("k", "C0", "C3")):
        ax2.plot(vg[0], 1e4 * vg[1], "o-" if band is None else "-", color=color, label=name)
        if band is not None:
            ax2.fill_between(vg[0], 1e4 * band[0], 1e4 * band[1], color=color, alpha=0.15)
    ax2.set(
        xlabel="lag (s)", ylabel="robust variogram γ (cm²)", title="How fast a link's error changes", ylim=(0, None)
    )
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(fit: fitting.RangeFit, rows: list[dict], mismatches: list[str]) -> str:
    f = fit
    lines = [
        f"## Fitted to {f.rows} ranges on {f.links} links",
        "",
    ]
    units = {"drift_tau": " (s)", "burst_tau": " (s)", "burst_prob": ""}
    numbers = [[f"{n}{units.get(n, ' (m)')}", f"{getattr(f, n):.4g}", f"{getattr(MILUV, n):g}"] for n in SHIPPED]
    lines += tables.markdown(["number", "fit", "shipped `miluv`"], numbers)
    lines += [
        "",
        f"Core: location {100 * f.core_location:+.1f} cm about the link medians, σ {100 * f.core_sigma:.1f} cm "
        f"(white {100 * f.sigma:.1f} + drift {100 * f.drift_sigma:.1f} cm, τ {f.drift_tau:.1f} s). Bursts: "
        f"{100 * f.burst_prob:.0f} % of the time, {100 * f.burst_mean:.0f} cm mean, τ {f.burst_tau:.2f} s "
        f"(the data's P(tail next | tail) {f.persistence:.2f}).",
        f"Bias against first-path power: {1000 * f.power_slope_m_per_db:.2f} mm/dB "
        f"(95 % {1000 * f.power_slope_ci[0]:.2f}…{1000 * f.power_slope_ci[1]:.2f}) over a {f.power_span_db:.0f} dB "
        f"span: {'supported' if f.power_term else 'not supported'}. Against distance: "
        f"{100 * f.distance_slope_m_per_decade:.1f} cm per decade (95 % {100 * f.distance_slope_ci[0]:.1f}…"
        f"{100 * f.distance_slope_ci[1]:.1f}): {'supported' if f.distance_term else 'not supported'}.",
        "",
        "## The data against both models, simulated at the log's times, links and distances (line of sight)",
        "",
    ]
    head = ["source", "robust σ (cm)", "above +30 cm (%)", "95th pct (cm)", "beyond 2 m (%)", "P(tail next | tail)"]
    head += ["γ at 1 lag (cm²)", "γ at 10 lags (cm²)"]
    table = [
        [r["source"], f"{r['robust_sigma_cm']:.1f}", f"{r['above_30cm_pct']:.1f}", f"{r['p95_cm']:.1f}"]
        + [f"{r['beyond_2m_pct']:.2f}", f"{r['tail_persistence']:.2f}", f"{r['lag1_gamma_cm2']:.1f}"]
        + [f"{r['lag10_gamma_cm2']:.1f}"]
        for r in rows
    ]
    lines += tables.markdown(head, table)
    lines += [
        "",
        "Shipped numbers: " + ("the fit's, rounded." if not mismatches else "DIFFER: " + "; ".join(mismatches)),
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("fit_ranging", __doc__)
    ap.add_argument("--data", type=Path, default=DATA, help="the range log (default: the MILUV fixture)")
    ap.add_argument("--replicas", type=int, default=200, help="simulated logs per model (default: %(default)s)")
    ap.add_argument("--seed", type=_cli.seed, default=0, help="simulation and bootstrap seed (default: %(default)s)")
    _cli.add_output(ap, "ranging-fit")
    args = ap.parse_args(argv)
    if not 1 <= args.replicas <= 10_000:
        ap.error("--replicas must be in [1, 10000]")
    try:
        log = fitting.load_log(args.data)
    except (OSError, ValueError) as e:
        ap.error(f"--data: {e}")
    with _cli.claimed(ap, args):
        t0 = time.perf_counter()
        fit = fitting.fit(log, seed=args.seed)
        rows, curves = compare(log, fit, args.replicas, args.seed)
        figure(log, curves, args.out / "fit.png")
        bad = shipped_mismatches(fit) if args.data.resolve() == DATA else []
        fileio.write_text(args.out / "fit.json", json.dumps(dataclasses.asdict(fit), indent=1) + "\n")
        _cli.write_tables(
            args.out, "fit", rows, COLUMNS, markdown(fit, rows, bad) + f"\n{time.perf_counter() - t0:.0f} s.\n"
        )
    if bad:
        raise SystemExit(1)
    return args.out


if __name__ == "__main__":
    main()
