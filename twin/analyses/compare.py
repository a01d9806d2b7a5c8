"""One scenario under several controller set-ups: one table, one plot, one recording.

A set-up is named like ``metrics.json``'s controller field, plus the sensor:

- ``encoder-pi``: PI on the encoders + nominal kinematics (the classic path);
- ``vision-pi``: PI on the held vision measurement (the scenario's sensor);
- ``smith``: Smith predictor, ZOH residual, on vision;
- ``modified-smith/interp2+corrector`` (any prediction, with or without ``+corrector``);
- any vision set-up + ``@continuous``: the same controller on emulated vision taken every
  cycle with no delay, the yardstick for what the camera's timing costs.

The set-ups run in parallel over ``--workers`` processes (:class:`~twin.analyses.engine.Pool`,
default: the cores this process may use), the rendered ones first so the cheap ones fill
in at the end; the table is in the order asked for and every number is the one a serial
run gives (each set-up is one deterministic run, wherever it runs).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..paths import atomic_write_text, check_writable
from ..progress import cycle_progress, progress_bar
from ..scenario import PATH_PREDICTIONS, Scenario, load_scenario

__all__ = ["setup_overrides", "compare", "format_table", "plot_compare", "DEFAULT_SETUPS",
           "add_arguments", "run_command"]

DEFAULT_SETUPS = ("encoder-pi", "vision-pi", "smith", "smith+corrector", "modified-smith/foh+corrector",
                  "modified-smith/interp2+corrector")


CONTINUOUS = "@continuous"


def setup_overrides(name: str, s: Scenario) -> dict:
    """Scenario sections to change for the set-up ``name`` (see the module doc)."""
    if name.endswith(CONTINUOUS):
        base = name.removesuffix(CONTINUOUS)
        if base == "encoder-pi":
            raise UsageError(f"'{name}': {CONTINUOUS} is for vision set-ups; encoder-pi is already continuous")
        over = setup_overrides(base, s)
        over["sensor"] = {"kind": "emulated", "delay_ms": 0.0, "interval_cycles": 1, "averaging": 1}
        return over
    vision_kind = s.sensor.kind if s.sensor.kind != "encoder" else "emulated"
    gain = s.controller.corrector_gain or 1.0
    if name == "encoder-pi":
        return {"sensor": {"kind": "encoder"}, "controller": {"kind": "pi", "path_prediction": "zoh", "corrector_gain": 0.0}}
    if name == "vision-pi":
        return {"sensor": {"kind": vision_kind}, "controller": {"kind": "pi", "path_prediction": "zoh", "corrector_gain": 0.0}}
    corrector = name.endswith("+corrector")
    base, _, rest = name.removesuffix("+corrector").partition("/")
    prediction = rest or "zoh"
    if base == "smith" and not rest:
        return {"sensor": {"kind": vision_kind},
                "controller": {"kind": "smith", "path_prediction": "zoh", "corrector_gain": gain if corrector else 0.0}}
    if base == "modified-smith" and prediction in PATH_PREDICTIONS:
        return {"sensor": {"kind": vision_kind},
                "controller": {"kind": "modified-smith", "path_prediction": prediction,
                               "corrector_gain": gain if corrector else 0.0}}
    raise UsageError(f"unknown controller set-up '{name}': use encoder-pi, vision-pi, smith[+corrector] or "
                     f"modified-smith/PREDICTION[+corrector], each optionally {CONTINUOUS}, "
                     f"with PREDICTION one of {', '.join(PATH_PREDICTIONS)}")


def _run_setup(task):
    """One set-up (a pool task): ``(index, name, scenario)`` -> ``(index, name, result, metrics)``."""
    from ..sim.loop import simulate  # noqa: PLC0415
    from ..sim.metrics import compute_metrics  # noqa: PLC0415
    i, name, sc = task[:3]
    progress = task[3] if len(task) > 3 else None
    r = simulate(sc, progress=progress)
    return i, name, r, compute_metrics(r)


def compare(s: Scenario, setups=DEFAULT_SETUPS, progress=None, workers: int = 1, done=None):
    """Run every set-up; returns a list of (name, RunResult, metrics) in the order asked for.

    Parameters
    ----------
    s : Scenario
    setups : sequence of str
    progress : callable, optional
        ``progress(name, i, n) -> cycle callback`` for a serial run (one bar per set-up).
    workers : int
        Processes to run the set-ups on; 1: one after another here.
    done : callable, optional
        ``done(name)`` as each set-up finishes (a parallel run's progress).
    """
    runs = [(name, s.replace(**setup_overrides(name, s))) for name in setups]  # validate all first
    if workers <= 1 or len(runs) <= 1:
        out = []
        for i, (name, sc) in enumerate(runs):
            out.append(_run_setup((i, name, sc, progress(name, i, len(runs)) if progress else None))[1:])
            if done:
                done(name)
        return out
    from .engine import Pool  # noqa: PLC0415
    # the rendered set-ups are the long ones: first, so the short ones fill the gaps at the end
    order = sorted(range(len(runs)), key=lambda i: runs[i][1].sensor.kind != "camera")
    out = [None] * len(runs)
    with Pool(workers) as pool:
        for i, name, r, m in pool.map_unordered(_run_setup, [(i, *runs[i]) for i in order]):
            out[i] = (name, r, m)
            if done:
                done(name)
    return out


def _cell(x: float, width: int) -> str:
    return f"{x:{width}.2f}" if np.isfinite(x) else "-".rjust(width)


def format_table(rows) -> str:
    """The comparison as text: one row per set-up, ratios to the encoder path and, where
    the same controller also ran ``@continuous``, to continuous vision."""
    by_name = {n: m for n, _, m in rows}
    base = by_name.get("encoder-pi")
    head = (f"{'controller set-up':48s}{'true RMS um':>12s}{'true max um':>12s}{'believed RMS':>13s}"
            f"{'vision RMS':>11s}{'vs encoder':>11s}{'vs contin.':>11s}")
    lines = [head, "-" * len(head)]
    for name, _, m in rows:
        v = m["vision"]["rms_measurement_error_um"] if m["vision"] else float("nan")
        ratio = m["rms_planar_error_um"] / base["rms_planar_error_um"] if base else float("nan")
        cont = by_name.get(name + CONTINUOUS)
        vs_cont = m["rms_planar_error_um"] / cont["rms_planar_error_um"] if cont else float("nan")
        believed = m["encoder_believed_rms_error_um"] if name == "encoder-pi" else float("nan")
        lines.append(f"{name:48s}{_cell(m['rms_planar_error_um'], 12)}{_cell(m['max_planar_error_um'], 12)}"
                     f"{_cell(believed, 13)}{_cell(v, 11)}{_cell(ratio, 11)}{_cell(vs_cont, 11)}")
    lines.append("true = the tool point against the display; believed = what the encoder path thinks its error is")
    return "\n".join(lines)


def write_csv(rows, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["setup", "controller", "sensor", "rms_planar_error_um", "max_planar_error_um",
                    "encoder_believed_rms_error_um", "vision_rms_measurement_error_um", "real_time_factor"])
        for name, _, m in rows:
            w.writerow([name, m["controller"], m["sensor"], f"{m['rms_planar_error_um']:.4f}", f"{m['max_planar_error_um']:.4f}",
                        f"{m['encoder_believed_rms_error_um']:.4f}",
                        f"{m['vision']['rms_measurement_error_um']:.4f}" if m["vision"] else "",
                        f"{m['real_time_factor']:.3f}"])
    tmp.replace(path)


def plot_compare(rows, path: Path, magnify: float = 200.0) -> None:
    """True tool path against the reference (error magnified) and planar error over time.

    A set-up whose magnified error would dwarf the trajectory (more than half its span,
    e.g. a loop that diverged to the end stops) is left out of the path panel, so it
    cannot squash the others to a dot, and named in the legend with its RMS; the error
    panel's scale then follows the others.
    """
    from .plotting import plt, save_figure  # noqa: PLC0415
    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(13, 6.5), gridspec_kw={"width_ratios": [1, 1.4]},
                                          layout="constrained")
    r0 = rows[0][1]
    span = float(np.max(np.ptp(r0.reference_m, axis=0)))
    ax_path.plot(r0.reference_m[:, 0] * 1e3, r0.reference_m[:, 1] * 1e3, "k--", lw=1, label="reference")
    on_chart_max = []
    for i, (name, r, m) in enumerate(rows):
        colour = f"C{i % 10}"
        keep = r.t_s >= r.scenario.run.warmup_s
        e = (r.true_m - r.reference_m)[keep]
        err_um = np.linalg.norm(r.reference_m - r.true_m, axis=1) * 1e6
        worst = float(np.max(np.linalg.norm(e, axis=1))) if e.size else 0.0
        off_chart = not np.isfinite(worst) or (span > 0 and magnify * worst > 0.5 * span)
        if off_chart:
            ax_path.plot([], [], color=colour, lw=1,
                         label=f"{name} ({m['rms_planar_error_um']:.4g} um RMS: off this chart)")
        else:
            p = r.reference_m[keep] + magnify * e
            ax_path.plot(p[:, 0] * 1e3, p[:, 1] * 1e3, color=colour, lw=1,
                         label=f"{name} ({m['rms_planar_error_um']:.1f} um RMS)")
            on_chart_max.append(float(np.nanmax(err_um)) if np.any(np.isfinite(err_um)) else np.nan)
        ax_err.plot(r.t_s, err_um, color=colour, lw=0.8, label=name + (" (off the path chart)" if off_chart else ""))
    ax_path.set_aspect("equal")
    ax_path.set_xlabel("x (mm)")
    ax_path.set_ylabel("y (mm)")
    ax_path.set_title(f"true tool path, error magnified {magnify:g}x")
    ax_path.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("|reference - true| (um)")
    ax_err.set_yscale("log")
    top = [v for v in on_chart_max if np.isfinite(v) and v > 0]
    if top and len(on_chart_max) < len(rows):
        ax_err.set_ylim(1e-2, 5.0 * max(top))
    else:
        ax_err.set_ylim(bottom=1e-2)
    ax_err.axvspan(0, r0.scenario.run.warmup_s, color="0.9", label="warm-up")
    ax_err.set_title(f"planar error of the true tool point: {r0.scenario.name}")
    ax_err.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)
    save_figure(fig, path, dpi=120)


def add_arguments(q, scenario_args) -> None:
    scenario_args(q)
    q.add_argument("--controllers", default=None, metavar="A,B,...",
                   help="set-ups, default: " + ",".join(DEFAULT_SETUPS))
    q.add_argument("--out", metavar="DIR", help="output folder (default results/compare-SCENARIO)")
    q.add_argument("--rerun", metavar="FILE.rrd", help="also write a recording with every tool path")
    q.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes to run the set-ups on (default: the cores available; 1: one after another)")


def _workers(asked: int | None, n_setups: int) -> int:
    if asked is not None and asked < 1:
        raise UsageError(f"--workers {asked}: give at least 1 (1 runs the set-ups one after another)")
    if asked is None:
        from ..sensing.frame_worker import usable_cores  # noqa: PLC0415
        asked = usable_cores()
    return max(1, min(asked, n_setups))


def run_command(args) -> int:
    s = load_scenario(args.scenario, args.set)
    setups = [c.strip() for c in args.controllers.split(",")] if args.controllers else list(DEFAULT_SETUPS)
    out = Path(args.out) if args.out else Path("results") / f"compare-{s.name}"
    check_writable(out, "--out")
    check_writable(args.rerun, "--rerun", is_dir=False)
    workers = _workers(args.workers, len(setups))

    def progress(name, i, n):
        return cycle_progress(f"[{i + 1}/{n}] {name}", s.n_cycles)

    if workers > 1:
        bar = progress_bar(len(setups), f"{len(setups)} set-ups on {workers} processes", "set-up")
        rows = compare(s, setups, workers=workers, done=lambda name: bar.update(1))
        bar.close()
    else:
        rows = compare(s, setups, progress)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(rows))
    write_csv(rows, out / "compare.csv")
    atomic_write_text(out / "compare.json", json.dumps({n: m for n, _, m in rows}, indent=2) + "\n")
    plot_compare(rows, out / "compare.png")
    print(f"wrote {out / 'compare.csv'}, {out / 'compare.png'}")
    if args.rerun:
        from ..sim.recording import write_recording  # noqa: PLC0415 - rerun only when asked for
        best = min(rows[1:] or rows, key=lambda row: row[2]["rms_planar_error_um"])
        write_recording(best[1], Path(args.rerun), extra_paths={n: r for n, r, _ in rows})
        print(f"wrote {args.rerun} (open it with: rerun {args.rerun})")
    return 0
