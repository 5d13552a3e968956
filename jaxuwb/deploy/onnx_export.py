"""A policy checkpoint as an ONNX model, built with the ``onnx`` package (the ``[deploy]`` extra).

The graph is the actor MLP exactly: input ``observation`` (B, N·H + 2K) float32 — the H newest
range readings in metres, newest first, then (K = ``command_history`` > 0) the K last normalised
commands, newest first, as :class:`~jaxuwb.deploy.inference.RangeHistory` builds it (for an actor
that sees the filter or a phase clock, those inputs after them, as
:class:`~jaxuwb.deploy.inference.ActorInputs` builds it); B free —
then MatMul + Add + Relu per hidden layer, MatMul +
Add, the first two outputs (the tanh-normal's loc) and Tanh: output ``action`` (B, 2) in
[−1, 1], the deterministic action; v = action[0]·v_max (m/s), ω = action[1]·ω_max (rad/s).
The model's metadata carries the spec (anchors, H, K, t_s, v_max, ω_max, what else the actor
sees and the filter it needs) as JSON. The weights
come from the numpy checkpoint reader, so exporting needs neither JAX nor brax: this module imports numpy only
(and onnx).

Written by hand rather than through a converter: jax2onnx-style exporters trace JAX at pinned
versions this project does not use, and the network is five operators.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Union

import numpy as np

from jaxuwb import fileio
from jaxuwb.deploy import checkpoint

#: the ONNX operator set the model declares (every operator used is in opset 13 and later unchanged)
OPSET = 17
#: IR version: ONNX Runtime 1.17 and later read it
IR_VERSION = 8
#: the model's input and output names
INPUT, OUTPUT = "observation", "action"


def _onnx():
    try:
        import onnx
    except ImportError as e:
        raise ImportError("ONNX export needs the onnx package: pip install -e '.[deploy]'") from e
    return onnx


def to_onnx(name_or_path: Union[str, Path]):
    """The ONNX ``ModelProto`` of a shipped policy name or a checkpoint path (checked with
    ``onnx.checker``)."""
    onnx = _onnx()
    from onnx import TensorProto, helper, numpy_helper

    header, leaves = checkpoint.read_raw(name_or_path)
    spec = header["spec"]
    params = checkpoint.params_tree(spec, leaves)["params"]
    n_in = checkpoint.actor_size(spec)
    inits, nodes = [], []
    x = INPUT
    n_layers = len(params)
    for i in range(n_layers):
        w, b = f"hidden_{i}.kernel", f"hidden_{i}.bias"
        inits += [
            numpy_helper.from_array(params[f"hidden_{i}"]["kernel"], w),
            numpy_helper.from_array(params[f"hidden_{i}"]["bias"], b),
        ]
        nodes += [helper.make_node("MatMul", [x, w], [f"h{i}_mm"]), helper.make_node("Add", [f"h{i}_mm", b], [f"h{i}"])]
        x = f"h{i}"
        if i < n_layers - 1:
            nodes.append(helper.make_node("Relu", [x], [f"h{i}_relu"]))
            x = f"h{i}_relu"
    inits += [
        numpy_helper.from_array(np.array(v, np.int64), n)
        for n, v in (("loc_start", [0]), ("loc_end", [2]), ("loc_axis", [1]))
    ]
    nodes += [
        helper.make_node("Slice", [x, "loc_start", "loc_end", "loc_axis"], ["loc"]),
        helper.make_node("Tanh", ["loc"], [OUTPUT]),
    ]
    graph = helper.make_graph(
        nodes,
        "jaxuwb_policy",
        [helper.make_tensor_value_info(INPUT, TensorProto.FLOAT, ["batch", n_in])],
        [helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["batch", 2])],
        initializer=inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="jaxuwb",
        doc_string="UWB active-localization policy: observation (B, N*H + 2K [+ filter, phase]) = ranges "
        "(m, newest first) then the K last normalised commands [then the filter's belief, the phase clock] "
        "-> action (B, 2)",
    )
    model.ir_version = IR_VERSION
    meta = {k: spec[k] for k in ("anchors", "history", "t_s", "v_max", "omega_max", "hidden")}
    meta["command_history"] = checkpoint.commands(spec)
    meta["actor_sees"], meta["phase_steps"] = checkpoint.sees(spec)
    if "filter" in spec:
        meta["filter"] = spec["filter"]
    helper.set_model_props(model, {"jaxuwb_spec": json.dumps(meta), "format": header["format"]})
    onnx.checker.check_model(model, full_check=True)
    return model


def export(name_or_path: Union[str, Path], out: Union[str, Path]) -> Path:
    """Write the ONNX model of ``name_or_path`` to ``out`` atomically; returns ``out``."""
    model = to_onnx(name_or_path)
    data = model.SerializeToString()
    return fileio.atomic_write(Path(out), lambda f: f.write(data))
