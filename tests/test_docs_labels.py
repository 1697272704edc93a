"""The paper's label index of the docs: complete, resolvable, and equal to the tex's labels."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# CI keeps a copy of shared/ beside the clone; a worktree may sit one level deeper
_TEXS = [
    base / "shared" / "paper" / "IFAC_Attack_Review_Final_Submission.tex"
    for base in (ROOT.parent, ROOT.parent.parent)
]
TEX = next((t for t in _TEXS if t.is_file()), _TEXS[0])


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


pl = _load("paper_labels")


def test_every_label_has_a_resolvable_entry():
    assert pl.check(ROOT) == []


def test_check_catches_missing_and_bad_entries(monkeypatch):
    labels = dict(pl.LABELS)
    del labels["eq1"]
    labels["eq2"] = {**labels["eq2"], "code": ["dosctl.no_such_function"]}
    labels["eq4"] = {**labels["eq4"], "tests": ["tests/test_design.py::test_no_such_test"]}
    labels["nolabel"] = labels["eq5"]
    monkeypatch.setattr(pl, "LABELS", labels)
    problems = "\n".join(pl.check(ROOT))
    assert "'eq1' of the paper has no entry" in problems
    assert "dosctl.no_such_function" in problems
    assert "test_no_such_test" in problems
    assert "'nolabel' is not a label of the paper" in problems


def test_extract_labels_marks_commented_ones():
    tex = "a \\label{x}\n%\\label{y}\n\\label{z} % \\label{x} \\label{w}\n100\\% \\label{v}\n"
    assert pl.extract_labels(tex) == [
        ("x", "active"), ("y", "commented"), ("z", "active"), ("w", "commented"), ("v", "active")
    ]


@pytest.mark.skipif(not TEX.is_file(), reason="the paper's tex is not beside the clone")
def test_committed_label_list_equals_the_tex():
    assert pl.read_label_list() == pl.extract_labels(TEX.read_text(encoding="utf-8"))
