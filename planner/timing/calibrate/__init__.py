"""Calibration: fit a TimingModel's parameters to measured telemetry (``planner.timing.telemetry``).

The module moved here whole as :mod:`~planner.timing.calibrate.form`; the next commits carve
it along its jobs. Every public name is re-exported so ``from planner.timing.calibrate import X``
reads as before.
"""

from planner.timing.calibrate.form import (CONTRADICTION_PCT, EFFECT_NAMES, POORLY_DETERMINED, ROUTE_SOURCE,
                                           Calibration, CalibrationError, ContextEffects, Estimate,
                                           KindResidual, RouteCheck, Run, Step, base_value, calibrate,
                                           calibrate_files, calibrated_description, effects_comment,
                                           parameter_names, predict_runs, read_runs, route_steps,
                                           runs_from_rows, with_values)

__all__ = ["CONTRADICTION_PCT", "EFFECT_NAMES", "POORLY_DETERMINED", "ROUTE_SOURCE", "Calibration",
           "CalibrationError", "ContextEffects", "Estimate", "KindResidual", "RouteCheck", "Run", "Step",
           "base_value", "calibrate", "calibrate_files", "calibrated_description", "effects_comment",
           "parameter_names", "predict_runs", "read_runs", "route_steps", "runs_from_rows", "with_values"]
