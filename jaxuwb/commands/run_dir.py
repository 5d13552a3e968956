"""A training run's directory: what ``jaxuwb train`` writes while it trains and after.

:class:`RunWriter` keeps ``config.json``, ``policy.npz`` (``jaxuwb.control.policy.load`` reads it),
``metrics.jsonl`` / ``metrics.csv`` (one row per evaluation), ``training_curve.png``,
``status.json`` and ``summary.md`` (the policy's MLE on the 85 cm scenarios beside the static
baseline) consistent at every evaluation, so an interrupted run leaves a directory that resumes;
:func:`run` trains one config into one directory.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from jaxuwb import configio, fileio, tables
from jaxuwb.assessment import evaluation, plots
from jaxuwb.control import policy
from jaxuwb.geometry import anchors as anchor_layouts
from jaxuwb.learning import algorithms, training
from jaxuwb.learning.training import TrainConfig, train
from jaxuwb.sim.scenarios import SCENARIOS


class Diverged(RuntimeError):
    """Training produced non-finite parameters; the run directory keeps the last finite state."""


def fmt_time(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 60}:{seconds % 60:02d}"


def summarize(
    checkpoint: Path, anchors: str, distance: float = 0.85, n_realizations: int = 200, noise="paper", robot=None
) -> list[dict]:
    """MLE (cm) of the trained policy and of the static twin (``SUL-<anchors>``, or ``SUL`` on
    ``robot``) on every scenario at ``distance``, both under ranging model ``noise`` (the
    paper's by default, whatever the policy trained on, so every run's summary is comparable;
    ``None`` with a robot: the robot's own)."""
    rows = []
    static_method = "SUL" if robot is not None else f"SUL-{anchors}"
    for name in SCENARIOS:
        ours = evaluation.evaluate(checkpoint, name, distance, n_realizations, noise=noise, robot=robot)
        static = evaluation.evaluate(static_method, name, distance, n_realizations, noise=noise, robot=robot)
        rows.append(
            {
                "scenario": name,
                "policy_mu_cm": ours.mu_cm,
                "policy_sigma_cm": ours.sigma_cm,
                "static_mu_cm": static.mu_cm,
                "static_sigma_cm": static.sigma_cm,
                "policy_collision_fraction": ours.collision_fraction,
            }
        )
    return rows


class RunWriter:
    """One seed's run directory, written as its training goes: the callbacks of
    :func:`jaxuwb.learning.training.train` (and, with the seed first, of
    :func:`jaxuwb.learning.seeds.train_seeds`, or of PPO's and APG's ``train``), then :meth:`finish`.

    At each evaluation the directory gets, each atomically and in this order: ``policy.npz``,
    ``metrics.jsonl``/``.csv``, ``status.json`` and ``sac_state.npz`` (the whole learner, see
    :class:`jaxuwb.learning.training.SACState`); on Ctrl-C or SIGTERM ``sac_state.npz`` is
    rewritten with the replay buffer too (when the trainer captured it; SAC only: PPO's and APG's
    runs keep no learner state). ``resume``: continue the
    run ``out`` holds from its ``sac_state.npz`` (:attr:`saved`). ``tag``: a prefix for the
    progress lines (the seed, when several train at once)."""

    def __init__(self, cfg, out: Path, label: str, robot=None, resume: bool = False, tag: str = ""):
        self.cfg, self.out, self.label, self.robot, self.tag = cfg, out, label, robot, tag
        self.name = (
            robot.name if robot is not None else (cfg.env.anchors if isinstance(cfg.env.anchors, str) else "custom")
        )
        self.state_path = out / "sac_state.npz"
        self.rows: list[dict] = []
        self.saved = None
        self.identity = training.identity(_config_record(cfg, label, robot))
        if resume:
            self.saved = training.load_state(self.state_path)
            self.rows = [r for r in read_rows(out / "metrics.jsonl") if r["step"] <= self.saved.step]
        else:
            fileio.write_text(out / "config.json", json.dumps(_config_record(cfg, label, robot), indent=2))
        self.total = algorithms.total_steps(cfg)
        # a resumed run's clock goes on from where it stopped
        self.offset = self.rows[-1]["seconds"] if self.rows else 0.0
        self.last = {"step": self.rows[-1]["step"] if self.rows else 0, "t": self.offset, "calls": 0}
        # the first training interval of a process also compiles the training programs: its rate would
        # inflate the ETA (a fresh run's first call is the evaluation at step 0, before any interval)
        self.first_timed_call = 1 if resume else 2
        self.spec = policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden)
        self.t0 = time.perf_counter()
        self.latest: dict = {}  # the policy params and learner state of the latest evaluation
        if not resume:
            fileio.write_text(out / "status.json", json.dumps({"state": "starting", "step": 0}))

    def announce(self) -> None:
        """Print what this run is about to do."""
        cfg, saved = self.cfg, self.saved
        rounded = (
            f" (asked {cfg.num_timesteps:,}, rounded up to whole evaluation intervals)"
            if self.total != cfg.num_timesteps
            else ""
        )
        how = (
            f"{cfg.num_envs} envs, networks {cfg.policy_hidden}/{cfg.q_hidden}, {cfg.grad_updates_per_step} gradient "
            f"updates per {cfg.num_envs} env steps ({cfg.grad_updates_per_step / cfg.num_envs:g} per env step)"
            if isinstance(cfg, TrainConfig)
            else cfg.describe()
        )
        print(
            f"{'resuming' if saved else 'training'} AUL-{self.name} ({self.label}, seed {cfg.seed}): "
            f"{self.total:,} env steps{rounded}, {how} → {self.out}"
            + (
                f"; from step {saved.step:,} ({saved.epochs} of {max(cfg.num_evals - 1, 1)} epochs done, replay "
                f"buffer {'restored' if saved.buffer_rows else 'refilled'})"
                if saved
                else ""
            ),
            flush=True,
        )

    def progress(self, step: int, seconds: float, m: dict) -> None:
        """Record and print one evaluation, then write the run directory (the trainer's ``progress``)."""
        seconds += self.offset
        last = self.last
        rate = (step - last["step"]) / max(seconds - last["t"], 1e-9) if step > last["step"] else 0.0
        eta = (self.total - step) / rate if rate > 0 and last["calls"] >= self.first_timed_call else float("nan")
        last.update(step=step, t=seconds, calls=last["calls"] + 1)
        row = {
            "step": step,
            "seconds": round(seconds, 2),
            "eval_return": m.get("eval/episode_reward"),
            "eval_return_std": m.get("eval/episode_reward_std"),
            "eval_episode_length": m.get("eval/avg_episode_length"),
            "steps_per_s": rate,
        }
        self.rows.append(row)
        eta_s = fmt_time(max(eta, 0.0)) if np.isfinite(eta) else ("compiling" if step == 0 else "measuring")
        print(
            f"{self.tag}[{fmt_time(seconds)}] step {step:>9,}/{self.total:,}  eval return {row['eval_return']:7.1f} ± "
            f"{row['eval_return_std'] or 0:5.1f}  "
            f"{rate:8,.0f} steps/s  ETA {eta_s}",
            flush=True,
        )
        self.write_state(step, self.latest["params"], "running")

    def checkpoint(self, step: int, params) -> None:
        """The trainer's ``checkpoint``: keep the policy just evaluated."""
        self.latest.update(params=params)

    def on_state(self, state) -> None:
        """The trainer's ``on_state``: keep the learner just captured."""
        self.latest.update(sac=state)

    def write_state(self, step: int, params, state: str) -> Path:
        """The policy just evaluated, the metrics up to it, the run's state and the learner, each
        atomically: an interrupt at any point leaves a consistent run directory (a resume reads
        the learner and drops any metrics row past it)."""
        out, rows = self.out, self.rows
        extra = {
            "train_seconds": self.offset + time.perf_counter() - self.t0,
            "steps": step,
            "seed": self.cfg.seed,
            "preset": self.label,
            "state": state,
        }
        if self.robot is not None:
            extra["robot"] = self.robot.name
        if not policy.finite(params):
            fileio.write_text(out / "status.json", json.dumps({"state": "diverged", "step": step}))
            raise Diverged(
                f"training diverged at step {step:,}: the policy's parameters are NaN or inf. {out} keeps the last "
                "finite policy, metrics and learner state (status 'diverged'); lower the learning rate or start again"
            )
        ckpt = policy.save(out / "policy.npz", self.spec, params, extra=extra)
        fileio.write_text(out / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
        if rows:
            fileio.write_text(out / "metrics.csv", fileio.csv_text(rows, rows[0]))
        fileio.write_text(
            out / "status.json",
            json.dumps(
                {"state": state, "step": step, "seconds": round(self.offset + time.perf_counter() - self.t0, 2)}
            ),
        )
        if "sac" in self.latest:
            keep_buffer = state == "interrupted"  # the buffer is large: written when a run stops early only
            sac = self.latest["sac"] if keep_buffer else self.latest["sac"].without_buffer()
            training.save_state(self.state_path, dataclasses.replace(sac, identity=self.identity))
        return ckpt

    def interrupted(self) -> None:
        """Ctrl-C or SIGTERM: keep the last evaluation's policy, metrics and learner."""
        step = self.rows[-1]["step"] if self.rows else 0
        if "params" in self.latest:
            self.write_state(step, self.latest["params"], "interrupted")
        print(
            f"interrupted: {self.out} holds the policy, metrics and learner of the last evaluation "
            f"(step {step:,}); continue with python -m experiments.train --resume {self.out}",
            flush=True,
        )

    def finish(self, result, summary_realizations: int) -> dict:
        """The trained policy, its training curve and its 85 cm summary; returns the run's record
        (seed, return, MLE per scenario)."""
        cfg, out, rows, name, robot = self.cfg, self.out, self.rows, self.name, self.robot
        seconds = self.offset + result.seconds
        ckpt = self.write_state(rows[-1]["step"], result.params[1], "trained")
        fig = plots.training_curve(
            [r["step"] for r in rows],
            [r["eval_return"] for r in rows],
            [r["eval_return_std"] or 0 for r in rows],
            [r["seconds"] for r in rows],
            title=f"AUL-{name}, {self.label}, seed {cfg.seed}",
        )
        plots.save(fig, out / "training_curve.png")
        print(f"{self.tag}trained in {fmt_time(seconds)} (compile included); checkpoint {ckpt}", flush=True)

        anchors = cfg.env.anchors if cfg.env.anchors in anchor_layouts.LAYOUTS else "IS"
        noise_label = "the paper's ranging model" if robot is None else f"{robot.name}'s own ranging model"
        summary = summarize(
            ckpt, anchors, n_realizations=summary_realizations, noise="paper" if robot is None else None, robot=robot
        )
        lines = [
            f"# AUL-{name} ({self.label}, seed {cfg.seed}): MLE at 85 cm under {noise_label}, {summary_realizations} "
            "realizations",
            "",
        ]
        table = [
            [r["scenario"], f"{r['policy_mu_cm']:.1f} ± {r['policy_sigma_cm']:.1f}"]
            + [f"{r['static_mu_cm']:.1f} ± {r['static_sigma_cm']:.1f}"]
            + [f"{100 * (1 - r['policy_mu_cm'] / r['static_mu_cm']):.0f} %"]
            for r in summary
        ]
        head = ["scenario", f"AUL-{name} μ ± σ (cm)", "SUL static twin μ ± σ (cm)", "reduction"]
        lines += tables.markdown(head, table)
        text = "\n".join(lines) + f"\n\ntraining time {fmt_time(seconds)} (compile included)\n"
        fileio.write_text(out / "summary.md", text)
        fileio.write_text(out / "summary.json", json.dumps(summary, indent=2))
        fileio.write_text(
            out / "status.json",
            json.dumps({"state": "complete", "step": rows[-1]["step"], "seconds": round(seconds, 2)}),
        )
        print("\n" + text, flush=True)
        record = {
            "seed": cfg.seed,
            "train_seconds": round(seconds, 1),
            "final_eval_return": rows[-1]["eval_return"],
            "curve": ([r["step"] for r in rows], [r["eval_return"] for r in rows]),
        }
        record.update({f"{r['scenario']}_cm": r["policy_mu_cm"] for r in summary})
        record["max_collision_fraction"] = max(r["policy_collision_fraction"] for r in summary)
        return record


def run(cfg, out: Path, label: str, summary_realizations: int, robot=None, resume: bool = False, tag: str = "") -> dict:
    """Train ``cfg`` (any trainer's config) into run directory ``out`` (see :class:`RunWriter`);
    returns the run's record (seed, return, MLE per scenario). ``resume``: continue the SAC run
    ``out`` holds."""
    w = RunWriter(cfg, out, label, robot, resume, tag=tag)
    w.announce()
    try:
        if isinstance(cfg, TrainConfig):
            result = train(cfg, w.progress, w.checkpoint, resume=w.saved, on_state=w.on_state)
        else:
            result = algorithms.train(cfg, w.progress, w.checkpoint)
    except KeyboardInterrupt:
        w.interrupted()
        raise
    return w.finish(result, summary_realizations)


def _config_record(cfg, label: str, robot) -> dict:
    record = {"preset": label, "train": configio.to_dict(cfg)}
    if robot is not None:
        record["robot"] = configio.to_dict(robot)
    return record


def read_rows(path: Path) -> list[dict]:
    """A run's ``metrics.jsonl``: one JSON object a line, each with a finite ``step`` and
    ``seconds``, steps increasing. ``ValueError`` naming the first bad line (a run's files are
    written atomically, so a bad line is damage, not an interrupted write); no file: no rows."""
    if not path.exists():
        return []
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            ok = isinstance(row, dict) and all(
                isinstance(row.get(k), (int, float)) and not isinstance(row.get(k), bool) and math.isfinite(row[k])
                for k in ("step", "seconds")
            )
        except (ValueError, RecursionError):
            ok = False
        if not ok or (rows and row["step"] <= rows[-1]["step"]):
            raise ValueError(f"{path} line {i} is not a metrics row (a JSON object with increasing step and seconds)")
        rows.append(row)
    return rows


def run_length_problem(cfg) -> str | None:
    """Why the trainer would not run ``cfg`` as asked (``None`` if it would): SAC's warm-up must
    fit in the run, and evaluations must not stretch any trainer's run (Brax rounds each
    evaluation interval up to whole batch steps or updates)."""
    if not isinstance(cfg, TrainConfig):
        actual = cfg.total_steps()
        if actual > 1.1 * cfg.num_timesteps:
            return (
                f"--evals {cfg.num_evals} is too many for --steps {cfg.num_timesteps:,}: every evaluation interval "
                f"needs at least one {algorithms.name_of(cfg).upper()} step of {cfg.step_size:,} env steps, so Brax "
                f"would run {actual:,} steps; use fewer --evals or more --steps"
            )
        return None
    prefill = training.prefill_steps(cfg)
    if cfg.num_timesteps <= prefill:
        return (
            f"--steps {cfg.num_timesteps:,} must exceed the replay warm-up of {prefill:,} env steps "
            f"(min_replay_size {cfg.min_replay_size:,} rounded up to {cfg.num_envs} envs)"
        )
    actual = training.total_steps(cfg)
    if actual > 1.1 * cfg.num_timesteps:
        most = max(1, (cfg.num_timesteps - prefill) // cfg.num_envs) + 1
        return (
            f"--evals {cfg.num_evals} is too many for --steps {cfg.num_timesteps:,}: every evaluation interval needs "
            f"at least one batch step of {cfg.num_envs} envs, so Brax would run {actual:,} steps; use --evals <= {most}"
        )
    return None
