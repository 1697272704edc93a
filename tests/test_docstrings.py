"""Every public callable documents each of its parameters (numpydoc "Parameters" section)."""

from __future__ import annotations

import enum
import inspect
import re

import pytest

import dosctl


def _public() -> list[tuple[str, object]]:
    out = []
    for name in dosctl.__all__:
        obj = getattr(dosctl, name)
        if inspect.isclass(obj) and issubclass(obj, (Exception, enum.Enum)):
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            out.append((name, obj))
    return out


@pytest.mark.parametrize(("name", "obj"), _public(), ids=[n for n, _ in _public()])
def test_parameters_documented(name: str, obj: object) -> None:
    target = obj.__init__ if inspect.isclass(obj) else obj  # type: ignore[misc]
    try:
        params = inspect.signature(target).parameters  # type: ignore[arg-type]
    except (TypeError, ValueError):
        pytest.skip("no signature")
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and target.__doc__:  # type: ignore[attr-defined]
        doc += "\n" + (inspect.getdoc(target) or "")
    assert doc, f"{name} has no docstring"
    missing = [
        p for p in params
        if p not in ("self", "args", "kwargs")
        and not re.search(rf"^\s*(\w+\s*,\s*)*{re.escape(p)}(\s*,\s*\w+)*\s*:", doc, re.M)
    ]
    assert not missing, f"{name}: parameters not documented: {missing}"
