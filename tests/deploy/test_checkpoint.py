"""Tests of ``jaxuwb.deploy.checkpoint``."""

from __future__ import annotations

import io
import json
import zipfile

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.control import policy
from jaxuwb.deploy import inference
from jaxuwb.sim import config as C
from tests.helpers import FUZZ, junk, names_one_of


def test_corrupt_checkpoint_is_rejected_by_the_numpy_reader(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a valid"):
        inference.NumpyPolicy.load(bad)
    with pytest.raises(FileNotFoundError):
        inference.NumpyPolicy.load(tmp_path / "missing.npz")


def _good(tmp_path):
    spec = policy.PolicySpec.from_env(C.EnvConfig(), (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    return policy.save(tmp_path / "good.npz", spec, params), spec, params


def _rewrite(src, dst, edit):
    """Copy npz ``src`` to ``dst`` with ``edit(name, bytes) -> bytes`` applied to each member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, edit(info.filename, zin.read(info)))
    return dst


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def test_zip_bomb_is_rejected_before_decompressing(tmp_path):
    good, _, _ = _good(tmp_path)
    # a leaf of 200 MiB of zeros compresses to a few hundred kB
    huge = _npy(np.zeros(50 << 20, np.float32))
    bomb = _rewrite(good, tmp_path / "bomb.npz", lambda n, b: huge if n == "leaf_000.npy" else b)
    assert bomb.stat().st_size < 2 << 20
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ValueError, match="bytes"):
        policy.load(bomb)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100_000  # kB: nothing big was allocated


def test_leaf_declaring_a_huge_shape_is_a_value_error(tmp_path):
    good, _, _ = _good(tmp_path)

    def lie(name, b):
        if name != "leaf_000.npy":
            return b
        buf = io.BytesIO()  # a .npy header declaring 10¹² float32s, followed by the 8 real ones
        np.lib.format.write_array_header_1_0(
            buf, {"descr": "<f4", "fortran_order": False, "shape": (1_000_000, 1_000_000)}
        )
        return buf.getvalue() + np.zeros(8, np.float32).tobytes()

    with pytest.raises(ValueError, match="more than it holds|not a valid"):
        policy.load(_rewrite(good, tmp_path / "liar.npz", lie))


@pytest.mark.parametrize(
    "leaf, says",
    [
        (
            np.full(8, np.nan, np.float32),
            "NaN or inf",
        ),  # the (8,) bias slot, right shape and dtype: only the value is bad
        (np.array([0, 0, 0, np.inf, 0, 0, 0, 0], np.float64), "NaN or inf"),
        (np.ones(8, np.int32), "dtype int32"),
        (np.ones(8, np.complex64), "dtype complex64"),
        (np.array(["x"] * 8), "dtype <U1"),
        (np.ones((30, 8), np.float32), "do not match its network spec"),
    ],
)
def test_bad_parameter_values_are_rejected(tmp_path, leaf, says):
    good, _, _ = _good(tmp_path)
    bad = _rewrite(good, tmp_path / "bad.npz", lambda n, b: _npy(leaf) if n == "leaf_000.npy" else b)
    for read in (policy.load, inference.NumpyPolicy.load):
        with pytest.raises(ValueError, match=f"not a valid.*{says}"):
            read(bad)


def _header(tmp_path, edit):
    good, _, _ = _good(tmp_path)
    with np.load(good) as z:
        header = json.loads(bytes(z["header"]).decode())
    text = edit(header) or json.dumps(header)
    blob = _npy(np.frombuffer(text.encode(), np.uint8))
    return _rewrite(good, tmp_path / "crafted.npz", lambda n, b: blob if n == "header.npy" else b)


def _deep(header):
    """The header as text, with 100 000 nested lists in its metadata (json.dumps cannot write it)."""
    header["extra"] = {"deep": "@"}
    return json.dumps(header).replace('"@"', "[" * 100_000 + "0" + "]" * 100_000)


@pytest.mark.parametrize(
    "edit, says",
    [
        (_deep, "recursion|nest"),
        (lambda h: h["spec"].update(history=float("inf")), "history"),
        (lambda h: h["spec"].update(v_max=float("nan")), "v_max"),
        (lambda h: h["spec"].update(v_max=1e9), "v_max"),
        (lambda h: h["spec"].update(t_s=-0.1), "t_s"),
        (lambda h: h["spec"].update(anchors=[[0, 0], [0.1, 0.1], [0.2, 0.2]]), "collinear"),
        (lambda h: h["spec"].update(anchors=[[0.01 * k, 0.1 * (k % 2)] for k in range(40)]), "at most 16"),
        (lambda h: h.update(env={"type": "Robot", "name": "x"}), "not an EnvConfig"),
        (lambda h: h.update(env={"type": "TrainConfig"}), "not an EnvConfig"),
        (lambda h: h["env"].update(d_m=1e-9), "d_m"),
        (lambda h: h["env"].update(v_max=0.3), "differs from its spec"),
        (lambda h: h["spec"].update(hidden=[8] * 50), "hidden"),
        (lambda h: h["spec"].update(command_history=-1), "command_history"),
        (lambda h: h["spec"].update(command_history=2), "command_history"),
        (lambda h: h["env"].update(command_history=2), "command_history"),
        (lambda h: h["spec"].update(actor_sees="oracle"), "actor_sees"),
        (lambda h: h["spec"].update(actor_sees="filter"), "names no filter"),
        (lambda h: h["env"].update(phase_steps=20), "phase_steps"),
        (lambda h: h["spec"].update(phase_steps=-1), "phase_steps"),
    ],
)
def test_crafted_headers_are_refused_by_both_readers(tmp_path, edit, says):
    bad = _header(tmp_path, edit)
    for read in (policy.load, inference.NumpyPolicy.load):
        with pytest.raises(ValueError, match=f"not a valid.*({says})"):
            read(bad)


@pytest.mark.parametrize("header", [[1, 2], "text", {"format": "jaxuwb-policy-v2", "spec": [1]}, {"format": "other"}])
def test_malformed_headers_are_value_errors(tmp_path, header):
    good, _, _ = _good(tmp_path)
    blob = _npy(np.frombuffer(json.dumps(header).encode(), np.uint8))
    bad = _rewrite(good, tmp_path / "hdr.npz", lambda n, b: blob if n == "header.npy" else b)
    with pytest.raises(ValueError, match="not a valid"):
        policy.load(bad)


_HEADER_FIELDS = [("spec", k) for k in ("t_s", "v_max", "omega_max", "history", "hidden", "anchors")] + [
    ("env", k) for k in ("d_m", "t_s", "v_max", "history", "anchors", "footprint", "noise", "episode_steps")
]


@FUZZ
@given(
    field=st.sampled_from(_HEADER_FIELDS),
    value=st.one_of(
        json_junk := junk.filter(lambda v: type(v) in (type(None), bool, int, float, str)),  # what JSON holds
        st.lists(json_junk, max_size=4),
        st.lists(st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2), max_size=5),
        st.dictionaries(st.sampled_from(["type", "sigma"]), json_junk, max_size=2),
    ),
    keep=st.booleans(),
)
def test_fuzzed_header_fields_load_or_name_the_field(field, value, keep):
    """Any value in a header field of either part (the network spec, the env record): both
    readers refuse it with one error naming the file and that field, or load a policy whose
    command is finite. ``keep`` writes the field's own value back (the success path)."""
    import tempfile
    from pathlib import Path

    where, key = field
    with tempfile.TemporaryDirectory() as d:
        good, _, _ = _good(Path(d))

        def edit(h):
            h[where][key] = h[where][key] if keep else value

        bad = _header(Path(d), edit)
        for read in (policy.load, inference.NumpyPolicy.load):
            try:
                read(bad)
            except ValueError as e:
                assert not keep, e
                assert "is not a valid jaxuwb policy checkpoint" in str(e)
                names_one_of(e, key, key.rstrip("s"), "EnvConfig", "layout")
                continue
            npol = inference.NumpyPolicy.load(bad)
            v, w = npol.command(np.full(npol.input_size, 0.8, np.float32))
            assert np.isfinite(v) and np.isfinite(w)
