r"""USV route planning through the AUV circles: Section 3.4 and Section 4.1 of [1].

The USV must pass every AUV k at its optimal horizontal distance r_k = max(r̂_k, r_m, r_s) while
obeying its minimum turning radius r_s, and reach a goal pose, with the shortest path. Each AUV is
a circle on the surface; the route touches every circle tangentially (the USV's heading at the
contact point is tangent to the circle) and, in the default ``mode="avoid"``, never enters any
circle (the paper's "circular obstacles"); ``mode="touch"`` allows entering.

Method (SPEC §6)
----------------
1. *Layered graph.* Each circle k carries ``angle_samples`` contact angles θ × two directions
   (CCW: heading θ + π/2, CW: heading θ − π/2), i.e. ``2 * angle_samples`` contact poses. Between
   any two consecutive contacts the USV flies a Dubins curve (radius r_s).
2. *Batched leg costs.* For each ordered circle pair (i, j), the lengths of all six Dubins words
   from every pose of i to every pose of j come from one vectorized call of
   :func:`usblkit.dubins.all_word_lengths`; in avoid mode each candidate word is collision-checked
   exactly against every circle (closed-form distance from a circle centre to a line segment and
   to an arc), the shortest collision-free word is kept, and a pair with none is infeasible.
   Each pair matrix is computed once and reused by every visiting order. Pruning keeps this
   cheap and exact: a coarse pass (every ``angle_samples // 12``-th angle, all orders) and the
   full grid along its best order give a feasible full-grid route of length U; the full grid
   then skips every leg that cannot lie on a route shorter than U — first by
   (Dubins s → a) + ‖ab‖ + (Dubins b → g) > U (the Dubins curve is the shortest
   bounded-curvature path), and in avoid mode by the exact Held–Karp bound over the leg lengths
   that ignore the circles (best route through the leg, forward from the start over the circles
   before it and backward from the goal over the rest), so the collision checks are only run
   where they can matter. The exact distance is only evaluated for (leg, circle) pairs that
   pass the ellipse test ‖c − a‖ + ‖c − b‖ − 2r ≤ L, each leg's segments computed once for
   all its circles. The bound's matrices use each circle pair once: a Dubins leg driven
   backwards (headings turned by π) is a leg of the same length, so the matrix of (j, i) is
   that of (i, j) with both node orders reversed (CCW ↔ CW at the same angle); the legs a
   route uses are always evaluated directly. ``tests/test_planning.py`` checks that the
   pruned search returns exactly the unpruned grid optimum.
3. *Exact search over orders* (m ≤ ``exact_limit`` = 7 by default): Held–Karp dynamic programming
   over (visited set, last circle, contact pose). It is exact over all visiting orders and all
   sampled contact poses, i.e. equal to a separate DP per order (the tests check this), at a
   fraction of the cost because orders share their prefixes.
   *Heuristic* beyond (or ``search="heuristic"``): nearest-neighbour orders from every first
   circle and the coarse pass's best order as seeds, then 2-opt and or-opt moves over orders
   (first improvement, until none improves), each order scored by the same exact chain DP.
   Its gap to the exact search is measured in ``benchmarks/bench_planning.py``.
4. *Refinement.* The contact angles of the best candidates (the best route ending at each circle
   within ``candidate_margin`` of the best) are refined by a shrinking-window DP: a local grid of
   17 angles around every contact angle, the exact chain DP over all of them jointly (one
   batched Dubins call), each window recentred and shrunk 4× once its optimum is inside, down to
   1e-8 rad — a vectorized, multi-dimensional analogue of golden-section search that keeps the
   constraints (an infeasible leg costs +∞) and never increases the length (the current angles
   are always on the grid). Directions (CW/CCW) and the order stay fixed.
5. *Verification.* Before a :class:`Route` is returned it is checked: every leg ends on its
   contact pose, every contact lies on its circle, and in avoid mode the densely sampled route
   never enters a circle. A violation raises instead of returning.

Why hand-written: no maintained Python package plans curvature-constrained routes through
ordered tangent contacts on circles (a Dubins travelling-salesman variant); OMPL plans in
configuration space without "touch this circle" goals. The building blocks are NumPy (batched
geometry) and :mod:`usblkit.dubins`.

Layout
------
``geometry`` (circle radii, contact poses, exact leg clearance, batched leg lengths) · ``graph``
(the layered graph and its pruned leg matrices) · ``search`` (chain DP, Held–Karp, 2-opt /
or-opt) · ``refine`` (shrinking-window DP over the contact angles) · ``route`` (:class:`Route`,
build and verify) · ``planner`` (:func:`plan_route`: validate -> coarse -> bound -> full ->
build -> verify) · ``tangent`` (the closed form of Fig. 4, :func:`tangent_path`).

Limits of the search space. The avoid mode searches the paper's family of routes: one Dubins leg
(of any of the six words; for CCC the shorter middle-arc branch that :mod:`usblkit.dubins`
reports) between consecutive tangent contacts. A route that *follows* the boundary of a circle
larger than r_s is not in that family (it is when r_k = r_s, where a turn of radius r_s runs along
the boundary), nor is a leg that needs an extra intermediate pose to get round a circle; when no
route of the family exists (e.g. a goal close to a circle and heading away from it) a
``ValueError`` says which end is blocked. In touch mode the family is complete: the shortest
path through given contact poses is a chain of shortest Dubins legs.

References
----------
[1] The paper of :mod:`usblkit` (its reference is there).

[2] L. E. Dubins, "On curves of minimal length with a constraint on average curvature...",
    Amer. J. Math. 79(3), 1957. doi:10.2307/2372560

[3] M. Held, R. M. Karp, "A dynamic programming approach to sequencing problems",
    J. SIAM 10(1), 1962. doi:10.1137/0110015
"""

from __future__ import annotations

import math

from usblkit.planning.geometry import (
    PlanningError,
    circle_radii,
    contact_poses,
    leg_clearance,
    leg_lengths,
)
from usblkit.planning.planner import PlannerOptions, PlanningProblem, plan_route
from usblkit.planning.route import Route
from usblkit.planning.tangent import TangentPath, tangent_path

__all__ = [
    "PAPER_EXAMPLE",
    "PlannerOptions",
    "PlanningError",
    "PlanningProblem",
    "Route",
    "TangentPath",
    "circle_radii",
    "contact_poses",
    "leg_clearance",
    "leg_lengths",
    "paper_example",
    "plan_route",
    "tangent_path",
]

# Deprecated names (figure names moved to usblkit.reproduce; removed in the next release). A
# model never imports reproduce, so the paper's example is repeated here until then;
# tests/test_planning_route.py checks that it equals usblkit.reproduce.PAPER_EXAMPLE.

#: Deprecated: use :data:`usblkit.reproduce.PAPER_EXAMPLE`.
PAPER_EXAMPLE = PlanningProblem(
    start=(20.0, 0.0, math.radians(60.0)),
    goal=(45.0, 20.0, math.radians(60.0)),
    circles=((25.0, 10.0, 3.0), (25.0, 23.0, 4.0), (36.0, 40.0, 3.0)),
    turning_radius=3.0,
)


def paper_example() -> PlanningProblem:
    """Deprecated: use :func:`usblkit.reproduce.paper_example` (the example of §4.1 of [1])."""
    return PAPER_EXAMPLE
