"""``dosctl reproduce``: the paper's numerical section (Section VII), on any system file.

For every channel configuration of the system (the paper's test system has a shared channel
0.7 and independent channels diag(0.7, 0.01)), under UDP-like and TCP-like operation, three
attacks:

* ``nominal``: the channel as the operator assumes it;
* ``iid``: the optimal IID attack of Theorems 1-2 (shared channel) or of the per-channel box QP
  (independent channels), computed at the initial state and held fixed over the run: IID means
  a constant delivery mean, so its detection probability is exact
  (:func:`~dosctl.alarm_probability`);
* ``nonstationary``: the Section VI attack, re-solved from the current state at every step with
  its first block applied (receding horizon), so it adapts to each realisation.

The table ``memory`` answers the paper's claim that memory pays for each reading of the
detection constraint (:data:`READINGS`): Section VI as printed (``per-step``: the receding
attacker of the run above), the monitor's running mean after its burn-in (``running-mean``) and
the mean over the horizon (``horizon-mean``), and the attack under an exact alarm budget equal
to the IID attack's detection probability (:func:`dosctl.attacks.budgeted.budgeted_attack`,
``alarm-budget``: a schedule fixed in advance over the run, its terminal cost and catch
probability exact, its run Monte Carlo).  Every reading but the budget also gets its certified
open-loop optimum at ``X_0`` over the horizon (expected horizon cost, the paper's model, and its
gain over the best constant schedule).  The receding attacker that keeps the monitor's
history under ``running-mean`` and ``horizon-mean``
(:class:`dosctl.attacks.policy.NonStationaryPolicy` with ``delivered``) is run in closed loop
with ``readings_realizations=R'`` realisations (default :data:`READINGS_REALIZATIONS`;
``dosctl reproduce --readings-realizations R'``): each of its ``R' x T`` decisions is a
certified polytope QP (tolerance :data:`READINGS_TOL`) with no reuse across realisations (the
history differs), by far the slowest part of the reproduction (slowest under UDP-like on
independent channels, and under ``running-mean`` more than ``horizon-mean``; each row records
its ``closed_loop_seconds``), so each such run is a task of its own on the executor.  With
``R' = 0`` those rows give the open-loop optimum and say ``closed loop not run``.  Otherwise
they give the terminal cost
with its 99 % interval, the gain over an IID run of the same ``R'`` realisations and seed
(common random numbers: the IID attack is re-run with ``R'`` realisations for this comparison),
the Monte Carlo probability that the paper's monitor catches it (burn-in
:data:`DETECTION_BURN_IN`, the monitor object of the other rows; under running-mean the attacker
plans against that monitor's region and burn-in, keeping the *expected* running mean inside it,
while the monitor tests the realised one), and how many of its decisions were relaxed (the
history made the window infeasible) or not certified within the node limit.

The paper's "terminal cost" is read as the mean over realisations of the cumulative stage cost
at the last step (:attr:`dosctl.Simulation.terminal_cost`). The paper's reported numbers
(:data:`PAPER_TERMINAL_COSTS`) appear only when the system is the paper's test system,
recognised by its content (:func:`paper_channels`), whatever the file is called.

Every row of ``terminal_costs`` names the channel, protocol, attack, seed, steps and
realisations of its run, so ``dosctl simulate --system FILE --channel C --protocol P --attack A
--steps S --realizations R --seed K`` re-runs it.

The reproduction is split by concept, each module importable on its own; this module is the
command (output folder, printed tables, manifest) and the entrance that re-exports the rest:

* :mod:`~dosctl.paper.section7`: what the paper gives (its test system, its reported numbers,
  :func:`paper_channels`);
* :mod:`~dosctl.paper.settings`: the reproduction's choices (attacks, protocols, burn-in,
  readings);
* :mod:`~dosctl.paper.runs`: the runs and their tables (:func:`run_reproduction`,
  :class:`Reproduction`), with the "memory" table's rows from
  :mod:`~dosctl.paper.memory_table`;
* :mod:`~dosctl.paper.claims`: the paper's claims checked (:func:`claims_table`);
* :mod:`~dosctl.paper.figures`: Figs. 3-4 (drawn by :mod:`dosctl.plot`);
* :mod:`~dosctl.paper.manifest`: ``manifest.json``.
"""

from __future__ import annotations

