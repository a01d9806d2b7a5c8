"""One scenario under several controller set-ups: one table, one plot, one recording.

A set-up is named like ``metrics.json``'s controller field, plus the sensor:

- ``encoder-pi``: PI on the encoders + nominal kinematics (the classic path);
- ``vision-pi``: PI on the held vision measurement (the scenario's sensor);
- ``smith``: Smith predictor, ZOH residual, on vision;
- ``modified-smith/interp2+corrector`` (any prediction, with or without ``+corrector``);
- any vision set-up + ``@continuous``: the same controller on emulated vision taken every
  cycle with no delay, the yardstick for what the camera's timing costs.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..paths import atomic_write_text, check_writable
from ..progress import cycle_progress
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


def compare(s: Scenario, setups=DEFAULT_SETUPS, progress=None):
    """Run every set-up; returns a list of (name, RunResult, metrics)."""
    from ..sim.loop import simulate  # noqa: PLC0415
    from ..sim.metrics import compute_metrics  # noqa: PLC0415
    runs = [(name, s.replace(**setup_overrides(name, s))) for name in setups]  # validate all first
    out = []
    for i, (name, sc) in enumerate(runs):
        r = simulate(sc, progress=progress(name, i, len(runs)) if progress else None)
        out.append((name, r, compute_metrics(r)))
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


def plot_compare(rows, path: Path) -> float:
    """The tool path (deviation magnified) or, on one axis, the deviation against position,
    beside the planar error against time; returns the magnification.

    Set-ups that did not complete (diverged, stopped) are left out of the path panel and
    the main error panel's scale and shown in a panel of their own below it.  The panels
    are :mod:`twin.sim.plotting`'s, so ``twin run``'s plot reads the same.
    """
    from ..sim.deviation import magnification  # noqa: PLC0415
    from ..sim.plotting import Drawn, comparison_error_panels, path_panel, plt, save_figure  # noqa: PLC0415
    runs = [Drawn(name, r, m, f"C{i % 10}") for i, (name, r, m) in enumerate(rows)]
    factor = magnification((d.result, d.metrics) for d in runs)
    bad = any(not d.ok for d in runs)
    fig = plt.figure(figsize=(14, 7), layout="constrained")
    grid = fig.add_gridspec(2 if bad else 1, 2, width_ratios=[1, 1.35], height_ratios=[3, 1] if bad else [1])
    path_panel(fig.add_subplot(grid[:, 0]), runs, factor)
    comparison_error_panels(fig, grid[0, 1], grid[1, 1] if bad else None, runs, rows[0][1].scenario.name)
    save_figure(fig, path, dpi=120)
    return factor


def add_arguments(q, scenario_args) -> None:
    scenario_args(q)
    q.add_argument("--controllers", default=None, metavar="A,B,...",
                   help="set-ups, default: " + ",".join(DEFAULT_SETUPS))
    q.add_argument("--out", metavar="DIR", help="output folder (default results/compare-SCENARIO, "
                                                "results/compare-SCENARIO-DIGEST for a variant)")
    q.add_argument("--rerun", metavar="FILE.rrd", help="also write a recording with every tool path")


def main_run(rows):
    """The run a recording is built around: the completed vision set-up with the lowest RMS
    (its camera frames and vision timing are shown), else the first."""
    from ..sim.deviation import completed  # noqa: PLC0415
    fit = [row for row in rows if row[2]["sensor"] != "encoder" and completed(row[1], row[2])]
    return min(fit, key=lambda row: row[2]["rms_planar_error_um"]) if fit else rows[0]


def write_setup_scenarios(rows, out: Path, command: str) -> None:
    """``out/setups/SET-UP.toml``: each set-up's resolved scenario, ``twin run`` repeats that row."""
    from ..sim.provenance import write_scenario  # noqa: PLC0415
    from ..sim.recording import entity_slug  # noqa: PLC0415
    for name, r, _ in rows:
        folder = out / "setups" / entity_slug(name)
        write_scenario(folder, r.scenario, f"{command}  (set-up {name})")


def run_command(args) -> int:
    from ..sim.provenance import command_of, default_output_dir, note_replaced, write_provenance  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    setups = [c.strip() for c in args.controllers.split(",")] if args.controllers else list(DEFAULT_SETUPS)
    variant = "" if setups == list(DEFAULT_SETUPS) else ",".join(setups)
    out = Path(args.out) if args.out else default_output_dir(s, "compare-", variant)
    check_writable(out, "--out")
    check_writable(args.rerun, "--rerun", is_dir=False)
    note_replaced(out, s)

    def progress(name, i, n):
        return cycle_progress(f"[{i + 1}/{n}] {name}", s.n_cycles)

    rows = compare(s, setups, progress)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(rows))
    command = command_of(args)
    write_csv(rows, out / "compare.csv")
    atomic_write_text(out / "compare.json", json.dumps({n: m for n, _, m in rows}, indent=2) + "\n")
    factor = plot_compare(rows, out / "compare.png")
    write_provenance(out, s, args)
    write_setup_scenarios(rows, out, command)
    from ..sim.deviation import moving_axes  # noqa: PLC0415
    shown = f"deviation x{factor:g}" if len(moving_axes(rows[0][1].reference_m)) == 2 else "deviation against position"
    print(f"wrote {out}/: compare.csv, compare.json, compare.png ({shown}), scenario.toml, "
          f"setups/*/scenario.toml (twin run one to repeat its row)")
    if args.rerun:
        from ..sim.recording import write_recording  # noqa: PLC0415 - rerun only when asked for
        name, main, metrics = main_run(rows)
        write_recording(main, Path(args.rerun), camera_frames=main.camera_frames, extra_paths={n: r for n, r, _ in rows},
                        metrics=metrics, extra_metrics={n: m for n, _, m in rows}, main_label=name, error_gain=factor)
        print(f"wrote {args.rerun}: every set-up (deviation x{factor:g}), main run {name} with its "
              f"{len(main.camera_frames)} camera frames (open it with: rerun {args.rerun})")
    return 0
