"""The numerical tolerances of the mechanics, in one place (docs/theory.md §4–§5).

Each constant says what it separates.  Lengths are in peg widths (W = 1), twists in
units of the nominal speed |t0| = 1, so a speed and a length compare directly.

>>> TIE, TOUCH
(1e-09, 1e-09)
"""
from __future__ import annotations

__all__ = ["TIE", "TOUCH", "PARALLEL", "STRAIGHT", "ON_EDGE", "VERTEX_VERTEX", "EMPTY",
           "SIGN_ZERO", "FULL_RANK"]

#: A tie of the nominal sliding (docs/theory.md §5): |w_t·t0| ≤ TIE (with μ' > 0) is no
#: nominal sliding direction, so both friction signs are tried (``motion``, the compiled
#: loops of ``mechanics``, ``force``).  Before issue 18 the motion used 1e-12 and the
#: simulator 1e-9 for its nominal sliding sign; no contact of the 1800 run records has
#: |w_t·t0| < 1e-3, and ``benchmarks/mechanics_invariance.py`` measures the random
#: near-tie inputs that the unification changes (docs/theory.md §5).
TIE = 1e-9

#: A touch (docs/theory.md §4): a penetration depth or pair gap of at most TOUCH still
#: counts as touching, not penetrating (feasibility, the simulator's pairs, the starts).
TOUCH = 1e-9

#: Two contact lines (or edges) are parallel when the determinant of their unit
#: directions is below PARALLEL: no two-point configuration solves them.
PARALLEL = 1e-12

#: A fixed-part corner is convex (a Vi-Ej candidate) when the cross product of its edges
#: is below −STRAIGHT; a straight or reflex corner is no vertex contact.
STRAIGHT = 1e-12

#: A contact point within ON_EDGE (peg widths) of its edge's ends is still on the edge.
ON_EDGE = 1e-12

#: A two-point state needs both contact points strictly inside their edges, by
#: VERTEX_VERTEX times the edge length (a vertex on a vertex is not a state).
VERTEX_VERTEX = 1e-9

#: A contact's local θ interval (rad) narrower than EMPTY is empty (no candidate).
EMPTY = 1e-12

#: The certificate's sign-deciding functions at most SIGN_ZERO at a cell's three points
#: vanish identically there (they decide nothing, docs/theory.md §8).
SIGN_ZERO = 1e-13

#: |det(W·Wᵀ)| of two sticking contacts' four wrenches below FULL_RANK: they do not span
#: the plane's wrenches, and no jammed force balance is solved (docs/theory.md §5.1).
FULL_RANK = 1e-24
