"""Module groups of the repository and which group may import which (single source).

Used by the architecture page and enforced by ``tests/test_docs_architecture.py``, which parses
every module's imports with :mod:`ast` (function-level imports included).
"""

from __future__ import annotations

import ast
from pathlib import Path

__all__ = ["ALLOWED", "GROUPS", "SURFACE", "group_of", "imports_of", "violations"]

#: Top-level modules of ``dosctl/`` that face the user and may import every group of dosctl:
#: the package's namespace, the command line and ``dosctl analyse``.
SURFACE = ("dosctl/__init__.py", "dosctl/cli.py", "dosctl/analyse.py")

#: group -> (what it is, the path prefixes it covers: a folder with everything below it, or a
#: single file).  The folders are the layers: the model, then the monitors and the solver, the
#: loop, the infrastructure, the attacker, and above them studies, paper and the surface.
GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "surface": ("user-facing entry points: namespace, CLI, analyse", SURFACE),
    "base": ("errors, argument validation, memory checks, signals, the attack registry, "
             "version", ("dosctl/*.py",)),
    "model": ("plant, channel, protocols, the operator's design, random plants",
              ("dosctl/model/",)),
    "boxqp": ("the certified global box-QP solver", ("dosctl/boxqp/",)),
    "monitors": ("the detection region, delivery monitors (the paper's running mean and the "
                 "monitors beside it), exact alarm probabilities, Monte Carlo intervals, "
                 "calibration", ("dosctl/monitors/",)),
    "loop": ("the closed loop: Monte Carlo and exact moments", ("dosctl/loop/",)),
    "infra": ("config files, sweeps, atomic output, tables", ("dosctl/infra/",)),
    "attacks": ("the attacker: one problem, one result; IID, non-stationary, alarm-budget "
                "families, cost increase", ("dosctl/attacks/",)),
    "studies": ("studies beyond the paper (sweeps over plants, regimes, memory)",
                ("dosctl/studies/",)),
    "plot": ("figures of a design under attack (matplotlib imported on call)",
             ("dosctl/plot.py",)),
    "paper": ("the paper itself: reproduction of Section VII, errata, fixtures",
              ("dosctl/paper/",)),
    "benchmarks": ("timings against baselines (not in the wheel)", ("benchmarks/",)),
    "tools": ("repository maintenance (README blocks; not in the wheel)", ("tools/",)),
}

_DOSCTL = ("surface", "base", "model", "boxqp", "monitors", "loop", "infra", "attacks",
           "studies", "plot", "paper")

#: group -> the groups its modules may import (besides third-party packages).
ALLOWED: dict[str, frozenset[str]] = {
    "surface": frozenset(_DOSCTL),
    "base": frozenset({"base"}),
    "model": frozenset({"base", "model"}),
    "boxqp": frozenset({"base", "boxqp"}),
    "monitors": frozenset({"base", "model", "monitors"}),
    # the closed loop runs the operator's monitor; named attacks come through base's registry
    "loop": frozenset({"base", "model", "monitors", "loop"}),
    # the config builds plants, designs and regions; sweeps and output are standard library
    "infra": frozenset({"base", "model", "monitors", "infra"}),
    "attacks": frozenset({"base", "model", "boxqp", "monitors", "loop", "infra", "attacks"}),
    "studies": frozenset({"base", "model", "boxqp", "monitors", "loop", "infra", "attacks",
                          "studies"}),
    "plot": frozenset({"base", "model", "boxqp", "monitors", "loop", "infra", "attacks",
                       "plot"}),
    "paper": frozenset({"base", "model", "boxqp", "monitors", "loop", "infra", "attacks",
                        "plot", "paper"}),
    "benchmarks": frozenset({*_DOSCTL, "benchmarks"}),
    "tools": frozenset({*_DOSCTL, "tools"}),
}


def group_of(relpath: str) -> str | None:
    """The group of a repository path such as ``dosctl/attacks/iid.py`` (``None``: none)."""
    if relpath in SURFACE:
        return "surface"
    for name in ("model", "boxqp", "monitors", "loop", "infra", "plot", "attacks", "studies",
                 "paper", "benchmarks", "tools"):
        for prefix in GROUPS[name][1]:
            if relpath == prefix or (prefix.endswith("/") and relpath.startswith(prefix)):
                return name
    if relpath.startswith("dosctl/") and relpath.count("/") == 1:
        return "base"
    return None


def _module_path(module: str, root: Path) -> str | None:
    parts = module.split(".")
    if parts[0] not in ("dosctl", "benchmarks", "tools"):
        return None
    for i in range(len(parts), 0, -1):
        base = root.joinpath(*parts[:i])
        if (base / "__init__.py").is_file():
            return (base / "__init__.py").relative_to(root).as_posix()
        if base.with_suffix(".py").is_file():
            return base.with_suffix(".py").relative_to(root).as_posix()
    return None


def imports_of(path: Path, root: Path) -> list[tuple[int, str]]:
    """``(line, imported repository path)`` of every import of the repository's own modules."""
    rel = path.relative_to(root)
    package = list(rel.parent.parts)
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for name in names:
            target = _module_path(name, root)
            if target is not None:
                out.append((node.lineno, target))
    return out


def violations(root: Path) -> list[str]:
    """Every import that breaks :data:`ALLOWED`, as ``file:line: group -> group (target)``."""
    bad: list[str] = []
    files = [p for d in ("dosctl", "benchmarks", "tools") for p in (root / d).rglob("*.py")]
    for path in sorted(files):
        src = group_of(path.relative_to(root).as_posix())
        if src is None:
            continue
        for line, target in imports_of(path, root):
            dst = group_of(target)
            msg = f"{path.relative_to(root)}:{line}: {src} -> {dst} ({target})"
            if dst is not None and dst not in ALLOWED[src] and msg not in bad:
                bad.append(msg)
    return bad
