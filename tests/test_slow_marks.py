"""The ``slow`` marks of tests/conftest.py name files and tests that exist, and are applied."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import SLOW_FILES, SLOW_TESTS, _is_slow

ROOT = Path(__file__).resolve().parents[1]


def _functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}


def test_every_slow_file_exists():
    assert [f for f in sorted(SLOW_FILES) if not (ROOT / f).is_file()] == []


def test_every_slow_test_exists():
    missing = []
    for nodeid in sorted(SLOW_TESTS):
        path, name = nodeid.split("::")
        if not (ROOT / path).is_file() or name not in _functions(ROOT / path):
            missing.append(nodeid)
    assert missing == [], "slow tests listed in tests/conftest.py that no longer exist"


def test_slow_is_registered_and_applied(pytestconfig: pytest.Config, request: pytest.FixtureRequest):
    assert any(m.startswith("slow:") for m in pytestconfig.getini("markers"))
    assert request.node.get_closest_marker("slow") is None

    class _Item:
        def __init__(self, nodeid: str) -> None:
            self.nodeid = nodeid

    assert _is_slow(_Item("notebooks/01_plant_model_and_gates.ipynb::Cell 3"))  # type: ignore[arg-type]
    assert _is_slow(_Item(next(iter(SLOW_FILES)) + "::test_any"))  # type: ignore[arg-type]
    assert _is_slow(_Item(next(iter(SLOW_TESTS)) + "[case-1]"))  # type: ignore[arg-type]
    assert not _is_slow(_Item("tests/test_slow_marks.py::test_every_slow_file_exists"))  # type: ignore[arg-type]
