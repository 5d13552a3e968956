"""The on-robot loop at 10 Hz, with numpy alone: ranges in, estimate and wheel command out.

    python -m experiments.realtime [--policy aul-is] [--backend numpy|onnx] [--seconds 30] [--no-sleep] [--ring]

Each tick: read one range vector, push it into :class:`~jaxuwb.deploy.inference.RangeHistory`
(a lost range is held and flagged), run the policy (numpy, or ONNX Runtime on a model written
by ``experiments.export``), fix the tag with :func:`~jaxuwb.deploy.inference.trilaterate` and
track it with :class:`~jaxuwb.deploy.inference.TagTracker` (the simulator's tracking filter, in
numpy, with the previous tick's command as odometry). The
ranges here come from a stand-in for the UWB driver — a TagBot circling the robot's start 0.85 m
away, σ = 5 cm, 3 % of ranges lost, 1 % outliers of +0.5 m — and the robot follows the command
as an ideal unicycle; on a robot, replace :class:`SimulatedRanging` with the serial reader and
the unicycle with the wheel driver. Prints the per-tick compute latency (median, 99th
percentile, max), deadline misses and the error of both estimates; ``--log FILE.csv`` keeps
every tick. ``--ring`` also reads a proximity ring on the robot (the stand-in's TagBot seen as a
10 cm disk) and runs its collision monitor after the policy (:mod:`jaxuwb.safety.monitor`). JAX is
never imported (checked at the end).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxuwb import fileio
from jaxuwb.commands import _cli
from jaxuwb.deploy import onnx_export
from jaxuwb.deploy.inference import NumpyPolicy, TagTracker, trilaterate
from jaxuwb.safety import monitor
from jaxuwb.safety.monitor import CollisionMonitor
from jaxuwb.sensing import proximity
from jaxuwb.sensing.proximity import ProximityRing


class SimulatedRanging:
    """Stand-in for a UWB driver: ranges (m) from the robot's anchors to a tag circling the
    robot's start (world frame), with Gaussian noise, lost ranges (NaN) and outliers."""

    def __init__(
        self,
        anchors: np.ndarray,
        radius: float = 0.85,
        speed: float = 0.25,
        sigma: float = 0.05,
        loss: float = 0.03,
        outliers: float = 0.01,
        seed: int = 0,
    ):
        self.anchors, self.radius, self.omega = anchors, radius, speed / radius
        self.sigma, self.loss, self.outliers = sigma, loss, outliers
        self.rng = np.random.default_rng(seed)

    def tag_world(self, t: float) -> np.ndarray:
        return self.radius * np.array([np.cos(self.omega * t), np.sin(self.omega * t)])

    def tag_body(self, pose: np.ndarray, t: float) -> np.ndarray:
        d = self.tag_world(t) - pose[:2]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    def read(self, pose: np.ndarray, t: float) -> np.ndarray:
        true = np.linalg.norm(self.tag_body(pose, t) - self.anchors, axis=-1)
        r = true + self.sigma * self.rng.standard_normal(true.shape)
        r = r + np.where(self.rng.random(true.shape) < self.outliers, 0.5, 0.0)
        return np.where(self.rng.random(true.shape) < self.loss, np.nan, np.maximum(r, 0.0))


class OnnxPolicy:
    """The policy through ONNX Runtime (a model written by ``python -m experiments.export``)."""

    def __init__(self, path: Path, reference: NumpyPolicy):
        """``ValueError`` unless ``path`` is an ONNX model of ``reference``'s policy: one written
        by the exporter, for the same anchors, history and limits (its ``jaxuwb_spec``)."""
        import onnxruntime as ort

        try:
            self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for a file that is not a model
            raise ValueError(f"{path} is not an ONNX model: {str(e).splitlines()[0][:200]}") from None
        raw = self.session.get_modelmeta().custom_metadata_map.get("jaxuwb_spec")
        try:
            spec = json.loads(raw) if raw else None
        except ValueError:
            spec = None
        if not isinstance(spec, dict):
            raise ValueError(f"{path} is not a jaxuwb policy model (no jaxuwb_spec metadata)")
        for key in ("anchors", "history", "t_s", "v_max", "omega_max", "command_history"):
            theirs, ours = spec.get(key, 0), reference.spec.get(key, 0)  # both parsed from JSON; K defaults to 0
            if theirs != ours:
                raise ValueError(f"{path} is a model of another policy: its {key} {theirs!r} is not {ours!r}")
        self.ref = reference

    def command(self, obs: np.ndarray) -> tuple[float, float]:
        a = self.session.run(["action"], {"observation": obs[None].astype(np.float32)})[0][0]
        return float(a[0]) * self.ref.v_max, float(a[1]) * self.ref.omega_max


