"""Generate the site's computed pages from runs of the code, before Sphinx reads the sources.

``generate(docs_dir)`` writes into ``docs/_generated/``:

* ``api/*.rst``: one page per public module, its autosummary table built from ``__all__``;
* ``paper_index.md``: every label of the paper with its code, tests and errata;
* ``errata.md``, ``reproduce.md``, ``findings.md``, ``benchmarks.md``, ``own_system.md``:
  tables computed now (``dosctl.errata()``, ``run_reproduction()``...) or read from committed
  run outputs (``benchmarks/results/``);
* ``notebooks/``: copies of the committed notebooks (with their outputs).

Anything inconsistent (a paper label without an entry, a name that does not import, a test
that does not exist) raises, so the build fails.
"""

from __future__ import annotations

import importlib
import inspect
import json
import numbers
import re
import shutil
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: The modules of the API reference, each documented from its ``__all__``.
API_MODULES = ["dosctl", "dosctl.attacks", "dosctl.boxqp", "dosctl.studies", "dosctl.paper",
               "dosctl.plot"]


def _root(docs: Path) -> Path:
    return docs.resolve().parent


def _md_table(df: pd.DataFrame) -> str:
    from dosctl.infra.tables import format_markdown

    return format_markdown(df)


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)) or v is None:
        return str(bool(v)) if v is not None else ""
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        f = float(v)
        if f != f:  # NaN
            return "\u2014"
        return f"{f:.4f}" if f == 0.0 or abs(f) >= 1e-3 else f"{f:.3g}"
    return str(v)


def _html_table(df: pd.DataFrame) -> str:
    """A data table as raw HTML (cells escaped: no markdown is interpreted in them)."""
    import html

    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>"
        for row in df.itertuples(index=False)
    )
    return (
        "```{raw} html\n"
        f'<table class="docutils data"><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table>\n"
        "```\n"
    )


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")  # unchanged files keep Sphinx's cache valid


# ------------------------------------------------------------------------------ API pages
def _canonical() -> dict[int, str]:
    """Object id -> the one public name it is documented under (top level first)."""
    out: dict[int, str] = {}
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", []):
            out.setdefault(id(getattr(mod, name)), f"{modname}.{name}")
    return out


def documented_names() -> set[str]:
    """Every dotted name the API reference documents (objects and their public members)."""
    names = set()
    for modname in API_MODULES:
        names.add(modname)
    for oid, full in _canonical().items():
        del oid
        names.add(full)
        obj = _resolve(full)
        if inspect.isclass(obj):
            for member in dir(obj):
                if not member.startswith("_"):
                    names.add(f"{full}.{member}")
    return names


def _resolve(dotted: str) -> Any:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    try:
        from paper_labels import resolve
    finally:
        sys.path.pop(0)
    return resolve(dotted)


def api_pages(out: Path) -> None:
    """One rst page per module of :data:`API_MODULES`, plus the index of the reference."""
    canon = _canonical()
    index = [
        "API reference",
        "=============",
        "",
        "Generated from each module's ``__all__``; every object is documented once, under the",
        "first module of this list that exports it.",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ]
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        own, elsewhere = [], []
        for name in getattr(mod, "__all__", []):
            full = canon[id(getattr(mod, name))]
            (own if full == f"{modname}.{name}" else elsewhere).append((name, full))
        lines = [
            f"``{modname}``",
            "=" * (len(modname) + 4),
            "",
            f".. automodule:: {modname}",
            "   :no-members:",
            "",
        ]
        if own:
            lines += [
                f".. currentmodule:: {modname}",
                "",
                ".. autosummary::",
                "   :toctree: generated",
                "",
            ]
            lines += [f"   {name}" for name, _ in own]
            lines.append("")
        if elsewhere:
            lines += ["Also exported here, documented at the top level:", ""]
            lines += [f"* :py:obj:`{modname}.{name} <{full}>`" for name, full in elsewhere]
            lines.append("")
        _write(out / "api" / f"{modname}.rst", "\n".join(lines))
        index.append(f"   {modname}")
    _write(out / "api" / "index.rst", "\n".join(index) + "\n")