import os
import platform
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from .._signals import interrupt_reason, terminate_as_interrupt
from .._validate import as_int
from ..infra._io import output_lock, prepare_output_folder, sha256_file, write_text_atomic
from ..infra.config import SystemConfig, load_system
from ..infra.tables import format_table
from .claims import claims_table
from .figures import _figures
from .manifest import MANIFEST_FORMAT, _manifest, _now, _write_manifest
from .runs import Reproduction, _count, bursty_left_out, run_reproduction
from .section7 import PAPER_A as PAPER_A
from .section7 import PAPER_B as PAPER_B
from .section7 import PAPER_CHANNELS as PAPER_CHANNELS
from .section7 import PAPER_TERMINAL_COSTS, paper_channels
from .settings import ATTACKS as ATTACKS
from .settings import DETECTION_BURN_IN, MEMORY_PRINTED
from .settings import MEMORY_BUDGET_FAMILIES as MEMORY_BUDGET_FAMILIES
from .settings import MEMORY_LEVEL as MEMORY_LEVEL
from .settings import PROTOCOLS as PROTOCOLS
from .settings import READINGS as READINGS
from .settings import READINGS_MAX_NODES as READINGS_MAX_NODES
from .settings import READINGS_REALIZATIONS as READINGS_REALIZATIONS
from .settings import READINGS_TOL as READINGS_TOL

__all__ = [
    "MANIFEST_FORMAT",
    "PAPER_TERMINAL_COSTS",
    "Reproduction",
    "claims_table",
    "paper_channels",
    "reproduce",
    "run_reproduction",
]


def reproduce(
    out: str | Path = "dosctl-output",
    system: str | Path | None = None,
    realizations: int | None = None,
    echo: Callable[[str], None] = print,
    progress: bool | None = None,
    *,
    steps: int | None = None,
    seed: int | None = None,
    readings_realizations: int = READINGS_REALIZATIONS,
    executor: Executor | None = None,
) -> Reproduction:
    """Run the reproduction, print the tables through ``echo``, write CSV, PNG and a manifest.

    ``out`` is checked before any computation, and stale temporaries of killed runs in it are
    removed. Every file is written atomically (temporary file, then rename) with the usual
    permissions. ``manifest.json`` is written first with ``"status": "running"`` and rewritten
    last with ``"complete"`` (or ``"failed"`` and the error), so a folder always says which run
    its files come from:

    .. code-block:: text

        {"format": "dosctl-reproduce-manifest/1", "run_id": "<uuid4 hex>",
         "dosctl_version": "<dosctl.__version__>", "python": "<x.y.z>", "pid": 1234,
         "system": {"name": ..., "path": ..., "sha256": ..., "paper_system": true,
                    "channels": {"shared": {"delivery": 0.7, "epsilon": 0.1}, ...}},
         "seed": 0, "realizations": 1000, "steps": 50, "readings_realizations": 10,
         "left_out": [],
         "started_at": "2026-01-01T00:00:00Z", "status": "complete",
         "finished_at": "2026-01-01T00:00:12Z", "seconds": 12.3,
         "files": [{"name": "terminal_costs.csv", "sha256": ..., "bytes": ...}, ...]}

    ``left_out`` lists, per Gilbert-Elliott channel entry, what is computed on it, what is
    left out and why (:func:`~dosctl.paper.runs.bursty_left_out`), also printed before the
    runs; ``system.channels`` records every entry's keys (a bursty one's chain).

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing).
    system : path, optional
        System TOML file (default: the embedded paper test system).
    realizations, steps, seed : int, optional
        Override the file's ``[simulation]`` settings (see :func:`run_reproduction`).
    readings_realizations : int, optional
        Realisations of the history-keeping closed-loop rows of the ``memory`` table (see
        :func:`run_reproduction`; default
        :data:`~dosctl.paper.settings.READINGS_REALIZATIONS`, ``0``: not run); recorded in the
        manifest.
    echo : callable
        Where the text goes.
    progress : bool, optional
        Progress bar (``None``: only on a terminal).
    executor : concurrent.futures.Executor, optional
        Where the configurations and the history-keeping runs run (see
        :func:`run_reproduction`; ``dosctl reproduce`` passes a local process pool of one
        worker per core, ``--workers N`` one of ``N``, ``--dask ADDRESS`` a dask cluster's);
        ``None``: in this process.

    Returns
    -------
    Reproduction
        The tables and simulations.

    Raises
    ------
    OutputError
        If ``out`` is an existing file, cannot be created or is not writable (before any work).
    ConfigError, InputError
        On an invalid system file or setting.
    """
    from .._version import __version__

    # every input is checked before anything is created or computed
    cfg = load_system(system)
    R = _count("realizations", realizations, cfg.realizations, 1)
    T = _count("steps", steps, cfg.steps, 1)
    base_seed = _count("seed", seed, cfg.seed, 0)
    Rr = as_int("readings_realizations", readings_realizations, minimum=0)
    outdir = prepare_output_folder(out, "out")
    paper = paper_channels(cfg)
    base: dict[str, Any] = {
        "format": MANIFEST_FORMAT,
        "run_id": uuid.uuid4().hex,
        "dosctl_version": __version__,
        "python": platform.python_version(),
        "pid": os.getpid(),
        "system": {
            "name": cfg.name,
            "path": str(cfg.path),
            "sha256": sha256_file(cfg.path),
            "paper_system": bool(paper),
            # each entry as the file gives it (a Gilbert-Elliott entry: its chain)
            "channels": {c: cfg.entry(c) for c in cfg.channels},
        },
        "left_out": bursty_left_out(cfg),
        "seed": base_seed,
        "realizations": R,
        "steps": T,
        "readings_realizations": Rr,
        "started_at": _now(),
    }
    with output_lock(outdir, "out"), terminate_as_interrupt():
        return _run_and_write(cfg, outdir, base, paper, R, T, base_seed, Rr, echo, progress,
                              executor)


