"""The package's import graph: no cycle between modules, no private name across modules.

Every module of ``src/bipanto`` is parsed (not imported); module-level imports
(outside ``if TYPE_CHECKING:``) are the edges of the graph searched for
cycles; imports inside functions (lazy imports) are allowed to close a loop
but, like all imports, may not name another module's private (``_x``) name.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "bipanto"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    """Absolute name of the module a ``from ... import`` reads from."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not _is_package(module):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(module: str):
    """``(target module, imported names, module level?)`` of every import in ``module``."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if _type_checking(child):
                continue
            inner = top and not isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)
            )
            if isinstance(child, ast.Import):
                out.extend((a.name, [], inner) for a in child.names if a.name.startswith("bipanto"))
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, child)
                if target.startswith("bipanto"):
                    names = [a.name for a in child.names]
                    subs = [n for n in names if f"{target}.{n}" in MODULES]
                    out.extend((f"{target}.{n}", [], inner) for n in subs)
                    rest = [n for n in names if n not in subs]
                    if rest or not subs:
                        out.append((target, rest, inner))
            visit(child, inner)

    visit(tree, True)
    return out


def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _, top in _imports(m) if top and t in MODULES and t != m} for m in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _without_packages(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Edges into a package ``__init__`` from its own submodules are not followed: a
    package re-exporting its modules is not a cycle between modules."""
    return {
        m: {t for t in ts if not (_is_package(t) and m.startswith(t + "."))}
        for m, ts in graph.items()
    }


def test_the_walker_finds_the_modules_and_their_imports() -> None:
    assert "bipanto.identification.evaluator" in MODULES and "bipanto.cli" in MODULES
    g = _graph()
    assert "bipanto.identification.cost" in g["bipanto.identification.evaluator"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_between_modules() -> None:
    cycles = _cycles(_without_packages(_graph()))
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_module_imports_a_private_name_of_another() -> None:
    bad = [
        f"{m} imports {n} from {t}"
        for m in MODULES
        for t, names, _ in _imports(m)
        for n in names
        if n.startswith("_") and not n.startswith("__") and t != m
    ]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("layer", ["bipanto.io"])
def test_io_is_a_base_layer(layer: str) -> None:
    """``io`` imports no ``plotting``, ``cli``, ``solver``, ``identification`` or ``diagnosis``."""
    banned = ("plotting", "cli", "solver", "identification", "diagnosis")
    bad = [
        f"{m} -> {t}"
        for m in MODULES
        if m.startswith(layer)
        for t, _, _ in _imports(m)
        if any(t.startswith(f"bipanto.{b}") for b in banned)
    ]
    assert not bad, bad


@pytest.mark.parametrize("layer", ["bipanto.identification", "bipanto.diagnosis"])
def test_the_analysis_layers_do_not_import_the_data_generators(layer: str) -> None:
    """Fits and diagnoses never depend on how synthetic data were made (``bipanto.synthetic``)."""
    bad = [
        f"{m} -> {t}"
        for m in MODULES
        if m.startswith(layer)
        for t, _, _ in _imports(m)
        if t.startswith("bipanto.synthetic")
    ]
    assert not bad, bad
