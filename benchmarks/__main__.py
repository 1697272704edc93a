"""``uv run python -m benchmarks [--quick] [--only GROUP ...] [--family CH-PROTO ...] [--out DIR]``.

Runs the benchmarks (all, or the groups named by ``--only``: solver, families, receding,
import, monte_carlo, sweep, jamming), prints them and writes each table to ``DIR/<name>.csv``
(default ``benchmarks/results``), with ``DIR/meta.json`` holding ``date``, ``machine``,
``python``, ``command`` and ``tables`` (the tables that command wrote), and ``runs``: for every
table the run that wrote it last (``--only`` keeps the others' records; a table without one is
from the run recorded in ``other_tables``), so the docs can render the run behind each table.
``--family independent-tcp`` (repeatable) limits the solver benchmark's paper instances.
``meta.json`` also records the 1-minute load average at the start and the end of the run (the
other work on the machine, which the interleaved timings share but which still moves them).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
from pathlib import Path

from dosctl.infra._io import write_text_atomic
from dosctl.infra.tables import format_table

from .bench import GROUPS, run_benchmarks

#: Where the results are written by default.
RESULTS = Path(__file__).resolve().parent / "results"


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:  # pragma: no cover - not Linux
        pass
    return f"{platform.system()} {platform.machine()}, {cpu}, {os.cpu_count()} cores"


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:  # pragma: no cover - not available
        return "unknown"


def main() -> None:
    """Parse the flags, run the benchmarks, print one table each and save them."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller instances")
    parser.add_argument("--out", type=Path, default=RESULTS, help="directory of the CSV files")
    parser.add_argument("--only", nargs="+", choices=list(GROUPS), default=None,
                        help="benchmark groups to run (default: all)")
    parser.add_argument("--family", action="append", default=None,
                        choices=[f"{c}-{p}" for c in ("shared", "independent")
                                 for p in ("udp", "tcp")],
                        help="paper family of the solver benchmark (repeatable; default: all)")
    args = parser.parse_args()
    families = None if args.family is None else [tuple(f.split("-")) for f in args.family]
    from .bench_attack import peer_status

    for msg in peer_status().values():
        if msg is not None:
            print(msg, flush=True)
    load_start = _load()
    tables = run_benchmarks(quick=args.quick, only=args.only, families=families)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    for name, df in tables.items():
        print(f"{name}:\n{format_table(df)}\n", flush=True)
        write_text_atomic(out / f"{name}.csv", df.to_csv(index=False))
    command = "uv run python -m benchmarks" + (" --quick" if args.quick else "")
    if args.only:
        command += " --only " + " ".join(args.only)
    for f in args.family or ():
        command += f" --family {f}"
    run = {
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "machine": _machine(),
        "python": sys.version.split()[0],
        "command": command,
        "load_average": f"{load_start} at the start, {_load()} at the end (1 minute)",
    }
    meta: dict[str, object] = {**run, "tables": ", ".join(tables)}
    runs: dict[str, object] = {}
    old_meta = out / "meta.json"
    if args.only and old_meta.is_file():
        prev = json.loads(old_meta.read_text(encoding="utf-8"))
        runs = dict(prev.get("runs") or {})
        meta["other_tables"] = prev.get("other_tables") or (
            f"{prev.get('date', '?')}: {prev.get('command', '?')}"
        )
    meta["runs"] = {**runs, **{name: run for name in tables}}  # each table: its own run
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=2) + "\n")


if __name__ == "__main__":
    main()
