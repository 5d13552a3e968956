"""Tests of ``python -m experiments.train``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from tests.helpers import ROOT, junk


def _damaged_copies_are_not_resumed(out, tmp_path, capsys):
    """Each damage to a copy of the interrupted run ``out`` is a usage error naming it; the copy is left as it was."""
    import shutil

    from jaxuwb.commands import train
    from jaxuwb.learning import training

    def nan_state(d):
        st = training.load_state(d / "sac_state.npz")
        k = next(k for k, v in st.arrays.items() if v.dtype.kind == "f" and v.size)
        st.arrays[k] = np.full_like(st.arrays[k], np.nan)
        training.save_state(d / "sac_state.npz", st)

    def edit_json(name, edit):
        def do(d):
            data = json.loads((d / name).read_text())
            edit(data)
            (d / name).write_text(json.dumps(data))

        return do

    def other_seed(record):
        record["train"]["seed"] = 7

    def other_layout(record):
        record["train"]["env"]["anchors"] = "EQ"

    def other_step(status):
        status["step"] = status["step"] + 1000

    cases = [
        (nan_state, "NaN or inf"),
        (edit_json("config.json", other_seed), "belongs to another run"),
        (edit_json("config.json", other_layout), "belongs to another run"),
        (edit_json("status.json", other_step), "another point"),
        (lambda d: (d / "metrics.jsonl").write_text((d / "metrics.jsonl").read_text() + "{not json\n"), "line"),
        (lambda d: (d / "metrics.jsonl").write_text('{"step": "x", "seconds": 1}\n'), "line 1"),
    ]

    def refused(d, says):
        before = {p.name: p.read_bytes() for p in d.iterdir()}
        capsys.readouterr()
        with pytest.raises(SystemExit) as e:
            train.main(["--resume", str(d)])
        err = capsys.readouterr().err
        assert e.value.code == 2 and says in err and "Traceback" not in err, (says, err)
        lines = err.strip().splitlines()  # argparse's usage, then one line
        assert lines[-1].startswith("python -m experiments.train: error: ") and err.count("error:") == 1, err
        assert {p.name: p.read_bytes() for p in d.iterdir()} == before, says

    for i, (damage, says) in enumerate(cases):
        d = tmp_path / f"damaged{i}"
        shutil.copytree(out, d)
        damage(d)
        refused(d, says)

    # fuzz: any other value in the fields a resume checks is refused the same way
    status = json.loads((out / "status.json").read_text())
    record = json.loads((out / "config.json").read_text())
    json_junk = junk.filter(lambda v: type(v) in (type(None), bool, int, float, str))

    def set_in(name, *path):
        def damage(d, v):
            def put(data):
                for k in path[:-1]:
                    data = data[k]
                data[path[-1]] = v

            edit_json(name, put)(d)

        return damage

    def metrics_seconds(d, v):
        lines = (d / "metrics.jsonl").read_text().splitlines()
        (d / "metrics.jsonl").write_text("\n".join(json.dumps(dict(json.loads(x), seconds=v)) for x in lines))

    fields = {
        "status state": (set_in("status.json", "state"), status["state"]),
        "status step": (set_in("status.json", "step"), status["step"]),
        "train seed": (set_in("config.json", "train", "seed"), record["train"]["seed"]),
        "env t_s": (set_in("config.json", "train", "env", "t_s"), 0.1),
        "metrics seconds": (metrics_seconds, None),
    }

    def resumable(field, value) -> bool:
        """Values a resume would take (it would train): the fuzz draws only the others."""
        if value == fields[field][1]:
            return True
        if field == "status state":
            return value in ("running", "interrupted")
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        return field == "metrics seconds" and number and bool(np.isfinite(value))

    @settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
    @given(field=st.sampled_from(sorted(fields)), value=json_junk)
    def fuzz(field, value):
        damage, original = fields[field]
        assume(value != original and not (field == "status state" and value in ("running", "interrupted")))
        assume(
            not (
                field == "metrics seconds"
                and isinstance(value, (int, float))
                and not isinstance(value, bool)
                and np.isfinite(value)
            )
        )
        d = tmp_path / "fuzzed"
        shutil.rmtree(d, ignore_errors=True)
        shutil.copytree(out, d)
        damage(d, value)
        refused(d, "")

    fuzz()


@pytest.mark.slow
def test_sigterm_leaves_a_consistent_run_directory(tmp_path, capsys):
    import signal
    import time

    # long enough that the evaluations after the first (≈ 1 s apart here) outlast the poll and the
    # signal's delivery: at 12 000 steps they were 0.2 s apart and a warm run could finish first
    STEPS = 48_000
    out = tmp_path / "run"
    log = open(tmp_path / "train.log", "w")  # the run's own output, shown if it does not exit as asked
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "experiments.train",
            "--smoke",
            "--steps",
            str(STEPS),
            "--evals",
            "9",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.time() + 300
        while time.time() < deadline:
            try:
                if json.loads((out / "status.json").read_text())["step"] > 0:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=120)
        log.close()
        assert code == 130, (code, (tmp_path / "train.log").read_text()[-4000:])
    finally:
        proc.kill()
        log.close()
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "interrupted" and 0 < status["step"] < STEPS
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["step"] == status["step"]
    spec, _, extra = policy.read(out / "policy.npz")
    assert extra["steps"] == status["step"] and extra["state"] == "interrupted"
    assert policy.load(out / "policy.npz")(np.zeros(30)).shape == (2,)
    assert not (out / ".lock").exists() and not [p for p in os.listdir(out) if p.endswith(".tmp")]
    from jaxuwb.learning import training

    state = training.load_state(out / "sac_state.npz")  # the whole learner, with the buffer on interrupt
    assert state.step == status["step"] and state.buffer_rows > 0
    assert any("q_optimizer_state" in k for k in state.arrays) and "ts/.alpha_params" in state.arrays

    assert state.identity == training.identity(json.loads((out / "config.json").read_text()))
    _damaged_copies_are_not_resumed(out, tmp_path, capsys)

    # ... and --resume finishes the run in the same directory
    from jaxuwb.commands import train

    capsys.readouterr()
    assert train.main(["--resume", str(out), "--summary-realizations", "2"]) == out
    said = capsys.readouterr().out
    assert f"from step {status['step']:,}" in said and "replay buffer restored" in said
    final = json.loads((out / "status.json").read_text())
    assert final["state"] == "complete" and final["step"] == STEPS
    steps = [json.loads(line)["step"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) and steps[-1] == STEPS and status["step"] in steps
    assert policy.read(out / "policy.npz")[2]["steps"] == STEPS
    with pytest.raises(SystemExit) as again:
        train.main(["--resume", str(out)])
    assert again.value.code == 2 and "already finished" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--summary-realizations", "0"], "--summary-realizations"),
        (["--summary-realizations", "200000"], "--summary-realizations"),
        (["--steps", str(2**40)], "--steps must be in"),
        (["--evals", "0"], "--evals must be in"),
        (["--seed", str(2**64)], "seed must be an integer in"),
        (["--steps", "30000", "--evals", "1000"], "--evals 1000 is too many"),
        (["--steps", "1000"], "replay warm-up"),
        (["--steps", "0"], "--steps must be in"),
        (["--anchors", "XY"], "unknown anchor layout"),
        (["--robot", "robots/paper.toml", "--anchors", "IS"], "not both"),
        (["--robot", "no/such/robot.toml"], "no robot description file"),
    ],
)
def test_train_cli_validates_before_writing_anything(argv, says, tmp_path, capsys):
    from jaxuwb.commands import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(argv + ["--out", str(tmp_path / "run")])
    assert e.value.code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--resume", "no/such/run"], "not a resumable run directory"),
        (["--resume", "robots", "--steps", "5000"], "drop --steps"),
        (["--resume", "robots", "--out", "x"], "drop --out"),
    ],
)
def test_resume_cli_errors(argv, says, capsys):
    from jaxuwb.commands import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.slow
def test_train_runs_in_one_process_write_their_own_directories_and_report_their_own_policies(tmp_path):
    """Two seeds in one process (each its own directory and summary, and a seed report), then a
    third run into one seed's directory (--overwrite): each summary is its own policy's, not a
    cached earlier run's."""
    import csv

    from jaxuwb.commands import train as cli

    many = cli.main(["--smoke", "--seeds", "3", "1", "--out", str(tmp_path / "many"), "--summary-realizations", "2"])
    with open(many / "seeds.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["3", "1", "mean", "std", "min", "max"]
    assert sum(r["selected"] == "1" for r in rows) == 1
    for col in ("front_cm", "side_cm", "behind_cm", "line_cm", "circle_cm", "square_cm"):
        vals = [float(r[col]) for r in rows[:2]]
        assert float(rows[2][col]) == pytest.approx(np.mean(vals), abs=1e-3)
        assert float(rows[4][col]) == pytest.approx(min(vals), abs=1e-3)
    md = (many / "seeds.md").read_text()
    assert "mean ± std" in md and "min – max" in md and "Selected for shipping" in md
    for s in (3, 1):
        for name in (
            "config.json",
            "status.json",
            "policy.npz",
            "sac_state.npz",
            "metrics.jsonl",
            "metrics.csv",
            "training_curve.png",
            "summary.md",
            "summary.json",
        ):
            assert (many / f"s{s}" / name).is_file(), (s, name)
        assert len((many / f"s{s}" / "metrics.jsonl").read_text().splitlines()) >= 2
        a = policy.load(many / f"s{s}" / "policy.npz")(np.ones(30))
        assert a.shape == (2,) and np.all(np.abs(np.asarray(a)) <= 1)
    summaries = [json.loads((many / f"s{s}" / "summary.json").read_text()) for s in (3, 1)]
    assert summaries[0] != summaries[1]

    out = many / "s1"
    assert cli.main(["--smoke", "--out", str(out), "--summary-realizations", "2", "--seed", "0", "--overwrite"]) == out
    third = json.loads((out / "summary.json").read_text())
    assert third not in summaries
    again = evaluation.evaluate(out / "policy.npz", "line", 0.85, n_realizations=2)
    assert next(r for r in third if r["scenario"] == "line")["policy_mu_cm"] == pytest.approx(again.mu_cm)


@pytest.mark.slow
def test_train_and_campaign_take_a_robot_file(tmp_path, capsys):
    from jaxuwb.commands import campaign
    from jaxuwb.commands import train as cli

    out = tmp_path / "run"
    cli.main(["--smoke", "--robot", "robots/square4.toml", "--out", str(out), "--summary-realizations", "2"])
    spec, _, extra = policy.read(out / "policy.npz")
    assert extra["robot"] == "square-4-anchors" and spec.env.n_anchors == 4 and spec.env.footprint == (0.4, 0.3)
    assert "under square-4-anchors's own ranging model" in (out / "summary.md").read_text()
    argv = ["--robot", "robots/square4.toml", "--methods", "SUL", "GEO", str(out / "policy.npz")]
    argv += ["--realizations", "2", "--distances", "85", "--scenarios", "front", "circle", "--no-figures"]
    argv += ["--estimators", "nlls"]  # the filter on a 4-anchor robot: tests/estimation/tracking/test_runner.py
    campaign.main(argv + ["--out", str(tmp_path / "c")])
    md = (tmp_path / "c" / "results.md").read_text()
    assert "GEO-square-4-anchors vs SUL-square-4-anchors" in md and "Robot: square-4-anchors" in md


@pytest.mark.slow
def test_a_run_that_diverges_stops_with_one_line_and_keeps_its_last_finite_state(tmp_path, monkeypatch, capsys):
    """Parameters that turn NaN after the first evaluation (made so here, as a too-high learning
    rate would): exit 1 with one line, status 'diverged', and the step-0 policy and metrics kept."""
    from jaxuwb.commands import train as cli

    calls = []

    def finite_once(params):  # the step-0 evaluation's check and its save's pass; the next is NaN
        calls.append(1)
        return len(calls) <= 2

    monkeypatch.setattr(policy, "finite", finite_once)  # the module the run directory checks with
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        cli.main(["--smoke", "--out", str(out), "--summary-realizations", "2"])
    assert str(e.value.code).startswith("python -m experiments.train: training diverged at step 600")
    assert "\n" not in str(e.value.code)
    assert json.loads((out / "status.json").read_text()) == {"state": "diverged", "step": 600}
    monkeypatch.undo()
    assert policy.read(out / "policy.npz")[2]["steps"] == 0  # the last finite policy
    assert [json.loads(x)["step"] for x in (out / "metrics.jsonl").read_text().splitlines()] == [0]
    assert not (out / "summary.md").exists()
    with pytest.raises(SystemExit) as again:  # nothing to resume from a diverged run
        cli.main(["--resume", str(out)])
    assert again.value.code == 2
