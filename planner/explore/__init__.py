"""The search run: exploring a maze the mouse does not know (issue 14).

The hidden truth is a maze file; the mouse's map starts with only the boundary and the start
cell known, and grows by sensing as it moves. :mod:`~planner.explore.sensing` holds the map
arithmetic on flat wall arrays (one mouse or a batch), :mod:`~planner.explore.strategies`
the search strategies (flood-fill, the fastest planner on the optimistic map),
:mod:`~planner.explore.explorer` the run itself (search, explore until the fast run is
proven, return) with every command timed by the TimingModel, and
:mod:`~planner.explore.mms` the client for the mackorone/mms simulator.
"""

from planner.explore.explorer import (ExploreConfig, ExploreResult, ExploreState, Phase, advance,
                                      begin, explore, run_steps, step_commands)
from planner.explore.sensing import Sensors, initial_knowledge, sensed_walls
from planner.explore.strategies import (Decision, FastestSearch, FloodFill, Pose, Strategy,
                                        flood_distances, optimistic)

__all__ = ["Decision", "ExploreConfig", "ExploreResult", "ExploreState", "FastestSearch",
           "FloodFill", "Phase", "Pose", "Sensors", "Strategy", "advance", "begin", "explore",
           "flood_distances", "initial_knowledge", "optimistic", "run_steps", "sensed_walls",
           "step_commands"]
