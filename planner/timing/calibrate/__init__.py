"""Calibration: fit a TimingModel's parameters to measured telemetry (``planner.timing.telemetry``).

One module per job, each importing only those above it in this list:

* :mod:`~planner.timing.calibrate.runs`: telemetry CSVs into :class:`Run` s of :class:`Step` s
  (each command in its context, what was measured); :class:`CalibrationError`;
* :mod:`~planner.timing.calibrate.form`: the model form: :class:`ContextEffects`, the
  parameters (:func:`parameter_names`, :func:`base_value`, :func:`with_values`) and the
  vectorised prediction of every record, whose relative residuals are fitted and grouped;
* :mod:`~planner.timing.calibrate.fit`: which parameters the records determine (not excited,
  aliased) and the robust least-squares fit of those;
* :mod:`~planner.timing.calibrate.diagnose`: each parameter's :class:`Estimate` and status,
  the :class:`KindResidual` groups, the hold-out :class:`RouteCheck` s (:func:`predict_runs`)
  and the messages on what the data cannot determine or contradicts;
* :mod:`~planner.timing.calibrate.report`: :func:`calibrate` (and :func:`calibrate_files`)
  gathering fit and diagnosis into one :class:`Calibration` with its JSON form, and the
  description (:func:`calibrated_description`) and comment (:func:`effects_comment`) the
  fitted timing file gets.

Names with a leading underscore are the package's own, shared between its modules.
``import planner.timing.calibrate`` is light: numpy and scipy load inside :func:`calibrate`.
Every public name is re-exported here, so ``from planner.timing.calibrate import X`` reads as
before the split.
"""

from planner.timing.calibrate.diagnose import (CONTRADICTION_PCT, POORLY_DETERMINED, Estimate, KindResidual,
                                               RouteCheck, predict_runs)
from planner.timing.calibrate.form import EFFECT_NAMES, ContextEffects, base_value, parameter_names, with_values
from planner.timing.calibrate.report import (Calibration, calibrate, calibrate_files, calibrated_description,
                                             effects_comment)
from planner.timing.calibrate.runs import (ROUTE_SOURCE, CalibrationError, Run, Step, read_runs, route_steps,
                                           runs_from_rows)

__all__ = ["CONTRADICTION_PCT", "EFFECT_NAMES", "POORLY_DETERMINED", "ROUTE_SOURCE", "Calibration",
           "CalibrationError", "ContextEffects", "Estimate", "KindResidual", "RouteCheck", "Run", "Step",
           "base_value", "calibrate", "calibrate_files", "calibrated_description", "effects_comment",
           "parameter_names", "predict_runs", "read_runs", "route_steps", "runs_from_rows", "with_values"]
