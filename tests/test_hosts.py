"""Two processes on localhost as one JAX runtime (``jaxuwb.hosts``, ``jax.distributed``): the
Monte-Carlo map sharded across them, and ``experiments.train --seeds`` split across them."""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys

import jax
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb import hosts
from tests.helpers import ROOT

MC = """
import sys, numpy as np, jax
from jaxuwb import hosts
hosts.initialize(sys.argv[1], 2, int(sys.argv[2]))
import jaxuwb as ju
assert hosts.count() == 2 and len(jax.devices()) == 2 and len(jax.local_devices()) == 1
r = ju.monte_carlo_gdop(np.load(sys.argv[3]), ju.anchors.IS, key=jax.random.key(7), n_samples=300)
np.save(sys.argv[4], np.stack([np.asarray(f) for f in r]))
"""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _launch(args_for, timeout: float = 600) -> list[subprocess.CompletedProcess]:
    """Start two processes (``args_for(process_id)``) together and wait for both."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), XLA_FLAGS="")
    procs = [
        subprocess.Popen(
            [sys.executable, *args_for(i)],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for i in range(2)
    ]
    outs = []
    try:
        for p in procs:
            out, _ = p.communicate(timeout=timeout)
            outs.append(subprocess.CompletedProcess(p.args, p.returncode, out))
    finally:
        for p in procs:
            p.kill()
    for o in outs:
        assert o.returncode == 0, o.stdout[-3000:]
    return outs


@pytest.mark.slow
def test_monte_carlo_map_shards_across_two_processes(tmp_path):
    pts = np.random.default_rng(1).uniform(-2.0, 2.0, (77, 2)).astype(np.float32)
    np.save(tmp_path / "pts.npy", pts)
    addr = f"localhost:{_port()}"
    _launch(lambda i: ["-c", MC, addr, str(i), str(tmp_path / "pts.npy"), str(tmp_path / f"mc{i}.npy")])
    one = np.stack(
        [np.asarray(f) for f in ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(7), n_samples=300)]
    )
    for i in range(2):  # every process returns the whole map, and it is one process's map
        np.testing.assert_allclose(np.load(tmp_path / f"mc{i}.npy"), one, rtol=1e-5, atol=1e-7)


@pytest.mark.slow
def test_train_seeds_split_across_two_processes_gather_one_report(tmp_path):
    out = tmp_path / "run"
    addr = f"localhost:{_port()}"
    argv = ["-m", "experiments.train", "--smoke", "--seeds", "3", "1", "--out", str(out), "--summary-realizations", "2"]
    logs = _launch(lambda i: argv + ["--coordinator", addr, "--num-processes", "2", "--process-id", str(i)])
    with open(out / "seeds.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["3", "1", "mean", "std", "min", "max"]
    for s in (3, 1):
        assert (out / f"s{s}" / "policy.npz").is_file() and (out / f"s{s}" / "summary.json").is_file()
    # each process trained and wrote its own seed; process 0 wrote the report
    assert "s3 [" in logs[0].stdout and "s1 [" not in logs[0].stdout
    assert "s1 [" in logs[1].stdout
    assert "Selected for shipping" in logs[0].stdout and "Selected for shipping" not in logs[1].stdout
    # the curves are whole: every evaluation of each seed reached process 0
    steps = json.loads((out / "s1" / "metrics.jsonl").read_text().splitlines()[-1])["step"]
    assert steps > 0 and all(float(r["final_eval_return"]) > -1e9 for r in rows[:2])


@pytest.mark.parametrize(
    "args, says",
    [
        (("localhost", 2, 0), "host:port"),
        (("localhost:99999", 2, 0), "host:port"),
        (("localhost:1234", 0, 0), "num_processes"),
        (("localhost:1234", 2, 2), "process_id"),
        (("localhost:1234", 2, True), "process_id"),
    ],
)
def test_bad_launch_arguments_are_refused(args, says):
    with pytest.raises(ValueError, match=says):
        hosts.initialize(*args)


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--coordinator", "localhost:1234"], "go together"),
        (["--coordinator", "nohost", "--num-processes", "2", "--process-id", "0"], "host:port"),
        (["--coordinator", "localhost:1234", "--num-processes", "1", "--process-id", "3"], "process_id"),
    ],
)
def test_train_cli_refuses_a_bad_launch(extra, says, capsys):
    from jaxuwb.commands import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(["--smoke", "--seeds", "1", "2"] + extra)
    assert e.value.code == 2 and says in capsys.readouterr().err


def test_one_process_is_the_plain_runtime():
    hosts.initialize("localhost:1234", 1, 0)  # a no-op
    assert hosts.count() == 1 and hosts.index() == 0 and hosts.is_main()
    x = {"a": jax.numpy.arange(3.0)}
    np.testing.assert_array_equal(hosts.gather(x)["a"], [0.0, 1.0, 2.0])
    assert hosts.stack(np.ones(2)).shape == (1, 2)
