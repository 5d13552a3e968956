"""The package's layering, read from the code's imports (``ast``): each layer imports only the
layers above it (a concept folder's files each from their own layer), only ``learning`` imports
brax/flax/optax, every module that says it imports numpy only (all of ``deploy`` must) reaches no
JAX, no function-local import of a jaxuwb module hides a circle, and there is no circle at all."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.helpers import run_python

ROOT = Path(__file__).resolve().parents[1] / "jaxuwb"
#: top to bottom: a module may import its own layer and the layers before it
LAYERS = (
    "plumbing",
    "geometry",
    "sensing",
    "estimation",
    "sim",
    "deploy",
    "control",
    "learning",
    "assessment",
    "commands",
)
PLUMBING = {"_checks", "configio", "fileio", "hosts", "registry", "tables", "tuned"}
#: concept folders: one idea in one folder whose files sit in different layers (docs/design.md)
CONCEPTS = {
    "safety": {
        "__init__": "plumbing",  # its docstring alone: importing a file of it imports nothing else
        "barrier": "deploy",
        "monitor": "deploy",
        "shielding": "control",
        "tuning": "assessment",
    },
}
#: the phrase by which a module promises the robot's path: it, and all it imports, runs without JAX
NUMPY_ONLY = "This module imports numpy only"
TRAINING_STACK = ("brax", "flax", "optax", "mujoco")


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = path
    return out


MODULES = _modules()


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] == "__main__":
        return "face"
    if parts[1] in PLUMBING:
        return "plumbing"
    if parts[1] in CONCEPTS:
        files = CONCEPTS[parts[1]]
        assert len(parts) == 2 or parts[2] in files, f"{module}: name its layer in CONCEPTS"
        return files["__init__" if len(parts) == 2 else parts[2]]
    assert parts[1] in LAYERS, f"{module} is in no layer"
    return parts[1]


def _imports(path: Path, source: str | None = None) -> list[tuple[str, bool, int]]:
    """(imported module, at module level?, line) for every import statement in a file that runs
    (``if TYPE_CHECKING:`` blocks are for type checkers only and are skipped)."""
    tree = ast.parse(path.read_text() if source is None else source)
    out = []
    module_level = {id(n) for n in tree.body}
    typing_only = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.dump(node.test):
            typing_only |= {id(n) for n in ast.walk(node)}
        elif isinstance(node, (ast.If, ast.Try)):  # a guarded import at module level still runs at import
            module_level |= {id(n) for n in ast.walk(node)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in module_level, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.module or node.level):
            base = node.module or ""
            if node.level:  # `from . import x`, `from ..y import z`: resolved against this file's package
                package = list(path.relative_to(ROOT.parent).with_suffix("").parts)[:-1]
                base = ".".join(package[: len(package) - (node.level - 1)] + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names]
            # `from jaxuwb.x import y`: y may be a module or a name; count the deepest module that exists
            for full in names:
                target = full if full in MODULES else base
                out.append((target, id(node) in module_level, node.lineno))
    return out


def _jaxuwb_edges() -> dict[str, set[str]]:
    return {
        m: {t for t, top, _ in _imports(p) if top and t.startswith("jaxuwb") and t in MODULES and t != m}
        for m, p in MODULES.items()
    }


def test_every_module_is_in_a_layer():
    for m in MODULES:
        layer(m)


def test_no_import_runs_up_a_layer():
    bad = []
    for m, path in MODULES.items():
        if layer(m) == "face":
            continue
        for target, _, line in _imports(path):
            if target.startswith("jaxuwb") and target in MODULES and layer(target) != "face":
                if LAYERS.index(layer(target)) > LAYERS.index(layer(m)):
                    bad.append(
                        f"{path.relative_to(ROOT.parent)}:{line} ({layer(m)}) imports {target} ({layer(target)})"
                    )
    assert not bad, "\n".join(bad)


def test_plumbing_imports_no_other_jaxuwb_module():
    for m, path in MODULES.items():
        if layer(m) == "plumbing":
            assert not [t for t, _, _ in _imports(path) if t.startswith("jaxuwb")], m


def test_only_learning_imports_the_training_stack():
    bad = [
        f"{m}:{line} imports {t}"
        for m, path in MODULES.items()
        if layer(m) != "learning"
        for t, _, line in _imports(path)
        if t.split(".")[0] in TRAINING_STACK
    ]
    assert not bad, bad


def test_no_function_local_import_of_a_jaxuwb_module():
    bad = [
        f"{path.relative_to(ROOT.parent)}:{line} imports {t} inside a function"
        for m, path in MODULES.items()
        for t, top, line in _imports(path)
        if not top and t.startswith("jaxuwb")
    ]
    assert not bad, bad


def test_no_import_circle():
    edges = _jaxuwb_edges()
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                pytest.fail("import circle: " + " → ".join(stack[stack.index(t) :] + [t]))
            if t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in edges:
        if m not in state:
            visit(m, [m])


def _numpy_only() -> set[str]:
    said = {m: (ast.get_docstring(ast.parse(p.read_text())) or "").lower() for m, p in MODULES.items()}
    return {m for m, doc in said.items() if NUMPY_ONLY.lower() in " ".join(doc.split())}


def test_the_robots_path_needs_no_jax():
    """A per-file rule: every module that says it imports numpy only — and every module of
    ``deploy``, which must say so — reaches no JAX (or training stack) at import time."""
    promised = _numpy_only()
    unsaid = sorted(m for m in MODULES if layer(m) == "deploy" and m not in promised)
    assert not unsaid, f"deploy modules must say {NUMPY_ONLY!r}: {unsaid}"
    edges = _jaxuwb_edges()
    bad = []
    for start in sorted(promised):
        reach, todo = {start}, [start]
        while todo:
            for t in edges[todo.pop()]:
                if t not in reach:
                    reach.add(t)
                    todo.append(t)
        bad += [
            f"{start} says it imports numpy only, but {m} imports {t}"
            for m in sorted(reach)
            for t, top, _ in _imports(MODULES[m])
            if top and t.split(".")[0] in ("jax", "jaxlib", *TRAINING_STACK)
        ]
    assert not bad, bad
    for m in ("jaxuwb.safety.barrier", "jaxuwb.safety.monitor", "jaxuwb.estimation.tracking.robot"):
        assert m in promised, m  # the robot runs these


def test_largest_module_is_at_most_400_lines():
    sizes = {m: len(p.read_text().splitlines()) for m, p in MODULES.items()}
    assert max(sizes.values()) <= 400, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]


def test_core_import_does_not_pull_training_stack():
    """At run time too: the core, the controllers and the evaluation load without brax/flax/optax."""
    code = (
        "import sys, jaxuwb as ju; from jaxuwb import evaluation, policy; ju.gdop([1.0, 0.0], ju.anchors.IS); "
        "evaluation.controller('GEO-IS'); bad = [m for m in ('brax', 'flax', 'optax') if m in sys.modules]; "
        "assert not bad, bad"
    )
    r = run_python("-c", code)
    assert r.returncode == 0, r.stderr


def test_every_module_has_its_test_file():
    """``jaxuwb/<layer>/<name>.py`` is tested in ``tests/<layer>/test_<name>.py`` (a leading underscore
    dropped), a top-level module in ``tests/test_<name>.py``."""
    tests = ROOT.parent / "tests"
    missing = []
    for module, path in MODULES.items():
        if path.name in ("__init__.py", "__main__.py"):
            continue
        parts = module.split(".")[1:]
        where = tests.joinpath(*parts[:-1], f"test_{parts[-1].lstrip('_')}.py")
        if not where.is_file():
            missing.append(f"{module} → {where.relative_to(ROOT.parent)}")
    assert not missing, missing


def _providers(path: Path) -> list[tuple[str, int]]:
    """(provider module, line) for every ``Registry(..., providers=(...))`` in a file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Registry":
            for kw in node.keywords:
                if kw.arg == "providers":
                    out += [(e.value, node.lineno) for e in kw.value.elts]
    return out


