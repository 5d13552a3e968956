"""Tests of ``jaxuwb.learning.resume``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.learning.presets import SMOKE
from jaxuwb.learning.training import TrainConfig, train
from jaxuwb.sim.config import EnvConfig
from tests.helpers import FUZZ, junk


@pytest.mark.slow
def test_resume_restores_the_whole_learner():
    """A run resumed from the state after epoch 1 goes on from it: gradient steps and the replay
    buffer continue (not a fresh init), and the step count ends where the full run's does."""
    from jaxuwb.learning import training

    cfg = TrainConfig(**dict(SMOKE, num_timesteps=2000, num_evals=5), env=EnvConfig(episode_steps=50))
    states = []
    full = train(cfg, on_state=states.append)
    first = states[0]
    assert [s.epochs for s in states] == [1, 2, 3, 4] and first.buffer_rows == first.step

    def grad_steps(s):
        return int(s.arrays["ts/.gradient_steps.lo"].ravel()[0])

    per_epoch = grad_steps(states[1]) - grad_steps(states[0])
    for saved, with_buffer in ((first, True), (first.without_buffer(), False)):
        after = []
        resumed = train(cfg, resume=saved, on_state=after.append)
        assert [h[0] for h in resumed.history] == [h[0] for h in full.history][2:]
        assert grad_steps(after[0]) == grad_steps(first) + per_epoch  # restored, not re-initialised
        prefill = training.prefill_steps(cfg)
        epoch = training.epoch_steps(cfg)
        expect_rows = (first.buffer_rows if with_buffer else 0) + prefill + epoch
        assert after[0].buffer_rows == min(expect_rows, cfg.max_replay_size)
    with pytest.raises(ValueError, match="nothing left"):
        train(cfg, resume=states[-1])


def test_sac_state_file_round_trip_and_corruption(tmp_path):
    from jaxuwb.learning import training

    st = training.SACState(7, 1, {"ts/.a": np.arange(3.0), "buf/.data": np.ones((1, 2, 3), np.float32)}, 2)
    training.save_state(tmp_path / "s.npz", st)
    back = training.load_state(tmp_path / "s.npz")
    assert (back.step, back.epochs, back.buffer_rows) == (7, 1, 2) and set(back.arrays) == set(st.arrays)
    np.testing.assert_array_equal(back.arrays["buf/.data"], st.arrays["buf/.data"])
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a valid jaxuwb SAC state"):
        training.load_state(tmp_path / "bad.npz")


@FUZZ
@given(
    field=st.sampled_from(["format", "step", "epochs", "buffer_rows", "identity"]),
    value=st.one_of(junk.filter(lambda v: type(v) in (type(None), bool, int, float, str)), st.lists(st.integers())),
    keep=st.booleans(),
)
def test_fuzzed_state_metadata_loads_or_is_a_clear_error(field, value, keep):
    """Any value in a saved learner state's metadata: it loads with whole, non-negative counters and
    an identity object (or none), or raises one error naming the file as not a SAC state."""
    import json
    import tempfile
    from pathlib import Path

    from jaxuwb.learning import training

    st_ = training.SACState(7, 1, {"ts/.a": np.arange(3.0)}, 0, {"seed": 0, "config_sha256": "ab"})
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.npz"
        training.save_state(path, st_)
        with np.load(path) as z:
            members = {k: z[k] for k in z.files}
        meta = json.loads(bytes(members["meta"]).decode())
        if not keep:
            meta[field] = value
        members["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
        np.savez(path, **members)
        try:
            back = training.load_state(path)
        except ValueError as e:
            assert not keep, e
            assert "is not a valid jaxuwb SAC state" in str(e)
            return
        assert all(isinstance(v, int) and v >= 0 for v in (back.step, back.epochs, back.buffer_rows))
        assert back.identity is None or isinstance(back.identity, dict)
        np.testing.assert_array_equal(back.arrays["ts/.a"], np.arange(3.0))
