"""``uv run python -m benchmarks [--quick] [--out DIR]``: run every benchmark, print, save.

Each table is printed and written to ``DIR/<name>.csv`` (default ``benchmarks/results``),
with ``DIR/meta.json`` holding ``date``, ``machine``, ``python`` and ``command``, so the docs
can render the last committed run.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
from pathlib import Path

from dosctl.tables import format_table

from .bench import run_benchmarks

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


def main() -> None:
    """Parse the flags, run the benchmarks, print one table each and save them."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller instances")
    parser.add_argument("--out", type=Path, default=RESULTS, help="directory of the CSV files")
    args = parser.parse_args()
    from .bench_attack import peer_status

    for msg in peer_status().values():
        if msg is not None:
            print(msg, flush=True)
    tables = run_benchmarks(quick=args.quick)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    for name, df in tables.items():
        print(f"{name}:\n{format_table(df)}\n", flush=True)
        df.to_csv(out / f"{name}.csv", index=False)
    meta = {
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "machine": _machine(),
        "python": sys.version.split()[0],
        "command": "uv run python -m benchmarks" + (" --quick" if args.quick else ""),
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
