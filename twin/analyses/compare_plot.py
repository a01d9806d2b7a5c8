"""``twin compare``'s figure: the tool path (or, on a circle, the radial deviation a ballbar
reads) beside the planar error against time, every set-up on the same axes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_compare", "g_label"]


def g_label(name: str, m: dict, direction: str) -> str:
    """A set-up's legend entry on the radial panel: G of the revolution drawn and, where the
    circle also ran the other way (H exists), G both ways, the figure the printed table gives."""
    circle = m.get("circle") or {}
    g = circle.get("G_um") or {}
    here = g.get(direction)
    if here is None:
        return name
    both = g.get("bidirectional") if circle.get("H_um") is not None else None
    return f"{name} (G {here:.1f} um {direction}" + (f", {both:.1f} both ways)" if both is not None else ")")


def _radial_panel(ax, rows) -> list[bool]:
    """On a circle: each set-up's radial deviation (um) over its last revolution about its
    least-squares centre (a ballbar's view), on a ring scale; a run with less than one
    revolution after its warm-up is shown about the circle's nominal centre (a centre fitted
    to part of a circle is not one).  Returns which set-ups are off the chart (not finite,
    or off the circle by more than a tenth of the radius)."""
    from .circular.evaluation import DIVERGED_SHARE, Trace, last_revolution, lsq_circle, radial_deviation  # noqa: PLC0415
    from .circular.plots import ring_axes, ring_scale  # noqa: PLC0415
    t = rows[0][1].scenario.trajectory
    radius, nominal = t.radius_mm * 1e-3, np.asarray(t.center_mm) * 1e-3
    curves, off, whole = [], [], True
    for name, r, m in rows:
        if m.get("status") == "safe-stop":       # no circle to draw: named in the legend only
            off.append(True)
            curves.append((None, None))
            continue
        tr = last_revolution(r)
        if tr is None:
            whole = False
            keep = r.t_s >= r.scenario.run.warmup_s
            tr = Trace(r.scenario.trajectory.direction, r.true_m[keep], r.reference_m[keep])
        ok = tr.xy_m.size > 0 and np.all(np.isfinite(tr.xy_m))
        centre = (lsq_circle(tr.xy_m)[0] if whole else nominal) if ok else None
        th, dr = radial_deviation(tr.xy_m, centre, radius) if ok else (None, None)
        off.append(not ok or float(np.max(np.abs(dr))) > DIVERGED_SHARE * radius)
        curves.append((th, None if off[-1] else dr * 1e6))
    shown = [dr for _, dr in curves if dr is not None]
    scale = ring_scale(min(map(np.min, shown)), max(map(np.max, shown))) if shown else (-1.0, 1.0, 0.5)
    ring_axes(ax, scale, curves)
    for i, ((name, r, m), (th, dr)) in enumerate(zip(rows, curves)):
        colour = f"C{i % 10}"
        if dr is None:
            stopped = m.get("status") == "safe-stop"
            ax.plot([], [], color=colour, lw=1,                                       # a status, not a figure
                    label=f"{name} (safe stop at {m['stop_time_s']:.2f} s)" if stopped else f"{name} (off this chart)")
            continue
        label = g_label(name, m, r.scenario.trajectory.direction)
        if whole:                      # one revolution: drawn by angle, closed
            order = np.argsort(th)
            th, dr = np.append(th[order], th[order][0]), np.append(dr[order], dr[order][0])
        ax.plot(th, dr, color=colour, lw=1, label=label)
    what = (f"last revolution, {t.direction}, about the LSQ centre" if whole else
            f"{t.direction}, less than one revolution after the warm-up: about the nominal centre")
    ax.set_title(f"radial deviation, {scale[2]:g} um / division\n({what})", fontsize=9)
    return off


def plot_compare(rows, path: Path) -> float:
    """The tool path beside the planar error against time; returns the deviation factor.

    The path panel: on a circle, the radial deviation in um on a polar ring scale (what a
    ballbar shows, :func:`_radial_panel`); on one axis, the deviation against position;
    otherwise the path with every set-up's deviation magnified by one factor.  Set-ups
    that did not complete (diverged, stopped) are left out of the path panel and the main
    error panel's scale and shown in a panel of their own below it.  The panels are
    :mod:`twin.sim.plotting`'s, so ``twin run``'s plot reads the same.
    """
    from ..sim.deviation import magnification  # noqa: PLC0415
    from ..sim.plotting import Drawn, comparison_error_panels, path_panel, plt, save_figure  # noqa: PLC0415
    runs = [Drawn(name, r, m, f"C{i % 10}") for i, (name, r, m) in enumerate(rows)]
    factor = magnification((d.result, d.metrics) for d in runs)
    circle = rows[0][1].scenario.trajectory.kind == "circle"
    bad = any(not d.ok for d in runs)
    fig = plt.figure(figsize=(14, 8 if circle else 7), layout="constrained")
    if circle:             # the layout engine leaves a polar axes' title no room of its own
        fig.get_layout_engine().set(rect=(0.0, 0.0, 1.0, 0.96))
    rows_ = 2 if bad or circle else 1
    grid = fig.add_gridspec(rows_, 2, width_ratios=[1, 1.35], height_ratios=[3, 1] if rows_ == 2 else [1])
    if circle:
        # the legend in a row of its own below the rings: inside, the ring scale's hole is too
        # small for nine set-ups' G figures
        ax_path = fig.add_subplot(grid[0, 0], projection="polar")
        _radial_panel(ax_path, rows)
        ax_key = fig.add_subplot(grid[1, 0])
        ax_key.axis("off")
        handles, labels = ax_path.get_legend_handles_labels()
        key = ax_key.legend(handles, labels, fontsize=6.5, loc="center", ncol=-(-len(labels) // 11), frameon=False)
        key.set_in_layout(False)          # sized to the column, not the column to it
    else:
        ax_path = fig.add_subplot(grid[:, 0])
        path_panel(ax_path, runs, factor)
    comparison_error_panels(fig, grid[0, 1] if bad else grid[:, 1], grid[1, 1] if bad else None, runs,
                            rows[0][1].scenario.name)
    save_figure(fig, path, dpi=120)
    return factor
