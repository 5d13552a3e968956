"""Robot description files: one TOML file says what an AnchorBot is.

    name = "gopigo3-dwm1001"        # free text, kept in checkpoints
    anchors = "IS"                   # a layout name (any case), or [[x, y], ...] in the body frame, m (N >= 3)
    footprint = [0.28, 0.35]         # body length along x, width along y, m (shadows ranges)
    d_m = 0.35                       # collision distance, m
    v_max = 0.5                      # m/s
    omega_max = 2.0                  # rad/s
    t_s = 0.1                        # control period, s
    noise = "paper"                  # "paper" | "realistic" | "randomized" | "miluv"
    actuation = "ideal"              # "ideal" | "realistic"

    [noise_params]                   # optional: fields of the noise model (RangeNoise / RealisticNoise)
    sigma = 0.05

    [actuation_params]               # optional: fields of jaxuwb.sim.actuation.Actuation
    latency = 1

    [proximity]                      # optional: a proximity ring, fields of jaxuwb.sensing.proximity.ProximityRing
    n = 8                            # (an empty table: the ring's defaults; no table: no ring)

Every key but ``name`` is optional (the paper's robot by default) and every value is checked:
an unknown key, a wrong type, a collinear or too small layout, a non-positive limit all raise
``ValueError`` naming the file and the key. ``python -m experiments.train --robot FILE``,
``python -m experiments.campaign --robot FILE`` and ``evaluation.controller(..., robot=...)``
take it; a checkpoint stores the resulting :class:`~jaxuwb.sim.config.EnvConfig` (anchors,
footprint, limits, noise) and the robot's name. ``robots/`` in the repository holds examples.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, Optional, Union

from jaxuwb import configio
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.sensing.noise import NOISE_MODELS, RandomizedNoise, RangeNoise, RealisticNoise
from jaxuwb.sensing.proximity import ProximityRing
from jaxuwb.sim.actuation import ACTUATIONS, Actuation
from jaxuwb.sim.config import EnvConfig

KEYS = (
    "name",
    "anchors",
    "footprint",
    "d_m",
    "v_max",
    "omega_max",
    "t_s",
    "noise",
    "actuation",
    "noise_params",
    "actuation_params",
    "proximity",
)
_NUMBERS = ("d_m", "v_max", "omega_max", "t_s")


@configio.register()
@dataclasses.dataclass(frozen=True)
class Robot:
    """An AnchorBot: ``name``, and the :class:`EnvConfig` fields a robot file sets (metres,
    seconds, radians; ``noise`` and ``actuation`` as models)."""

    name: str
    anchors: Union[str, tuple[tuple[float, float], ...]] = "IS"
    footprint: tuple[float, float] = _anchors.FOOTPRINT
    d_m: float = 0.35
    v_max: float = 0.5
    omega_max: float = 2.0
    t_s: float = 0.1
    noise: Union[RangeNoise, RealisticNoise, RandomizedNoise] = RangeNoise()
    actuation: Actuation = Actuation()
    proximity: Optional[ProximityRing] = None

    def __post_init__(self):
        self.env_config()  # every check EnvConfig makes, once

    @property
    def n_anchors(self) -> int:
        return self.env_config().n_anchors

    def env_config(self, base: EnvConfig | None = None) -> EnvConfig:
        """``base`` (default ``EnvConfig()``) with this robot's anchors, footprint, limits, period and models."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "name"}
        return dataclasses.replace(EnvConfig() if base is None else base, **fields)

    def matches(self, env: EnvConfig) -> bool:
        """Whether ``env`` (say, a checkpoint's) was made for this robot's body: anchors,
        footprint, d_m, limits and t_s."""
        mine = self.env_config()
        same = ("footprint", "d_m", "v_max", "omega_max", "t_s")
        return (
            mine.anchor_array.shape == env.anchor_array.shape
            and bool((abs(mine.anchor_array - env.anchor_array) < 1e-9).all())
            and all(getattr(mine, k) == getattr(env, k) for k in same)
        )


def _fail(where: str, msg: str) -> ValueError:
    return ValueError(f"{where}: {msg}")


def _model(kind: str, options: dict, where: str, table: str, cls_by_kind: dict) -> Any:
    """The named noise model with ``options`` (its fields) replaced."""
    cls = cls_by_kind[kind]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise _fail(where, f"[{table}] has unknown keys {unknown}; valid for {kind!r}: {sorted(names)}")
    base = NOISE_MODELS[kind]
    try:
        return dataclasses.replace(base, **options) if options else base
    except (TypeError, ValueError) as e:
        raise _fail(where, f"[{table}]: {e}") from None


