"""Time: how long each motion command takes, and how that model is fitted from real runs.

* :mod:`~planner.timing.model`: :class:`TimingModel` (one TOML file), :func:`duration` of a
  command in its :class:`MotionContext`; presets in ``planner/timing/presets/*.toml``;
* :mod:`~planner.timing.profiles`: which commands a mouse may use (pivot, smooth, diagonal);
* :mod:`~planner.timing.program`: the time of a whole program (what every planner reports);
* :mod:`~planner.timing.tables`: every duration a plan can need, in one call per model and
  profile (the fastest planner's weights, the RL sim's action times);
* :mod:`~planner.timing.telemetry`: the CSV schema of a run's measured command times;
* :mod:`~planner.timing.collect`: the calibration run plan, every primitive in one program;
* :mod:`~planner.timing.calibrate`: the fit of a model to telemetry, its diagnosis and report
  (a package: runs, form, fit, diagnose, report).

Knows the maze (the collection plan walks its lattice), never a planner, RL or exploration.
The names below are the model's, so ``from planner.timing import TimingModel`` reads as before.
"""

from planner.timing.model import (MotionContext, Straight, TimingModel, Turn, dumps_timing, duration,
                                  from_dict, load_timing, loads_timing, preset_names,
                                  replace_params, save_timing, straight_time, to_dict,
                                  try_duration)

__all__ = ["MotionContext", "Straight", "TimingModel", "Turn", "dumps_timing", "duration",
           "from_dict", "load_timing", "loads_timing", "preset_names", "replace_params",
           "save_timing", "straight_time", "to_dict", "try_duration"]
