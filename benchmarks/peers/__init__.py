"""The training race's peers (``python -m benchmarks.train_race``): Stable-Baselines3, SBX and
rejax SAC on jaxuwb's env, each scored by the one :mod:`benchmarks.peers.scoring`.

Each peer module has ``run(settings, line, seed, max_seconds) -> Trace``; every peer gets the
asymmetric actor-critic (its actor reads the 30 ranges, its critics the privileged state) through
its library's own extension points, so every trained actor is a jaxuwb policy checkpoint and is
scored by the same code. Their libraries come from ``pip install -e ".[bench]"``.
"""

PEERS = ("sb3", "sbx", "rejax")
