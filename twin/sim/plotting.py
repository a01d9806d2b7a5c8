"""Matplotlib for runs: a headless backend, atomic saves, the panels a run and a comparison share.

Every panel has units on both axes and keeps its legend inside the figure.  A panel takes
``runs``, a list of :class:`Drawn` (label, result, metrics, colour), so ``twin run``'s plot
(:func:`plot_run`) and ``twin compare``'s (:func:`twin.analyses.compare_plot.plot_compare`)
draw the same things the same way, and a new panel (e.g. a polar one for circles) is one
more function beside these.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .deviation import completed, deviation_path_mm, magnification, moving_axes, outcome, peak_error_m  # noqa: E402
from .result import RunResult, first_with_blackouts  # noqa: E402

__all__ = ["plt", "save_figure", "Drawn", "path_panel", "error_panel", "comparison_error_panels", "plot_run"]

_FLOOR_UM = 1e-2        # bottom of the log error scales (the encoder's 0.25 um count is far above)


def save_figure(fig, path: Path, dpi: int = 120) -> None:
    """Write the figure to a temporary name, rename, close: never a half-written PNG."""
    path = Path(path)
    if fig.get_layout_engine() is None:       # a figure made with its own layout keeps it
        fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)


@dataclass
class Drawn:
    """One run as a panel draws it."""

    label: str
    result: RunResult
    metrics: dict
    colour: str

    @property
    def ok(self) -> bool:
        return completed(self.result, self.metrics)

    def figures(self) -> str:
        """RMS and max for a run that completed; for the others their status (not a figure) and the peak."""
        m = self.metrics
        if self.ok:
            return f"{_um(m['rms_planar_error_um'])} um RMS, max {_um(m['max_planar_error_um'])}"
        # a stopped run's metrics hold no tracking figure: its peak from the run itself, over
        # the whole run when it stopped inside the warm-up
        r = self.result
        peak = peak_error_m(r)
        if not math.isfinite(peak) and r.n:
            peak = float(np.max(np.linalg.norm(r.reference_m - r.true_m, axis=1)))
        return f"{outcome(r, self.metrics)} (peak {_um(peak * 1e6)} um)"


def _um(x: float | None) -> str:
    """Three significant digits, never in exponent form (1230, not 1.23e+03)."""
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def path_panel(ax, runs: list[Drawn], factor: float, every_run: bool = False) -> None:
    """Where the tool went against the reference.

    Two moving axes: the XY path, each completed run's deviation ``factor`` times (one
    factor for all, in the title).  One axis: the deviation along it (um) against the
    position (mm), the classic lead-error / reversal plot.  Runs that did not complete are
    left out (named in the error panels) unless ``every_run`` (a plot of one run).
    """
    r0 = runs[0].result
    axes = moving_axes(r0.reference_m)
    if len(axes) == 1:
        a = axes[0]
        name = "xy"[a]
        for d in runs:
            if d.ok or every_run:
                keep = d.result.t_s >= d.result.scenario.run.warmup_s
                ref = d.result.reference_m[keep, a]
                ax.plot(ref * 1e3, (d.result.true_m[keep, a] - ref) * 1e6, color=d.colour, lw=0.8)
        ax.axhline(0.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel(f"reference {name} (mm)")
        ax.set_ylabel(f"true - reference along {name} (um)")
        ax.set_title(f"deviation along {name} against position (after the warm-up)")
        return
    ref = r0.reference_m * 1e3
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    # the frame: the reference and a margin of 30 % of its span; a run's excursions beyond it (a rapid's
    # following error, magnified) are cut, so they cannot shrink the rest to a dot
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    margin = 0.3 * max(float(np.max(hi - lo)), 1e-3)
    cut = False
    for d in runs:
        if d.ok or every_run:
            keep = d.result.t_s >= d.result.scenario.run.warmup_s
            p = deviation_path_mm(d.result, factor)[keep]
            ax.plot(p[:, 0], p[:, 1], color=d.colour, lw=1)
            cut = cut or bool(np.any(p < lo - margin) or np.any(p > hi + margin))
    ax.set_xlim(lo[0] - margin, hi[0] + margin)
    ax.set_ylim(lo[1] - margin, hi[1] + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"true tool path, deviation from the reference x{factor:g}"
                 + ("\n(excursions beyond the frame cut)" if cut else ""))
    ax.legend(fontsize=7, loc="center" if _encloses_centre(ref) else "best")


def _encloses_centre(ref_mm: np.ndarray) -> bool:
    """A closed loop around its centre (a circle, a contour): the legend fits inside it."""
    if len(ref_mm) < 3:
        return False
    c = (ref_mm.min(axis=0) + ref_mm.max(axis=0)) / 2
    r = np.linalg.norm(ref_mm - c, axis=1)
    return bool(r.min() > 0.35 * r.max())


def error_panel(ax, curves, title: str, warmup_s: float = 0.0, legend_cols: int = 1, *,
                warmup_label: bool = True, decades_per_row: float = 0.3, lost=()) -> None:
    """Errors against time on a log scale, the upper decades left free for the legend.

    ``curves``: (label, t_s, error_um, colour) tuples; ``decades_per_row``: the room one
    legend row needs (more in a short panel); ``lost``: [t0, t1] intervals without vision
    (``sensor.blackouts``), shaded.
    """
    peaks = []
    for z, (label, t, e, colour) in enumerate(curves):
        # the first curve on top: the others are its context
        ax.plot(t, np.maximum(e, _FLOOR_UM * 0.5), color=colour, lw=0.9 if z == 0 else 0.7, label=label,
                zorder=3 + len(curves) - z)
        finite = e[np.isfinite(e)]
        if finite.size:
            peaks.append(float(finite.max()))
    if warmup_s > 0:
        ax.axvspan(0, warmup_s, color="0.9", label="warm-up (not in the figures)" if warmup_label else None, zorder=0)
    t_end = max((float(t[-1]) for _, t, _, _ in curves if len(t)), default=0.0)
    for j, (t0, t1) in enumerate(lost):
        if t0 < t_end:
            ax.axvspan(t0, min(t1, t_end), color="mistyrose", label="vision lost" if j == 0 else None, zorder=0)
    ax.set_yscale("log")
    top = max(peaks) if peaks else 1.0
    rows = -(-(len(curves) + (warmup_s > 0 and warmup_label)) // legend_cols)
    ax.set_ylim(_FLOOR_UM, max(top, _FLOOR_UM * 10) * 10 ** (decades_per_row * (rows + 1)))   # room for the legend
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|reference - true| (um)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper right", ncol=legend_cols, framealpha=0.9)


def _run_curves(runs: list[Drawn]):
    return [(f"{d.label}: {d.figures()}", d.result.t_s, d.result.planar_error_um, d.colour) for d in runs]


def comparison_error_panels(fig, spec_ok, spec_bad, runs: list[Drawn], scenario_name: str) -> None:
    """Completed runs in one panel (their scale); the others, if any, in a panel of their own."""
    warmup = runs[0].result.scenario.run.warmup_s
    good = [d for d in runs if d.ok]
    bad = [d for d in runs if not d.ok]
    with_lost = first_with_blackouts(d.result for d in runs)
    lost = with_lost.scenario.sensor.blackouts if with_lost is not None else ()
    error_panel(fig.add_subplot(spec_ok), _run_curves(good), f"planar error of the true tool point: {scenario_name}",
                warmup, legend_cols=2 if len(good) > 3 else 1, lost=lost)
    if bad and spec_bad is not None:
        error_panel(fig.add_subplot(spec_bad), _run_curves(bad), "set-ups that did not complete (own scale)", warmup,
                    legend_cols=2 if len(bad) > 2 else 1, warmup_label=False, decades_per_row=1.0)


def plot_run(r: RunResult, metrics: dict, path: Path) -> None:
    """``twin run``'s plot: path, positions, errors and voltages of one run."""
    s = r.scenario
    me = Drawn(s.controller_label, r, metrics, "C0")
    factor = magnification([(r, metrics)])
    fig, ((ax_path, ax_pos), (ax_err, ax_u)) = plt.subplots(2, 2, figsize=(13, 8.5), layout="constrained")
    path_panel(ax_path, [me], factor, every_run=True)
    axes = moving_axes(r.reference_m) or [0]
    for a in axes:
        name = "xy"[a]
        ax_pos.plot(r.t_s, r.reference_m[:, a] * 1e3, "k--", lw=1, label=f"reference {name}")
        ax_pos.plot(r.t_s, r.true_m[:, a] * 1e3, lw=1, label=f"true {name}")
    ax_pos.set_xlabel("time (s)")
    ax_pos.set_ylabel("position (mm)")
    ax_pos.set_title("reference and true tool position")
    ax_pos.legend(fontsize=7, loc="upper right", framealpha=0.9)
    believed = np.linalg.norm(r.reference_m - r.encoder_m, axis=1) * 1e6
    gap = np.linalg.norm(r.true_m - r.encoder_m, axis=1) * 1e6
    error_panel(ax_err, [(f"true: {me.figures()}", r.t_s, r.planar_error_um, "C0"),
                         ("encoder-believed |reference - encoder|", r.t_s, believed, "C1"),
                         ("|true - encoder|: what the encoder cannot see", r.t_s, gap, "C2")],
                "planar error", s.run.warmup_s)
    limit = s.drive.voltage_limit_v
    for a in (0, 1):
        ax_u.plot(r.t_s, r.voltage_v[:, a], lw=0.8, label=f"u {'xy'[a]}")
    for sign in (-1, 1):
        ax_u.axhline(sign * limit, color="0.4", ls=":", lw=1, label="amplifier limit" if sign > 0 else None)
    ax_u.set_ylim(-1.15 * limit, 1.15 * limit)
    ax_u.set_xlabel("time (s)")
    ax_u.set_ylabel("motor voltage (V)")
    ax_u.set_title("motor voltages")
    ax_u.legend(fontsize=7, loc="upper right", framealpha=0.9)
    fig.suptitle(f"{s.name}: plant {s.plant.kind}, sensor {s.sensor.kind}, controller {s.controller_label}")
    save_figure(fig, path)