# ------------------------------------------------------------------------------ paper index
def _label_token_re(label: str) -> re.Pattern[str]:
    return re.compile(rf"(?<![\w:-]){re.escape(label)}(?![\w:-])")


def _code_cell(dotted: str, documented: set[str]) -> str:
    if dotted in documented:
        return f"{{py:obj}}`{dotted}`"
    return f"`{dotted}`"


@cache
def _errata() -> pd.DataFrame:
    from dosctl import errata

    return errata()


def paper_index(out: Path, root: Path) -> None:
    """The page listing every label of the paper (fails on any inconsistency)."""
    sys.path.insert(0, str(root / "docs"))
    try:
        import paper_labels as pl
    finally:
        sys.path.pop(0)
    problems = pl.check(root)
    if problems:
        raise RuntimeError("paper label index:\n  " + "\n  ".join(problems))
    err = _errata()
    if "label" not in err.columns:
        raise RuntimeError("dosctl.errata() has no 'label' column")
    documented = documented_names()
    used: set[int] = set()
    rows = []
    for label, status in pl.read_label_list():
        entry = pl.LABELS[label]
        hits = [
            i for i, text in enumerate(err["label"].astype(str))
            if _label_token_re(label).search(text)
        ]
        used.update(hits)
        errata_cell = "; ".join(
            f"{err['status'].iloc[i]}: {err['label'].iloc[i]}" for i in hits
        ) or "none"
        rows.append(
            "| "
            + " | ".join(
                [
                    f"`{label}`" + (" (commented out)" if status == "commented" else ""),
                    entry["what"].replace("|", "\\|"),
                    "<br>".join(_code_cell(c, documented) for c in entry["code"]),
                    "<br>".join(f"`{t}`" for t in entry["tests"]),
                    errata_cell.replace("|", "\\|"),
                ]
            )
            + " |"
        )
    text = [
        "| label | in the paper | implemented by | checked by | errata (`dosctl.errata()`) |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]
    rest = [i for i in range(len(err)) if i not in used]
    if rest:
        text += [
            "",
            "Errata rows of `dosctl.errata()` that name no label of the paper:",
            "",
            *[f"- {err['status'].iloc[i]}: {err['label'].iloc[i]}" for i in rest],
            "",
        ]
    _write(out / "paper_index.md", "\n".join(text))


# ------------------------------------------------------------------------------ tables
def errata_page(out: Path) -> None:
    """The full errata table of ``dosctl.errata()``."""
    err = _errata()
    counts = err["status"].value_counts()
    head = ", ".join(f"{int(v)} {k}" for k, v in counts.items())
    _write(out / "errata.md", f"Rows: {len(err)} ({head}).\n\n{_html_table(err)}\n")


@cache
def _reproduction() -> Any:
    import os

    from dosctl.infra.sweep import process_pool
    from dosctl.paper.reproduce import run_reproduction

    # the default run of `dosctl reproduce`, on a pool of one process per core as the command
    pool = process_pool(max(1, len(os.sched_getaffinity(0))))
    try:
        return run_reproduction(progress=False, executor=pool)
    finally:
        pool.shutdown(wait=True)


def reproduce_page(out: Path) -> None:
    """Terminal costs beside the paper's, the claims, the parameters and why, the figures."""
    from dosctl.paper import reproduce as rp

    rep = _reproduction()
    cfg = rep.config
    first = rep.simulations[next(iter(rep.simulations))]
    figs = rp._figures(rep, out / "figures")
    lines = [
        f"Run while this site was built: {first.realizations} realisations x {first.steps} "
        f"steps per configuration, {rep.seconds:.1f} s.",
        "",
        "### Terminal cost, the paper's beside ours",
        "",
        _html_table(rep.terminal_costs),
        "",
        "### Expected horizon cost at the initial state",
        "",
        _html_table(rep.horizon_costs),
        "",
        "### Detection",
        "",
        _html_table(rep.detection),
        "",
        "### The paper's claims under our parameters",
        "",
        _html_table(rep.claims),
        "",
        "### Does memory pay?",
        "",
        "Each reading of the detection constraint and the exact alarm budget (notebook 10); "
        "the `running-mean` and `horizon-mean` rows are the receding attacker that keeps the "
        "monitor's history, in closed loop with the realisations of their `realizations` "
        "column.",
        "",
        _html_table(rep.memory[[c for c in rp.MEMORY_PRINTED if c in rep.memory]
                               + ["decisions"]]),
        "",
        "### The parameters and why",
        "",
        f"System: {cfg.name} (channels: {', '.join(cfg.channels)}).",
        "",
    ]
    reasons = getattr(cfg, "reasons", {}) or {}
    if reasons:
        lines += [_html_table(pd.DataFrame({"parameter": list(reasons),
                                          "why": list(reasons.values())})), ""]
    lines += ["### Figures", ""]
    for f in figs:
        lines += [f"![{f.stem}](/_generated/figures/{f.name})", ""]
    _write(out / "reproduce.md", "\n".join(lines))


def findings_page(out: Path) -> None:
    """The findings' numbers, computed now (``tools.readme.findings_block``)."""
    from tools.readme import findings_block

    _write(out / "findings.md", findings_block() + "\n")


def benchmarks_page(out: Path, root: Path) -> None:
    """Every CSV of ``benchmarks/results/`` with the run's ``meta.json``."""
    res = root / "benchmarks" / "results"
    csvs = sorted(res.glob("*.csv")) if res.is_dir() else []
    meta_file = res / "meta.json"
    if not csvs:
        _write(out / "benchmarks.md",
               "No benchmark run is committed (`benchmarks/results/` holds no CSV).\n")
        return
    from tools.readme import _run_of

    lines = []
    meta = None
    if meta_file.is_file():
        meta = json.loads(meta_file.read_text(encoding="utf-8"))
        last = {k: v for k, v in meta.items() if k != "runs"}
        lines += ["The last committed run:", "", _html_table(pd.DataFrame([last])), ""]
    else:
        lines += ["The committed run has no `meta.json`: its date and machine are unknown.", ""]
    for f in csvs:
        lines += [f"### `{f.name}`", ""]
        if meta is not None:
            lines += [f"Run of {_run_of(meta, f.stem)}.", ""]
        lines += [_html_table(pd.read_csv(f)), ""]
    _write(out / "benchmarks.md", "\n".join(lines))


def own_system_page(out: Path) -> None:
    """The system-file reference from ``dosctl.infra.config.schema_rows()`` and ``template()``."""
    from dosctl.infra import config

    rows_fn: Callable[[], list[dict[str, Any]]] | None = getattr(config, "schema_rows", None)
    template_fn: Callable[[], str] | None = getattr(config, "template", None)
    if rows_fn is None or template_fn is None:
        _write(out / "own_system.md",
               "The schema is not available in this version: `dosctl.infra.config.schema_rows()` "
               "and `dosctl.infra.config.template()` are missing.\n")
        return
    df = pd.DataFrame(rows_fn())
    cols = ["table", "key", "type", "required", "default", "description"]
    df = df[[c for c in cols if c in df.columns]]
    text = [
        "### Every key",
        "",
        _html_table(df.astype(object).where(df.notna(), "")),
        "",
        "### A commented template",
        "",
        "The text of `dosctl.infra.config.template()`, ready to edit:",
        "",
        "```toml",
        template_fn().rstrip("\n"),
        "```",
        "",
    ]
    _write(out / "own_system.md", "\n".join(text))


def architecture_page(out: Path, root: Path) -> None:
    """The module groups and what each may import (from ``docs/import_rules.py``)."""
    sys.path.insert(0, str(root / "docs"))
    try:
        import import_rules as ir
    finally:
        sys.path.pop(0)
    bad = ir.violations(root)
    if bad:
        raise RuntimeError("import rules broken:\n  " + "\n  ".join(bad))
    order = list(ir.GROUPS)
    df = pd.DataFrame(
        {
            "group": order,
            "paths": [", ".join(f"`{p}`" for p in ir.GROUPS[g][1]) for g in order],
            "what": [ir.GROUPS[g][0] for g in order],
            "may import": [", ".join(x for x in order if x in ir.ALLOWED[g]) for g in order],
        }
    )
    _write(out / "architecture.md", _md_table(df) + "\n")


#: The figures page: (file stem, caption, code run on the paper system).
FIGURES: list[tuple[str, str, str]] = [
    ("trajectories", "Mean state and 5-95 % band per attack, cost over time beside it",
     "sims = {a: simulate(design, 'udp', spec, steps=50, realizations=300, seed=1,\n"
     "                    region=region) for a, spec in attacks.items()}\n"
     "fig = dosctl.plot.trajectories(sims, cost_panel=True)"),
    ("cost_over_time", "Cumulative stage cost per attack, exact expectation beside it",
     "exact = {'nominal': dosctl.expected_closed_loop_cost(design, 'udp', None, steps=50)}\n"
     "fig = dosctl.plot.cost_over_time(sims, exact=exact)"),
    ("attack_terms", "f(alpha) and g(alpha) over the detection region, optimum marked",
     "fig = dosctl.plot.attack_terms(design, region, x=plant.x_mean)"),
    ("alarm_curves", "Probability of an alarm by step k (burn-in 10)",
     "fig = dosctl.plot.alarm_curves(region, 50, burn_in=10)"),
    ("schedule_heatmap", "Optimal non-stationary schedule, independent channels, UDP-like",
     "att = dosctl.nonstationary_attack(ind, 'udp', plant.x_mean, ind_region)\n"
     "fig = dosctl.plot.schedule_heatmap(att, ind_region)"),
]


def figures_page(out: Path) -> None:
    """Draw every figure of :data:`FIGURES` on the paper system and write the page."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import dosctl
    import dosctl.plot
    from dosctl import simulate

    cfg = dosctl.load_system()
    design = cfg.designs["shared"]
    plant = design.plant
    region = cfg.region("shared")
    ind = cfg.designs["independent"]
    ind_region = cfg.region("independent")
    attacks = {"nominal": "nominal", "iid": "iid", "nonstationary": "nonstationary"}
    env: dict[str, Any] = {
        "dosctl": dosctl, "simulate": simulate, "design": design, "plant": plant,
        "region": region, "ind": ind, "ind_region": ind_region, "attacks": attacks,
    }
    lines = [
        "Each figure is a function of {mod}`dosctl.plot` that takes your own objects and returns",
        "the matplotlib figure. Drawn here on the embedded paper system (shared channel 0.7,",
        "eps 0.1, UDP-like) when this site was built:",
        "",
        "```python",
        "import dosctl",
        "from dosctl import simulate",
        "cfg = dosctl.load_system()",
        "design, region = cfg.designs['shared'], cfg.region('shared')",
        "plant = design.plant",
        "ind, ind_region = cfg.designs['independent'], cfg.region('independent')",
        "attacks = {'nominal': 'nominal', 'iid': 'iid', 'nonstationary': 'nonstationary'}",
        "```",
        "",
    ]
    (out / "figures").mkdir(parents=True, exist_ok=True)
    for stem, caption, code in FIGURES:
        exec(code, env)  # the page's own code, shown verbatim above its figure
        fig = env["fig"]
        path = out / "figures" / f"plot_{stem}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        lines += [f"## {caption}", "", f"{{func}}`dosctl.plot.{stem}`:", "", "```python",
                  code, "```", "", f"![{stem}](/_generated/figures/{path.name})", ""]
    _write(out / "figures.md", "\n".join(lines))


def copy_notebooks(out: Path, root: Path) -> None:
    """Copy the committed notebooks (with their outputs) where Sphinx reads them."""
    dest = out / "notebooks"
    dest.mkdir(parents=True, exist_ok=True)
    for nb in sorted((root / "notebooks").glob("*.ipynb")):
        target = dest / nb.name
        if not target.exists() or target.read_bytes() != nb.read_bytes():
            shutil.copyfile(nb, target)


def generate(docs: Path) -> None:
    """Write every generated source of the site into ``docs/_generated``."""
    root = _root(docs)
    out = docs / "_generated"
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    api_pages(out)
    paper_index(out, root)
    errata_page(out)
    reproduce_page(out)
    findings_page(out)
    benchmarks_page(out, root)
    own_system_page(out)
    architecture_page(out, root)
    figures_page(out)
    copy_notebooks(out, root)


# ------------------------------------------------------------------------------ Sphinx hooks
_DOCSTRING_OF = re.compile(r"docstring of ([\w.]+)")


@cache
def _canon_cached() -> dict[int, str]:
    return _canonical()


@cache
def _documented_cached() -> frozenset[str]:
    return frozenset(documented_names())


def _public_name(dotted: str) -> str | None:
    """The documented public name of the object ``dotted`` names (``None``: not found)."""
    parts = dotted.split(".")
    canon = _canon_cached()
    for i in range(len(parts), 0, -1):
        try:
            head = _resolve(".".join(parts[:i]))
        except (ImportError, AttributeError, ValueError):
            continue
        if i < len(parts):
            try:
                _resolve(dotted)
            except (ImportError, AttributeError, ValueError):
                return None
        public = canon.get(id(head))
        if public is None:
            return dotted if i == len(parts) else None
        return ".".join([public, *parts[i:]])
    return None


def missing_reference(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a Python reference written with the defining module's name.

    Docstrings say :func:`dosctl.alarm_probability` or :func:`second_moment_operator`
    (relative to their own module); the site documents each object once, under its public
    name.  A reference to an object that exists but is not public is shown as plain code;
    a reference to a name that does not exist keeps its warning (and fails the build).
    """
    if node.get("refdomain") != "py":
        return None
    target = str(node.get("reftarget", "")).lstrip("~.")
    context = []
    m = _DOCSTRING_OF.search(str(node.source or ""))
    if m:
        parts = m.group(1).split(".")
        context = [".".join(parts[:i]) for i in range(len(parts), 0, -1)]
    context.append(str(node.get("py:module") or ""))
    if "." not in target:  # a bare name: also the dosctl module that defines it, if one does
        context += sorted(
            name for name, mod in list(sys.modules.items())
            if name.startswith("dosctl") and mod is not None and hasattr(mod, target)
        )
    documented = _documented_cached()
    domain = env.get_domain("py")
    for prefix in [*context, ""]:
        dotted = f"{prefix}.{target}" if prefix else target
        public = _public_name(dotted)
        if public is None:
            continue
        if public in documented:
            for typ in (node.get("reftype"), "obj"):
                ref = domain.resolve_xref(
                    env, node.get("refdoc"), app.builder, typ, public, node, contnode
                )
                if ref is not None:
                    return ref
        return contnode  # exists, not public: plain code, no link
    return None


_UNDERLINE = re.compile(r"^([=\-~^\"'`#*+]{3,})$")


def fix_underlines(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """Lengthen a section underline that is shorter than its title (docutils warns)."""
    del app, what, name, obj, options
    for i in range(1, len(lines)):
        m = _UNDERLINE.match(lines[i].strip())
        title = lines[i - 1].rstrip()
        if m and title.strip() and len(set(m.group(1))) == 1 and len(m.group(1)) < len(title):
            if not _UNDERLINE.match(title.strip()):
                indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
                lines[i] = indent + m.group(1)[0] * len(title.strip())


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension: the reference resolver and the docstring hook."""
    app.connect("missing-reference", missing_reference)
    app.connect("autodoc-process-docstring", fix_underlines)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
