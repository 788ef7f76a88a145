"""The report: :func:`calibrate` runs the fit and the diagnosis on runs and gathers them into
one :class:`Calibration` (with its JSON form), and the description and TOML comment the fitted
timing file gets. (The human text of ``micromouse calibrate`` is the CLI's.)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Sequence

from planner.timing.calibrate.diagnose import (Estimate, KindResidual, RouteCheck, _estimates, _flat_at_solution,
                                               _group_residuals, _leave_one_out, _messages, predict_runs)
from planner.timing.calibrate.fit import _fit, _select, _values
from planner.timing.calibrate.form import (EFFECT_NAMES, ContextEffects, _Design, _internal, parameter_names,
                                           with_values)
from planner.timing.calibrate.runs import CalibrationError, Run, read_runs
from planner.timing.model import TimingModel


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`."""

    model: TimingModel
    effects: ContextEffects
    parameters: tuple[Estimate, ...]
    residuals: tuple[KindResidual, ...]
    r_squared: float | None
    rms_pct: float
    observations: int
    runs: int
    holdout: tuple[RouteCheck, ...]
    messages: tuple[str, ...]
    points: tuple[tuple[str, float, float], ...] = field(repr=False, default=())
    """(kind, predicted_s, measured_s) of every fitted record, for a picture."""

    @property
    def contradictions(self) -> tuple[KindResidual, ...]:
        return tuple(r for r in self.residuals if r.contradicts)

    @property
    def holdout_error_pct(self) -> float | None:
        """The largest absolute hold-out route error, percent (None without a hold-out)."""
        return max((abs(c.error_pct) for c in self.holdout), default=None)

    def parameter(self, name: str) -> Estimate:
        for estimate in self.parameters:
            if estimate.name == name:
                return estimate
        raise KeyError(name)

    def as_json(self) -> dict[str, Any]:
        return {"parameters": [p.as_json() for p in self.parameters],
                "effects": {k: getattr(self.effects, k) for k in EFFECT_NAMES},
                "residuals": [r.as_json() for r in self.residuals],
                "r_squared": self.r_squared, "rms_pct": round(self.rms_pct, 4),
                "observations": self.observations, "runs": self.runs,
                "holdout": [c.as_json() for c in self.holdout],
                "holdout_error_pct": self.holdout_error_pct,
                "messages": list(self.messages)}


def calibrate(runs: Sequence[Run], model: TimingModel, *, effects: bool = True,
              holdout: Sequence[Run] = (), leave_one_out: bool = True) -> Calibration:
    """Fit ``model``'s parameters (and, with ``effects``, the context effects) to ``runs``.

    ``holdout``: whole runs kept out of the fit, predicted by the fitted model and compared
    with their measured totals. Without one and with ``leave_one_out``, each run is held out
    in turn (refitted without it) where the rest still determines the same parameters."""
    import numpy as np

    runs = [run for run in runs if run.steps]
    if not runs:
        raise CalibrationError("no usable records to fit (every run is empty or crashed at once)")
    if model.quantum_s > 0:
        raise CalibrationError(f"model {model.name!r} has quantum_s > 0 (durations floored to a grid): "
                               "the fit needs a continuous model; give a --model without quantum_s")
    base_effects = ContextEffects()
    design = _Design(runs, model)
    if np.any(design.measured <= 0):
        bad = int(np.argmax(design.measured <= 0))
        run = runs[design.run_of_obs[bad]]
        raise CalibrationError("a record measured 0 s: a telemetry glitch or a command the board "
                               "did not run; remove it", path=run.path, line=run.lines[0] if run.lines else None)
    names_all = parameter_names(model, effects=effects)
    internal = _internal(model, base_effects, names_all)
    for name in parameter_names(model, effects=True):
        if name not in names_all:
            internal[name] = 0.0
    chosen, reasons = _select(design, names_all, internal)
    fit = _fit(design, chosen, internal)
    flat = _flat_at_solution(fit)
    if flat:  # the data stops depending on these at the solution (a speed under a cap, ...)
        for name in flat:
            reasons[name] = ("not excited: at the fitted values no record depends on it "
                             "(another limit governs these records)")
        chosen = [n for n in chosen if n not in flat]
        fit = _fit(design, chosen, internal)
    dof = design.observations - len(chosen)
    estimates, public = _estimates(fit, names_all, reasons, internal, model, base_effects, dof)
    fitted, fitted_effects = with_values(model, public)
    values = _values(fit.names, fit.x, {k: v for k, v in internal.items() if k not in fit.names})
    predicted = design.predict(values)
    rel = predicted / design.measured - 1.0
    groups = _group_residuals(design, rel)
    ss_res = float(np.sum((predicted - design.measured) ** 2))
    ss_tot = float(np.sum((design.measured - design.measured.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 and design.observations > 1 else None
    messages = _messages(estimates, groups, design, rel, effects)
    checks: list[RouteCheck] = []
    if holdout:
        checks = predict_runs(holdout, model, values)
    elif leave_one_out and len(runs) > 1:
        checks, skipped = _leave_one_out(runs, model, names_all, internal, chosen)
        if skipped:
            messages.append(f"hold-out: {skipped} run(s) not held out in turn: without them the rest "
                            "does not determine the same parameters")
    if not checks and not (leave_one_out and len(runs) > 1 and not holdout):
        messages.append("hold-out: none (give whole routes kept out of the fit to check predictions)")
    points = tuple((label, float(p), float(m)) for label, p, m in zip(design.labels, predicted, design.measured))
    return Calibration(fitted, fitted_effects, tuple(estimates), tuple(groups), r2,
                       float(np.sqrt(np.mean(rel * rel)) * 100.0), design.observations, len(runs),
                       tuple(checks), tuple(messages), points)


def calibrate_files(paths: Sequence[str | os.PathLike[str]], model: TimingModel, *,
                    holdout: Sequence[str | os.PathLike[str]] = (), robot: str | None = None,
                    effects: bool = True) -> Calibration:
    """:func:`calibrate` on telemetry files (hold-out files must be of the same robot)."""
    runs = read_runs(paths, robot=robot)
    held = read_runs(holdout, robot=robot or (runs[0].robot if runs else None)) if holdout else []
    return calibrate(runs, model, effects=effects, holdout=held)


def calibrated_description(calibration: Calibration, sources: Sequence[str]) -> str:
    """A description line for the fitted model's file."""
    shown = ", ".join(sources[:3]) + (f" and {len(sources) - 3} more" if len(sources) > 3 else "")
    return (f"calibrated from {calibration.observations} records in {calibration.runs} runs ({shown}); "
            f"rms residual {calibration.rms_pct:.2f}%")


def effects_comment(effects: ContextEffects) -> str:
    """TOML comment lines recording the fitted context effects (the planner cannot use them)."""
    lines = ["# context effects fitted alongside (the planner's timing model has no slot for them):"]
    lines += [f"#   {name} = {getattr(effects, name):.6g}" for name in EFFECT_NAMES]
    return "\n".join(lines) + "\n"
