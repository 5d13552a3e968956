"""Export a trained policy for a robot: ONNX (any runtime) or a numpy-only check.

    python -m experiments.export NAME_OR_PATH --onnx OUT.onnx [--overwrite]

``NAME_OR_PATH``: a shipped policy (``aul-is``, ``aul-eq``, ``aul-is-robust``, ``aul-is-drive``; any case) or a
checkpoint ``.npz``. The model takes ``observation`` (B, N·H + 2K) float32 — the H newest range
readings in metres, newest first, then the policy's K last normalised commands (K = 0 for the
shipped ranges-only policies) — and gives ``action`` (B, 2) in [−1, 1]: v = action[0]·v_max (m/s),
ω = action[1]·ω_max (rad/s); its metadata holds those limits, the anchors, H and K. When ONNX
Runtime is installed (``pip install -e '.[deploy]'``) the written model is run on 1 024 random
inputs and compared with the numpy policy; the largest difference is printed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxuwb.commands import _cli
from jaxuwb.deploy import checkpoint, onnx_export
from jaxuwb.deploy.inference import NumpyPolicy


def compare(onnx_path: Path, name_or_path: str, n: int = 1024, seed: int = 0) -> float | None:
    """Largest |ONNX Runtime − numpy policy| over ``n`` random observations (None without onnxruntime)."""
    try:
        import onnxruntime as ort
    except ImportError:
        return None
    pol = NumpyPolicy.load(name_or_path)
    x = np.random.default_rng(seed).uniform(0.0, 3.0, (n, pol.input_size)).astype(np.float32)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    return float(np.abs(sess.run(["action"], {"observation": x})[0] - pol(x)).max())


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("export", __doc__)
    ap.add_argument("policy", metavar="NAME_OR_PATH", help="shipped policy name or checkpoint .npz")
    ap.add_argument("--onnx", type=Path, required=True, metavar="OUT.onnx", help="where to write the ONNX model")
    ap.add_argument("--overwrite", action="store_true", help="replace OUT.onnx if it exists")
    args = ap.parse_args(argv)
    if args.onnx.is_dir():
        ap.error(f"--onnx {args.onnx} is a directory; give a file name such as {args.onnx / 'policy.onnx'}")
    if args.onnx.exists() and not args.overwrite:
        ap.error(f"--onnx {args.onnx} exists; pass --overwrite to replace it")
    try:
        header, _ = checkpoint.read_raw(args.policy)
    except (OSError, ValueError) as e:
        ap.error(str(e))
    try:
        onnx_export.export(args.policy, args.onnx)
    except (ImportError, OSError) as e:
        ap.error(f"could not write {args.onnx}: {e}" if isinstance(e, OSError) else str(e))
    spec = header["spec"]
    n_anchors = len(checkpoint.anchor_array(spec))
    print(
        f"wrote {args.onnx}: ranges (B, {n_anchors} × {spec['history']}) m → action (B, 2); "
        f"v_max {spec['v_max']} m/s, ω_max {spec['omega_max']} rad/s, t_s {spec['t_s']} s"
    )
    print(f"spec: {json.dumps({k: spec[k] for k in ('anchors', 'history', 't_s', 'v_max', 'omega_max')})}")
    diff = compare(args.onnx, args.policy)
    if diff is None:
        print("onnxruntime not installed: model not run (pip install -e '.[deploy]')")
    else:
        print(f"ONNX Runtime vs the numpy policy, 1,024 random inputs: max |Δaction| = {diff:.2e}")
    return args.onnx


if __name__ == "__main__":
    main()
