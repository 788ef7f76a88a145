"""Routes through a known maze, and the planners that find them.

* :mod:`~planner.route.model`: :class:`Route` (the cells visited, its pivot program);
* :mod:`~planner.route.search`: BFS (fewest moves) and Dijkstra (per-cell, per-turn costs);
* :mod:`~planner.route.fastest`: the exact fastest-time planner over the half-cell lattice
  under a timing model and a profile (its entry: the plan, the choice of search, the finish);
* :mod:`~planner.route.fastest_kernel`: its compiled search (numba) and that search's tables;
* :mod:`~planner.route.fastest_graph`: its graph search (numpy and scipy), the fallback and
  the kernel's test oracle; :mod:`~planner.route.fastest_lattice` the lattice arrays it uses;
* :mod:`~planner.route.fastest_states`: the state space (speed layers) both searches share;
* :mod:`~planner.route.compare`: BFS run as fast as possible versus the fastest route;
* :mod:`~planner.route.outcome`: what every planner reports (:class:`PlanOutcome`) and why
  there is no route, in the words every command uses.

Uses the maze and the timing model; never RL or exploration (they use it). The one call that
runs any planner, RL included, is :func:`planner.plan.plan`, the top of the package.
"""

from planner.route.model import Route, route_of

__all__ = ["Route", "route_of"]
