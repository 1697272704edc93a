"""No import cycle between dosctl's modules, hidden ones (imports inside functions) included.

Every ``import`` and ``from ... import`` anywhere in a module (top level, functions,
``TYPE_CHECKING`` blocks) is an edge to the module it loads: ``from a.b import c`` loads
``a/b/c.py`` when that is a module, else ``a/b``; loading ``a/b/c.py`` also runs the
``__init__.py`` of ``a/b`` (an edge too).  The one exception is a module's edge to the
``__init__.py`` of a package that contains it: that package is already being imported when
the module runs (a package and its own submodules).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "dosctl"


def _module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_of(p): p for p in sorted(PKG.rglob("*.py"))}


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    """The deepest module of ``known`` that ``name`` (dotted) loads."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        cand = ".".join(parts[:i])
        if cand in known:
            return cand
    return None


def _imported(path: Path, module: str, known: dict[str, Path]) -> set[str]:
    """Every dosctl module loaded by an import anywhere in ``path``."""
    is_pkg = path.name == "__init__.py"
    package = module.split(".") if is_pkg else module.split(".")[:-1]
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names += [f"{mod}.{a.name}" for a in node.names]
    out: set[str] = set()
    for name in names:
        target = _resolve(name, known)
        if target is None:
            continue
        # loading a.b.c runs a/__init__.py and a/b/__init__.py first
        parts = target.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))
    own_packages = {".".join(package[:i]) for i in range(1, len(package) + 1)}
    return {t for t in out if t != module and t not in own_packages and t in known}


def _graph() -> dict[str, set[str]]:
    known = _modules()
    return {m: _imported(p, m, known) for m, p in known.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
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
            visit(v)
    return out


def test_the_graph_sees_function_level_imports():
    graph = _graph()
    # lagrangian imports repair at the top; the repair imports the envelope module
    assert "dosctl.boxqp.repair" in graph["dosctl.boxqp.lagrangian"]
    assert "dosctl.boxqp.envelope" in graph["dosctl.boxqp.repair"]
    # a function-level import counts: the CLI loads the reproduction inside its command
    assert "dosctl.paper.reproduce" in graph["dosctl.cli"]
    # loading a submodule runs its package's __init__ (an edge), but not one's own package's
    assert "dosctl.paper" in graph["dosctl.cli"]
    assert "dosctl" not in graph["dosctl._validate"]
    assert "dosctl.infra" not in graph["dosctl.infra.sweep"]
    assert "dosctl.boxqp" not in graph["dosctl.boxqp.repair"]


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    assert _cycles(_graph()) == []
