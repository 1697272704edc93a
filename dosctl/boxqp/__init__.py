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
  is solved, by projected Newton steps (proxqp only where those leave a Frank-Wolfe gap; given
  a nonconvex QP proxqp reports success at a stationary point, so it never sees one).
  ``d`` starts as the minimal uniform shift and is improved at the root by a few descent
  steps on the convex function :math:`v \mapsto \max g_{v + \lambda_{\max}(Q -
  \mathrm{diag}(v))}` when the cheaper bounds do not certify.
* **McCormick bound in Lagrangian form** (:mod:`~dosctl.boxqp.lagrangian`).  Each product
  ``z_i z_j`` is over-estimated on the node box by a convex combination, with multiplier
  :math:`\lambda_{ij} \in [0, 1]`, of the two faces of its McCormick envelope
  (:mod:`~dosctl.boxqp.envelope`); the result is separable, so its maximum over the box (squares
  kept exact) is a closed-form upper bound for *every* choice of multipliers.  The multipliers are
  first made complementary to the incumbent (pure arithmetic, often exact on the attack problems),
  then the degenerate ones next to the coordinates where that is not tight are chosen by a small
  HiGHS LP (highspy, one instance kept alive), and only then by the full dual LP.  On vertex-only
  nodes this bound comes first; with spatial coordinates the concave one does.  Between the
  complementary multipliers and the LPs, a greedy repair (:mod:`~dosctl.boxqp.repair`) moves the
  free multipliers at the incumbent vertex so that it maximises the separable bound; on the
  paper's attack problems it certifies the root without any LP.
* **Shor-RLT bound** (:mod:`~dosctl.boxqp.shor`).  When the search passes 10 nodes,
  non-negative products of bound factors and a diagonal shift are folded into the objective,
  with multipliers from Polyak subgradient steps on the root bound (the Lagrangian dual of the
  Shor relaxation with RLT constraints).  Every later node re-anchors the products on its own
  box (``(z_i - l_i)(u_j - z_j)`` and so on: the same quadratic part, never a weaker bound, and
  one that shrinks with the box) and bounds that objective by the concave QP with its own
  shift.  Where that does not prune, the multipliers whose products are positive at the
  node's relaxation point are dropped and the bound taken again (the root's multipliers stall
  a few hundredths above the optimum next to it otherwise).  The McCormick LP then runs only
  while it keeps pruning nodes the other bounds left open.

**Propagation tree (vertex-only roots).**  When the McCormick bound without LPs leaves the
root of a vertex-only problem open, a depth-first tree of gradient-sign propagation alone
(split on the most coupled coordinate, nodes dropped by a termwise corner bound, at most 64
nodes) is tried before the LPs: on the TCP-like attack QPs fixing one or two coordinates fixes
all others, and a finished tree is the exact maximum without any relaxation.

Branching takes the free coordinate with the largest share of the winning bound's excess over
``f`` at its maximiser (its shift term, and half of each product term it is in): a vertex
coordinate is fixed at 0 and at 1, a spatial one is bisected.

**Validity of the bounds under inexact solves.**  Neither solver's objective is trusted.

* For the concave QP, any point ``z`` of the box gives the Frank-Wolfe bound
  :math:`\max_{box} g \le g(z) + \sum_i \max(\nabla_i (u_i - z_i), \nabla_i (l_i - z_i))`, valid
  by concavity whatever the accuracy of ``z``; if the computed largest eigenvalue ``e`` of the
  quadratic part is not negative (rounding), ``max(e, 0) * sum((u - l)**2)`` is added, which
  covers the missing curvature.
* The Shor-RLT multipliers come from our own iteration; the objective they define is
  bounded by the same Frank-Wolfe check, so an inexact iteration only loosens the bound.
* For the McCormick bound, whatever multipliers an LP solver returns are clipped to
  ``[0, 1]`` and the bound is evaluated by our own arithmetic, with a rounding allowance of a
  few ulps per term; the LP's objective and status are never used as a bound.

Incumbents come from rounding relaxation solutions followed by 1-flip / 2-flip local search on
vertex coordinates and exact coordinate ascent on spatial ones (at every one of the first 64
nodes, then at the 1st, 2nd, 4th, ... node after the last improvement).  Gradient-sign
propagation fixes coordinates whose partial derivative has one sign over a node's box.
Problems with a negative semidefinite ``H`` are solved by one convex QP (method
``"concave-qp"``); small ones by vectorised enumeration (method ``"enumeration"``).  The search
uses no randomness and no clock (except ``time_limit``), but it is not bitwise reproducible:
proxqp 0.8 can return a point differing in the last bits for the same inputs depending on what
ran before it in the process (a captured node QP, re-solved after a longer search, gave another
point), and a different last bit can change a branching choice.  The value and the certificate
are reproducible to ``tol``; the node count and time of a hard instance are not (dense n = 40,
seed 10: from 583 to 1049 nodes over repeated runs in one process).

Layout
------
``result`` (:class:`BoxQPResult`), ``_problem`` (checks, the change of variables),
``enumeration`` (exact reference), ``local_search`` (incumbents), ``concave`` (concave QPs
by projected Newton; the only place dosctl calls proxqp), ``bounds`` (propagation and its
tree, diagonal shift), ``lagrangian`` (McCormick bound), ``repair`` (its multipliers at a
vertex without an LP), ``shor`` (Shor-RLT bound),
``branch_and_bound`` and ``solve`` (the public driver, BLAS held to one thread);
``polytope`` (:func:`maximize_polytope_qp`: the same problem with linear rows, certified),
``polytope_presolve`` (its change to the increment basis when difference rows chain the
variables and that basis has few rows: the horizon-mean reading in cumulative form) and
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
