"""Score one method or checkpoint on one scenario and distance: the campaign's cell, alone.

    jaxuwb evaluate AUL-IS-robust --scenario circle --distance 0.85 [--realizations 200]
        [--noise paper|realistic|randomized|miluv] [--estimator nlls|ekf] [--safety] [--seed 0]
    jaxuwb evaluate runs/my-run/policy.npz --scenario line

METHOD is a registered method's name (``GEO-IS-tracking``, ``AUL-IS-robust``, …) or a checkpoint
(``policy.npz``). Prints the cell: the localization error's mean ± std, median and 95th
percentile (cm), and the fraction of steps in collision (:func:`jaxuwb.assessment.evaluation.evaluate`).
"""

from __future__ import annotations

from pathlib import Path

from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli
from jaxuwb.estimation.estimators import ESTIMATORS
from jaxuwb.sensing.noise import NOISE_MODELS
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, SCENARIOS


def main(argv: list[str] | None = None):
    ap = _cli.parser("evaluate", __doc__)
    ap.add_argument("method", help="a method's name or a checkpoint (policy.npz)")
    ap.add_argument("--scenario", choices=SCENARIOS + HELDOUT_SCENARIOS, default="line")
    ap.add_argument("--distance", type=float, default=0.85, help="the TagBot's spawn distance (m)")
    ap.add_argument("--realizations", type=int, default=200)
    ap.add_argument("--noise", choices=tuple(NOISE_MODELS), default="paper")
    ap.add_argument("--estimator", choices=tuple(ESTIMATORS.names()), default="nlls")
    ap.add_argument("--safety", action="store_true", help="commands through the method's tuned safety layer")
    ap.add_argument("--seed", type=_cli.seed, default=0)
    args = ap.parse_args(argv)
    method = Path(args.method) if args.method.endswith(".npz") else args.method
    try:
        r = evaluation.evaluate(
            method,
            args.scenario,
            args.distance,
            n_realizations=args.realizations,
            seed=args.seed,
            noise=args.noise,
            estimator=args.estimator,
            safety=True if args.safety else None,
        )
    except (ValueError, OSError) as e:
        ap.error(str(e))
    print(
        f"{r.method} on {r.scenario} at {100 * r.distance:.0f} cm, {r.n_realizations} realizations, {args.noise} "
        f"ranging, {r.estimator}: MLE {r.mu_cm:.2f} ± {r.sigma_cm:.2f} cm (median {r.median_cm:.2f}, 95th "
        f"percentile {r.p95_cm:.2f}), collision fraction {r.collision_fraction:.4f}"
    )
    return r


if __name__ == "__main__":
    main()
