"""How far a run strayed from its reference, as the plots and recordings show it.

Shared by ``twin run``'s plot, ``twin compare``'s plot and the rerun recording, so that
they agree on three things:

- which axes the reference moves (a one-axis sine is drawn as deviation against
  position, a two-axis path as the path itself);
- whether a run *completed* (status ok, not interrupted, stayed near its reference): only
  completed runs set the scale of an error view; the others are shown on their own;
- one magnification of the deviation for every set-up, stated where it is drawn.

Examples
--------
>>> nice_factor(373.0), nice_factor(0.4), nice_factor(2600.0)
(200.0, 1.0, 2000.0)
"""

from __future__ import annotations

import math

import numpy as np

from .result import RunResult

__all__ = ["moving_axes", "path_span_m", "peak_error_m", "outcome", "completed", "nice_factor",
           "magnification", "deviation_path_mm", "DIVERGED_SPAN_FRACTION", "DIVERGED_FLOOR_M"]

#: a run whose peak error after the warm-up exceeds the path's own span (and the floor) has
#: lost its reference: it is shown as diverged, not scaled with the others (a bad but bounded
#: run, e.g. a drifted model's 1 mm on a 2 mm sine, is a result and stays with them)
DIVERGED_SPAN_FRACTION = 1.0
DIVERGED_FLOOR_M = 1e-4

#: the worst completed set-up's RMS deviation is drawn at this fraction of the path's span, and its
#: peak at most at this one (a program's rapids can have peaks ten times their RMS)
MAGNIFIED_SPAN_FRACTION = 0.25
MAGNIFIED_PEAK_FRACTION = 0.5


def moving_axes(reference_m: np.ndarray, tol_m: float = 1e-9) -> list[int]:
    """Indices (0 = x, 1 = y) of the axes the reference moves along."""
    ref = np.asarray(reference_m, dtype=float).reshape(-1, 2)
    if not len(ref):
        return []
    return [i for i in range(2) if float(np.ptp(ref[:, i])) > tol_m]


def path_span_m(reference_m: np.ndarray) -> float:
    """The larger side of the reference's bounding box."""
    ref = np.asarray(reference_m, dtype=float).reshape(-1, 2)
    return float(np.max(np.ptp(ref, axis=0))) if len(ref) else 0.0


def peak_error_m(r: RunResult) -> float:
    """Largest |reference - true| after the warm-up (NaN for an empty run)."""
    keep = r.t_s >= r.scenario.run.warmup_s
    e = np.linalg.norm(r.reference_m[keep] - r.true_m[keep], axis=1)
    return float(np.max(e)) if e.size else math.nan


def outcome(r: RunResult, metrics: dict | None = None) -> str:
    """``"ok"``, the run's own status (``"safe-stop"``, ``"interrupted"``) or ``"diverged"``."""
    status = (metrics or {}).get("status", "ok")
    if status != "ok":
        return str(status)
    if r.interrupted:
        return "interrupted"
    peak = peak_error_m(r)
    limit = max(DIVERGED_SPAN_FRACTION * path_span_m(r.reference_m), DIVERGED_FLOOR_M)
    if not math.isfinite(peak) or peak > limit:
        return "diverged"
    return "ok"


def completed(r: RunResult, metrics: dict | None = None) -> bool:
    return outcome(r, metrics) == "ok"


def nice_factor(x: float) -> float:
    """The largest 1-2-5 number not above ``x`` (at least 1)."""
    if not math.isfinite(x) or x <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(x))
    return max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= x * (1 + 1e-12))


def magnification(runs) -> float:
    """One factor for every set-up: the worst completed RMS deviation drawn at a quarter of the
    span, and no completed peak beyond half of it (1-2-5 scale).

    ``runs``: (RunResult, metrics) pairs of the same reference.
    """
    runs = [(r, m) for r, m in runs if completed(r, m)]
    if not runs:
        return 1.0
    span = path_span_m(runs[0][0].reference_m)
    rms = [m.get("rms_planar_error_um", math.nan) * 1e-6 for _, m in runs]
    rms = [e for e in rms if math.isfinite(e) and e > 0]
    peak = max(peak_error_m(r) for r, _ in runs)
    if not rms or span <= 0:
        return 1.0
    limit = MAGNIFIED_SPAN_FRACTION * span / max(rms)
    if math.isfinite(peak) and peak > 0:
        limit = min(limit, MAGNIFIED_PEAK_FRACTION * span / peak)
    return nice_factor(limit)


def deviation_path_mm(r: RunResult, factor: float) -> np.ndarray:
    """The deviation drawn on the reference, ``factor`` times, mm (N x 2).

    Two axes: reference + factor (true - reference).  One axis: the deviation along it,
    drawn across it (position along, factor x deviation across), so that it can be seen.
    """
    ref, true = np.asarray(r.reference_m, dtype=float), np.asarray(r.true_m, dtype=float)
    axes = moving_axes(ref)
    if len(axes) != 1:
        return (ref + factor * (true - ref)) * 1e3
    a = axes[0]
    out = ref.copy()
    out[:, 1 - a] = ref[:, 1 - a] + factor * (true[:, a] - ref[:, a])
    return out * 1e3
