"""The import rules between module groups (docs/import_rules.py), enforced by parsing imports."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_spec = importlib.util.spec_from_file_location("import_rules", ROOT / "docs" / "import_rules.py")
ir = importlib.util.module_from_spec(_spec)
sys.modules["import_rules"] = ir
_spec.loader.exec_module(ir)


def test_no_import_breaks_the_rules():
    assert ir.violations(ROOT) == []


def test_every_module_has_a_group():
    files = [p for d in ("dosctl", "benchmarks", "tools") for p in (ROOT / d).rglob("*.py")]
    assert files
    assert [p for p in files if ir.group_of(p.relative_to(ROOT).as_posix()) is None] == []


def test_groups_of_known_modules():
    assert ir.group_of("dosctl/model/design.py") == "model"
    assert ir.group_of("dosctl/loop/closedloop.py") == "loop"
    assert ir.group_of("dosctl/monitors/region.py") == "monitors"
    assert ir.group_of("dosctl/infra/config.py") == "infra"
    assert ir.group_of("dosctl/_validate.py") == "base"
    assert ir.group_of("dosctl/__init__.py") == "surface"
    assert ir.group_of("dosctl/boxqp/solve.py") == "boxqp"
    assert ir.group_of("dosctl/attacks/iid.py") == "attacks"
    assert ir.group_of("dosctl/studies/__init__.py") == "studies"
    assert ir.group_of("dosctl/paper/errata.py") == "paper"
    assert ir.group_of("benchmarks/bench.py") == "benchmarks"
    assert ir.group_of("tools/readme.py") == "tools"


def test_core_never_imports_attacks_studies_paper_and_dosctl_never_benchmarks_tools():
    # the layers below the attacker (the former "core" group: base, model, monitors, loop,
    # infra, and the solver) never import the attacker or what sits above it
    for src in ("base", "model", "boxqp", "monitors", "loop", "infra"):
        assert not ir.ALLOWED[src] & {"attacks", "studies", "paper", "plot", "surface"}
    assert ir.ALLOWED["base"] == {"base"} and ir.ALLOWED["model"] == {"base", "model"}
    for src in ("surface", "base", "model", "boxqp", "monitors", "loop", "infra", "attacks",
                "studies", "plot", "paper"):
        assert not ir.ALLOWED[src] & {"benchmarks", "tools"}
    assert "paper" not in ir.ALLOWED["studies"] and "studies" not in ir.ALLOWED["paper"]


def test_a_bad_import_is_found(tmp_path):
    (tmp_path / "dosctl" / "attacks").mkdir(parents=True)
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "tools").mkdir()
    (tmp_path / "dosctl" / "__init__.py").write_text("")
    (tmp_path / "dosctl" / "attacks" / "__init__.py").write_text("")
    (tmp_path / "dosctl" / "attacks" / "iid.py").write_text("X = 1\n")
    (tmp_path / "dosctl" / "model").mkdir()
    (tmp_path / "dosctl" / "model" / "__init__.py").write_text("")
    (tmp_path / "dosctl" / "model" / "design.py").write_text(
        "def f():\n    from ..attacks.iid import X\n    return X\n"
    )
    (tmp_path / "dosctl" / "model" / "plant.py").write_text("import benchmarks.bench\n")
    (tmp_path / "benchmarks" / "__init__.py").write_text("")
    (tmp_path / "benchmarks" / "bench.py").write_text("import dosctl.model.design\n")
    bad = ir.violations(tmp_path)
    assert bad == [
        "dosctl/model/design.py:2: model -> attacks (dosctl/attacks/iid.py)",
        "dosctl/model/plant.py:1: model -> benchmarks (benchmarks/bench.py)",
    ]
