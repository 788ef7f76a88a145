"""Pictures of a calibration: predicted against measured durations, and route times."""

from __future__ import annotations

import os
from typing import Any, Sequence


def write_calibration_png(calibration: Any, path: str | os.PathLike[str], *, title: str = "") -> None:
    """Predicted against measured duration of every fitted record, coloured by command kind,
    with the hold-out routes (if any) as large markers, and the 1:1 line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 6.5), dpi=110)
    groups: dict[str, list[tuple[float, float]]] = {}
    for label, predicted, measured in calibration.points:
        kind = label.split(" ")[0]
        groups.setdefault(kind, []).append((measured, predicted))
    cmap = plt.get_cmap("tab20")
    for i, (kind, pairs) in enumerate(sorted(groups.items())):
        xs, ys = zip(*pairs)
        ax.scatter(xs, ys, s=10, alpha=0.7, color=cmap(i % 20), label=f"{kind} ({len(pairs)})")
    if calibration.holdout:
        held_x = [c.measured_s for c in calibration.holdout]
        held_y = [c.predicted_s for c in calibration.holdout]
        ax.scatter(held_x, held_y, s=80, marker="*", color="black", label=f"hold-out routes ({len(held_x)})", zorder=5)
    values = [v for _, p, m in calibration.points for v in (p, m)]
    values += [c.measured_s for c in calibration.holdout] + [c.predicted_s for c in calibration.holdout]
    if values:
        lo, hi = max(min(values) * 0.8, 1e-3), max(values) * 1.25
        ax.plot([lo, hi], [lo, hi], color="grey", linewidth=1, zorder=0)
        if hi / lo > 20:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
    r2 = "n/a" if calibration.r_squared is None else f"{calibration.r_squared:.4f}"
    held = calibration.holdout_error_pct
    subtitle = f"R² {r2}, rms {calibration.rms_pct:.2f}%" + (
        f", hold-out max error {held:.2f}%" if held is not None else "")
    ax.set_title((title + "\n" if title else "") + subtitle, fontsize=10)
    ax.set_xlabel("measured duration (s)")
    ax.set_ylabel("predicted duration (s)")
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_loop_png(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str], *, title: str = "") -> None:
    """Bars of predicted and measured route times, before and after calibration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    labels = [f"{r['stage']}\n{r['planner']}" for r in rows]
    x = range(len(rows))
    ax.bar([i - 0.2 for i in x], [r["predicted_s"] for r in rows], width=0.4, label="predicted")
    ax.bar([i + 0.2 for i in x], [r["measured_s"] for r in rows], width=0.4, label="measured")
    for i, r in enumerate(rows):
        ax.text(i, max(r["predicted_s"], r["measured_s"]) * 1.02, f"{r['error_pct']:+.1f}%",
                ha="center", fontsize=8)
    ax.set_xticks(list(x), labels, fontsize=8)
    ax.set_ylabel("route time (s)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
