"""Command-line interface: ``dosctl reproduce | analyse | simulate | bench | sweep``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .errors import DosctlError

__all__ = ["main"]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(out=args.out, system=args.system, realizations=args.realizations, echo=print)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``dosctl`` command."""
    parser = argparse.ArgumentParser(
        prog="dosctl",
        description="Denial-of-service attacks on control systems with packet loss.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    rep = sub.add_parser(
        "reproduce",
        help="reproduce the paper's numerical section on the embedded system",
        description="Reproduce Section VII of the paper: print the tables, write CSV and PNG.",
    )
    rep.add_argument("--out", default="dosctl-output", help="output folder (default: %(default)s)")
    rep.add_argument("--system", default=None, help="system TOML file (default: embedded)")
    rep.add_argument(
        "--realizations", type=int, default=None, help="Monte Carlo realisations (default: file)"
    )
    rep.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dosctl`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.func(args)
    except DosctlError as exc:
        print(f"dosctl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dosctl: interrupted", file=sys.stderr)
        return 130
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
