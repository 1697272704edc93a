"""Command-line interface: ``dosctl reproduce | analyse | simulate | sweep``.

Errors in the user's input print one line (``dosctl COMMAND: error: ...``) and exit with 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from .errors import DosctlError, InputError
from .tables import format_table

__all__ = ["build_parser", "main"]



def _state(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(
            f"--state must be comma-separated numbers like 1,0.5; found {text!r}"
        ) from None


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper.reproduce import reproduce

    reproduce(out=args.out, system=args.system, realizations=args.realizations, echo=print)
    return 0


def _cmd_analyse(args: argparse.Namespace) -> int:
    from .analyse import analyse_system

    tables = analyse_system(args.system, _state(args.state))
    if args.json:
        print(json.dumps({k: v.to_dict(orient="records") for k, v in tables.items()}, indent=2))
    else:
        for name, df in tables.items():
            print(f"{name}:\n{format_table(df)}\n")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ._io import write_text_atomic
    from .closedloop import simulate
    from .config import load_system

    cfg = load_system(args.system)
    if args.channel not in cfg.designs:
        raise InputError(
            f"--channel must be one of {', '.join(cfg.designs)}; found {args.channel!r}"
        )
    design, region = cfg.designs[args.channel], cfg.region(args.channel)
    attack: Any = args.attack
    if attack not in ("nominal", "iid", "nonstationary"):
        try:
            attack = float(args.attack)
        except ValueError:
            raise InputError(
                "--attack must be nominal, iid, nonstationary or a delivery probability; "
                f"found {args.attack!r}"
            ) from None
    sim = simulate(
        design, args.protocol, attack, steps=args.steps or cfg.steps,
        realizations=args.realizations or cfg.realizations, seed=args.seed, region=region,
    )
    lo, hi = sim.terminal_cost_ci(0.99)
    print(f"terminal cost {sim.terminal_cost:.4f} (99% CI {lo:.4f} .. {hi:.4f}), "
          f"{sim.states.shape[0]} realisations x {sim.states.shape[1] - 1} steps")
    if args.out:
        write_text_atomic(args.out, sim.to_pandas().to_csv(index=False))
        print(f"wrote {args.out}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from . import studies

    runners = {
        "regime": studies.regime_study,
        "memory": studies.memory_study,
        "random": studies.random_plant_study,
        "detection": studies.detection_study,
    }
    executor: Any = "serial" if args.workers == 1 else None
    df = runners[args.study](executor=executor, out=args.out, progress=True)
    print(format_table(df.head(20)))
    print(f"... {len(df)} points" + (f", written to {args.out}" if args.out else ""))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``dosctl`` command."""
    parser = argparse.ArgumentParser(
        prog="dosctl",
        description="Denial-of-service attacks on control systems with packet loss.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's numerical section on the embedded system",
        description="Reproduce Section VII of the paper: print the tables, write CSV and PNG.",
    )
    rep.add_argument("--out", default="dosctl-output", help="output folder (default: %(default)s)")
    rep.add_argument("--system", default=None, help="system TOML file (default: embedded)")
    rep.add_argument("--realizations", type=int, default=None,
                     help="Monte Carlo realisations (default: from the system file)")
    rep.set_defaults(func=_cmd_reproduce)

    ana = sub.add_parser(
        "analyse", help="gates and attack tables for your own system (TOML)",
        description="Gates, IID and non-stationary attacks, both protocols, every channel of "
        "SYSTEM (format: data/paper_test_system.toml).",
    )
    ana.add_argument("system", help="system TOML file")
    ana.add_argument("--state", default=None, help="state x as 'x1,x2,...' (default: x_mean)")
    ana.add_argument("--json", action="store_true", help="print JSON for scripts")
    ana.set_defaults(func=_cmd_analyse)

    sim = sub.add_parser(
        "simulate", help="Monte Carlo closed-loop run under an attack",
        description="Simulate the closed loop (vectorised Monte Carlo) under an attack.",
    )
    sim.add_argument("--system", default=None, help="system TOML file (default: embedded)")
    sim.add_argument("--channel", default="independent", help="channel name in the file")
    sim.add_argument("--protocol", default="udp", choices=["udp", "tcp"])
    sim.add_argument("--attack", default="nominal",
                     help="nominal, iid, nonstationary or a delivery probability")
    sim.add_argument("--steps", type=int, default=None)
    sim.add_argument("--realizations", type=int, default=None)
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--out", default=None, help="write the tidy run to this CSV file")
    sim.set_defaults(func=_cmd_simulate)


    swp = sub.add_parser(
        "sweep", help="studies beyond the paper (regimes, memory, random plants, detection)",
        description="Run a study over a parameter grid with a local process pool.",
    )
    swp.add_argument("study", choices=["regime", "memory", "random", "detection"])
    swp.add_argument("--out", default=None, help="CSV file (resumable journal beside it)")
    swp.add_argument("--workers", type=int, default=None, help="1: serial (default: all cores)")
    swp.set_defaults(func=_cmd_sweep)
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