def from_dict(data: dict, where: str = "robot") -> Robot:
    """A :class:`Robot` from the parsed TOML table (``where`` names the file in errors)."""
    if not isinstance(data, dict):
        raise _fail(where, "a robot description is a TOML table")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise _fail(where, f"unknown keys {unknown}; valid: {', '.join(KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise _fail(where, "'name' (a non-empty string) is required")
    kw: dict[str, Any] = {"name": name.strip()}
    for key in _NUMBERS:
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _fail(where, f"'{key}' must be a number, got {v!r}")
            kw[key] = float(v)
    if "anchors" in data:
        a = data["anchors"]
        if isinstance(a, str):
            try:
                kw["anchors"] = _anchors.canonical_name(a)
            except ValueError as e:
                raise _fail(where, f"'anchors': {e}") from None
        else:
            if not isinstance(a, list) or any(not isinstance(p, list) or len(p) != 2 for p in a):
                raise _fail(where, f"'anchors' must be a layout name or a list of [x, y] pairs (m), got {a!r}")
            if any(isinstance(c, bool) or not isinstance(c, (int, float)) for p in a for c in p):
                raise _fail(where, "'anchors' coordinates must be numbers (m)")
            if len(a) < 3:
                raise _fail(where, f"'anchors' needs at least 3 anchors for a 2-D fix, got {len(a)}")
            kw["anchors"] = tuple((float(x), float(y)) for x, y in a)
    if "footprint" in data:
        fp = data["footprint"]
        if (
            not isinstance(fp, list)
            or len(fp) != 2
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in fp)
        ):
            raise _fail(where, f"'footprint' must be [length, width] in metres, got {fp!r}")
        kw["footprint"] = (float(fp[0]), float(fp[1]))
    noise_kinds = {
        "paper": RangeNoise,
        "realistic": RealisticNoise,
        "randomized": RandomizedNoise,
        "miluv": RealisticNoise,
    }
    noise = data.get("noise", "paper")
    if not isinstance(noise, str) or noise.lower() not in noise_kinds:
        raise _fail(where, f"'noise' must be one of {', '.join(noise_kinds)}, got {noise!r}")
    for table in ("noise_params", "actuation_params"):
        if not isinstance(data.get(table, {}), dict):
            raise _fail(where, f"[{table}] must be a table")
    kw["noise"] = _model(noise.lower(), data.get("noise_params", {}), where, "noise_params", noise_kinds)
    actuation = data.get("actuation", "ideal")
    if not isinstance(actuation, str) or actuation.lower() not in ACTUATIONS:
        raise _fail(where, f"'actuation' must be one of {', '.join(ACTUATIONS)}, got {actuation!r}")
    base = ACTUATIONS[actuation.lower()]
    opts = data.get("actuation_params", {})
    unknown = sorted(set(opts) - {f.name for f in dataclasses.fields(Actuation)})
    if unknown:
        raise _fail(where, f"[actuation_params] has unknown keys {unknown}")
    if "proximity" in data:
        kw["proximity"] = _ring(data["proximity"], where)
    try:
        kw["actuation"] = dataclasses.replace(base, **opts)
    except (TypeError, ValueError) as e:
        raise _fail(where, f"[actuation_params]: {e}") from None
    try:
        return Robot(**kw)
    except (TypeError, ValueError) as e:
        raise _fail(where, str(e)) from None


