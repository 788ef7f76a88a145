"""Routes through a known maze, and the planners that find them.

* :mod:`~planner.route.model`: :class:`Route` (the cells visited, its pivot program);
* :mod:`~planner.route.search`: BFS (fewest moves) and Dijkstra (per-cell, per-turn costs);
* :mod:`~planner.route.fastest`: the exact fastest-time planner over the half-cell lattice
  under a timing model and a profile;
* :mod:`~planner.route.kernel`: the fastest planner's compiled search (numba);
* :mod:`~planner.route.compare`: BFS run as fast as possible versus the fastest route;
* :mod:`~planner.route.outcome`: what every planner reports (:class:`PlanOutcome`) and why
  there is no route, in the words every command uses.

Uses the maze and the timing model; never RL or exploration (they use it). The one call that
runs any planner, RL included, is :func:`planner.plan.plan`, the top of the package.
"""

from planner.route.model import Route, route_of

__all__ = ["Route", "route_of"]
