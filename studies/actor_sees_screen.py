"""The screening of an actor that sees the onboard filter (docs/learning.md, "An actor that sees
the filter"): one seed of each PPO and APG candidate on the robust env (randomised ranging and
TagBot motion), each into ``OUT/<candidate>/s0/`` so that ``studies.filter_policy`` scores
them all at once. The SAC rows come from the command line:

    PYTHONPATH=. python studies/actor_sees_screen.py OUT [CANDIDATE ...]
    python -m experiments.train --preset robust --reward blend --actor-sees filter --out OUT/sees-white/s0
    python -m experiments.train --preset robust --reward blend --actor-sees filter --exploration-correlation 0.9 \
        --out OUT/sees-x0.9
    python -m experiments.train --preset robust --reward blend --exploration-correlation 0.9 --out OUT/x0.9
    python -m studies.filter_policy --seeds-dir OUT/* --out OUT-scored
"""

import dataclasses
import sys
from pathlib import Path

from jaxuwb.commands import train
from jaxuwb.learning.apg import APGConfig
from jaxuwb.learning.ppo import PPOConfig
from jaxuwb.sim.config import EnvConfig

SEES = EnvConfig(onboard_filter=True, actor_sees="filter")
CLOCK = dataclasses.replace(SEES, phase_steps=20)  # a 2 s phase clock
APG = dict(horizon_length=128, learning_rate=1e-3, num_timesteps=1_000_000, num_evals=11)
CANDIDATES = {
    "ppo-blend-sees": lambda: PPOConfig.preset("robust", reward="blend", env=SEES),
    "ppo-filter-sees-clock": lambda: PPOConfig.preset("robust", reward="filter", env=CLOCK),
    "apg-filter-sees": lambda: APGConfig.preset("robust", reward="filter", env=SEES, **APG),
    "apg-filter-sees-clock": lambda: APGConfig.preset("robust", reward="filter", env=CLOCK, **APG),
}

if __name__ == "__main__":
    out = Path(sys.argv[1])
    for name in sys.argv[2:] or CANDIDATES:
        train.run(CANDIDATES[name](), out / name / "s0", f"{name}, robust env", 200)
