"""The safety table: how often each method collides, with and without the safety layer.

    python -m experiments.safety [--realizations 1000] [--methods …] [--miluv] [--out DIR]

Every method (default: the shipped policies and GEO-IS), without and with the safety layer (the
tuning for the condition's ranging kind: each tuned controller's own,
``jaxuwb.deploy.shield.TUNED_FOR``, the others ``TUNED``; chosen by ``experiments.tune_safety``'s
rule), on every Table-I
scenario at every campaign distance and every held-out motion at 85 and 150 cm, under four
conditions: the paper's ranging with the ideal drive train, realistic ranging with the ideal one,
with the realistic one, and with the realistic one at twice its lag (``--miluv``: the model
fitted to real ranges with those three drive trains instead). Each cell is
``--realizations`` noisy realizations of 30 s. Writes ``results.csv`` (every cell: steps in
collision, collision fraction, NLLS MLE), ``results.md`` (per method and condition: cells with any step in collision,
the largest fraction, the MLE) and ``safety.png``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from jaxuwb.assessment import evaluation
from jaxuwb.assessment.tuning import SAFETY_TUNING_ACTUATION
from jaxuwb.commands import _cli
from jaxuwb.commands.campaign import DISTANCES_CM
from jaxuwb.control import safety
from jaxuwb.deploy.checkpoint import SHIPPED
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, SCENARIOS, scenario

#: condition → (ranging model, drive train)
CONDITIONS = {
    "paper ranging, ideal drive": ("paper", "ideal"),
    "realistic ranging, ideal drive": ("realistic", "ideal"),
    "realistic ranging, realistic drive": ("realistic", "realistic"),
    "realistic ranging, realistic drive at 2× lag": ("realistic", SAFETY_TUNING_ACTUATION),
}
#: the conditions under the ranging fitted to real DW1000 ranges (``--miluv``): the realistic
#: ranging's three drive trains
MILUV_CONDITIONS = {
    cond.replace("realistic ranging", "miluv ranging"): ("miluv", drive)
    for cond, (noise, drive) in CONDITIONS.items()
    if noise == "realistic"
}
HELDOUT_DISTANCES_CM = (85, 150)
COLUMNS = (
    "condition",
    "method",
    "shield",
    "scenario",
    "distance_cm",
    "n_realizations",
    "collision_steps",
    "collision_fraction",
    "mu_cm",
)


def cells() -> list[tuple[str, tuple[float, ...]]]:
    """(scenario, distances cm): the Table-I scenarios at the campaign's distances, the held-out ones at 85 and 150."""
    return [(s, DISTANCES_CM) for s in SCENARIOS] + [(s, HELDOUT_DISTANCES_CM) for s in HELDOUT_SCENARIOS]


def cell_runs(ctrl, n_realizations: int, seed: int = 0) -> Iterator[tuple[str, float, np.ndarray, np.ndarray]]:
    """(scenario, distance cm, collision (runs, steps) bool, error (runs, steps) m) of the controller
    ``ctrl`` on every cell of :func:`cells`, with the table's noise keys for ``seed``."""
    for name, distances in cells():
        r = evaluation.rollout_cells(ctrl, [scenario(name, d / 100) for d in distances], n_realizations, seed)
        col, err = np.asarray(r.collision), np.asarray(r.error)
        for i, d in enumerate(distances):
            yield name, d, col[i], err[i]


def cell_metrics(name: str, d: float, col: np.ndarray, err: np.ndarray) -> dict:
    """One cell's entry of a row (see :data:`COLUMNS`) from :func:`cell_runs`: its steps in
    collision, their fraction and the NLLS MLE (cm)."""
    return dict(
        scenario=name,
        distance_cm=d,
        collision_steps=int(col.sum()),
        collision_fraction=float(col.mean()),
        mu_cm=100 * float(err.mean()),
    )


def run(methods: list[str], n_realizations: int, seed: int = 0, log=print, conditions: dict = CONDITIONS) -> list[dict]:
    """Every condition of ``conditions`` × method × shield off/on × cell → rows (see :data:`COLUMNS`)."""
    rows, t0, done = [], time.perf_counter(), 0
    total = len(conditions) * len(methods) * 2
    for cond, (noise, drive) in conditions.items():
        for m in methods:
            plain = evaluation.controller(m, noise, drive)
            for shielded, ctrl in ((False, plain), (True, safety.shielded(plain))):
                for cell in cell_runs(ctrl, n_realizations, seed):
                    rows.append(
                        dict(
                            condition=cond,
                            method=plain.name,
                            shield="on" if shielded else "off",
                            n_realizations=n_realizations,
                            **cell_metrics(*cell),
                        )
                    )
                done += 1
                el = time.perf_counter() - t0
                eta = el / done * (total - done)
                log(
                    f"[{el:6.0f} s] {cond}: {m} shield {'on' if shielded else 'off'} ({done}/{total}, ETA {eta:5.0f} s)"
                )
    return rows


