"""The diagnosis of a fit: each parameter's estimate and status, the residuals by group, the
hold-out check on whole runs, and the messages naming what the data cannot determine or
contradicts.

Uncertainties are one standard deviation from the Jacobian at the solution
(``s^2 (J^T J)^-1``). Residuals are grouped by command kind and context; a group whose mean
residual is far outside its noise is reported as data that contradicts the model form.
Hold-out runs (or, without them, each run in turn, refitted without it) are predicted whole
and compared with their measured totals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

from planner.timing.calibrate.fit import _Fit, _fit, _select, _values
from planner.timing.calibrate.form import EFFECT_NAMES, ContextEffects, _Design, _internal, _transform, base_value
from planner.timing.calibrate.runs import Run
from planner.timing.model import TimingModel

if TYPE_CHECKING:
    import numpy as np


POORLY_DETERMINED = 0.02
"""A fitted parameter whose one-sigma uncertainty exceeds this fraction of its value is
reported as poorly determined."""

CONTRADICTION_PCT = 1.5
"""A residual group whose mean is beyond this many percent (and 4 standard errors) is
reported as contradicting the model form."""


@dataclass(frozen=True)
class Estimate:
    """One parameter: its fitted (or kept) value, one-sigma uncertainty, base value, status.

    ``status``: ``fitted``; ``not excited`` (no record depends on it); ``aliased`` (the records
    cannot tell it apart from the fitted ones); ``at bound`` (fitted, but pushed to the edge of
    its allowed range)."""

    name: str
    value: float
    sigma: float | None
    base: float
    status: str
    note: str = ""

    @property
    def relative_sigma(self) -> float | None:
        if self.sigma is None or not self.value or math.isinf(self.value):
            return None
        return abs(self.sigma / self.value)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "sigma": self.sigma, "base": self.base,
                "status": self.status, "note": self.note}


@dataclass(frozen=True)
class KindResidual:
    """Relative residuals (predicted / measured - 1) of one command kind in one context."""

    kind: str
    count: int
    mean_pct: float
    rms_pct: float
    stderr_pct: float
    contradicts: bool

    def as_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "count": self.count, "mean_pct": round(self.mean_pct, 4),
                "rms_pct": round(self.rms_pct, 4), "stderr_pct": round(self.stderr_pct, 4),
                "contradicts": self.contradicts}


@dataclass(frozen=True)
class RouteCheck:
    """A whole run predicted by the fitted model against its measured time."""

    run: str
    path: str
    commands: int
    predicted_s: float
    measured_s: float

    @property
    def error_pct(self) -> float:
        return 100.0 * (self.predicted_s / self.measured_s - 1.0)

    def as_json(self) -> dict[str, Any]:
        return {"run": self.run, "file": self.path, "commands": self.commands,
                "predicted_s": round(self.predicted_s, 6), "measured_s": round(self.measured_s, 6),
                "error_pct": round(self.error_pct, 4)}


def _flat_at_solution(fit: _Fit) -> list[str]:
    import numpy as np

    if not fit.names:
        return []
    norms = np.linalg.norm(fit.jac, axis=0)
    scale = float(norms.max()) or 1.0
    return [name for name, norm in zip(fit.names, norms) if norm <= 1e-7 * scale]


def _estimates(fit: _Fit, names_all: Sequence[str], reasons: dict[str, str], internal: dict[str, float],
               model: TimingModel, base_effects: ContextEffects, dof: int) -> tuple[list[Estimate], dict[str, float]]:
    import numpy as np

    values = _values(fit.names, fit.x, {})
    sigmas: dict[str, float | None] = {n: None for n in fit.names}
    if fit.names and dof > 0:
        s2 = float(np.sum(fit.residuals ** 2)) / dof
        try:
            cov = np.linalg.pinv(fit.jac.T @ fit.jac) * s2
            for j, name in enumerate(fit.names):
                sx = math.sqrt(max(cov[j, j], 0.0))
                kind = _transform(name)
                sigmas[name] = values[name] * sx if kind == "log" else sx
        except np.linalg.LinAlgError:
            pass
    out: list[Estimate] = []
    public: dict[str, float] = {}
    for name in names_all:
        base = base_value(model, base_effects, name)
        if name in fit.names:
            value, sigma = values[name], sigmas[name]
            if name.endswith(".accel"):  # back from the inverse
                inv = value
                value = math.inf if inv <= 1e-9 else 1.0 / inv
                sigma = None if sigma is None or inv <= 0 else sigma / (inv * inv)
            j = fit.names.index(name)
            status, note = "fitted", ""
            if fit.active[j]:
                status, note = "at bound", "pushed to the edge of its range: the model form may not fit the data"
            elif sigma is None and dof <= 0:
                note = "exact fit: as many parameters as records, no uncertainty"
        else:
            value, sigma = base, None
            status, note = reasons[name].split(":", 1)[0], reasons[name].split(":", 1)[1].strip()
            note += "; kept at the base model's value"
        out.append(Estimate(name, value, sigma, base, status, note))
        public[name] = value
    return out, public


def _group_residuals(design: _Design, rel: "np.ndarray") -> list[KindResidual]:
    import numpy as np

    out = []
    labels = np.array(design.labels)
    # the noise of one record: robust spread of all residuals (a few groups off the form do
    # not inflate it), a floor under each group's own spread, which is unreliable when small
    noise = 1.4826 * float(np.median(np.abs(rel - np.median(rel)))) * 100.0
    for label in sorted(set(design.labels)):
        r = rel[labels == label] * 100.0
        n = len(r)
        mean = float(r.mean())
        rms = float(np.sqrt(np.mean(r * r)))
        own = float(r.std(ddof=1)) if n > 1 else math.inf
        se = max(own, noise) / math.sqrt(n)
        contradicts = n >= 5 and abs(mean) > max(4.0 * se, CONTRADICTION_PCT)
        out.append(KindResidual(label, n, mean, rms, se, contradicts))
    return out


def predict_runs(runs: Sequence[Run], model: TimingModel, values: dict[str, float] | None = None,
                 effects: ContextEffects | None = None) -> list[RouteCheck]:
    """Each run's total predicted under the form with ``values`` (internal units), or under
    ``model`` and ``effects`` when ``values`` is None."""
    runs = [run for run in runs if run.steps]
    if not runs:
        return []
    design = _Design(runs, model)
    if values is None:
        values = _internal(model, effects or ContextEffects(), ())
        for name in EFFECT_NAMES:
            values[f"effects.{name}"] = getattr(effects or ContextEffects(), name)
    times = design.step_times(values)
    return [RouteCheck(run.key, run.path, len(run.steps), float(times[a:b].sum()), run.measured_total)
            for run, (a, b) in zip(runs, design.run_steps)]


def _leave_one_out(runs: Sequence[Run], model: TimingModel, names_all: Sequence[str],
                   internal: dict[str, float], chosen: Sequence[str]) -> tuple[list[RouteCheck], int]:
    checks: list[RouteCheck] = []
    skipped = 0
    for i, run in enumerate(runs):
        rest = [r for j, r in enumerate(runs) if j != i]
        design = _Design(rest, model)
        names, _ = _select(design, names_all, internal)
        if list(names) != list(chosen) or design.observations <= len(names):
            skipped += 1
            continue
        fit = _fit(design, names, internal)
        values = _values(fit.names, fit.x, {k: v for k, v in internal.items() if k not in fit.names})
        checks += predict_runs([run], model, values)
    return checks, skipped


def _messages(estimates: Sequence[Estimate], groups: Sequence[KindResidual], design: _Design,
              rel: "np.ndarray", effects: bool) -> list[str]:
    import numpy as np

    messages = []
    unexcited = [e.name for e in estimates if e.status == "not excited"]
    if unexcited:
        messages.append(f"too little data for {', '.join(unexcited)}: no record depends on "
                        f"{'it' if len(unexcited) == 1 else 'them'}; kept at the base model's values")
    for e in estimates:
        if e.status == "aliased":
            messages.append(f"too little data for {e.name}: {e.note}")
        elif e.status == "at bound":
            messages.append(f"data contradicts the model form: {e.name} {e.note}")
        elif e.relative_sigma is not None and e.relative_sigma > POORLY_DETERMINED:
            messages.append(f"too little data for {e.name}: poorly determined, uncertainty "
                            f"{100 * e.relative_sigma:.1f}% of its value")
    for g in groups:
        if g.contradicts:
            messages.append(f"data contradicts the model form: {g.kind} measure {-g.mean_pct:+.1f}% against "
                            f"the fitted model ({g.count} records, noise +-{g.stderr_pct:.1f}%): the form "
                            "has no term for what makes these differ")
    if not effects and design.observations > 10 and np.ptp(design.driving) > 0:
        slope, se = _slope(design.driving, rel)
        span = float(np.ptp(design.driving))
        if abs(slope) > 4 * se and abs(slope * span) * 100 > CONTRADICTION_PCT:
            messages.append(f"data contradicts the model form: durations drift by {-100 * slope * 60:+.2f}% "
                            "per minute of driving (battery sag?), which the form without effects lacks")
    return messages


def _slope(x: "np.ndarray", y: "np.ndarray") -> tuple[float, float]:
    import numpy as np

    xc = x - x.mean()
    denominator = float(np.sum(xc * xc))
    slope = float(np.sum(xc * (y - y.mean())) / denominator)
    resid = y - y.mean() - slope * xc
    se = math.sqrt(float(np.sum(resid * resid)) / max(len(x) - 2, 1) / denominator)
    return slope, se
