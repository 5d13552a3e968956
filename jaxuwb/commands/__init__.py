"""The ``jaxuwb`` command: one installed entry point with a subcommand per user command.

    jaxuwb train [--smoke] [--preset …] [--seeds …] [--out DIR]
    jaxuwb campaign | evaluate | export | realtime | layout | fit-ranging | gdop-maps | safety …
    jaxuwb <command> --help

Each subcommand is a module here (``jaxuwb train`` is :mod:`jaxuwb.commands.train`), and a
checkout runs the same code as ``python -m experiments.<name>``. Every command uses JAX's
persistent compilation cache, keyed to this machine (:mod:`jaxuwb.commands._cache`;
``JAXUWB_COMPILE_CACHE=off`` turns it off): it is enabled here, before any command imports JAX.
This module imports no JAX.
"""

from __future__ import annotations

import importlib
import sys

from jaxuwb.commands import _cache, _cli

_cache.enable()

#: subcommand → (module, one line of what it does)
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("train", "train a policy (SAC, PPO or APG): run directory, checkpoint, curves, summary"),
    "campaign": ("campaign", "the evaluation campaign: every method × scenario × distance, tables and figures"),
    "evaluate": ("evaluate", "score one method or checkpoint on one scenario and distance"),
    "export": ("export", "export a checkpoint to ONNX"),
    "realtime": ("realtime", "run a policy in a 10 Hz loop on logged or simulated ranges (no JAX)"),
    "layout": ("layout", "design where to mount N anchors, by gradient; writes a robot file"),
    "fit-ranging": ("fit_ranging", "fit the realistic ranging model to a log of ranges"),
    "gdop-maps": ("gdop_maps", "GDOP and loss maps, Monte-Carlo against analytic"),
    "safety": ("safety", "the safety table: collisions with and without the safety layer"),
}


def usage() -> str:
    """The ``jaxuwb`` usage text: the subcommands and what each does."""
    width = max(map(len, COMMANDS))
    lines = ["usage: jaxuwb <command> [options]   (jaxuwb <command> --help for its options)", "", "commands:"]
    lines += [f"  {name:<{width}}  {what}" for name, (_, what) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None):
    """Run ``jaxuwb <command> …`` (``argv`` defaults to the process's arguments); an unknown or
    missing command prints the usage and exits 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        raise SystemExit(0 if argv else 2)
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"jaxuwb: unknown command {name!r}; valid: {', '.join(COMMANDS)}\n\n{usage()}", file=sys.stderr)
        raise SystemExit(2)
    module = importlib.import_module(f"jaxuwb.commands.{COMMANDS[name][0]}")
    before, _cli.PROG = _cli.PROG, f"jaxuwb {name}"  # the command's usage names the installed program
    try:
        return module.main(rest)
    finally:
        _cli.PROG = before


def console() -> int:
    """The installed ``jaxuwb`` script: :func:`main` on the process's arguments, exit status 0 when it
    returns (a command's result — a run directory, a cell — is for callers of :func:`main`)."""
    main()
    return 0