def _ring(table, where: str) -> ProximityRing:
    """The ``[proximity]`` table as a :class:`ProximityRing` (its fields; ``poses`` as [x, y, heading] lists)."""
    if not isinstance(table, dict):
        raise _fail(where, "[proximity] must be a table")
    names = {f.name for f in dataclasses.fields(ProximityRing)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise _fail(where, f"[proximity] has unknown keys {unknown}; valid: {sorted(names)}")
    opts = dict(table)
    if "poses" in opts:
        poses = opts["poses"]
        if not isinstance(poses, list) or any(not isinstance(p, list) for p in poses):
            raise _fail(where, f"[proximity] poses must be a list of [x, y, heading] (m, m, rad), got {poses!r:.80}")
        opts["poses"] = tuple(tuple(p) for p in poses)
    if "dead" in opts:
        dead = opts["dead"]
        if not isinstance(dead, list) or any(isinstance(i, bool) or not isinstance(i, int) for i in dead):
            raise _fail(where, f"[proximity] dead must be a list of sensor indices, got {dead!r:.80}")
        opts["dead"] = tuple(dead)
    for k, v in opts.items():
        if k not in ("poses", "dead") and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise _fail(where, f"[proximity] {k} must be a number, got {v!r}")
    try:
        return ProximityRing(**opts)
    except (TypeError, ValueError) as e:
        raise _fail(where, f"[proximity]: {e}") from None


def load(path: Union[str, Path]) -> Robot:
    """Read and check a robot description file (TOML)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no robot description file at {path}")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size} bytes; a robot file is at most {MAX_FILE_BYTES}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid TOML: arrays or tables nested too deeply") from None
    if _depth(data) > MAX_DEPTH:
        raise ValueError(f"{path}: arrays or tables nested deeper than {MAX_DEPTH} levels")
    return from_dict(data, str(path))


#: a robot file's largest size and deepest nesting (its deepest legitimate value, the anchor
#: list of pairs inside a table, is 3 levels down)
MAX_FILE_BYTES, MAX_DEPTH = 64 << 10, 6


def _depth(value, level: int = 0) -> int:
    """How deeply ``value`` nests lists and dicts (stops counting past :data:`MAX_DEPTH`)."""
    if level > MAX_DEPTH or not isinstance(value, (list, dict)):
        return level
    items = value.values() if isinstance(value, dict) else value
    return max((_depth(v, level + 1) for v in items), default=level + 1)


def _named(model, table: dict, kinds) -> tuple[str, dict]:
    """``model`` as a name of ``table`` plus the fields that differ from that named model."""
    for name, base in table.items():
        if model == base:
            return name, {}
    for name, base in table.items():
        if type(base) is type(model) and name in kinds:
            diff = {
                f.name: getattr(model, f.name)
                for f in dataclasses.fields(model)
                if getattr(model, f.name) != getattr(base, f.name)
            }
            return name, diff
    raise ValueError(f"a robot file cannot hold the model {model!r}")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, tuple) and all(isinstance(i, int) and not isinstance(i, bool) for i in v):
        return "[" + ", ".join(map(str, v)) + "]"
    raise ValueError(f"a robot file cannot hold {v!r}")


def to_toml(robot: Robot, comment: str = "") -> str:
    """A robot description file that :func:`load` reads back as ``robot`` (``comment``: lines
    put at its top as ``#`` comments). Units: metres, seconds, radians."""
    lines = [f"# {c}" if c else "#" for c in comment.splitlines()] if comment else []
    anchors = robot.anchors if isinstance(robot.anchors, str) else robot.env_config().anchor_array
    lines.append(f"name = {_toml_value(robot.name)}")
    if isinstance(anchors, str):
        lines.append(f"anchors = {_toml_value(anchors)}")
    else:
        # to the micrometre: a float32 design's 0.17500000000000002 is written 0.175
        pairs = ", ".join(f"[{round(float(x), 6)!r}, {round(float(y), 6)!r}]" for x, y in anchors)
        lines.append(f"anchors = [{pairs}]   # body frame: x forward, y left (m)")
    lines.append(f"footprint = [{robot.footprint[0]!r}, {robot.footprint[1]!r}]   # length along x, width along y (m)")
    for key in _NUMBERS:
        lines.append(f"{key} = {getattr(robot, key)!r}")
    noise, noise_opts = _named(robot.noise, NOISE_MODELS, ("paper", "realistic", "randomized"))
    actuation, actuation_opts = _named(robot.actuation, ACTUATIONS, tuple(ACTUATIONS))
    lines += [f"noise = {_toml_value(noise)}", f"actuation = {_toml_value(actuation)}"]
    for table, opts in (("noise_params", noise_opts), ("actuation_params", actuation_opts)):
        if opts:
            lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in opts.items()]
    if robot.proximity is not None:
        ring, default = robot.proximity, ProximityRing()
        lines += ["", "[proximity]   # the proximity ring: metres, radians"]
        if ring.poses:
            lines.append("poses = [" + ", ".join(f"[{x!r}, {y!r}, {h!r}]" for x, y, h in ring.poses) + "]")
        else:
            lines.append(f"n = {ring.n}")
        for f in dataclasses.fields(ring):
            if f.name not in ("n", "poses") and getattr(ring, f.name) != getattr(default, f.name):
                lines.append(f"{f.name} = {_toml_value(getattr(ring, f.name))}")
    return "\n".join(lines) + "\n"
