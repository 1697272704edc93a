"""What one erratum check is: a paper label, a function of the instances, one table row.

A :class:`Check` is one row of :func:`dosctl.paper.errata.errata`: it evaluates one closed form
of the paper **as printed** against direct evaluation of the expected cost on the instances
of a :class:`Context` and returns its row (:func:`row`, :func:`holds_row`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..._validate import FloatArray
from ...model.design import MPCDesign
from ...monitors.detection import DetectionRegion
from .witness import close, fmt, xs

__all__ = ["COLUMNS", "Check", "Context", "holds_row", "row"]

#: Columns of the errata table, in order.
COLUMNS = (
    "label",
    "status",
    "as printed",
    "corrected",
    "witness",
    "printed fails on witness",
    "instance",
)


@dataclass(frozen=True)
class Context:
    """The instances the checks run on.

    Parameters
    ----------
    main : MPCDesign
        Scalar-channel design of the rows that hold on any design.
    main_x : ndarray
        Witness state of ``main``.
    main_name : str
        How the ``instance`` column names ``main``.
    indep : MPCDesign
        Design with independent nominal channels of different means.
    indep_x : ndarray
        Witness state of ``indep``.
    indep_name : str
        How the ``instance`` column names ``indep``.
    region : DetectionRegion
        Region ``C(mu, eps)`` of ``main``.
    """

    main: MPCDesign
    main_x: FloatArray
    main_name: str
    indep: MPCDesign
    indep_x: FloatArray
    indep_name: str
    region: DetectionRegion


@dataclass(frozen=True)
class Check:
    """One erratum check: the paper label its row names and the function computing the row.

    Parameters
    ----------
    label : str
        The ``label`` column of the row (equation label, lemma or section).
    run : callable
        ``run(context) -> dict``, the row.
    """

    label: str
    run: Callable[[Context], dict[str, Any]]


def row(
    label: str,
    status: str,
    printed_text: str,
    corrected: str,
    witness: str,
    fails: bool,
    instance: str,
) -> dict[str, Any]:
    """One row of the errata table (columns :data:`COLUMNS`).

    Parameters
    ----------
    label : str
        Equation label, lemma or section.
    status : str
        ``"erratum"``, ``"holds"`` or ``"note"``.
    printed_text : str
        The form as printed.
    corrected : str
        The corrected form.
    witness : str
        The numbers that show it.
    fails : bool
        The printed form fails on the witness.
    instance : str
        The instance the witness was computed on.
    """
    return {
        "label": label,
        "status": status,
        "as printed": printed_text,
        "corrected": corrected,
        "witness": witness,
        "printed fails on witness": bool(fails),
        "instance": instance,
    }


def holds_row(
    label: str, printed_text: str, pv: float, dv: float, what: str, x: FloatArray, inst: str
) -> dict[str, Any]:
    """The row of a form that is compared by value: it holds when ``pv`` and ``dv`` agree.

    Parameters
    ----------
    label : str
        Equation label.
    printed_text : str
        The form as printed.
    pv : float
        The printed form's value.
    dv : float
        The direct value.
    what : str
        How the direct value was computed.
    x : ndarray
        The witness state.
    inst : str
        The instance.
    """
    ok = close(pv, dv, 1e-6)
    return row(
        label,
        "holds" if ok else "erratum",
        printed_text,
        "(as printed)" if ok else "see witness",
        f"printed {fmt(pv)} vs {what} {fmt(dv)} at x={xs(x)}",
        not ok,
        inst,
    )
