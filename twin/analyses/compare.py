"""One scenario under several controller set-ups: one table, one plot, one recording.

A set-up is named like ``metrics.json``'s controller field, plus the sensor:

- ``encoder-pi``: PI on the encoders + nominal kinematics (the classic path);
- ``vision-pi``: PI on the held vision measurement (the scenario's sensor);
- ``smith``: Smith predictor, ZOH residual, on vision;
- ``modified-smith/interp2+corrector`` (any prediction, with or without ``+corrector``);
- any vision set-up + ``@continuous``: the same controller on emulated vision taken every
  cycle with no delay and no faults, the yardstick for what the camera's timing costs.

Every set-up's scenario is built and its reference checked against the travel and the
LCD before the first runs.  The table gives each run's status: a set-up that was stopped
safely (:mod:`twin.sim.safety`) shows ``safe-stop``, its time and reason in place of
tracking figures, which it does not have; the lost and rejected vision measurements are
counted beside.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..paths import atomic_write_text, check_writable
from ..progress import cycle_progress
from ..scenario import PATH_PREDICTIONS, Scenario, load_scenario, no_vision_faults

__all__ = ["setup_overrides", "parse_setups", "compare", "format_table", "plot_compare", "DEFAULT_SETUPS",
           "add_arguments", "run_command"]

DEFAULT_SETUPS = ("encoder-pi", "vision-pi", "smith", "smith+corrector", "modified-smith/foh+corrector",
                  "modified-smith/interp2+corrector")


CONTINUOUS = "@continuous"

#: the sensor keys that switch the vision faults off (the encoder path and @continuous have none)
NO_FAULTS = no_vision_faults()


def parse_setups(text: str | None) -> list[str]:
    """``--controllers A,B,...`` -> the set-up names (default :data:`DEFAULT_SETUPS`); each once."""
    if text is None:
        return list(DEFAULT_SETUPS)
    setups = [c.strip() for c in text.split(",")]
    if not any(setups) or not all(setups):
        raise UsageError(f"--controllers {text!r}: give set-up names separated by commas, e.g. "
                         f"--controllers {','.join(DEFAULT_SETUPS[:3])} (leave it out for the defaults)")
    twice = sorted({c for c in setups if setups.count(c) > 1})
    if twice:
        raise UsageError(f"--controllers: {', '.join(twice)} given twice (each set-up is one row: name it once)")
    return setups


def setup_overrides(name: str, s: Scenario) -> dict:
    """Scenario sections to change for the set-up ``name`` (see the module doc)."""
    if name.endswith(CONTINUOUS):
        base = name.removesuffix(CONTINUOUS)
        if base == "encoder-pi":
            raise UsageError(f"'{name}': {CONTINUOUS} is for vision set-ups; encoder-pi is already continuous")
        over = setup_overrides(base, s)
        over["sensor"] = {"kind": "emulated", "delay_ms": 0.0, "interval_cycles": 1, "averaging": 1, **NO_FAULTS}
        return over
    vision_kind = s.sensor.kind if s.sensor.kind != "encoder" else "emulated"
    gain = s.controller.corrector_gain or 1.0
    if name == "encoder-pi":
        return {"sensor": {"kind": "encoder", **NO_FAULTS},
                "controller": {"kind": "pi", "path_prediction": "zoh", "corrector_gain": 0.0}}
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
    from ..sim.safety import check_scenario  # noqa: PLC0415
    runs = [(name, s.replace(**setup_overrides(name, s))) for name in setups]  # validate all first
    for name, sc in runs:
        try:
            check_scenario(sc)
        except UsageError as exc:
            raise UsageError(f"set-up {name}: {exc}") from None
    out = []
    for i, (name, sc) in enumerate(runs):
        r = simulate(sc, progress=progress(name, i, len(runs)) if progress else None)
        out.append((name, r, compute_metrics(r)))
        if r.interrupted:
            break                      # Ctrl-C: the set-ups done so far, this one marked interrupted
    return out


def _cell(x, width: int) -> str:
    return f"{x:{width}.2f}" if x is not None and np.isfinite(x) else "-".rjust(width)


def _ratio(a, b) -> float:
    return a / b if a is not None and b else float("nan")


def _faults_cell(m: dict) -> str:
    v = m["vision"]
    if not v:
        return "-"
    return f"{v['lost'] + v['dropped']}/{v['rejected']}"


def format_table(rows) -> str:
    """The comparison as text: one row per set-up, ratios to the encoder path and, where
    the same controller also ran ``@continuous``, to continuous vision; the status of each
    run, and its lost (or dropped) / rejected vision measurements."""
    from ..sim.metrics import status_text  # noqa: PLC0415
    by_name = {n: m for n, _, m in rows}
    base = by_name.get("encoder-pi")
    head = (f"{'controller set-up':48s}{'true RMS um':>12s}{'true max um':>12s}{'believed RMS':>13s}"
            f"{'vision RMS':>11s}{'vs encoder':>11s}{'vs contin.':>11s}{'lost/rej':>10s}  status")
    lines = [head, "-" * (len(head) + 30)]
    for name, _, m in rows:
        v = m["vision"]["rms_measurement_error_um"] if m["vision"] else None
        ratio = _ratio(m["rms_planar_error_um"], base["rms_planar_error_um"]) if base else float("nan")
        cont = by_name.get(name + CONTINUOUS)
        vs_cont = _ratio(m["rms_planar_error_um"], cont["rms_planar_error_um"]) if cont else float("nan")
        believed = m["encoder_believed_rms_error_um"] if name == "encoder-pi" else None
        lines.append(f"{name:48s}{_cell(m['rms_planar_error_um'], 12)}{_cell(m['max_planar_error_um'], 12)}"
                     f"{_cell(believed, 13)}{_cell(v, 11)}{_cell(ratio, 11)}{_cell(vs_cont, 11)}"
                     f"{_faults_cell(m):>10s}  {status_text(m)}")
    lines.append("true = the tool point against the display; believed = what the encoder path thinks its error is")
    stopped = [(n, m) for n, _, m in rows if m.get("status") == "safe-stop"]
    for n, m in stopped:
        safety = m.get("safety") or {}
        pos = safety.get("max_abs_position_mm") or {}
        u = m.get("until_stop") or {}
        lines.append(f"{n}: stopped safely at {m['stop_time_s']:.2f} s ({m['stop_reason']}: {safety.get('stop_detail')}); "
                     f"no tracking figure; braked to a standstill {_cell(u.get('stopping_distance_um'), 0).strip()} um "
                     f"further, the table within |x| <= {pos.get('x', float('nan')):.2f} mm, "
                     f"|y| <= {pos.get('y', float('nan')):.2f} mm of the +-{safety.get('travel_limit_mm', float('nan')):g} mm travel")
    return "\n".join(lines)


def _num(v, fmt: str) -> str:
    return "" if v is None else format(v, fmt)


def write_csv(rows, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["setup", "controller", "sensor", "rms_planar_error_um", "max_planar_error_um",
                    "encoder_believed_rms_error_um", "vision_rms_measurement_error_um", "real_time_factor",
                    "status", "stop_reason", "stop_time_s", "vision_lost", "vision_dropped", "vision_rejected"])
        for name, _, m in rows:
            v = m["vision"] or {}
            w.writerow([name, m["controller"], m["sensor"], _num(m["rms_planar_error_um"], ".4f"),
                        _num(m["max_planar_error_um"], ".4f"), _num(m["encoder_believed_rms_error_um"], ".4f"),
                        _num(v.get("rms_measurement_error_um"), ".4f"), _num(m["real_time_factor"], ".3f"),
                        m["status"], m["stop_reason"] or "", _num(m["stop_time_s"], ".3f"),
                        v.get("lost", ""), v.get("dropped", ""), v.get("rejected", "")])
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
        stopped = m.get("status") == "safe-stop"
        off_chart = stopped or not np.isfinite(worst) or (span > 0 and magnify * worst > 0.5 * span)
        if stopped:
            ax_path.plot([], [], color=colour, lw=1,
                         label=f"{name} (safe stop at {m['stop_time_s']:.2f} s: {m['stop_reason']})")
        elif off_chart:
            ax_path.plot([], [], color=colour, lw=1,
                         label=f"{name} ({_cell(m['rms_planar_error_um'], 0).strip()} um RMS: off this chart)")
        else:
            p = r.reference_m[keep] + magnify * e
            ax_path.plot(p[:, 0] * 1e3, p[:, 1] * 1e3, color=colour, lw=1,
                         label=f"{name} ({_cell(m['rms_planar_error_um'], 0).strip()} um RMS)")
            on_chart_max.append(float(np.nanmax(err_um)) if np.any(np.isfinite(err_um)) else np.nan)
        ax_err.plot(r.t_s, err_um, color=colour, lw=0.8,
                    label=name + (" (safe stop)" if stopped else (" (off the path chart)" if off_chart else "")))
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


def run_command(args) -> int:
    from ..sim.metrics import figure, json_safe  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    setups = parse_setups(args.controllers)
    out = Path(args.out) if args.out else Path("results") / f"compare-{s.name}"
    check_writable(out, "--out")
    check_writable(args.rerun, "--rerun", is_dir=False)

    def progress(name, i, n):
        return cycle_progress(f"[{i + 1}/{n}] {name}", s.n_cycles)

    rows = compare(s, setups, progress)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(rows))
    write_csv(rows, out / "compare.csv")
    atomic_write_text(out / "compare.json", json.dumps(json_safe({n: m for n, _, m in rows}), indent=2,
                                                       allow_nan=False) + "\n")
    plot_compare(rows, out / "compare.png")
    print(f"wrote {out / 'compare.csv'}, {out / 'compare.png'}")
    if args.rerun:
        from ..sim.recording import write_recording  # noqa: PLC0415 - rerun only when asked for
        ran = [row for row in rows[1:] or rows if row[2]["rms_planar_error_um"] is not None] or rows
        best = min(ran, key=lambda row: figure(row[2], "rms_planar_error_um"))
        write_recording(best[1], Path(args.rerun), extra_paths={n: r for n, r, _ in rows})
        print(f"wrote {args.rerun} (open it with: rerun {args.rerun})")
    return 130 if any(m.get("status") == "interrupted" for _, _, m in rows) else 0
