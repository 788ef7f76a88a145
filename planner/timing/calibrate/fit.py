"""The fit: which parameters the records determine, and the robust least-squares fit of those.

The fit is ``scipy.optimize.least_squares`` on relative residuals (predicted / measured - 1)
with the ``soft_l1`` robust loss, over the parameter vector of
:mod:`~planner.timing.calibrate.form` (positive parameters as logarithms, accelerations as
inverses, the rest bounded linear). A parameter the data does not move is *not excited* and
keeps the base value; one the data cannot tell apart from others already fitted is *aliased*
and keeps the base value (:func:`_select`; the diagnosis reports both by name).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

from planner.timing.calibrate.form import _LIN_BOUNDS, _Design, _transform

if TYPE_CHECKING:
    import numpy as np


_LOG_RANGE = math.log(20.0)
_INV_MAX = 1.0 / 0.02


@dataclass(frozen=True)
class _Fit:
    names: tuple[str, ...]
    x: Any
    jac: Any
    residuals: Any
    active: Any


def _values(names: Sequence[str], x: Any, fixed: dict[str, float]) -> dict[str, float]:
    values = dict(fixed)
    for name, xi in zip(names, x):
        kind = _transform(name)
        values[name] = math.exp(xi) if kind == "log" else float(xi)
    return values


def _x0(names: Sequence[str], internal: dict[str, float]) -> list[float]:
    out = []
    for name in names:
        value = internal[name]
        out.append(math.log(value) if _transform(name) == "log" else value)
    return out


def _bounds(names: Sequence[str], x0: Sequence[float]) -> tuple[list[float], list[float]]:
    lo, hi = [], []
    for name, xi in zip(names, x0):
        kind = _transform(name)
        if kind == "log":
            lo.append(xi - _LOG_RANGE)
            hi.append(xi + _LOG_RANGE)
        elif kind == "inv":
            lo.append(0.0)
            hi.append(_INV_MAX)
        else:
            lo.append(_LIN_BOUNDS[name][0])
            hi.append(_LIN_BOUNDS[name][1])
    return lo, hi


def _jacobian(design: _Design, names: Sequence[str], x0: Sequence[float], fixed: dict[str, float]) -> "np.ndarray":
    """d(relative residual)/dx by central differences (the design is cheap to evaluate)."""
    import numpy as np

    x = np.asarray(x0, dtype=float)
    columns = []
    for j in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[j]))
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        if _transform(names[j]) == "inv":
            down[j] = max(down[j], 0.0)
        f_up = design.predict(_values(names, up, fixed)) / design.measured
        f_down = design.predict(_values(names, down, fixed)) / design.measured
        columns.append((f_up - f_down) / (up[j] - down[j]))
    return np.column_stack(columns) if columns else np.zeros((design.observations, 0))


def _select(design: _Design, names: Sequence[str], internal: dict[str, float]
            ) -> tuple[list[str], dict[str, str]]:
    """The parameters the data determines, in priority order, and why each other one is not.

    Excitation and rank are judged at the base values, and again with the accelerations
    finite (an infinite base acceleration hides how the data would move it)."""
    import numpy as np

    probe = dict(internal)
    for name in names:
        if name.endswith(".accel") and probe[name] == 0.0:
            top = probe[name.replace("accel", "top_speed")]
            probe[name] = 1.0 / max(top * 4.0, 1e-3)   # a plausible finite acceleration
    x = _x0(names, probe)
    jac = _jacobian(design, names, x, probe)
    norms = np.linalg.norm(jac, axis=0) if jac.size else np.zeros(len(names))
    reasons: dict[str, str] = {}
    chosen: list[int] = []
    scale = max(float(norms.max()) if norms.size else 0.0, 1e-300)
    for j, name in enumerate(names):
        if norms[j] <= 1e-9 * scale or norms[j] == 0.0:
            reasons[name] = "not excited: no record depends on it"
            continue
        trial = chosen + [j]
        if len(trial) > design.observations:
            reasons[name] = (f"aliased: {design.observations} record(s) cannot determine more than "
                             f"{len(chosen)} parameter(s)")
            continue
        block = jac[:, trial] / norms[trial]
        singular = np.linalg.svd(block, compute_uv=False)
        if singular[-1] < 1e-6 * singular[0]:
            # which fitted parameters it duplicates: the largest weights of the null vector
            _, _, vt = np.linalg.svd(block)
            null = vt[-1]
            partners = [names[trial[i]] for i in np.argsort(-np.abs(null[:-1]))[:3]
                        if abs(null[i]) > 0.05]
            reasons[name] = "aliased: the records cannot tell it apart from " + (", ".join(partners) or "the others")
            continue
        chosen.append(j)
    return [names[j] for j in chosen], reasons


def _fit(design: _Design, names: Sequence[str], internal: dict[str, float]) -> _Fit:
    """The robust fit, with BLAS on one thread: its small SVDs only slow down when threaded."""
    import scipy.optimize  # noqa: F401 - loaded first: the limit applies to loaded BLAS only
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _fit_unthreaded(design, names, internal)


def _fit_unthreaded(design: _Design, names: Sequence[str], internal: dict[str, float]) -> _Fit:
    import numpy as np
    from scipy.optimize import least_squares

    fixed = {k: v for k, v in internal.items() if k not in names}
    x0 = _x0(names, internal)
    lo, hi = _bounds(names, x0)
    x0 = [min(max(xi, l), h) for xi, l, h in zip(x0, lo, hi)]

    def residual(x: np.ndarray) -> np.ndarray:
        return design.predict(_values(names, x, fixed)) / design.measured - 1.0

    if not names:
        r = residual(np.array([]))
        return _Fit((), np.array([]), np.zeros((len(r), 0)), r, np.array([], dtype=bool))
    # a first plain least-squares pass finds the basin; the robust pass then down-weights outliers
    first = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac", method="trf",
                          ftol=1e-12, xtol=1e-10, gtol=1e-12, max_nfev=200)
    scale = max(1.4826 * float(np.median(np.abs(first.fun - np.median(first.fun)))), 1e-4)
    result = least_squares(residual, first.x, bounds=(lo, hi), x_scale="jac", method="trf",
                           loss="soft_l1", f_scale=2.0 * scale, ftol=1e-12, xtol=1e-10, gtol=1e-12, max_nfev=200)
    x = result.x
    active = (np.isclose(x, lo, atol=1e-9) & (np.array([_transform(n) for n in names]) != "inv")) | \
        np.isclose(x, hi, atol=1e-9)
    return _Fit(tuple(names), x, _jacobian(design, names, x, fixed), residual(x), active)
