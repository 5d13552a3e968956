"""How the ``aligned`` reward's numbers were chosen, measured again in one command.

    python -m studies.choose_objective [--episodes 256] [--samples 20000] [--out DIR]

1. The simulated error profile in front of the layout (Monte-Carlo NLLS, σ = 5 cm): the
   closer the tag, the lower the error, down to the collision disk.
2. The hold distance, by the rule GEO-IS is tuned with (:func:`jaxuwb.assessment.tuning.tune_target`):
   the closest target that a controller holding the tag there keeps ≥ 5 cm clear of the
   collision disk over episodes of the *training* TagBot (never the evaluation scenarios).
3. α that puts ℓ's minimum at that distance (:func:`jaxuwb.geometry.loss.alpha_for_minimum`), and how
   flat each reward is around its optimum: the band of distances where r_l stays within 1 %
   and 5 % of its maximum (narrower = the reward tells holding points apart), for the paper's
   r_l = 1 − ℓ_s and the aligned r_l = 1 − √ℓ_s.

Writes ``objective.md`` to ``--out`` (default ``objective``, new unless ``--overwrite``) and prints it.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

import jaxuwb as ju
from jaxuwb import fileio, tables
from jaxuwb.assessment import tuning
from jaxuwb.commands import _cli
from jaxuwb.control import geometric
from jaxuwb.geometry.loss import alpha_for_minimum
from jaxuwb.sim.config import ALIGNED_HOLD_DISTANCE, EnvConfig


def reward_band(env: EnvConfig, within: float, xs: np.ndarray) -> tuple[float, float]:
    """The distances along the x axis where r_l = max(0, 1 − ℓ_s^p) stays within ``within`` of its max."""
    b = env.loss_bounds()
    pts = np.stack([xs, np.zeros_like(xs)], -1)
    ell = np.asarray(ju.loss(pts, env.anchor_array, env.loss.alpha, env.loss.c1, env.loss.k1))
    r = np.maximum(0.0, 1.0 - np.maximum((ell - b.min) / (b.max - b.min), 0.0) ** env.reward_power)
    ok = xs[r >= r.max() - within]
    return float(ok.min()), float(ok.max())


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.choose_objective", __doc__)
    ap.add_argument(
        "--episodes", type=int, default=256, help="training-distribution episodes per target (default: %(default)s)"
    )
    ap.add_argument("--samples", type=int, default=20000, help="Monte-Carlo draws per point (default: %(default)s)")
    _cli.add_output(ap, "objective")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.samples < 2:
        ap.error("--episodes must be >= 1 and --samples >= 2")
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            text = measure(args)
            fileio.write_text(args.out / "objective.md", text)
            print(text)
    except fileio.RunDirError as e:
        ap.error(str(e))
    return args.out


def measure(args) -> str:
    """Every measurement of the objective, as Markdown."""

    lines = ["# Choosing the aligned objective (IS layout)", ""]
    xs = np.round(np.arange(0.40, 1.001, 0.05), 2)
    mc = ju.monte_carlo_gdop(np.stack([xs, 0 * xs], -1), ju.anchors.IS, key=jax.random.key(0), n_samples=args.samples)
    lines += [
        "## 1. Simulated NLLS error straight ahead (σ = 5 cm)",
        "",
        *tables.markdown(
            ["x (m)", *(f"{x:.2f}" for x in xs)], [["MLE (cm)", *(f"{100 * v:.1f}" for v in np.asarray(mc.mle))]]
        ),
        "",
    ]

    env = EnvConfig()
    chosen, trials = tuning.tune_target(env, n_episodes=args.episodes)
    lines += [
        f"## 2. Hold distance: closest target kept ≥ 5 cm clear of d_m = {env.d_m} m ({args.episodes} training "
        "episodes)",
        "",
        *tables.markdown(
            ["target x (m)", "MLE (cm)", "closest approach (m)", "steps in collision"],
            [[f"{t.x:.2f}", f"{t.mle_cm:.2f}", f"{t.closest_m:.3f}", f"{t.collision_fraction:.5f}"] for t in trials],
            align="rrrr",
        ),
    ]
    lines += [
        "",
        f"Chosen: **{chosen:.2f} m** (shipped constant: {ALIGNED_HOLD_DISTANCE:.2f} m; GEO-IS target: "
        f"{geometric.TUNED_TARGET_X:.2f} m).",
        "",
    ]

    fine = np.round(np.arange(0.36, 3.0, 0.01), 2)
    rows = []
    for name in ("paper", "aligned"):
        for layout in ("IS", "EQ"):
            e = EnvConfig(anchors=layout).with_reward(name)
            b1, b5 = reward_band(e, 0.01, fine), reward_band(e, 0.05, fine)
            rows.append(
                [name, layout, f"{e.loss.alpha:.3f}", f"{e.r_max:g}", f"{e.reward_power:g}"]
                + [f"{e.loss_bounds().argmin[0]:.2f}", f"{b1[0]:.2f}–{b1[1]:.2f}", f"{b5[0]:.2f}–{b5[1]:.2f}"]
            )
    head = ["reward", "layout", "α", "r_max (m)", "p", "ℓ minimum at (m)", "r_l within 1 % of max", "within 5 %"]
    lines += ["## 3. α and reward flatness", "", *tables.markdown(head, rows, align="llrrrrrr")]
    lines += [
        "",
        f"α for the chosen distance, solved: IS {alpha_for_minimum(ju.anchors.IS, chosen):.4f}, EQ "
        f"{alpha_for_minimum(ju.anchors.EQ, chosen):.4f}.",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
