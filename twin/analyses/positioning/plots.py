"""The standard's plot of a positioning test: mean deviation +- 2s per direction over the targets.

One figure per axis and set-up, one panel per instrument (truth, camera, encoder) on the
same scale: the mean unidirectional deviations x̄_i↑ (blue) and x̄_i↓ (red) joined over the
targets, each with its band x̄ +- 2s (the ISO 230-2 presentation of A, the band's span),
every run's readings as dots, and the figures A, B, R, E, M in the panel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .evaluation import per_target
from .runs import INSTRUMENTS
from .table import deviations

__all__ = ["plot_positioning", "plot_angles", "DIRECTION_STYLE"]

DIRECTION_STYLE = {"up": ("C0", "positive (↑)"), "down": ("C3", "negative (↓)")}
_TITLES = {"truth": "truth (interferometer's role)", "camera": "camera (direct sensing)",
           "encoder": "encoder (what the control believes)"}


def plot_positioning(plan, res: dict, figures: dict, path: Path, title: str) -> None:
    """``figures[instrument]``: that instrument's A, B, R, E, M (``positioning.json``'s)."""
    from ..plotting import plt, save_figure  # noqa: PLC0415
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), sharey=True, layout="constrained")
    p = plan.targets_mm
    for ax, inst in zip(axes, INSTRUMENTS):
        d = deviations(plan, res["readings"], inst)
        ax.axhline(0.0, color="0.6", lw=0.8)
        if np.isnan(d["up"]).any() or np.isnan(d["down"]).any():
            ax.text(0.5, 0.5, "no readings", transform=ax.transAxes, ha="center")
        else:
            t = per_target(d["up"] * 1e6, d["down"] * 1e6)
            for key in ("up", "down"):
                colour, label = DIRECTION_STYLE[key]
                mean, s = t["mean_" + key], t["s_" + key]
                ax.plot(p, mean, "-o", color=colour, ms=3, lw=1.2, label=f"{label}: mean")
                ax.fill_between(p, mean - 2 * s, mean + 2 * s, color=colour, alpha=0.15, lw=0,
                                label=f"{label}: mean +- 2s")
                for j in range(plan.runs):
                    ax.plot(p, d[key][:, j] * 1e6, ".", color=colour, ms=2, alpha=0.5)
        f = figures[inst]
        # the figures under the title, not in the panel, where they would cover readings
        numbers = ("" if f.get("A_um") is None else "\n" + "  ".join(f"{k} {f[k + '_um']:.2f}" for k in
                   ("A", "B", "R", "E", "M")) + f"  B\u0304 {f['B_mean_um']:+.2f} um")
        ax.set_title(_TITLES[inst] + numbers, fontsize=10)
        ax.set_xlabel(f"target position {plan.axis} (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("positional deviation (um)")
    handles, labels = next(((h, lab) for h, lab in (ax.get_legend_handles_labels() for ax in axes) if h), ([], []))
    if handles:                 # below the panels: inside one it covers the readings at an end of the travel
        fig.legend(handles, labels, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path, dpi=110)


def plot_angles(plan, res: dict, angles: dict, path: Path, title: str) -> None:
    """The angles of one axis (``positioning.json``'s ``angles``): the yaw at each target
    (every reading, the targets' means, the true and the injected, with the fitted slopes),
    and the Abbe error tool - camera along and across the axis (true, injected, from the
    camera's measured yaw)."""
    from ..plotting import plt, save_figure  # noqa: PLC0415
    pt, y = angles["per_target"], angles["yaw_per_100mm_urad"]
    q = np.array(pt["carriage_mm"])
    q_all = np.array([q[ap.target] for ap in plan.approaches()])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
    ax = axes[0]
    theta = res["readings"]["theta_rad"] * 1e6
    if np.isfinite(theta).any():
        ax.plot(q_all, theta, ".", color="C0", ms=3, alpha=0.4, label="camera, each reading")
        se = f" +- {y['measured_se']:.1f}" if y.get("measured_se") is not None else ""
        ax.plot(q, [np.nan if v is None else v for v in pt["yaw_measured_urad"]], "o", color="C0",
                label=f"camera, target's mean: {y['measured']:.1f}{se} urad / 100 mm")
    ax.plot(q, [np.nan if v is None else v for v in pt["yaw_true_urad"]], "s", mfc="none", color="k",
            label=f"true (the model): {y['true']:.1f}" if y["true"] is not None else "true")
    ax.plot(q, pt["yaw_injected_urad"], "-", color="C3", lw=1.2, label=f"injected: {y['injected']:.1f}")
    ax.set_xlabel(f"{plan.axis} carriage position from home (mm)")
    ax.set_ylabel("yaw (urad)")
    ax.set_title(f"yaw of the camera over the test of {plan.axis}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    for side, colour in (("along", "C0"), ("across", "C2")):
        ax.plot(q, pt[f"abbe_injected_{side}_um"], "-", color=colour, lw=1.2, label=f"{side} {plan.axis}: injected")
        ax.plot(q, [np.nan if v is None else v for v in pt[f"abbe_true_{side}_um"]], "s", mfc="none", color=colour,
                label=f"{side}: true (tool - camera)")
        ax.plot(q, [np.nan if v is None else v for v in pt[f"abbe_measured_{side}_um"]], "x", color=colour,
                label=f"{side}: from the camera's yaw")
    d = angles["tool_offset_mm"]
    ax.set_xlabel(f"{plan.axis} carriage position from home (mm)")
    ax.set_ylabel("tool point less the camera's point (um)")
    ax.set_title(f"the Abbe error: the tool ({d[0]:g}, {d[1]:g}, {d[2]:g}) mm from the camera", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path, dpi=110)


def plot_loop(pos: dict, circ: dict, plans: dict, circle_plan, path: Path, scenario: str, source: str) -> None:
    """Before and after the compensation: each axis's mean deviations per direction (truth,
    +- 2s), and the circular test's radial deviation (truth) before and after."""
    from ..circular.plots import polar_traces  # noqa: PLC0415
    from ..plotting import plt, save_figure  # noqa: PLC0415
    stages = [st for st in ("before", "after-twin") if st in pos]
    n = len(plans) + (1 if circle_plan is not None else 0)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.6), layout="constrained", squeeze=False)
    styles = {"before": ("-", 1.0, "before"), "after-twin": ("-", 1.0, "after (compensation.json)")}
    for ax, (a, plan) in zip(axes[0], plans.items()):
        for st in stages:
            res = pos[st].get(a)
            if res is None or res["status"] != "ok":
                continue
            d = deviations(plan, res["readings"], "truth")
            t = per_target(d["up"] * 1e6, d["down"] * 1e6)
            for key in ("up", "down"):
                colour, label = DIRECTION_STYLE[key]
                alpha = 0.45 if st == "before" else 1.0
                ax.plot(plan.targets_mm, t["mean_" + key], "--" if st == "before" else "-o", ms=3, color=colour,
                        alpha=alpha, label=f"{styles[st][2]}, {label}")
                ax.fill_between(plan.targets_mm, t["mean_" + key] - 2 * t["s_" + key],
                                t["mean_" + key] + 2 * t["s_" + key], color=colour, alpha=0.08 if st == "before"
                                else 0.2, lw=0)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel(f"target position {a} (mm)")
        ax.set_ylabel("positional deviation, truth (um)")
        ax.set_title(f"positioning {a}: mean +- 2s per direction", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if circle_plan is not None:
        ax = axes[0][-1]
        for st in stages:
            runs = circ.get(st, {})
            if len(runs) != 2 or any(r["status"] != "ok" for r in runs.values()):
                continue
            polar, _ = polar_traces([runs[d]["true"] for d in ("ccw", "cw")], circle_plan.radius_mm * 1e-3)
            for direction, (th, dr) in polar.items():
                ax.plot(np.degrees(th), dr, lw=1.0, ls="--" if st == "before" else "-",
                        color="C0" if direction == "ccw" else "C3", alpha=0.5 if st == "before" else 1.0,
                        label=f"{styles[st][2]}, {direction}")
        ax.set_xlabel("angle on the circle (deg)")
        ax.set_ylabel("radial deviation about the LSQ centre, truth (um)")
        ax.set_title(f"circular test R = {circle_plan.radius_mm:g} mm", fontsize=10)
        ax.set_xlim(0, 360)
        ax.set_xticks(range(0, 361, 90))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{scenario}: before and after the compensation from {source}", fontsize=11)
    save_figure(fig, path, dpi=110)
