"""The committed notebooks keep their figures and tables, and only what nbval compares besides."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

_spec = importlib.util.spec_from_file_location("nb_build", ROOT / "notebooks" / "build.py")
build = importlib.util.module_from_spec(_spec)
sys.modules["nb_build"] = build
_spec.loader.exec_module(build)


def _draws_figures(nb: dict) -> bool:
    return any(
        "plt.show()" in "".join(c["source"]) or "dosctl.plot." in "".join(c["source"])
        for c in nb["cells"]
        if c["cell_type"] == "code"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_outputs_kept_and_stripped(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    images = 0
    k = 0
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        k += 1
        assert cell["execution_count"] == k  # ordinals: nbval needs counts where outputs are
        checked = build.CHECK in "".join(cell["source"])
        for out in cell.get("outputs", []):
            images += "image/png" in out.get("data", {})
            if not checked:
                # only rich outputs outside the compared cells: no printed text, no counts
                assert out["output_type"] == "display_data", (path.name, out["output_type"])
                assert set(out["data"]) & set(build.RICH)
    if _draws_figures(nb):
        assert images > 0, f"{path.name} draws figures but its committed outputs hold none"


def test_rich_output_filter():
    new = nbformat.v4.new_output
    png = new("execute_result", data={"image/png": "AAAA", "text/plain": "<Figure>"},
              execution_count=3)
    kept = build.rich_output(png)
    assert kept["output_type"] == "display_data" and set(kept["data"]) == {"image/png",
                                                                           "text/plain"}
    html = new("display_data", data={"text/html": "<table/>", "text/plain": "df",
                                     "application/json": {}})
    assert set(build.rich_output(html)["data"]) == {"text/html", "text/plain"}
    assert build.rich_output(new("stream", name="stdout", text="took 1.2 s")) is None
    assert build.rich_output(new("execute_result", data={"text/plain": "3"},
                                 execution_count=1)) is None
