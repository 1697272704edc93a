"""``uv run python -m benchmarks [--quick]``: run every benchmark and print its table."""

from __future__ import annotations

import argparse

from dosctl.tables import format_table

from .bench import run_benchmarks


def main() -> None:
    """Parse the flags, run the benchmarks, print one table each."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller instances")
    args = parser.parse_args()
    for name, df in run_benchmarks(quick=args.quick).items():
        print(f"{name}:\n{format_table(df)}\n", flush=True)


if __name__ == "__main__":
    main()
