"""The policy checkpoint file, read with numpy alone (no JAX): what a robot needs to load a policy.

A checkpoint is one ``.npz``: ``header`` (JSON, uint8 bytes) — its ``format``, the policy's
``spec`` (anchors, history H, t_s, v_max, omega_max, hidden sizes and — where the actor sees
its own commands — ``command_history`` K, 0 when absent; where it sees more, ``actor_sees`` and
``phase_steps``, and for an actor that sees the filter the ``filter`` the robot runs), the full training ``env``
config and free-form ``extra`` metadata — and ``leaf_000`` … the network's parameters in the
order of :func:`param_names`. :func:`read_raw` validates a file before it trusts it: sizes and
dtypes from the zip and .npy headers before anything is decompressed, then finite float
parameters of the shapes the spec implies. This module imports numpy only.
"""

from __future__ import annotations

import contextlib
import json
import zipfile
from importlib import resources
from pathlib import Path
from typing import Iterator, Union

import numpy as np

from jaxuwb import _checks, configio
from jaxuwb.estimation.tracking import belief
from jaxuwb.estimation.tracking.config import Tracker
from jaxuwb.geometry import anchors as _anchors

FORMAT = "jaxuwb-policy-v2"
#: older formats still read (v1 stored no EnvConfig: its env is rebuilt from the spec's fields)
READS = ("jaxuwb-policy-v1", FORMAT)
#: policies shipped in the package, by name (any case)
SHIPPED = {
    "aul-is": "aul_is.npz",
    "aul-eq": "aul_eq.npz",
    "aul-is-robust": "aul_is_robust.npz",
    "aul-is-drive": "aul_is_drive.npz",
}
#: limits on what :func:`read_raw` will decompress: members, bytes per member, bytes in all
MAX_MEMBERS, MAX_MEMBER_BYTES, MAX_TOTAL_BYTES = 256, 64 << 20, 256 << 20


@contextlib.contextmanager
def locate(name_or_path: Union[str, Path]) -> Iterator[Path]:
    """The file of a shipped policy name (``"aul-is"``, any case) or of a checkpoint path."""
    if isinstance(name_or_path, str) and name_or_path.lower() in SHIPPED:
        ref = resources.files("jaxuwb") / "policies" / SHIPPED[name_or_path.lower()]
        with resources.as_file(ref) as p:
            yield Path(p)
    else:
        yield Path(name_or_path)


def anchor_array(spec: dict) -> np.ndarray:
    """The ``(N, 2)`` anchors (m) of a header ``spec``, whose ``anchors`` is a layout name or points."""
    anchors = spec["anchors"]
    return _anchors.get(anchors).astype(np.float64) if isinstance(anchors, str) else np.asarray(anchors, np.float64)


def commands(spec: dict) -> int:
    """K: how many of its own last commands the actor of a header ``spec`` sees (0 when the spec
    does not say: every checkpoint written before the field existed)."""
    return int(spec.get("command_history", 0))


def sees(spec: dict) -> tuple[str, int]:
    """What else the actor of a header ``spec`` sees: ``actor_sees`` (``"ranges"`` or
    ``"filter"``: the onboard filter's belief too) and ``phase_steps`` (its phase clock's period
    in steps; 0: none) — ``("ranges", 0)`` when the spec does not say."""
    return spec.get("actor_sees", "ranges"), int(spec.get("phase_steps", 0))


def actor_size(spec: dict) -> int:
    """The actor's input size for a header ``spec``: N·H + 2K, plus the filter's belief features
    and the phase clock where it sees them (:func:`jaxuwb.estimation.tracking.belief.extra_inputs`)."""
    n = len(anchor_array(spec))
    return n * int(spec["history"]) + 2 * commands(spec) + belief.extra_inputs(n, *sees(spec))


