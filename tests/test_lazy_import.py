"""``import dosctl`` is cheap: public names are imported on first access (PEP 562).

Every check of what an import loads runs in a fresh interpreter: the test process has long
imported everything.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import dosctl

ROOT = Path(__file__).resolve().parents[1]

#: Heavy third-party modules that ``import dosctl`` must not load.
HEAVY = ("control", "pandas", "scipy.stats", "matplotlib")


def _fresh(code: str) -> object:
    """Run ``code`` in a fresh interpreter from the repository root; its last stdout line, JSON."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loaded_after(statement: str) -> list[str]:
    return _fresh(
        f"""
        import json, sys
        {statement}
        print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))
        """
    )


def test_the_fresh_interpreter_imports_this_checkout():
    assert _fresh("import dosctl, json; print(json.dumps(dosctl.__file__))") == str(
        ROOT / "dosctl" / "__init__.py"
    )


def test_import_dosctl_loads_no_heavy_module():
    assert _loaded_after("import dosctl") == []


def test_import_of_the_boxqp_solver_loads_neither_control_nor_pandas():
    loaded = _loaded_after("import dosctl.boxqp")
    assert "control" not in loaded and "pandas" not in loaded


def test_import_of_the_errors_and_the_monitors_loads_no_heavy_module():
    assert _loaded_after("import dosctl.errors") == []
    assert _loaded_after("import dosctl.monitors") == []


def test_first_use_imports_the_name_and_what_it_needs():
    assert "control" in _loaded_after("import dosctl; dosctl.NetworkedPlant")


def test_cli_help_loads_no_heavy_module():
    # the console script ``dosctl`` (pyproject [project.scripts]) is dosctl.cli:main
    out = _fresh(
        f"""
        import contextlib, io, json, sys
        from dosctl.cli import main
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            try:
                main(["--help"])
            except SystemExit as e:
                code = e.code
        print(json.dumps([code, buf.getvalue(), [m for m in sys.modules if m in {HEAVY!r}]]))
        """
    )
    code, text, loaded = out
    assert code == 0 and text.startswith("usage: dosctl")
    assert loaded == []


def test_every_public_name_resolves_lazily_to_the_object_of_its_defining_module():
    bad = _fresh(
        """
        import importlib, json
        import dosctl
        bad = []
        for name in dosctl.__all__:
            lazy = name not in vars(dosctl)
            obj = getattr(dosctl, name)
            if lazy and vars(dosctl).get(name) is not obj:
                bad.append([name, "not cached"])
            if lazy and name not in dosctl._LAZY:
                bad.append([name, "not in the table"])
            home = importlib.import_module(obj.__module__)
            if getattr(home, obj.__qualname__) is not obj:
                bad.append([name, "not the defining module's object"])
            if lazy:
                mod = importlib.import_module("dosctl." + dosctl._LAZY[name])
                if getattr(mod, name) is not obj:
                    bad.append([name, "not the table's module's object"])
        print(json.dumps(bad))
        """
    )
    assert bad == []


def test_the_table_holds_exactly_the_lazy_public_names_and_the_plot_submodule():
    eager = {n for n in dosctl.__all__ if n not in dosctl._LAZY}
    assert set(dosctl._LAZY) - set(dosctl.__all__) == {"plot"}
    # eager: the error classes (light) and sweep (its name is also its submodule's)
    assert eager == set(dosctl.errors.__all__) | {"sweep"}


def test_the_type_checking_imports_are_the_table():
    # mypy and IDEs read the imports under TYPE_CHECKING; at run time the table is used
    tree = ast.parse((ROOT / "dosctl" / "__init__.py").read_text(encoding="utf-8"))
    blocks = [n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test)
              and not isinstance(n.test, ast.UnaryOp)]
    assert len(blocks) == 1
    seen = {}
    for node in blocks[0].body:
        assert isinstance(node, ast.ImportFrom) and node.level == 1
        for alias in node.names:
            seen[alias.asname or alias.name] = alias.name if node.module is None else node.module
    assert seen == dosctl._LAZY


def test_dir_lists_every_public_name_and_plot():
    names = _fresh("import dosctl, json; print(json.dumps(dir(dosctl)))")
    assert set(dosctl.__all__) <= set(names)
    assert {"plot", "__version__"} <= set(names)
    assert names == sorted(names)


def test_an_unknown_attribute_raises_attribute_error():
    with pytest.raises(AttributeError, match=r"^module 'dosctl' has no attribute 'no_such_name'$"):
        dosctl.no_such_name  # noqa: B018
    assert not hasattr(dosctl, "no_such_name")
    with pytest.raises(ImportError, match="no_such_name"):
        exec("from dosctl import no_such_name", {})


def test_star_import_and_named_import():
    out = _fresh(
        """
        import json
        ns = {}
        exec("from dosctl import *", ns)
        from dosctl import NetworkedPlant
        from dosctl.model.plant import NetworkedPlant as home
        import dosctl
        print(json.dumps([sorted(k for k in ns if not k.startswith("__")),
                          NetworkedPlant is home]))
        """
    )
    assert out == [sorted(dosctl.__all__), True]


def test_plot_is_the_submodule_and_sweep_stays_the_function():
    out = _fresh(
        """
        import json, types
        import dosctl
        plot = dosctl.plot
        import dosctl.plot
        import dosctl.studies  # imports the submodule dosctl.sweep
        import dosctl.infra.sweep
        from dosctl.infra.sweep import sweep
        print(json.dumps([plot is dosctl.plot, plot.__name__, dosctl.sweep is sweep,
                          isinstance(dosctl.sweep, types.FunctionType)]))
        """
    )
    assert out == [True, "dosctl.plot", True, True]


def test_named_attacks_known_to_simulate_without_importing_the_attacks():
    # the registry is filled the first time simulate meets a name it does not know
    out = _fresh(
        """
        import json, sys
        import dosctl
        from dosctl.loop.closedloop import ATTACK_RESOLVERS, simulate
        before = ["dosctl.attacks" in sys.modules, sorted(ATTACK_RESOLVERS)]
        design = dosctl.load_system().designs["shared"]
        try:
            simulate(design, "udp", "no-such-attack", steps=2, realizations=1)
        except dosctl.InputError as e:
            msg = str(e)
        print(json.dumps([before, sorted(ATTACK_RESOLVERS), msg]))
        """
    )
    before, after, msg = out
    assert before == [False, []]
    assert after == ["iid", "nonstationary"]
    assert "expected one of: iid, nominal, nonstationary" in msg
