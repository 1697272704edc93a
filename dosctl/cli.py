"""Command-line interface: ``dosctl reproduce | analyse | simulate | sweep | defend | template``.

Every flag is checked when the command line is parsed, before any computation; a value the user
typed is never replaced by a default.  An error in the user's input prints one line
(``dosctl COMMAND: error: ...``) on stderr and exits with status 2; no traceback is shown.

Over 500 lines for one reason: it is the one command-line surface, the parser and a short
command function per subcommand, sharing the flag types that check every value where it is
typed; the work of each command lives in the library.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import math
import os
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .errors import DosctlError, InputError
from .infra.attack_spec import JammingSpec

__all__ = ["build_parser", "main"]

_ATTACKS = ("nominal", "iid", "nonstationary")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``PROG: error: MESSAGE``."""

    def error(self, message: str) -> NoReturn:
        # argparse writes "argument --flag: MESSAGE"; our type functions already name the flag
        head, sep, rest = message.partition(": ")
        if sep and head.startswith("argument ") and rest.startswith(head[len("argument "):]):
            message = rest
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def _integer(flag: str, minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum`` (never a float, never a default)."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip(), 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{flag} must be an integer >= {minimum}; found {text!r}"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(
                f"{flag} must be an integer >= {minimum}; found {value}"
            )
        return value

    parse.__name__ = flag
    return parse


def _state(text: str) -> list[float]:
    """An argparse type for ``--state``: comma-separated finite numbers."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--state must be comma-separated numbers like 1,0.5; found {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"--state must be comma-separated finite numbers like 1,0.5; found {text!r}"
        )
    return values


def _attack(text: str) -> str | float | tuple[float, ...] | JammingSpec:
    """An argparse type for ``--attack``: a name, a delivery, or the budgeted jammer.

    A name, a delivery probability, one per input, or ``jamming`` (the file's ``[jamming]``)
    / ``jamming(count=N, ...)``.
    """
    if text in _ATTACKS:
        return text
    if text.strip().startswith("jamming"):
        return _jamming_attack(text)
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            "--attack must be nominal, iid, nonstationary, a delivery probability in [0, 1] "
            f"or one per input, comma-separated; found {text!r}"
        ) from None
    checked = tuple(_probability("--attack", v) for v in values)
    return checked[0] if len(checked) == 1 else checked


def _jamming_attack(text: str) -> str | JammingSpec:
    """``--attack jamming[(...)]`` parsed by :func:`dosctl.infra.attack_spec.parse_jamming`."""
    from .infra.attack_spec import parse_jamming

    try:
        spec = parse_jamming(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return "jamming" if spec is None else spec


def _jamming_spec(attack: str | JammingSpec, cfg: Any) -> JammingSpec:
    """The spec of ``--attack``: given, or the config file's ``[jamming]`` table."""
    if isinstance(attack, JammingSpec):
        return attack
    if cfg.jamming is None:
        raise InputError(
            f"--attack jamming uses the config file's [jamming] table; {cfg.path} has none "
            "(add one, or give --attack 'jamming(count=N)')"
        )
    spec: JammingSpec = cfg.jamming
    return spec


def _probability(flag: str, value: float) -> float:
    """``value`` checked by :func:`dosctl._validate.as_probability`, as an argparse error."""
    from ._validate import as_probability

    try:
        return as_probability(flag, value)
    except InputError as exc:  # NaN, inf or outside [0, 1]: the one wording
        raise argparse.ArgumentTypeError(str(exc)) from None


def _monitor(text: str) -> Any:
    """An argparse type for ``--monitor``: a monitor label like ``cusum(kappa=0.2)``."""
    from .monitors.spec import parse_monitor_spec

    try:
        return parse_monitor_spec(text, name="--monitor")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _false_alarm(text: str) -> float:
    """An argparse type for ``dosctl simulate --false-alarm``: one probability in (0, 1)."""
    values = _rates(text)
    if len(values) != 1:
        raise argparse.ArgumentTypeError(
            f"--false-alarm must be one probability in (0, 1) here; found {text!r}"
        )
    return values[0]


def _out_file(text: str) -> Path:
    """An argparse type for a file to be written: checked before anything is computed."""
    path = Path(text)
    if text == "":
        raise argparse.ArgumentTypeError("--out must be a file path; found an empty string")
    if path.is_dir():
        raise argparse.ArgumentTypeError(
            f"--out must be a file to write; found {text!r}, an existing directory"
        )
    parent = path.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise argparse.ArgumentTypeError(
            f"--out must be in an existing directory; found {text!r}, whose folder "
            f"{str(parent)!r} {what}"
        )
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(
            f"--out must be a writable file; found {text!r}, an existing read-only file"
        )
    from .infra._io import write_probe

    problem = write_probe(parent)
    if problem is not None:
        raise argparse.ArgumentTypeError(
            f"--out must be in a writable directory; found {text!r}, whose folder "
            f"{str(parent)!r} is not writable ({problem})"
        )
    return path


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper.reproduce import READINGS_REALIZATIONS, reproduce

    readings = (READINGS_REALIZATIONS if args.readings_realizations is None
                else args.readings_realizations)

    # reproduce checks the config file, every setting and --out before any computation; a
    # --dask cluster is reached first (a wrong address fails in seconds).  Without --workers
    # or --dask a local pool of one process per core (each configuration has its own seed:
    # the tables are those of a run in this process)
    with _executor("reproduce", args, _cores()) as executor:  # one worker per core
        reproduce(out=args.out, system=args.system, realizations=args.realizations, echo=_say,
                  steps=args.steps, seed=args.seed,
                  readings_realizations=readings,
                  executor=executor if executor not in (None, "serial") else None)
    return 0


def _cmd_analyse(args: argparse.Namespace) -> int:
    from .analyse import analyse_system
    from .infra.config import load_system
    from .infra.tables import format_table

    cfg = load_system(args.system)
    if args.state is not None:
        for channel, plant in cfg.plants.items():
            if len(args.state) != plant.n:
                raise InputError(
                    f"--state must have n = {plant.n} numbers (one per state of channel "
                    f"{channel!r}); found {len(args.state)}"
                )
    spec = None if args.attack is None else _jamming_spec(args.attack, cfg)
    if not args.json:  # what runs, said first (the certified attacks take a while)
        jam_note = "" if spec is None else f", the jammer {spec.label}"
        iid = [c for c in cfg.channels if c not in cfg.bursty]
        what = [f"gates and attacks on the channels {', '.join(iid)}"] if iid else []
        if cfg.bursty:
            what.append(f"moments, stability margin, false alarms and the worst Markov attack "
                        f"on the Gilbert-Elliott chains of {', '.join(cfg.bursty)}")
        _say(f"dosctl analyse: {cfg.name} ({cfg.path}): {'; '.join(what)}, both "
             f"protocols{jam_note}\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # a bar on a terminal, else a line per channel entry and protocol (not under --json:
        # its stdout is the document, its stderr the warnings)
        tables = analyse_system(cfg, args.state, jamming=spec, progress=None,
                                log=None if args.json else _say)
    found = [str(w.message) for w in caught]
    for text in found:
        print(f"dosctl analyse: warning: {text}", file=sys.stderr)
    if args.json:
        # through pandas' JSON writer: NaN (no critical delivery) becomes null, not NaN
        doc: dict[str, Any] = {
            k: json.loads(v.to_json(orient="records")) for k, v in tables.items()
        }
        doc["warnings"] = found
        print(json.dumps(doc, indent=2))
    else:
        for name, df in tables.items():
            if len(df):
                print(f"{name}:\n{format_table(df)}\n")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .infra._io import write_text_atomic
    from .infra.config import load_system
    from .loop.closedloop import simulate

    cfg = load_system(args.system)
    chosen = ""
    if args.channel is None:
        if len(cfg.designs) == 1:
            args.channel = next(iter(cfg.designs))
        elif "independent" in cfg.designs:
            args.channel = "independent"
            chosen = (f" (the default among the config's entries {', '.join(cfg.designs)}; "
                      "choose one with --channel)")
        else:
            raise InputError(
                f"--channel is required: the config file has the channels "
                f"{', '.join(cfg.designs)}; found no --channel"
            )
    if args.channel not in cfg.designs:
        raise InputError(
            f"--channel must be one of {', '.join(cfg.designs)}; found {args.channel!r}"
        )
    design, region = cfg.designs[args.channel], cfg.region(args.channel)
    chain = cfg.chain(args.channel)
    if chain is not None:
        _bursty_attack_check(args, cfg)
    steps = cfg.steps if args.steps is None else args.steps
    realizations = cfg.realizations if args.realizations is None else args.realizations
    seed = cfg.seed if args.seed is None else args.seed
    monitor, note = _simulate_monitor(args, region, steps, seed, chain)
    run_attack, jam = args.attack, None
    spec = (_jamming_spec(args.attack, cfg)
            if isinstance(args.attack, JammingSpec) or args.attack == "jamming" else None)
    means = args.attack if isinstance(args.attack, tuple) else (args.attack,)
    attack = (spec.label if spec is not None else args.attack if isinstance(args.attack, str)
              else "delivery " + ", ".join(f"{v:g}" for v in means))
    # what runs, said first (a closed loop under the receding attacker takes a while)
    _say(f"channel {args.channel}{chosen}, protocol {args.protocol}, attack {attack}")
    if spec is not None:
        from .attacks.jamming import jamming_schedule

        jam = jamming_schedule(design, args.protocol, spec.count, steps,
                               per_input=spec.per_input, window=spec.window)
        run_attack = jam
        _say(f"{spec.label}: jammed steps {jam.jammed_steps.tolist()}, exact cost "
             f"{jam.expected_cost:.4f} ({'certified' if jam.certified else 'not certified'} "
             "worst schedule)")
    sim = simulate(
        design, args.protocol, run_attack, steps=steps, realizations=realizations, seed=seed,
        region=region, monitor=monitor,
    )
    lo, hi = sim.terminal_cost_ci(0.99)
    print(f"terminal cost {sim.terminal_cost:.4f} (99% CI {lo:.4f} .. {hi:.4f}), "
          f"{sim.states.shape[0]} realisations x {sim.states.shape[1] - 1} steps, seed {seed}")
    if chain is not None:
        from .loop.moments import expected_closed_loop_cost

        moments = expected_closed_loop_cost(design, args.protocol, steps=steps)
        print(f"exact terminal cost {moments.terminal_cost:.4f} (the moments on the chain)")
    if monitor is not None and sim.alarms is not None:
        al = sim.alarms
        a_lo, a_hi = al.rate_ci(0.99)
        print(f"monitor {args.monitor.label}: {note}")
        exact = al.exact_rate
        tail = (
            f"; exact P(alarm by step {steps}) {exact:.4f}"
            if exact is not None
            else "; no exact probability (the attack reacts to the state, or the monitor has "
            "none over this run)"
        )
        print(f"alarm rate by step {steps} {al.rate:.4f} (99% CI {a_lo:.4f} .. {a_hi:.4f})"
              f"{tail}")
    if args.out is not None:
        write_text_atomic(args.out, sim.to_pandas().to_csv(index=False))
        print(f"wrote {args.out}")
    return 0


def _cores() -> int:
    """Cores this process may run on (its CPU affinity where the system tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _capped_workers(command: str, workers: int | None) -> int | None:
    """``--workers`` capped at the available cores, with a warning on stderr when capped."""
    cores = _cores()
    if workers is not None and workers > cores:
        print(f"dosctl {command}: warning: --workers {workers} capped at the {cores} available "
              f"core{'s' if cores != 1 else ''}", file=sys.stderr)
        return cores
    return workers


def _add_executor_arguments(parser: argparse.ArgumentParser, tasks: str = "the points") -> None:
    """``--workers`` and ``--dask``: where ``tasks`` run (read by :func:`_executor`)."""
    parser.add_argument("--workers", type=_integer("--workers", 1), default=None,
                        help=f"number of worker processes running {tasks}, an integer >= 1; "
                        "1 runs in this process (default: one per available core); the results "
                        "are the same")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help=f"run {tasks} on the dask cluster whose scheduler is at ADDRESS "
                        "(e.g. tcp://10.0.0.5:8786; needs the 'distributed' extra) instead of "
                        "a local pool; the results are the same")


@contextlib.contextmanager
def _executor(command: str, args: argparse.Namespace, tasks: int | None) -> Iterator[Any]:
    """The executor of ``--dask ADDRESS`` or ``--workers N`` (sweep, defend, reproduce).

    ``--dask``: a client of the dask scheduler at ``ADDRESS`` (its executor; closed after);
    ``--workers 1``: ``"serial"`` (this process); ``--workers N``: a local process pool of N
    (capped at the cores); neither: a local pool of one worker per core, at most ``tasks``
    (the number of tasks that can run at once; ``None``: the command's own default).
    """
    from .infra.sweep import process_pool, stop_pool

    if args.dask is not None:
        if args.workers is not None:
            raise InputError("--dask and --workers exclude each other: the cluster's workers "
                             f"run the {command}; found --workers {args.workers}")
        try:
            from distributed import Client
        except ImportError:
            raise InputError(
                "--dask needs dask.distributed, which is not installed: uv sync --extra "
                "distributed (or pip install 'dosctl[distributed]')"
            ) from None
        try:
            client = Client(args.dask, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"--dask must be the address of a running dask scheduler; cannot reach "
                f"{args.dask!r} ({exc})"
            ) from None
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    workers = _capped_workers(command, args.workers)
    if workers is None and tasks is not None:
        workers = min(_cores(), tasks)
    if workers == 1:
        yield "serial"
    elif workers is None:
        yield None
    else:
        pool = process_pool(workers)
        try:
            yield pool
        except BaseException:
            stop_pool(pool)  # an interrupted run ends now, not after its running tasks
            raise
        pool.shutdown(wait=True)
def _bursty_attack_check(args: argparse.Namespace, cfg: Any) -> None:
    """On a Gilbert-Elliott entry only ``--attack nominal`` runs: the others set IID means.

    Raised before any calibration or computation, naming the entry and its chain.
    """
    if args.attack == "nominal":
        return
    if isinstance(args.attack, JammingSpec) or args.attack == "jamming":
        what = ("the budgeted jammer's certified schedule is computed on IID deliveries "
                "(dosctl.jamming_schedule) and does not compose with a chain")
    elif isinstance(args.attack, str):
        what = (f"the {args.attack} attack sets IID delivery means (its cost, labels eq11 and "
                "eq:31, assumes IID deliveries)")
    else:
        what = "a fixed delivery sets IID delivery means"
    text = (args.attack if isinstance(args.attack, str) else "jamming"
            if isinstance(args.attack, JammingSpec) else
            ",".join(f"{v:g}" for v in (args.attack if isinstance(args.attack, tuple)
                                        else (args.attack,))))
    raise InputError(
        f"--attack {text}: the channel entry {args.channel!r} is a Gilbert-Elliott channel "
        f"({cfg.plants[args.channel].channel.describe()}); {what}; on it dosctl simulate runs "
        "--attack nominal (the deliveries drawn by the chain)"
    )


def _simulate_monitor(
    args: argparse.Namespace, region: Any, steps: int, seed: int, chain: Any = None
) -> tuple[Any, str]:
    """The monitor of ``dosctl simulate --monitor``: calibrated as ``dosctl defend`` does.

    On a Gilbert-Elliott entry (``chain``) the threshold is calibrated under its nominal chain.
    """
    spec = args.monitor
    if spec is None:
        if args.false_alarm is not None:
            raise InputError(
                f"--false-alarm calibrates the threshold of --monitor; found --false-alarm "
                f"{args.false_alarm:g} without --monitor"
            )
        return None, ""
    from .monitors import calibrate
    from .studies.defender import make_monitor

    if spec.scaled and region.shared:
        raise InputError(
            f"--monitor {spec.label!r}: scaled needs independent channels; found the channel "
            f"{args.channel!r}, one shared channel"
        )

    def member(h: float) -> Any:
        return make_monitor(region, spec.family, spec.parameter, h, spec.scaled)

    if spec.threshold is not None:
        if args.false_alarm is not None:
            raise InputError(
                f"--false-alarm calibrates the threshold; found both --false-alarm "
                f"{args.false_alarm:g} and threshold={spec.threshold:g} in --monitor"
            )
        return member(spec.threshold), f"threshold {spec.threshold:g} (given)"
    beta = 0.01 if args.false_alarm is None else args.false_alarm
    cal = calibrate(member, beta, steps, seed=seed, chain=chain)
    how = "exact" if cal.method == "exact" else (
        f"Monte Carlo, 99% CI {cal.ci_low:.4f} .. {cal.ci_high:.4f}"
    )
    under = "" if chain is None else " under the nominal Gilbert-Elliott chain"
    return cal.monitor, (
        f"threshold {cal.threshold:.6g} calibrated to P(false alarm by step {steps}) <= "
        f"{beta:g}{under} (achieved {cal.achieved:.4g}, {how})"
    )


def _cmd_sweep(args: argparse.Namespace) -> int:
    from . import studies
    from .infra.tables import format_table

    runners = {
        "regime": studies.regime_study,
        "memory": studies.memory_study,
        "random": studies.random_plant_study,
        "detection": studies.detection_study,
    }
    run = runners[args.study]
    grid = None
    where = "the paper system"
    if args.system is not None:
        grid = _sweep_grid(args.study, args.system)
        where = str(args.system)
    from .infra.sweep import sweep_points

    points = sweep_points(run.grid() if grid is None else grid)
    _say(f"dosctl sweep: the {args.study} study on {where}, {len(points)} points"
         + (f", written to {args.out}" if args.out else ""))
    with _executor("sweep", args, None) as executor:
        df = run(executor=executor, grid=points, out=args.out, progress=True, log=_say)
    print(format_table(df.head(20)))
    print(f"... {len(df)} points" + (f", written to {args.out}" if args.out else ""))
    return 0


def _sweep_grid(study: str, system: str) -> Any:
    """The grid of ``dosctl sweep STUDY --system FILE``: the study's own, on that system.

    The file is loaded (every key checked) and, for the detection study, every object its
    points need is built before any point runs (the plant of regime and memory is the file's,
    checked when it loads).
    """
    from .infra.config import load_system
    from .studies.detection import check_detection_grid, detection_grid
    from .studies.memory import memory_gain_grid
    from .studies.regimes import regime_grid

    if study == "random":
        raise InputError("--system applies to the regime, memory and detection studies; found "
                         "--system with the random study, which draws its own plants")
    load_system(system)
    path = str(Path(system).resolve())
    if study == "detection":
        grid = detection_grid(system=path)
        check_detection_grid(grid)
        return grid
    # regime and memory take the file's plant (its first channel entry) with their own channels
    return regime_grid(system=path) if study == "regime" else memory_gain_grid(system=path)


def _rates(text: str) -> list[float]:
    """An argparse type for ``--false-alarm``: comma-separated probabilities in (0, 1)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--false-alarm must be probabilities in (0, 1), comma-separated like 0.01,0.05; "
            f"found {text!r}"
        ) from None
    if not all(0.0 < v < 1.0 for v in values):  # also rejects nan
        raise argparse.ArgumentTypeError(
            f"--false-alarm must be probabilities in (0, 1); found {text!r}"
        )
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(
            f"--false-alarm must not repeat a rate; found {text!r}"
        )
    return values


def _budget(text: str) -> float:
    """An argparse type for ``--budget``: a probability in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--budget must be a probability in [0, 1]; found {text!r}"
        ) from None
    return _probability("--budget", value)


def _attack_families(text: str) -> tuple[str, ...]:
    """An argparse type for ``--families``: comma-separated names of the budgeted engine."""
    from .studies.defender import ATTACK_FAMILIES

    names = tuple(v.strip() for v in text.split(","))
    bad = [n for n in names if n not in ATTACK_FAMILIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"--families must be comma-separated names among {', '.join(ATTACK_FAMILIES)}; "
            f"found {text!r}"
        )
    return tuple(dict.fromkeys(names))


def _cmd_defend(args: argparse.Namespace) -> int:
    import time

    from .infra._io import prepare_output_folder, save_figure_atomic, write_text_atomic
    from .infra.config import load_system
    from .infra.tables import format_table
    from .studies.defender import (
        ALL_MONITORS,
        ATTACK_FAMILIES,
        CHAIN_FAMILY,
        CHAIN_REASON,
        CLI_MONITORS,
        chain_rows,
        check_defender_grid,
        defence_game_table,
        defender_grid,
        defender_study,
        frontier_table,
        monitor_label,
        plot_frontier,
        recommend_monitor,
    )

    cfg = load_system(args.system)
    channels = cfg.channels if args.channel is None else [args.channel]
    if args.channel is not None and args.channel not in cfg.designs:
        raise InputError(
            f"--channel must be one of {', '.join(cfg.designs)}; found {args.channel!r}"
        )
    outdir = None if args.out is None else prepare_output_folder(args.out, "--out")
    steps = cfg.steps if args.steps is None else args.steps
    families = ATTACK_FAMILIES if args.families is None else args.families  # None: flag absent
    grid = defender_grid(
        channels=channels,
        protocols=[args.protocol] if args.protocol else ("udp", "tcp"),
        monitors=ALL_MONITORS if args.monitors == "all" else CLI_MONITORS,
        false_alarms=args.false_alarm,
        steps=steps,
        budget=args.budget,
        families=families,
        system=None if args.system is None else str(Path(args.system).resolve()),
    )
    check_defender_grid(grid)  # every region, monitor and attack problem, before any work
    bursty = [c for c in channels if c in cfg.bursty]
    planned = [", ".join(families)] if not bursty else (
        ([f"{', '.join(families)} (IID entries)"] if len(bursty) < len(channels) else [])
        + [f"{CHAIN_FAMILY} (Gilbert-Elliott entries)"])
    _say(f"dosctl defend: {cfg.name}: {len(grid)} points (channels {', '.join(channels)}; "
         f"monitors {args.monitors}; false alarm {', '.join(f'{b:g}' for b in args.false_alarm)}"
         f" by step {steps}; attack families {'; '.join(planned)}), seed {args.seed}")
    for channel in bursty:
        _say(f"channels.{channel} is a Gilbert-Elliott channel: {CHAIN_REASON}; each monitor "
             "is also calibrated under IID deliveries of the same mean, with that threshold's "
             "real false-alarm rate on the chain")
    start = time.perf_counter()
    with _executor("defend", args, len(grid)) as executor:
        df = defender_study(executor=executor, grid=grid, progress=True, seed=args.seed,
                            log=_say)
    elapsed = time.perf_counter() - start
    failed = df[df["error"].notna()]
    for _, row in failed.iterrows():
        name = monitor_label(row["monitor"], row["parameter"], bool(row["scaled"]))
        print(f"dosctl defend: warning: {row['channel']} {row['protocol']} {name} at false "
              f"alarm {row['false_alarm']}: {row['error']}", file=sys.stderr)
    if len(failed) == len(df):
        raise InputError(f"every point of the frontier failed; first: {failed['error'].iloc[0]}")
    on_chain = chain_rows(df)
    game = None
    attacked = bool(df["cost_increase"].notna().any()) if "cost_increase" in df else False
    if attacked:
        rec = recommend_monitor(df)
        front = frontier_table(df)
        searched = dict.fromkeys(
            f for v in (df["searched"].dropna() if "searched" in df else families)
            for f in str(v).split(",") if f)
        print(f"recommended monitor per channel and protocol (false alarm by step {steps}; "
              f"attack families searched: {', '.join(searched)}; margin = worst case under "
              "the paper's running mean with burn-in 10 minus the recommended one's):")
        print(format_table(rec))
        left_out = sorted({lab for v in rec["not_compared"] for lab in str(v).split(",")
                           if lab})
        if left_out:
            print(f"not compared: {', '.join(left_out)} (a searched attack family could not "
                  "run on them, e.g. the free schedule against a Monte Carlo monitor, so their "
                  "worst case found is a weaker lower bound)")
        for _, r in rec.iterrows():
            where = f"{r['channel']} {r['protocol']} at false alarm {r['false_alarm']:g}"
            if bool(r["certified"]):
                verdict = "certified: its bound is below every other monitor's worst case found"
            elif math.isfinite(float(r["upper_increase"])):
                verdict = (f"not certified: its bound {r['upper_increase']:.4g} is above the "
                           f"worst case found against {str(r['overlap']).replace(',', ', ')}")
            else:
                verdict = "not certified: a searched family has no bound"
            line = f"{where}: {r['recommended']}, {verdict}"
            if r["recommended_mixed"]:
                how = "certified" if bool(r["mixed_certified"]) else "not certified"
                line += (f"; against the randomised attack {r['recommended_mixed']} "
                         f"({r['mixed_increase']:.4g}, {how})")
            if r["recommended_before_alarm"]:
                line += (f"; by the cost before the first alarm {r['recommended_before_alarm']}"
                         f" ({r['before_alarm_cost']:.4g})")
            print(line)
        print("\nfrontier (best member of each monitor family):")
        print(format_table(front))
        cols = ["channel", "protocol", "false_alarm", "label"] + [
            c for f in (*families, CHAIN_FAMILY) for c in (f"increase_{f}", f"upper_{f}")
            if c in df.columns]
        print("\nper monitor and attack family: the worst cost increase found (increase_) and "
              "its certified upper bound (upper_; NaN: none), over the nominal cost:")
        print(format_table(df[df["error"].isna() & df["cost_increase"].notna()][cols]))
        if args.game and len(on_chain) < len(df) - len(failed):  # the game needs IID entries
            game = defence_game_table(df)
            print("\nthe randomised defence (the operator draws its monitor; the attacker "
                  "randomises between deterministic schedules, knowing the mixture):")
            print(format_table(game))
    if len(on_chain):
        print(("\n" if attacked else "") + f"monitors on the Gilbert-Elliott channels "
              f"(false alarm by step {steps}; threshold calibrated under the nominal chain, "
              "iid_threshold under IID deliveries of the same mean and its real false-alarm "
              "rate on the chain; the worst Markov attack's chain, good_to_bad and "
              "bad_to_good per link):")
        print(format_table(on_chain[list(_CHAIN_COLUMNS)]))
    print(f"\n{len(df)} points in {elapsed:.1f} s, seed {args.seed}")
    if outdir is not None:
        csv = write_text_atomic(outdir / "frontier.csv", df.to_csv(index=False))
        if game is not None:
            print(f"wrote {write_text_atomic(outdir / 'game.csv', game.to_csv(index=False))}")
        if attacked:
            fig = plot_frontier(df)
            png = save_figure_atomic(fig, outdir / "frontier.png", dpi=120)
            print(f"wrote {csv} and {png}")
        else:
            print(f"wrote {csv} (no frontier.png: no attack was searched)")
    return 0


#: Columns of ``dosctl defend``'s table of the monitors on Gilbert-Elliott channel entries.
_CHAIN_COLUMNS = ("channel", "protocol", "false_alarm", "label", "threshold",
                  "false_alarm_achieved", "calibration", "iid_threshold",
                  "iid_false_alarm_on_chain", "attack_good_to_bad", "attack_bad_to_good")


def _cmd_template(args: argparse.Namespace) -> int:
    from .infra.config import template

    sys.stdout.write(template())
    return 0


_SYSTEM_HELP = "system TOML file (default: the embedded paper test system; `dosctl template` " \
    "prints a commented one to start from)"


def _say(text: str) -> None:
    """Print a line at once, also into a pipe or a log file (no block buffering)."""
    print(text, flush=True)



def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``dosctl`` command."""
    parser = _Parser(
        prog="dosctl",
        description="Denial-of-service attacks on control systems with packet loss.",
    )
    from ._version import __version__

    parser.add_argument("--version", action="version", version=f"dosctl {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's numerical section (or run it on your system)",
        description="Reproduce Section VII of the paper: print the tables, write CSV and PNG.",
    )
    rep.add_argument("--out", default="dosctl-output",
                     help="output folder for the CSV and PNG files (default: %(default)s)")
    rep.add_argument("--system", default=None, help=_SYSTEM_HELP)
    rep.add_argument("--realizations", type=_integer("--realizations", 1), default=None,
                     help="Monte Carlo realisations, an integer >= 1 (default: the system "
                     "file's [simulation] realizations)")
    rep.add_argument("--steps", type=_integer("--steps", 1), default=None,
                     help="run length in steps, an integer >= 1 (default: the config file's "
                     "[simulation] steps)")
    rep.add_argument("--seed", type=_integer("--seed", 0), default=None,
                     help="base seed, an integer >= 0 (default: the config file's "
                     "[simulation] seed)")
    rep.add_argument("--readings-realizations", type=_integer("--readings-realizations", 0),
                     default=None,
                     help="realisations of the history-keeping receding attacker of the memory "
                     "table (running-mean and horizon-mean readings) in closed loop, an integer "
                     ">= 0; 0: not run (default: 8, dosctl.paper.settings.READINGS_REALIZATIONS; "
                     "a certified QP per realisation and step)")
    _add_executor_arguments(rep, "each channel entry and protocol")
    rep.set_defaults(func=_cmd_reproduce)

    ana = sub.add_parser(
        "analyse", help="gates and attack tables for your own system (TOML)",
        description="Gates (reachability, definiteness, mean-square stability), IID and "
        "non-stationary attacks, both protocols, every channel of SYSTEM; costs as the "
        "paper's model and as the exact expectation. On a Gilbert-Elliott channel entry "
        "(model = \"gilbert-elliott\"): the exact moments on its chain with their Monte "
        "Carlo check, the stability margin, the same-mean IID comparison, the paper's "
        "monitor's false alarms and the worst stationary Markov attack inside the region "
        "(table bursty; table not_analysed says what is left out). "
        "Write a config file with `dosctl template`.",
    )
    ana.add_argument("system", nargs="?", default=None, help=_SYSTEM_HELP)
    ana.add_argument("--state", type=_state, default=None,
                     help="state x at which the attacks are computed, as 'x1,x2,...' "
                     "(default: the config file's x_mean)")
    ana.add_argument("--attack", type=_jamming_attack, default=None,
                     help="also the budgeted jammer's certified worst schedule over the file's "
                     "[simulation] steps: jamming (the file's [jamming] table) or "
                     "'jamming(count=N, window=W, per_input=true)' (default: the file's "
                     "[jamming] table, if any)")
    ana.add_argument("--json", action="store_true", help="print JSON for scripts")
    ana.set_defaults(func=_cmd_analyse)

    sim = sub.add_parser(
        "simulate", help="Monte Carlo closed-loop run under an attack",
        description="Simulate the closed loop (vectorised Monte Carlo) under an attack.",
    )
    sim.add_argument("--system", default=None, help=_SYSTEM_HELP)
    sim.add_argument("--channel", default=None,
                     help="channel entry: a [channels.NAME] of the config file "
                     "(default: the file's only entry, or 'independent')")
    sim.add_argument("--protocol", default="udp", choices=["udp", "tcp"],
                     help="operator's protocol: udp (UDP-like) or tcp (TCP-like) "
                     "(default: %(default)s)")
    sim.add_argument("--attack", type=_attack, default="nominal",
                     help="nominal, iid, nonstationary, a fixed delivery probability in "
                     "[0, 1], or one per input, comma-separated, for independent channels "
                     "(e.g. 0.6,0.0), or the budgeted jammer's certified worst schedule: "
                     "jamming (the file's [jamming] table) or 'jamming(count=N, window=W, "
                     "per_input=true)'; on a Gilbert-Elliott channel entry only nominal "
                     "(the deliveries drawn by its chain) (default: %(default)s)")
    sim.add_argument("--steps", type=_integer("--steps", 1), default=None,
                     help="run length in steps, an integer >= 1 (default: the config file's "
                     "[simulation] steps)")
    sim.add_argument("--realizations", type=_integer("--realizations", 1), default=None,
                     help="Monte Carlo realisations, an integer >= 1 (default: the system "
                     "file's [simulation] realizations)")
    sim.add_argument("--seed", type=_integer("--seed", 0), default=None,
                     help="random seed, an integer >= 0 (default: the config file's "
                     "[simulation] seed)")
    sim.add_argument("--monitor", type=_monitor, default=None, metavar="LABEL",
                     help="the operator's delivery monitor, spelt as dosctl defend prints it: "
                     "running_mean(burn_in=B), window(w=W), ewma(lambda=L) or "
                     "cusum(kappa=K), optionally followed by ' scaled' (independent "
                     "channels); its threshold is calibrated as dosctl defend does, to "
                     "P(false alarm by the last step) <= --false-alarm at the nominal "
                     "deliveries (exactly, or by Monte Carlo with --seed for the EWMA), "
                     "unless the label gives it, e.g. cusum(kappa=0.2, threshold=3.5). "
                     "Prints the alarm rate by the last step with its 99%% Clopper-Pearson "
                     "interval and the exact alarm probability where the monitor has one; "
                     "named attacks still respect the channel's detection region (default: "
                     "the paper's running mean on that region, tested from step 1, as the "
                     "CSV's alarm column)")
    sim.add_argument("--false-alarm", type=_false_alarm, default=None, metavar="BETA",
                     help="false-alarm target of --monitor's calibration, a probability in "
                     "(0, 1) (default: 0.01, as dosctl defend)")
    sim.add_argument("--out", type=_out_file, default=None,
                     help="write the tidy run to this CSV file (checked before computing)")
    sim.set_defaults(func=_cmd_simulate)

    swp = sub.add_parser(
        "sweep", help="studies beyond the paper (regimes, memory, random plants, detection)",
        description="Run a study over a parameter grid with a local process pool.",
    )
    swp.add_argument("study", choices=["regime", "memory", "random", "detection"],
                     help="which study to run")
    swp.add_argument("--out", type=_out_file, default=None,
                     help="CSV file for the table (a resumable journal is kept beside it)")
    swp.add_argument("--system", default=None,
                     help="system TOML file for the regime, memory and detection studies "
                     "(default: the embedded paper test system): detection on its channel "
                     "entries, regime and memory on its plant (that of its first channel "
                     "entry) with their own channels; the random study draws its own plants")
    _add_executor_arguments(swp)
    swp.set_defaults(func=_cmd_sweep)

    dfd = sub.add_parser(
        "defend", help="choose the delivery monitor that minimises the worst attack",
        description="Calibrate every monitor of a grid (running mean, window, EWMA, CUSUM) to "
        "a common false-alarm rate, find the worst attack against each under an alarm budget, "
        "and print the monitor minimising the worst case, per channel and protocol.",
    )
    dfd.add_argument("system", nargs="?", default=None, help=_SYSTEM_HELP)
    dfd.add_argument("--false-alarm", type=_rates, default=[0.01],
                     help="false-alarm probability by the last step, in (0, 1); several "
                     "comma-separated rates draw a frontier (default: 0.01)")
    dfd.add_argument("--steps", type=_integer("--steps", 1), default=None,
                     help="run length T in steps, an integer >= 1 (default: the config file's "
                     "[simulation] steps)")
    dfd.add_argument("--budget", type=_budget, default=0.1,
                     help="the attacker's alarm budget P(alarm by T) <= BETA, the same for "
                     "every monitor, a probability in [0, 1] (default: %(default)s)")
    dfd.add_argument("--families", type=_attack_families, default=None,
                     help="attack families searched, comma-separated among iid, front-loaded, "
                     "schedule, mixed (default: all four, the slowest; iid alone is far quicker "
                     "but misses the time-varying attacks, which are the worst against every "
                     "monitor; mixed is the attacker who randomises between deterministic "
                     "schedules); on a Gilbert-Elliott entry the attacker sets the chain "
                     "instead (the worst stationary Markov attack, family markov)")
    dfd.add_argument("--game", action="store_true",
                     help="also solve the randomised defence: the operator draws its monitor "
                     "at random, the attacker randomises between deterministic schedules "
                     "(minutes per channel and protocol)")
    dfd.add_argument("--monitors", choices=["quick", "all"], default="quick",
                     help="monitor grid: quick (the paper's running mean and the members with "
                     "cheap exact alarm probabilities) or all (every family: burn-ins 0/10/20, "
                     "windows 5/10/16, EWMA 0.1/0.2/0.3, CUSUM 0.05/0.1/0.2) "
                     "(default: %(default)s)")
    dfd.add_argument("--channel", default=None,
                     help="one channel entry of the config file (default: all)")
    dfd.add_argument("--protocol", default=None, choices=["udp", "tcp"],
                     help="one protocol (default: both)")
    dfd.add_argument("--seed", type=_integer("--seed", 0), default=0,
                     help="base seed of the Monte Carlo parts, an integer >= 0 (default: 0)")
    dfd.add_argument("--out", default=None,
                     help="folder for frontier.csv and frontier.png (created; checked before "
                     "computing)")
    _add_executor_arguments(dfd)
    dfd.set_defaults(func=_cmd_defend)

    tpl = sub.add_parser(
        "template", help="print a commented config file to start from",
        description="Print a commented system TOML file listing every table and key with its "
        "type, default and meaning (the paper's test system as values). Save it with "
        "`dosctl template > my_system.toml`.",
    )
    tpl.set_defaults(func=_cmd_template)
    return parser


def _unrecognized(parser: argparse.ArgumentParser, command: str, extra: list[str]) -> NoReturn:
    """Report arguments no parser took, as an error of the command (closest flag suggested)."""
    sub = parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            sub = action.choices.get(command, parser)
    flags = [f for a in sub._actions for f in a.option_strings]
    hint = ""
    first = next((e for e in extra if e.startswith("--")), None)
    if first is not None:
        close = difflib.get_close_matches(first.split("=")[0], flags, n=1)
        hint = f"; did you mean {close[0]}?" if close else ""
    sub.error(f"unrecognized arguments: {' '.join(extra)}{hint} (see dosctl {command} --help)")


class _QuietOnClosedPipe:
    """``sys.stdout`` that goes quiet when its reader closes the pipe (``dosctl ... | head``).

    The command goes on and writes every file it was asked to (``--out``); only what it
    prints is dropped.  File descriptor 1 is pointed at ``os.devnull``, so the interpreter's
    last flush at exit finds no broken pipe either.
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self.closed_pipe = False

    def write(self, text: str) -> int:
        if not self.closed_pipe:
            try:
                return int(self._stream.write(text))
            except BrokenPipeError:
                self._silence()
        return len(text)

    def flush(self) -> None:
        if not self.closed_pipe:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._silence()

    def _silence(self) -> None:
        self.closed_pipe = True
        with contextlib.suppress(OSError, ValueError, AttributeError):
            fd = self._stream.fileno()
            null = os.open(os.devnull, os.O_WRONLY)
            try:
                os.dup2(null, fd)
            finally:
                os.close(null)

    def __getattr__(self, name: str) -> Any:  # isatty, fileno, encoding, ...
        return getattr(self._stream, name)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dosctl`` command; returns the exit status.

    Returns
    -------
    int
        0 on success, 2 for an error in the user's input (one line on stderr), 130 when
        interrupted.
    """
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:
            _unrecognized(parser, args.command, extra)
    except SystemExit as exc:
        if exc.code in (0, None):
            raise  # --help and --version end the program as argparse intends
        return int(exc.code) if isinstance(exc.code, int) else 2
    stdout = sys.stdout
    sys.stdout = _QuietOnClosedPipe(stdout)
    try:
        status: int = args.func(args)
        sys.stdout.flush()
    except DosctlError as exc:
        print(f"dosctl {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"dosctl {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        from ._signals import interrupt_reason

        print(f"dosctl: interrupted ({interrupt_reason(exc)})", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", 2))
    finally:
        sys.stdout = stdout
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
