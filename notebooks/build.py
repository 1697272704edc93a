"""Build the notebooks from their sources in ``notebooks/src/`` and execute them.

Each source is a Python file in the "percent" format: ``# %%`` starts a code cell and
``# %% [markdown]`` a markdown cell (the text in ``#``-comments). The built notebook keeps

* every output of the cells that carry ``# NBVAL_CHECK_OUTPUT`` (the only ones
  ``pytest --nbval-lax`` compares);
* in every other cell, the rich results a reader needs on a rendered page: figures
  (``image/png``) and tables (``text/html``, e.g. pandas), each with its plain-text fallback;

and strips the rest (printed text, warnings), so that a rebuild changes
nothing that did not change. Figures come from the kernel's inline backend (Agg, with
``MPLBACKEND`` set for the kernel), whose PNGs carry no date, so a rebuild with the same
versions and seeds gives the same bytes. Run from the repository root::

    uv run python notebooks/build.py            # all notebooks
    uv run python notebooks/build.py 01 04      # the ones whose names start so
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
CHECK = "# NBVAL_CHECK_OUTPUT"


def parse(src: str) -> list[nbformat.NotebookNode]:
    """Split a percent-format source into notebook cells."""
    cells: list[nbformat.NotebookNode] = []
    kind, lines = None, []

    def flush() -> None:
        text = "\n".join(lines).strip("\n")
        if kind == "markdown":
            md = "\n".join(ln[2:] if ln.startswith("# ") else ln.lstrip("#") for ln in
                           text.splitlines())
            cells.append(nbformat.v4.new_markdown_cell(md))
        elif kind == "code" and text:
            cells.append(nbformat.v4.new_code_cell(text))

    for line in src.splitlines():
        if line.startswith("# %%"):
            flush()
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        elif kind is not None:
            lines.append(line)
    flush()
    return cells


#: MIME types kept in the outputs of cells that nbval does not compare.
RICH = ("image/png", "text/html")


def rich_output(output: nbformat.NotebookNode) -> nbformat.NotebookNode | None:
    """A figure or table output as ``display_data`` (no execution count), else ``None``."""
    if output.get("output_type") not in ("display_data", "execute_result"):
        return None
    data = output.get("data", {})
    if not any(k in data for k in RICH):
        return None
    keep = {k: v for k, v in data.items() if k in (*RICH, "text/plain")}
    meta = {k: v for k, v in output.get("metadata", {}).items() if k in keep}
    return nbformat.v4.new_output("display_data", data=keep, metadata=meta)


def coalesce_streams(outputs: list[nbformat.NotebookNode]) -> list[nbformat.NotebookNode]:
    """Merge consecutive stream outputs of the same stream (how the kernel chunks them varies)."""
    merged: list[nbformat.NotebookNode] = []
    for out in outputs:
        prev = merged[-1] if merged else None
        if (out.output_type == "stream" and prev is not None
                and prev.output_type == "stream" and prev.name == out.name):
            prev.text = prev.text + out.text
        else:
            merged.append(out)
    return merged


def strip(nb: nbformat.NotebookNode) -> None:
    """Keep what :func:`rich_output` keeps outside the compared cells; number cells in order.

    Every code cell gets its ordinal as execution count (what one run from the top gives):
    nbval refuses a cell that has outputs but no count, and ordinals do not change per build.
    """
    k = 0
    for cell in nb.cells:
        if cell.cell_type == "code":
            k += 1
            if CHECK not in cell.source:
                cell.outputs = [o for o in map(rich_output, cell.outputs) if o is not None]
            cell.outputs = coalesce_streams(cell.outputs)
            cell.execution_count = k
            cell.metadata = {}


def build(source: Path) -> Path:
    """Build and execute one notebook; return its path."""
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"  # the kernel's
    nb = nbformat.v4.new_notebook()
    nb.cells = parse(source.read_text(encoding="utf-8"))
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:02d}"  # stable ids: rebuilding changes no line that did not change
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(HERE)}}).execute()
    strip(nb)
    target = HERE / (source.stem + ".ipynb")
    tmp = target.with_suffix(".ipynb.tmp")
    nbformat.write(nb, tmp)
    tmp.replace(target)
    return target


def main(prefixes: list[str]) -> None:
    """Build every source whose name starts with one of ``prefixes`` (all if none)."""
    for src in sorted((HERE / "src").glob("*.py")):
        if not prefixes or any(src.stem.startswith(p) for p in prefixes):
            print(f"building {src.stem} ...", flush=True)
            build(src)


if __name__ == "__main__":
    main(sys.argv[1:])