def robot_filter(spec: dict) -> tuple[Tracker, bool, tuple[float, float]]:
    """The onboard filter a filter-seeing policy's header ``spec`` names: its tuning, whether the
    ranging is sequential, and the robot's body (length, width m); ``ValueError`` if it names none."""
    f = spec.get("filter")
    if not isinstance(f, dict) or not isinstance(f.get("sequential"), bool):
        raise ValueError("its actor sees the filter, but its spec names no filter (tuning, sequential, footprint)")
    tuning = configio.from_dict(f.get("tuning"), expect="Tracker")
    return tuning, f["sequential"], _checks.footprint(f.get("footprint"), "spec.filter.footprint")


def layer_sizes(spec: dict) -> list[int]:
    """Input, hidden and output sizes of the policy MLP (the output: the tanh-normal's loc and scale)."""
    return [actor_size(spec), *(int(h) for h in spec["hidden"]), 4]


def param_names(spec: dict) -> list[tuple[str, str, tuple[int, ...]]]:
    """``(layer, "bias" | "kernel", shape)`` in the order the leaves are stored — the sorted-key
    order in which JAX flattens the ``{"params": {"hidden_i": {"bias", "kernel"}}}`` tree."""
    sizes = layer_sizes(spec)
    layers = sorted(f"hidden_{i}" for i in range(len(sizes) - 1))
    out = []
    for name in layers:
        i = int(name.split("_")[1])
        out += [(name, "bias", (sizes[i + 1],)), (name, "kernel", (sizes[i], sizes[i + 1]))]
    return out


def _check_members(path: Path) -> None:
    """Reject oversized or ill-typed npz members from their zip and .npy headers alone,
    before anything is decompressed in bulk (a crafted file cannot exhaust memory)."""
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise ValueError(f"{len(infos)} members (at most {MAX_MEMBERS})")
        if sum(i.file_size for i in infos) > MAX_TOTAL_BYTES:
            raise ValueError(f"members total over {MAX_TOTAL_BYTES >> 20} MiB uncompressed")
        for info in infos:
            if info.file_size > MAX_MEMBER_BYTES:
                raise ValueError(f"member {info.filename} is {info.file_size} bytes (at most {MAX_MEMBER_BYTES})")
            with zf.open(info) as f:
                version = np.lib.format.read_magic(f)
                read_header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = read_header(f, max_header_size=10_000)
            want = (
                (np.dtype(np.uint8),) if info.filename == "header.npy" else (np.dtype(np.float32), np.dtype(np.float64))
            )
            if dtype not in want:
                expected = " or ".join(w.name for w in want)
                raise ValueError(f"member {info.filename} has dtype {dtype}; expected {expected}")
            n = int(np.prod(shape, dtype=object))
            if n * dtype.itemsize > info.file_size:
                raise ValueError(f"member {info.filename} declares {shape} {dtype}, more than it holds")


