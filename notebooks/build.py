"""Build the notebooks from their sources in ``notebooks/src/`` and execute them.

Each source is a Python file in the "percent" format: ``# %%`` starts a code cell and
``# %% [markdown]`` a markdown cell (the text in ``#``-comments). The built notebook keeps the
outputs of cells that carry ``# NBVAL_CHECK_OUTPUT`` (compared by ``pytest --nbval-lax``) and
strips every other output. Run from the repository root::

    uv run python notebooks/build.py            # all notebooks
    uv run python notebooks/build.py 01 04      # the ones whose names start so
"""

from __future__ import annotations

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


def build(source: Path) -> Path:
    """Build and execute one notebook; return its path."""
    nb = nbformat.v4.new_notebook()
    nb.cells = parse(source.read_text(encoding="utf-8"))
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:02d}"  # stable ids: rebuilding changes no line that did not change
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(HERE)}}).execute()
    for cell in nb.cells:
        if cell.cell_type == "code":
            if CHECK not in cell.source:
                cell.outputs = []
                cell.execution_count = None
            cell.metadata = {}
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