def test_registry_providers_are_modules_no_higher_than_their_registry():
    """A registry's providers are imported on its first lookup: each must exist and sit in the
    registry's layer or below, as an import there would."""
    found = 0
    for m, path in MODULES.items():
        for provider, line in _providers(path):
            found += 1
            assert provider in MODULES, f"{path}:{line}: no module {provider}"
            assert LAYERS.index(layer(provider)) <= LAYERS.index(layer(m)), f"{path}:{line}: {provider}"
    assert found == 5  # methods' three, estimators' two


def test_relative_imports_are_resolved():
    source = "from . import gdop\nfrom .anchors import LAYOUTS\n"
    path = ROOT / "geometry" / "loss.py"
    assert [t for t, _, _ in _imports(path, source)] == ["jaxuwb.geometry.gdop", "jaxuwb.geometry.anchors"]


def test_no_code_or_test_reads_the_results_or_the_guides():
    """``results/`` and ``docs/`` are outputs and prose: no module of the library, the commands or
    the tests names them in a string that code uses (docstrings aside), except the test that runs
    the guides' code blocks."""
    repo = ROOT.parent
    files = [*sorted((repo / "jaxuwb").rglob("*.py"))]
    files += [*sorted((repo / "experiments").rglob("*.py")), *sorted((repo / "studies").rglob("*.py"))]
    files += [p for p in sorted((repo / "tests").rglob("*.py")) if p.name not in ("test_docs.py", "test_layers.py")]
    bad = []
    for path in files:
        tree = ast.parse(path.read_text())
        docs = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
            and n.body
            and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)
        }
        joined = {  # `ROOT / "docs"`: a folder named in a path join
            id(n.right) for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                text = node.value.strip()
                if text.startswith(("docs/", "results/")) or (id(node) in joined and text in ("docs", "results")):
                    bad.append(f"{path.relative_to(repo)}:{node.lineno}: {text[:60]!r}")
    assert not bad, bad