def summary(rows: list[dict]) -> tuple[int, float, float]:
    """Of a set of cells' rows: how many have any step in collision, the largest collision
    fraction, and the mean NLLS MLE (cm) of the Table-I cells at 70 and 85 cm among them."""
    hits = sum(r["collision_fraction"] > 0 for r in rows)
    worst = max((r["collision_fraction"] for r in rows), default=0.0)
    mle = float(np.mean([r["mu_cm"] for r in rows if r["scenario"] in SCENARIOS and r["distance_cm"] in (70, 85)]))
    return hits, worst, mle


def markdown(rows: list[dict], methods: list[str]) -> str:
    n_cells = sum(len(d) for _, d in cells())
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    lines = [
        "# The safety table",
        "",
        f"Per method, condition and safety layer: the cells (of {n_cells}: Table-I at "
        f"{'/'.join(map(str, DISTANCES_CM))} cm, held-out at {'/'.join(map(str, HELDOUT_DISTANCES_CM))} cm) "
        "with any step in collision, the largest collision fraction, and the NLLS MLE (cm) on the Table-I "
        f"cells at 70 and 85 cm; {rows[0]['n_realizations']} realizations per cell.",
        "",
        "| method | safety layer | " + " | ".join(conditions) + " |",
        "|---|---|" + "---|" * len(conditions),
    ]
    for m in dict.fromkeys(r["method"] for r in rows):
        for shield in ("off", "on"):
            out = []
            for cond in conditions:
                sel = [r for r in rows if r["method"] == m and r["shield"] == shield and r["condition"] == cond]
                hits, worst, mle = summary(sel)
                out.append(f"{hits} · {worst:.4f} · {mle:.1f}")
            lines.append(f"| {m} | {shield} | " + " | ".join(out) + " |")
    lines += ["", "Cells with a collision, with the layer on:", ""]
    hits = [r for r in rows if r["shield"] == "on" and r["collision_fraction"] > 0]
    for r in sorted(hits, key=lambda r: -r["collision_fraction"])[:30]:
        lines.append(
            f"- {r['method']}, {r['condition']}: {r['scenario']} at {r['distance_cm']:g} cm, "
            f"{r['collision_fraction']:.4f}"
        )
    if not hits:
        lines.append("- none")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s for s, _ in cells()]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig, axes = plt.subplots(1, len(conditions), figsize=(4.2 * len(conditions), 4.2), sharey=True)
    for ax, cond in zip(axes, conditions):
        for k, m in enumerate(methods):
            for shield, style in (("off", "o--"), ("on", "s-")):
                y = [
                    max(
                        r["collision_fraction"]
                        for r in rows
                        if (r["condition"], r["method"], r["shield"], r["scenario"]) == (cond, m, shield, s)
                    )
                    for s in names
                ]
                ax.plot(
                    range(len(names)),
                    np.maximum(y, 1e-6),
                    style,
                    color=f"C{k}",
                    label=f"{m} ({'shield' if shield == 'on' else 'no shield'})",
                )
        ax.set_yscale("log")
        ax.set_ylim(5e-7, 0.5)
        ax.set_xticks(range(len(names)), names, rotation=60)
        ax.set_title(cond, fontsize=9)
        ax.axhline(1e-6, color="k", lw=0.5)
    axes[0].set_ylabel("largest collision fraction over distances (1e-6: none)")
    axes[-1].legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_cell_arguments(ap, realizations: int) -> None:
    """``--realizations`` (default ``realizations``) and ``--seed`` of the table's cells."""
    ap.add_argument(
        "--realizations", type=int, default=realizations, help="noisy realizations per cell (default: %(default)s)"
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")


def check_cell_arguments(ap, args) -> None:
    """A usage error for a number of realizations the cells cannot hold (five distances share a batch)."""
    if not 1 <= args.realizations <= evaluation.MAX_REALIZATIONS // 5:
        ap.error(f"--realizations must be in [1, {evaluation.MAX_REALIZATIONS // 5:,}]")


def main(argv: list[str] | None = None):
    ap = _cli.parser("safety", __doc__)
    ap.add_argument("--methods", nargs="+", default=[*SHIPPED, "GEO-IS"], help="methods (default: %(default)s)")
    ap.add_argument(
        "--miluv",
        action="store_true",
        help="the conditions under the ranging fitted to real ranges (miluv) with the three drive trains instead",
    )
    add_cell_arguments(ap, 1000)
    _cli.add_output(ap, "safety")
    args = ap.parse_args(argv)
    check_cell_arguments(ap, args)
    try:
        methods = [evaluation.controller(m).name for m in args.methods]
    except (ValueError, OSError) as e:
        ap.error(str(e))
    with _cli.claimed(ap, args) as out:
        rows = run(methods, args.realizations, args.seed, conditions=MILUV_CONDITIONS if args.miluv else CONDITIONS)
        _cli.write_tables(out, "results", rows, COLUMNS, markdown(rows, methods))
        figure(rows, out / "safety.png")
    return out


if __name__ == "__main__":
    main()
