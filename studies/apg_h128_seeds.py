"""Five seeds of APG on the robust env, the filter's error as reward, a 128-step horizon, Adam 1e-3,
1 M env steps: the screening's setting (docs/learning.md). Each seed trains into ``OUT/s<seed>/``.

    PYTHONPATH=. python studies/apg_h128_seeds.py OUT
    python -m studies.filter_policy --seeds-dir OUT --out OUT-scored
"""

import sys
from pathlib import Path

from jaxuwb.commands import train
from jaxuwb.learning.apg import APGConfig

if __name__ == "__main__":
    out = Path(sys.argv[1])
    for seed in range(5):
        cfg = APGConfig.preset(
            "robust",
            reward="filter",
            seed=seed,
            horizon_length=128,
            learning_rate=1e-3,
            num_timesteps=1_000_000,
            num_evals=11,
        )
        train.run(cfg, out / f"s{seed}", f"APG robust, filter reward, horizon 128, Adam 1e-3, seed {seed}", 200)
