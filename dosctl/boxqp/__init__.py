r"""Certified global maximisation of a box-constrained quadratic.

The problem is

.. math:: \max_{lo \le a \le hi} f(a) = a^\top H a + c^\top a,

with ``H`` symmetric and of any inertia.  :func:`maximize_box_qp` returns the best point it
found together with a *valid* upper bound on the maximum; ``certified`` is True only when the
two agree to ``tol * max(1, |value|)``.  :func:`enumerate_box_qp` is an exact, exhaustive
reference for small problems.

Method
------
The box is mapped to the unit cube, :math:`a = lo + (hi - lo) \circ z`.  A coordinate with
``H_ii >= 0`` is a *vertex coordinate*: ``f`` is convex along it, so some maximiser has it at
a bound and it can be treated as binary; there :math:`z_i^2 = z_i` lets its diagonal entry move
into the linear term (the "vertex form", exact on vertices).  The other coordinates are
*spatial* (``H_ii < 0``) and are branched on by bisection.

Each node of a best-first branch-and-bound is bounded by the smaller of two relaxations:

* **concave relaxation (alphaBB / diagonal shift).**  For a diagonal ``d`` (any sign on vertex
  coordinates, ``d_i >= 0`` on spatial ones)
  :math:`g_d(z) = f(z) + \sum_i d_i (z_i - l_i)(u_i - z_i)` is ``>= f`` where it matters and is
  concave once :math:`Q - \mathrm{diag}(d) \preceq 0`, checked by eigenvalues before the QP
  is handed to proxqp (proxqp given a nonconvex QP reports success at a stationary point, so it
  never sees one).  ``d`` starts as the minimal uniform shift and is improved at the root by a
  few descent steps on the convex function :math:`v \mapsto \max g_{v + \lambda_{\max}(Q -
  \mathrm{diag}(v))}` when the cheaper bounds do not certify.
* **McCormick bound in Lagrangian form** (:mod:`~dosctl.boxqp.lagrangian`).  Each product
  ``z_i z_j`` is over-estimated on the node box by a convex combination, with multiplier
  :math:`\lambda_{ij} \in [0, 1]`, of the two faces of its McCormick envelope; the result is
  separable, so its maximum over the box (squares kept exact) is a closed-form upper bound for
  *every* choice of multipliers.  The multipliers are first made complementary to the
  incumbent (pure arithmetic, often exact on the attack problems), then the degenerate ones
  next to the coordinates where that is not tight are chosen by a small HiGHS LP (highspy,
  one instance kept alive), and only then by the full dual LP.  On vertex-only nodes this
  bound comes first; with spatial coordinates the concave one does.

**Validity of the bounds under inexact solves.**  Neither solver's objective is trusted.

* For the concave QP, any point ``z`` of the box gives the Frank-Wolfe bound
  :math:`\max_{box} g \le g(z) + \sum_i \max(\nabla_i (u_i - z_i), \nabla_i (l_i - z_i))`, valid
  by concavity whatever the accuracy of ``z``; if the computed largest eigenvalue ``e`` of the
  quadratic part is not negative (rounding), ``max(e, 0) * sum((u - l)**2)`` is added, which
  covers the missing curvature.
* For the McCormick bound, whatever multipliers an LP solver returns are clipped to
  ``[0, 1]`` and the bound is evaluated by our own arithmetic, with a rounding allowance of a
  few ulps per term; the LP's objective and status are never used as a bound.

Incumbents come from rounding relaxation solutions followed by 1-flip / 2-flip local search on
vertex coordinates and exact coordinate ascent on spatial ones.  Gradient-sign propagation
fixes coordinates whose partial derivative has one sign over a node's box.  Problems with a
negative semidefinite ``H`` are solved by one convex QP (method ``"concave-qp"``); small ones
by vectorised enumeration (method ``"enumeration"``).  Everything is deterministic.

Layout
------
``result`` (:class:`BoxQPResult`), ``_problem`` (checks, the change of variables),
``enumeration`` (exact reference), ``local_search`` (incumbents), ``concave`` (the only place
dosctl calls proxqp), ``bounds`` (propagation, diagonal shift), ``lagrangian`` (McCormick
bound), ``branch_and_bound`` and ``solve`` (the public driver, BLAS held to one thread);
``polytope`` (:func:`maximize_polytope_qp`: the same problem with linear rows, certified) and
``polytope_enumeration`` (:func:`enumerate_polytope_qp`, its exact reference).
"""

from __future__ import annotations

from .enumeration import enumerate_box_qp
from .polytope import maximize_polytope_qp
from .polytope_enumeration import enumerate_polytope_qp
from .result import BoxQPResult
from .solve import maximize_box_qp

__all__ = [
    "BoxQPResult",
    "enumerate_box_qp",
    "enumerate_polytope_qp",
    "maximize_box_qp",
    "maximize_polytope_qp",
]