def _run_and_write(
    cfg: SystemConfig,
    outdir: Path,
    base: dict[str, Any],
    paper: dict[str, str],
    R: int,
    T: int,
    base_seed: int,
    Rr: int,
    echo: Callable[[str], None],
    progress: bool | None,
    executor: Executor | None = None,
) -> Reproduction:
    """Run the reproduction into the held ``outdir``; the manifest says how it ended."""
    _write_manifest(outdir, _manifest(base, "running", [], outdir, finished_at=None))
    written: list[Path] = []
    t0 = time.perf_counter()
    try:
        # what the run is, said first: the runs take a while and a log shows nothing else
        echo(f"dosctl reproduce: {cfg.name}")
        echo(f"system file: {cfg.path}")
        beside = (
            "the paper's values beside ours"
            if paper
            else "not the paper's test system: its values are not shown"
        )
        readings = ("" if not Rr else
                    f" ({Rr} for the history-keeping attacker of the memory table)")
        echo(f"{R} realisations{readings} x {T} steps per configuration; {beside}\n")
        for item in base["left_out"]:
            echo(f"channels.{item['channel']} is a Gilbert-Elliott channel: computed "
                 f"{'; '.join(item['computed'])}. Left out: {'; '.join(item['left_out'])}, "
                 f"because {item['reason']} (recorded in manifest.json, left_out)\n")
        rep = run_reproduction(cfg, realizations=R, steps=T, seed=base_seed, progress=progress,
                               readings_realizations=Rr, log=echo, executor=executor)
        titles = {
            "terminal_costs": "Terminal cost (mean cumulative stage cost at the last step)",
            "horizon_costs": "Expected horizon cost at X_0 (paper's model, eq11/eq:31)",
            "detection": f"Detection: probability of an alarm by the last step (burn-in "
            f"{DETECTION_BURN_IN})",
            "claims": "The paper's claims on this system",
            "memory": "Does memory pay? The non-stationary attack under each reading of the "
            "detection constraint and under an exact alarm budget (P(alarm by the last step) "
            "<= the IID attack's), terminal cost and probability that the monitor catches it "
            f"by step {T} (burn-in {DETECTION_BURN_IN}; exact for fixed schedules, Monte Carlo "
            "with its 99% interval for state feedback)",
        }
        for key, df in rep.tables.items():
            shown = df[[c for c in MEMORY_PRINTED if c in df]] if key == "memory" else df
            echo(f"{titles[key]}:\n{format_table(shown) if len(df) else '(none: left out)'}\n")
            written.append(write_text_atomic(outdir / f"{key}.csv", df.to_csv(index=False)))
        written += _figures(rep, outdir)
    except BaseException as exc:
        stopped = isinstance(exc, KeyboardInterrupt)
        _write_manifest(outdir, _manifest(
            base, "interrupted" if stopped else "failed", [p for p in written if p.is_file()],
            outdir, finished_at=_now(), seconds=round(time.perf_counter() - t0, 3),
            error=(f"interrupted by {interrupt_reason(exc)}" if stopped
                   else f"{type(exc).__name__}: {exc}"),
        ))
        raise
    manifest = _write_manifest(outdir, _manifest(
        base, "complete", written, outdir, finished_at=_now(),
        seconds=round(time.perf_counter() - t0, 3),
    ))
    echo(f"wrote {len(written) + 1} files to {outdir}/ in {rep.seconds:.1f} s "
         f"(manifest: {manifest.name})")
    return rep
