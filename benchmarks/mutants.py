"""Do the tests catch what they claim to? Named mutants of the package, each against the tests that guard it.

    python -m benchmarks.mutants [--only NAME ...] [--list]

Each mutant is one small, deliberate bug: a named edit of one line of ``jaxuwb/``. The script
copies the repository's tracked files to a temporary directory, applies the edit there (never
here), and runs the tests named for it with that copy first on the path. A mutant is *caught*
when those tests fail; the script prints one row per mutant and exits 1 if any survives.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parent.parent


class Mutant(NamedTuple):
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS = (
    Mutant(
        "checkpoint NaN check",
        "jaxuwb/deploy/checkpoint.py",
        "if not np.all(np.isfinite(leaf)):",
        "if False:",
        ("tests/deploy/test_checkpoint.py",),
    ),
    Mutant(
        "mode_action reads the scale head",
        "jaxuwb/deploy/inference.py",
        "return xp.tanh(x[..., :2])",
        "return xp.tanh(x[..., 2:])",
        ("tests/learning/test_networks.py", "tests/deploy/test_inference.py"),
    ),
    Mutant(
        "range history writes 0 instead of holding",
        "jaxuwb/deploy/inference.py",
        "self.buffer[0] = np.where(valid, r, self.buffer[1])",
        "self.buffer[0] = np.where(valid, r, 0.0)",
        ("tests/deploy/test_inference.py",),
    ),
    Mutant(
        "trilateration skips its iterations",
        "jaxuwb/estimation/trilateration.py",
        "x, y = loop(iterations, step, (x, y))",
        "x, y = loop(0, step, (x, y))",
        ("tests/deploy/test_inference.py", "tests/estimation/test_nlls.py"),
    ),
    Mutant(
        "trilaterate accepts zero iterations",
        "jaxuwb/deploy/inference.py",
        'iterations = _checks.integer("iterations", iterations, minimum=1)',
        'iterations = _checks.integer("iterations", iterations, minimum=-10)',
        ("tests/deploy/test_inference.py",),
    ),
    Mutant(
        "resume ignores the learner's identity",
        "jaxuwb/commands/train.py",
        "if saved.identity is not None and saved.identity != want:",
        "if False:",
        ("tests/commands/test_train.py::test_sigterm_leaves_a_consistent_run_directory",),
    ),
    Mutant(
        "GEO-filter follows a filter that has lost the tag",
        "jaxuwb/control/geometric.py",
        "FILTER_FALLBACK_M = 0.30",
        "FILTER_FALLBACK_M = 1e9",
        ("tests/estimation/tracking/test_onboard.py::test_geo_steered_by_the_filter",),
    ),
    Mutant(
        "the filter objective scores the geometry",
        "jaxuwb/sim/reward.py",
        'r_l = r_f if config.objective == "filter" else 0.5 * (r_l + r_f)',
        'r_l = r_l if config.objective == "filter" else 0.5 * (r_l + r_f)',
        ("tests/estimation/tracking/test_onboard.py::test_filter_objective_scores_the_filter_error",),
    ),
    Mutant(
        "physical bounds let any period through",
        "jaxuwb/_checks.py",
        '"t_s": (0.01, 10.0),  # s',
        '"t_s": (1e-12, 1e12),  # s',
        ("tests/sim/test_robot.py", "tests/deploy/test_checkpoint.py"),
    ),
)


def _copy() -> Path:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    dst = Path(tempfile.mkdtemp(prefix="jaxuwb-mutant-"))
    for f in files:
        (dst / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dst / f)
    return dst


def run(m: Mutant) -> tuple[bool, float, str]:
    """``(caught, seconds, last line of pytest's report)`` for one mutant, in a fresh copy."""
    copy = _copy()
    try:
        target = copy / m.path
        text = target.read_text()
        if text.count(m.old) != 1:
            raise RuntimeError(f"mutant {m.name!r}: {m.old!r} is not in {m.path} exactly once (the code moved)")
        target.write_text(text.replace(m.old, m.new))
        env = dict(os.environ, PYTHONPATH=str(copy))
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *m.tests],
            cwd=copy,
            env=env,
            capture_output=True,
            text=True,
            timeout=1800,
        )
        lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
        return r.returncode != 0, time.perf_counter() - t0, lines[-1] if lines else r.stderr[-200:]
    finally:
        shutil.rmtree(copy, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.mutants", description=__doc__)
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run these mutants (substrings)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if args.only is None or any(s.lower() in m.name.lower() for s in args.only)]
    if args.list or not chosen:
        for m in MUTANTS:
            print(f"{m.name}: {m.path}: {m.old!r} → {m.new!r}; tests {' '.join(m.tests)}")
        return 0 if args.list else 2
    print("| mutant | file | caught | s | pytest |\n|---|---|---|---:|---|")
    survived = 0
    for m in chosen:
        caught, seconds, last = run(m)
        survived += not caught
        print(f"| {m.name} | {m.path} | {'yes' if caught else '**NO**'} | {seconds:.0f} | {last} |", flush=True)
    print(f"\n{len(chosen) - survived} of {len(chosen)} mutants caught.")
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
