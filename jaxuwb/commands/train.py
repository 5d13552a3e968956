"""Train the active localization policy (AUL) with Brax SAC, PPO or APG — the project's main job.

    python -m experiments.train [--algo sac|ppo|apg] [--anchors IS|EQ|RT|SQ | --robot FILE.toml]
                                [--preset default|paper|robust|drive|massive] [--reward aligned|paper|filter|blend]
                                [--command-history K] [--actor-sees ranges|filter] [--phase-steps P]
                                [--exploration-correlation BETA]
                                [--steps N] [--horizon H]
                                [--seeds S [S ...]] [--out DIR] [--resume DIR]
                                [--coordinator HOST:PORT --num-processes N --process-id I]

Prints live progress (env steps, evaluation return, steps/s, ETA) and writes a run directory:
``config.json``, ``policy.npz`` (load with ``jaxuwb.control.policy.load``), ``metrics.jsonl`` and
``metrics.csv`` (one row per evaluation), ``training_curve.png`` and ``summary.md`` — the
policy's MLE on the 85 cm scenarios next to the static baseline.

``--algo`` picks the trainer (:mod:`jaxuwb.learning.algorithms`): SAC (the default), or Brax's
PPO or APG (analytic policy gradients through the smooth surrogate of the step), each with its
own presets (SAC: default, paper, robust, drive, massive; PPO and APG: default, robust, drive)
and the same run directory.

With several ``--seeds`` every SAC seed trains side by side in one vmapped program
(:func:`jaxuwb.learning.seeds.train_seeds`, the seed axis sharded over every device), PPO and
APG seeds one after another (Brax's loops hold their state), each into ``DIR/s<seed>/``, and
``DIR/seeds.csv`` / ``DIR/seeds.md`` give each seed's MLE on the six 85 cm scenarios with
mean ± std and min–max over seeds, plus the seed selected by :func:`select_seed` — the median
final training-env evaluation return, a rule that never looks at the evaluation scenarios.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import signal
from pathlib import Path

from jaxuwb import configio, fileio, hosts
from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli
from jaxuwb.commands.run_dir import (  # noqa: F401 (train.run, …)
    Diverged,
    RunWriter,
    _config_record,
    fmt_time,
    read_rows,
    run,
    run_length_problem,
    summarize,
)
from jaxuwb.commands.seed_report import (  # noqa: F401 (train.select_seed, …)
    RECORD_FIELDS,
    _run_seeds,
    _seeds,
    _seeds_files,
    gather_records,
    seeds_report,
    select_seed,
)
from jaxuwb.estimation.tracking import belief
from jaxuwb.geometry import anchors as anchor_layouts
from jaxuwb.learning import algorithms, training
from jaxuwb.learning.presets import SMOKE, SMOKES  # noqa: F401
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.config import REWARDS, EnvConfig

#: the longest run the CLI takes, env steps (the aligned preset's converged run is 400 000)
MAX_STEPS = 10**9


def main(argv: list[str] | None = None) -> Path:
    """The CLI (see the module docstring); a run that diverges ends with exit 1 and one line, not a traceback."""
    try:
        return _main(argv)
    except Diverged as e:
        raise SystemExit(f"python -m experiments.train: {e}") from None


def _main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("train", __doc__)
    ap.add_argument("--algo", choices=list(algorithms.ALGORITHMS), default="sac", help="trainer (default: %(default)s)")
    ap.add_argument("--anchors", default=None, help="anchor layout: IS, EQ, RT or SQ, any case (default: IS)")
    ap.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="robot description (anchors, footprint, d_m, limits, t_s, noise; see robots/) instead of --anchors",
    )
    ap.add_argument(
        "--preset",
        choices=sorted({p for cls, _ in algorithms.ALGORITHMS.values() for p in cls.PRESETS}),
        default=None,
        help="training preset (default: default; SAC has all, PPO and APG default, robust and drive)",
    )
    ap.add_argument(
        "--reward",
        choices=list(REWARDS),
        default=None,
        help="reward objective (default: the preset's — aligned for default and robust, paper for paper)",
    )
    ap.add_argument(
        "--command-history",
        type=int,
        default=None,
        metavar="K",
        help="the actor also sees its last K commands (default: the preset's — 3 for drive, 0 otherwise)",
    )
    ap.add_argument(
        "--actor-sees",
        choices=list(belief.ACTOR_SEES),
        default=None,
        help="what the actor observes: its ranges (and commands), or also the onboard filter's belief — estimate, "
        "covariance, offset uncertainties (default: ranges)",
    )
    ap.add_argument(
        "--phase-steps",
        type=int,
        default=None,
        metavar="P",
        help="the actor also sees a phase clock, (sin, cos) of 2π·step/P (default: none)",
    )
    ap.add_argument(
        "--exploration-correlation",
        type=float,
        default=None,
        metavar="BETA",
        help="SAC only: the acting noise is AR(1) per env with this per-step correlation in [0, 1), persisting "
        "≈ 1/(1 − BETA) steps; trains in the side-by-side seeds loop, even for one seed (default: 0, white noise)",
    )
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: the preset's)")
    ap.add_argument(
        "--horizon",
        type=int,
        default=None,
        metavar="H",
        help="APG only: steps the gradient runs back through the simulator per update (default: the preset's 32)",
    )
    ap.add_argument("--seed", type=_cli.seed, default=None, help="one seed (default: 0)")
    ap.add_argument(
        "--seeds",
        type=_cli.seed,
        nargs="+",
        default=None,
        help="several seeds: SAC's side by side in one vmapped program (sharded over every device), PPO's and APG's "
        "one after another",
    )
    ap.add_argument("--evals", type=int, default=None, help="evaluations during training (progress lines)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory (default runs/<anchors or robot>-<preset>[-<reward>]-s<seed>, or …-seeds)",
    )
    ap.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="continue the interrupted run in DIR with its own config (no other option but --summary-realizations)",
    )
    ap.add_argument(
        "--summary-realizations",
        type=int,
        default=200,
        help="realizations per 85 cm scenario in the summary (default: %(default)s)",
    )
    ap.add_argument("--overwrite", action="store_true", help="replace the results already in --out (default: refuse)")
    ap.add_argument(
        "--smoke",
        action="store_true",
        help="tiny envs/batches/episodes: checks the pipeline end to end in seconds (CI)",
    )
    _cli.add_hosts(ap)
    args = ap.parse_args(argv)
    _cli.join_hosts(ap, args)
    if hosts.count() > 1 and (args.resume is not None or args.seeds is None or args.algo != "sac"):
        ap.error(
            "several processes train SAC --seeds side by side (one seed, --resume, or PPO and APG run in one process)"
        )
    if not 1 <= args.summary_realizations <= evaluation.MAX_REALIZATIONS:
        ap.error(f"--summary-realizations must be in [1, {evaluation.MAX_REALIZATIONS:,}]")
    if args.steps is not None and not 1 <= args.steps <= MAX_STEPS:
        ap.error(f"--steps must be in [1, {MAX_STEPS:,}] env steps")
    if args.evals is not None and not 1 <= args.evals <= 10_000:
        ap.error("--evals must be in [1, 10000]")
    if args.command_history is not None and not 0 <= args.command_history <= 100:
        ap.error("--command-history must be in [0, 100] commands")
    if args.phase_steps is not None and not 1 <= args.phase_steps <= belief.MAX_PHASE_STEPS:
        ap.error(f"--phase-steps must be in [1, {belief.MAX_PHASE_STEPS}] steps")
    if args.resume is not None:
        if args.algo != "sac":
            ap.error("--resume continues a SAC run (drop --algo): Brax's PPO and APG trainers keep no resumable state")
        return _resume(ap, args)
    if args.seed is not None and args.seeds is not None:
        ap.error("give --seed or --seeds, not both")
    if args.robot is not None and args.anchors is not None:
        ap.error("give --anchors or --robot, not both (a robot file names its anchors)")
    seeds = args.seeds if args.seeds is not None else [0 if args.seed is None else args.seed]
    if len(set(seeds)) != len(seeds) or any(not 0 <= s < 2**32 for s in seeds):
        ap.error("seeds must be distinct integers in [0, 2**32)")
    preset = args.preset or "default"
    config_class = algorithms.config_class(args.algo)
    if preset not in config_class.PRESETS:
        ap.error(f"--algo {args.algo} has the presets {', '.join(config_class.PRESETS)}, not {preset!r}")
    robot = None
    try:
        if args.robot is not None:
            robot = robot_file.load(args.robot)
            base = robot.env_config()
        else:
            base = EnvConfig(anchors=anchor_layouts.canonical_name(args.anchors or "IS"))
    except (ValueError, OSError) as e:
        ap.error(str(e))
    name = fileio.safe_name(robot.name) if robot is not None else base.anchors
    if args.actor_sees == "filter":
        base = dataclasses.replace(base, onboard_filter=True, actor_sees="filter")
    if args.phase_steps is not None:
        base = dataclasses.replace(base, phase_steps=args.phase_steps)

    overrides: dict = dict(env=base)
    if args.smoke:
        overrides.update(SMOKES[args.algo], env=dataclasses.replace(base, episode_steps=50))
    if args.steps is not None:
        overrides["num_timesteps"] = args.steps
    if args.horizon is not None:
        if args.algo != "apg":
            ap.error("--horizon is APG's (the gradient's horizon through the simulator); give --algo apg")
        if not 1 <= args.horizon <= 10_000:
            ap.error("--horizon must be in [1, 10000] steps")
        overrides["horizon_length"] = args.horizon
    if args.evals is not None:
        overrides["num_evals"] = args.evals
    if args.exploration_correlation is not None:
        if args.algo != "sac":
            ap.error("--exploration-correlation is SAC's (Brax's PPO and APG draw their own noise)")
        if not 0 <= args.exploration_correlation < 1:
            ap.error("--exploration-correlation must be in [0, 1)")
        overrides["exploration_correlation"] = args.exploration_correlation
    try:
        configs = [
            config_class.preset(preset, reward=args.reward, command_history=args.command_history, seed=s, **overrides)
            for s in seeds
        ]
    except ValueError as e:
        ap.error(str(e))
    for cfg in configs[:1]:
        problem = run_length_problem(cfg)
        if problem:
            ap.error(problem)
    reward = args.reward or config_class.PRESET_REWARDS[preset]
    own_reward = reward == config_class.PRESET_REWARDS[preset]
    label = preset if own_reward else f"{preset} preset, {reward} reward"
    stem = f"{name}-{preset}" + ("" if own_reward else f"-{reward}")
    if args.algo != "sac":
        label, stem = f"{args.algo.upper()} {label}", f"{name}-{args.algo}-{stem[len(name) + 1 :]}"
    if args.command_history is not None:
        label += f", K = {args.command_history}"
        stem += f"-k{args.command_history}"
    if args.horizon is not None:
        label += f", horizon {args.horizon}"
        stem += f"-h{args.horizon}"
    if args.actor_sees == "filter":
        label += ", actor sees the filter"
        stem += "-sees-filter"
    if args.phase_steps is not None:
        label += f", phase clock {args.phase_steps} steps"
        stem += f"-p{args.phase_steps}"
    if args.exploration_correlation:
        label += f", exploration correlated at {args.exploration_correlation:g}"
        stem += f"-x{args.exploration_correlation:g}"
    out = args.out or Path("runs") / (f"{stem}-s{seeds[0]}" if len(seeds) == 1 else f"{stem}-seeds")
    with _sigterm_as_interrupt():
        try:
            with _claimed_by_main(out, args.overwrite):
                if len(seeds) == 1 and hosts.count() == 1 and not getattr(configs[0], "exploration_correlation", 0):
                    run(configs[0], out, label, args.summary_realizations, robot)
                else:
                    _run_seeds(configs, out, label, args, name, robot)
        except fileio.RunDirError as e:
            ap.error(str(e))
    return out


@contextlib.contextmanager
def _claimed_by_main(out: Path, overwrite: bool):
    """``out`` claimed (:func:`jaxuwb.fileio.claim_dir`) by process 0; the other processes of a
    multi-process run wait for the claim, then write their seeds' directories into it (a
    shared file system) or into a directory of that name of their own."""
    if hosts.is_main():
        with fileio.claim_dir(out, overwrite=overwrite):
            hosts.barrier("jaxuwb-train-claimed")
            yield out
    else:
        hosts.barrier("jaxuwb-train-claimed")
        out.mkdir(parents=True, exist_ok=True)
        yield out


def _resume(ap: argparse.ArgumentParser, args) -> Path:
    """``--resume DIR``: check that DIR holds an unfinished single-seed run, then continue it."""
    others = [
        f"--{k.replace('_', '-')}"
        for k in (
            "anchors",
            "robot",
            "preset",
            "reward",
            "command_history",
            "steps",
            "horizon",
            "actor_sees",
            "phase_steps",
            "exploration_correlation",
            "seed",
            "seeds",
            "evals",
            "out",
        )
        if getattr(args, k) is not None
    ]
    others += [f"--{k}" for k in ("overwrite", "smoke") if getattr(args, k)]
    if others:
        ap.error(f"--resume continues a run with its own config; drop {', '.join(others)}")
    out = args.resume
    if (out / "seeds.csv").exists() or (not (out / "config.json").exists() and any(out.glob("s*/config.json"))):
        ap.error(f"{out} is a multi-seed run; resume one seed's directory, e.g. {next(out.glob('s*'), out / 's0')}")
    try:
        record = json.loads((out / "config.json").read_text())
        status = json.loads((out / "status.json").read_text())
        cfg = configio.from_dict(record["train"], expect="TrainConfig")
        robot = configio.from_dict(record["robot"], expect="Robot") if isinstance(record.get("robot"), dict) else None
    except (OSError, ValueError, KeyError, TypeError) as e:
        ap.error(f"{out} is not a resumable run directory: {e}")
    state = status.get("state") if isinstance(status, dict) else None
    if state in ("trained", "complete"):
        ap.error(f"{out} already finished training (state {state!r}); nothing to resume")
    if state not in ("running", "interrupted") or not (out / "sac_state.npz").exists():
        ap.error(
            f"{out} has no learner state to resume from (state {state!r}): no evaluation had finished; start it again"
        )
    try:
        saved = training.load_state(out / "sac_state.npz")
        rows = read_rows(out / "metrics.jsonl")
    except ValueError as e:
        ap.error(str(e))
    want = training.identity(record)
    if saved.identity is not None and saved.identity != want:
        ap.error(
            f"{out}/sac_state.npz belongs to another run (seed {saved.identity.get('seed')}, config "
            f"{str(saved.identity.get('config_sha256'))[:12]}…) than its config.json (seed {want['seed']}, config "
            f"{want['config_sha256'][:12]}…): the state or the config was copied or edited; start a new run"
        )
    if saved.step != status.get("step") or not any(r["step"] == saved.step for r in rows):
        ap.error(
            f"{out}: the learner state is at step {saved.step:,} but status.json says {status.get('step')!r} "
            "and metrics.jsonl has no row for it: the state is from another run or another point of this one"
        )
    with _sigterm_as_interrupt():
        try:
            with fileio.claim_dir(out, resume=True):
                run(cfg, out, record.get("preset", "resumed"), args.summary_realizations, robot, resume=True)
        except fileio.RunDirError as e:
            ap.error(str(e))
        except ValueError as e:  # a corrupt or mismatched sac_state.npz
            ap.error(str(e))
    return out


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM ends a run as Ctrl-C does (a consistent directory, exit status 130)."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


if __name__ == "__main__":
    main()