def check_spec(spec: dict, env) -> None:
    """A header's ``spec`` and ``env`` hold a robot within :data:`jaxuwb._checks.ROBOT_BOUNDS`:
    the one validation an ``EnvConfig`` also runs, here without JAX. ``ValueError`` otherwise."""
    for name in ("t_s", "v_max", "omega_max"):
        _checks.robot_number(name, spec[name], owner="spec")
    _checks.integer("spec.history", spec["history"], minimum=1, maximum=_checks.MAX_HISTORY)
    _checks.integer("spec.command_history", spec.get("command_history", 0), minimum=0, maximum=_checks.MAX_HISTORY)
    actor_sees = spec.get("actor_sees", "ranges")
    if not isinstance(actor_sees, str) or actor_sees not in belief.ACTOR_SEES:
        raise ValueError(f"spec.actor_sees must be one of {', '.join(belief.ACTOR_SEES)}, got {actor_sees!r}")
    _checks.integer("spec.phase_steps", spec.get("phase_steps", 0), minimum=0, maximum=belief.MAX_PHASE_STEPS)
    if actor_sees == "filter":
        robot_filter(spec)
    hidden = spec["hidden"]
    if not isinstance(hidden, list) or not 1 <= len(hidden) <= 8:
        raise ValueError(f"spec.hidden must list 1 to 8 layer sizes, got {hidden!r}")
    for h in hidden:
        _checks.integer("spec.hidden[i]", h, minimum=1)
    anchors = spec["anchors"]
    if not isinstance(anchors, str) and (not isinstance(anchors, list) or len(anchors) > _checks.MAX_ANCHORS):
        raise ValueError(f"spec.anchors must be a layout name or at most {_checks.MAX_ANCHORS} points")
    a = anchor_array(spec) if isinstance(anchors, str) else _anchors.layout(anchors, name="spec.anchors")
    if env is not None:
        if not isinstance(env, dict) or env.get("type") != "EnvConfig":
            raise ValueError(
                f"its 'env' is not an EnvConfig (type {env.get('type') if isinstance(env, dict) else env!r})"
            )
        d_m = _checks.robot_number("d_m", env.get("d_m"), owner="env")
        _checks.robot_anchors(a, d_m, owner="env")
        for name in ("t_s", "v_max", "omega_max", "history", "anchors"):
            if name in env and env[name] != spec[name]:  # both parsed from JSON
                raise ValueError(f"its env's {name} {env[name]!r} differs from its spec's {spec[name]!r}")
        for name, default in (("command_history", 0), ("actor_sees", "ranges"), ("phase_steps", 0)):
            if env.get(name, default) != spec.get(name, default):
                raise ValueError(
                    f"its env's {name} {env.get(name, default)!r} differs from its spec's {spec.get(name, default)!r}"
                )


def read_raw(name_or_path: Union[str, Path]) -> tuple[dict, list[np.ndarray]]:
    """A checkpoint's header (dict) and parameter leaves, checked: ``FileNotFoundError`` if
    there is no file, ``ValueError`` if it is corrupt, oversized, of an unknown format, or holds
    parameters that are not finite floats of the shapes its spec implies."""
    with locate(name_or_path) as path:
        if not path.is_file():
            raise FileNotFoundError(f"no policy checkpoint at {path}")
        try:
            _check_members(path)
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(bytes(z["header"]).decode())
                leaves = [z[k] for k in sorted(k for k in z.files if k.startswith("leaf_"))]
            if not isinstance(header, dict) or header.get("format") not in READS:
                raise ValueError(f"unknown format {header.get('format') if isinstance(header, dict) else header!r}")
            spec = header["spec"]
            if not isinstance(spec, dict):
                raise ValueError("its 'spec' is not an object")
            check_spec(spec, header.get("env"))
            for i, leaf in enumerate(leaves):
                if not np.all(np.isfinite(leaf)):
                    raise ValueError(f"parameter leaf {i} holds NaN or inf")
            names = param_names(spec)
            if len(names) != len(leaves) or any(sh != np.shape(b) for (_, _, sh), b in zip(names, leaves)):
                raise ValueError(f"its parameters do not match its network spec {spec}")
            if not isinstance(header.get("extra", {}), dict):
                raise ValueError("its 'extra' metadata is not an object")
        except (
            OSError,
            KeyError,
            ValueError,
            TypeError,
            EOFError,
            OverflowError,
            RecursionError,  # a deeply nested JSON header
            zipfile.BadZipFile,
            MemoryError,
        ) as e:
            raise ValueError(f"{path} is not a valid jaxuwb policy checkpoint: {e}") from e
    return header, leaves


def params_tree(spec: dict, leaves: list[np.ndarray], dtype=np.float32) -> dict:
    """The leaves as the policy's parameter tree ``{"params": {"hidden_i": {"bias", "kernel"}}}``."""
    tree: dict = {}
    for (layer, kind, _), leaf in zip(param_names(spec), leaves):
        tree.setdefault(layer, {})[kind] = np.asarray(leaf, dtype)
    return {"params": tree}