#: ``--ring``: the proximity ring the stand-in reads (``robots/anchorbot-tof.toml``'s) and the
#: collision monitor that follows the policy on it, on the paper's robot (its collision distance)
RING, MONITOR, D_M = ProximityRing(), CollisionMonitor(), 0.35


def run(
    policy_name: str,
    backend: str,
    seconds: float,
    sleep: bool,
    seed: int = 0,
    log: Path | None = None,
    onnx_path: Path | None = None,
    ring: bool = False,
) -> dict:
    """Run the loop for ``seconds`` of robot time; returns the latency and error statistics
    (``ring``: with the proximity ring's collision monitor after the policy, and how often it acted)."""
    pol = NumpyPolicy.load(policy_name)
    watch, ring_rng, acted = monitor.start(RING.n), np.random.default_rng(seed + 1), 0
    driver = pol if backend == "numpy" else OnnxPolicy(onnx_path, pol)
    source = SimulatedRanging(pol.anchors, seed=seed)
    history = pol.inputs()
    tracker = TagTracker(pol.anchors, "paper", pol.t_s)
    pose = np.zeros(3)
    ticks = int(round(seconds / pol.t_s))
    latency, errors, tracked, rows, misses, dropped = [], [], [], [], 0, 0
    v = w = 0.0
    start = time.perf_counter()
    for k in range(ticks):
        t = k * pol.t_s
        reading = source.read(pose, t)
        t0 = time.perf_counter()
        dropped += int(history.push(reading).sum())
        last = (v, w)  # the command that drove the period this reading ends
        v = w = 0.0
        est, ok, filt = np.zeros(2), False, None
        if history.ready:
            v, w = driver.command(history.observation())
            est, ok = trilaterate(history.latest, pol.anchors)
        if ring:  # the ring reads the TagBot where it is now; the monitor may slow or stop the command
            watch = monitor.observe(
                watch, proximity.read(RING, source.tag_body(pose, t), ring_rng.random((RING.n, proximity.DRAWS)))
            )
            cmd = np.array([v, w])
            (v, w), zone = monitor.limit(MONITOR, watch, RING.mounts(), cmd, D_M, pol.v_max, RING.tag_radius)
            v, w, acted = float(v), float(w), acted + int(zone != 0)
        history.sent(v, w)  # what the wheels get this period (0 before the first full reading)
        if tracker.ready or np.all(np.isfinite(reading)):
            filt, _ = tracker.step(reading, last)
        latency.append(time.perf_counter() - t0)
        # the estimates are of the tag where it was when the reading was taken, in the body frame of then
        truth = source.tag_body(pose, t)
        errors.append(float(np.linalg.norm(est - truth)) if history.ready else np.nan)
        tracked.append(float(np.linalg.norm(filt - truth)) if filt is not None else np.nan)
        pose = pose + pol.t_s * np.array([v * np.cos(pose[2]), v * np.sin(pose[2]), w])
        if log is not None:
            rows.append((t, *reading, *est, bool(ok), v, w, latency[-1] * 1e6))
        if sleep:
            wait = start + (k + 1) * pol.t_s - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                misses += 1
    if log is not None:
        head = (
            "t_s,"
            + ",".join(f"range_{i}_m" for i in range(pol.n_anchors))
            + ",x_m,y_m,converged,v_mps,omega_radps,latency_us"
        )
        fileio.write_text(
            log,
            head
            + "\n"
            + "\n".join(",".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in r) for r in rows)
            + "\n",
        )
    lat = np.asarray(latency) * 1e6
    e, f = np.asarray(errors), np.asarray(tracked)
    e, f = e[np.isfinite(e)], f[np.isfinite(f)]
    return dict(
        ticks=ticks,
        median_us=float(np.median(lat)),
        p99_us=float(np.percentile(lat, 99)),
        max_us=float(lat.max()),
        misses=misses,
        dropped=dropped,
        mle_cm=float(100 * e.mean()),
        mle_filter_cm=float(100 * f.mean()),
        final_distance_m=float(np.linalg.norm(source.tag_body(pose, ticks * pol.t_s))),
        monitor_acted=acted,
        jax_imported="jax" in sys.modules,
    )


