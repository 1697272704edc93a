r"""Errata of Sections IV-V of the paper, one small check per erratum, each witness computed live.

:func:`errata` evaluates every closed form of "IID Attack Construction" and "Cost Increase
Analysis" **as printed** (literally: :math:`X^\top F^\top G^{-1}(\cdot)G^{-1}FX`, the printed
gains, signs and candidate sets; :func:`dosctl.paper.fixtures.printed`) against direct
evaluation of the paper's expected cost (:meth:`MPCDesign.expected_cost` /
:meth:`MPCDesign.attack_quadratic`, dense grids, finite differences) on real instances, and
reports the corrected form. Rows whose printed form holds are kept (``status = "holds"``) so
the table is a complete audit.

One :class:`~dosctl.paper.errata.check.Check` per row, named by its paper label, collected in
:data:`CHECKS` in table order: Section IV-A (:mod:`~dosctl.paper.errata.section_iv_udp`),
Section IV-B (:mod:`~dosctl.paper.errata.section_iv_tcp`), Section V
(:mod:`~dosctl.paper.errata.section_v`).

Instances
---------
* the paper system (``dosctl.load_system()``): channel ``shared`` (:math:`\mu = 0.7`) and
  ``independent`` (``diag(0.7, 0.01)``), state ``x_mean = (1, 1)``; or the ``design``/``x``
  given to :func:`errata` in their place;
* the paper plant with another scalar delivery (:func:`~dosctl.paper.fixtures.paper_variant`)
  where an erratum needs a regime (``mu = 0.6`` for eq44, ``0.3`` for the TCP-like condition,
  ``0.9`` for lem1);
* fixtures found by search (:data:`~dosctl.paper.fixtures.FIXTURES`,
  :func:`~dosctl.paper.fixtures.fixture_design`): a concave UDP-like plant and an
  independent-channel TCP-like plant with all :math:`\mu_i > 1/2`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..._validate import as_vector, ensure_instance
from ...errors import InputError
from ...infra.config import load_system
from ...model.design import MPCDesign
from ...monitors.detection import DetectionRegion
from ..fixtures import FIXTURES, fixture_design, paper_variant, printed
from . import section_iv_tcp, section_iv_udp, section_v
from .check import COLUMNS, Check, Context

__all__ = ["CHECKS", "COLUMNS", "FIXTURES", "errata", "fixture_design", "paper_variant", "printed"]

#: Every check, in table order (Section IV-A, IV-B, V).
CHECKS: tuple[Check, ...] = section_iv_udp.CHECKS + section_iv_tcp.CHECKS + section_v.CHECKS


def _context(design: MPCDesign | None, x: Any) -> Context:
    """The instances of the table: the given design and state, or the paper system's."""
    cfg = load_system()
    if design is None:
        main = cfg.designs["shared"]
        main_name = "paper system (shared, mu = 0.7)"
    else:
        main = ensure_instance("design", design, MPCDesign)
        main_name = "given design"
    main_x = main.plant.x_mean.copy() if x is None else as_vector("x", x, main.plant.n)
    if not np.any(main_x):
        raise InputError("x must be a nonzero state for the witnesses; found x = 0")
    uniform = bool(np.all(main.plant.delivery == main.plant.delivery[0]))
    if design is not None and not uniform:
        indep, indep_x, indep_name = main, main_x, main_name
        mu0 = float(np.mean(main.plant.delivery))
        main = paper_variant(mu0, main)
        main_name = f"given design with scalar delivery {mu0:g}"
    else:
        indep = cfg.designs["independent"]
        indep_x = indep.plant.x_mean.copy()
        indep_name = "paper system (independent, diag(0.7, 0.01))"
    mu = float(main.plant.delivery[0])
    eps = cfg.epsilon["shared"]
    region = DetectionRegion(mu, float(eps) if isinstance(eps, float) else float(eps[0]))
    return Context(main, main_x, main_name, indep, indep_x, indep_name, region)


def errata(design: MPCDesign | None = None, x: Any = None) -> pd.DataFrame:
    """The errata table of Sections IV-V, every witness computed now.

    Parameters
    ----------
    design : MPCDesign, optional
        Instance for the rows that hold on any design (default: the paper system's shared
        channel). With a design whose nominal means differ across inputs it also serves the
        independent-channel rows; otherwise those use the paper's ``independent`` channel.
        Regime-specific rows always use their fixtures (see the ``instance`` column).
    x : array_like (n,), optional
        Witness state (default: the design's ``x_mean``).

    Returns
    -------
    pandas.DataFrame
        One row per check of :data:`CHECKS`. Columns ``label`` (equation label or lemma),
        ``status`` (``"erratum"``, ``"holds"``, ``"note"``), ``as printed``, ``corrected``,
        ``witness``, ``printed fails on witness``, ``instance``.
    """
    ctx = _context(design, x)
    return pd.DataFrame([check.run(ctx) for check in CHECKS], columns=list(COLUMNS))
