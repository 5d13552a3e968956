"""Every code block of the README and of ``docs/`` runs, so none can rot.

Python blocks are executed, each page's blocks in order in one namespace (a later block may use
an earlier one's names), from the repository root. Shell blocks and inline commands are long jobs
(a training run, a campaign), so each ``python -m experiments.…`` / ``studies.…`` / ``benchmarks.…``
command in them is checked against the entry point's own argument parser: the module imports, and the command line
parses (flags, choices and types as the user would type them).
"""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
from pathlib import Path

import pytest

from jaxuwb import commands as jaxuwb_commands

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(page: Path, lang: str) -> list[tuple[int, str]]:
    text = page.read_text()
    return [(text[: m.start()].count("\n") + 1, m.group(2)) for m in FENCE.finditer(text) if m.group(1) == lang]


#: an inline command with one of these is a synopsis (``--out DIR``, ``[--seed S | --seeds S …]``), not a command
SYNOPSIS = re.compile(r"[\[\]|…<>]|\b(DIR|FILE|NAME|OUT|N|S)\b")


def _inline(page: Path) -> list[tuple[int, str]]:
    text = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), page.read_text())
    return [
        (text[: m.start()].count("\n") + 1, m.group(1))
        for m in re.finditer(r"`(python -m (?:experiments\.|studies\.|benchmarks\.|jaxuwb )[^`]+)`", text)
        if not SYNOPSIS.search(m.group(1))
    ]


def commands(page: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, argv) for every entry-point command in the page's shell blocks and inline code."""
    out = []
    for line, code in blocks(page, "bash") + _inline(page):
        for cmd in code.replace("\\\n", " ").splitlines():
            for part in cmd.split("&&"):
                words = shlex.split(part.split("#")[0])
                if "-m" in words:
                    i = words.index("-m")
                    if words[i + 1].startswith(("experiments.", "studies.", "benchmarks.")):
                        out.append((line, words[i + 1], words[i + 2 :]))
                    elif words[i + 1] == "jaxuwb" and len(words) > i + 2:  # python -m jaxuwb <command> …
                        module = jaxuwb_commands.COMMANDS[words[i + 2]][0]
                        out.append((line, f"jaxuwb.commands.{module}", words[i + 3 :]))
    return out


def _id(page: Path) -> str:
    return str(page.relative_to(REPO))


def test_the_pages_have_code_to_check():
    assert sum(len(blocks(p, "python")) for p in PAGES) >= 8
    assert sum(len(commands(p)) for p in PAGES) >= 10


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p, "python")], ids=_id)
def test_python_blocks_run(page, monkeypatch, capsys):
    monkeypatch.chdir(REPO)
    namespace: dict = {"__name__": "__docs__"}
    for line, code in blocks(page, "python"):
        exec(compile(code, f"{_id(page)}:{line}", "exec"), namespace)


class _Parsed(Exception):
    pass


#: packages of the ``[bench]`` extra, which the test install does not have
BENCH_ONLY = ("gymnasium", "stable_baselines3", "torch")
COMMANDS = [(page, *c) for page in PAGES for c in commands(page)]


@pytest.mark.parametrize(
    "page, line, module, argv", COMMANDS, ids=[f"{_id(p)}:{line}:{m}" for p, line, m, _ in COMMANDS]
)
def test_commands_parse(page, line, module, argv, monkeypatch):
    parse = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        parse(self, args, namespace)  # exits (SystemExit 2) on a bad command line
        raise _Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    try:
        main = importlib.import_module(module).main
    except ModuleNotFoundError as e:
        if e.name and e.name.split(".")[0] in BENCH_ONLY:
            pytest.skip(f"python -m {module} needs the [bench] extra ({e.name})")
        raise
    try:
        main(argv)
    except _Parsed:
        return
    except SystemExit as e:
        pytest.fail(f"{_id(page)}:{line}: python -m {module} {shlex.join(argv)} does not parse ({e})")
    pytest.fail(f"{_id(page)}:{line}: python -m {module} never parsed its arguments")