def main(argv: list[str] | None = None) -> dict:
    ap = _cli.parser("realtime", __doc__)
    ap.add_argument("--policy", default="aul-is", help="shipped policy name or checkpoint .npz (default: %(default)s)")
    ap.add_argument(
        "--backend", choices=("numpy", "onnx"), default="numpy", help="how the policy runs (default: %(default)s)"
    )
    ap.add_argument(
        "--onnx", type=Path, default=None, help="the --backend onnx model (default: exported to a temporary file)"
    )
    ap.add_argument("--seconds", type=float, default=30.0, help="robot time to run, s (default: %(default)s)")
    ap.add_argument(
        "--no-sleep", action="store_true", help="run the ticks back to back (latency only, no 10 Hz pacing)"
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="seed of the simulated ranging (default: %(default)s)")
    ap.add_argument("--log", type=Path, default=None, help="write every tick to this CSV")
    ap.add_argument(
        "--ring", action="store_true", help="read a proximity ring and run its collision monitor after the policy"
    )
    args = ap.parse_args(argv)
    if not (np.isfinite(args.seconds) and 0 < args.seconds <= 3600):
        ap.error("--seconds must be in (0, 3600]")
    try:
        pol = NumpyPolicy.load(args.policy)
    except (OSError, ValueError) as e:
        ap.error(str(e))
    if args.seconds < pol.t_s:
        ap.error(f"--seconds {args.seconds} is shorter than one control period ({pol.t_s} s)")
    if args.log is not None and (args.log.exists() or not args.log.parent.is_dir()):
        ap.error(f"--log {args.log}: give a new CSV file in an existing directory (it is never overwritten)")
    if args.log is not None and not os.access(args.log.parent, os.W_OK | os.X_OK):
        ap.error(f"--log {args.log}: its directory is not writable")
    if args.onnx is not None and (args.backend != "onnx" or not args.onnx.is_file()):
        ap.error(f"--onnx {args.onnx}: an existing model file, with --backend onnx")
    with contextlib.ExitStack() as scratch:  # a model exported for this run is removed with it
        onnx_path = args.onnx
        if args.backend == "onnx":
            try:
                import onnxruntime  # noqa: F401
            except ImportError:
                ap.error("--backend onnx needs onnxruntime: pip install -e '.[deploy]'")
            if onnx_path is None:
                folder = Path(scratch.enter_context(tempfile.TemporaryDirectory(prefix="jaxuwb-realtime-")))
                onnx_path = onnx_export.export(args.policy, folder / "policy.onnx")
            try:
                OnnxPolicy(onnx_path, pol)
            except ValueError as e:
                ap.error(f"--onnx: {e}")
        try:
            stats = run(
                args.policy, args.backend, args.seconds, not args.no_sleep, args.seed, args.log, onnx_path, args.ring
            )
        except OSError as e:  # the --log write: one line, not a traceback after the whole loop
            ap.error(f"--log {args.log}: {e.strerror or e}")
    pace = "back to back" if args.no_sleep else "paced at 10 Hz"
    print(
        f"{stats['ticks']} ticks ({pace}), {args.backend} backend: per-tick compute "
        f"median {stats['median_us']:.0f} µs, "
        f"p99 {stats['p99_us']:.0f} µs, max {stats['max_us']:.0f} µs; {stats['misses']} deadline misses; "
        f"{stats['dropped']} ranges lost and held; error: per-step NLLS {stats['mle_cm']:.1f} cm, "
        f"tracking filter {stats['mle_filter_cm']:.1f} cm; tag "
        f"{stats['final_distance_m']:.2f} m away at the end; JAX imported: {stats['jax_imported']}"
        + (f"; the ring's monitor acted on {stats['monitor_acted']} ticks" if args.ring else "")
    )
    return stats


if __name__ == "__main__":
    main()
