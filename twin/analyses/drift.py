"""``twin drift``: a plant that changes under a fixed model (App. F), and what the corrector does.

The Smith model is fixed (identified once); the plant is not: App. F's leadscrew under
four lubrication states swings 6 to 14 mm for the same open-loop drive.  A scenario with
``machine.friction_schedule`` (``scenarios/drifting-plant.toml``: heavy lubrication, dry
from t = 10 s) changes the MuJoCo drive's friction during the run; this module runs it
with and without the model input corrector and logs, every control cycle, what the
predictor carries:

- the **residual** em = y(c) - ym(c) of each vision sample (plant minus model at the
  capture time), as it arrives;
- em^(k), the residual the predictor feeds back at cycle k (held / predicted);
- the **model drift** y(k) - ym(k): the true plant position minus the model output,
  every cycle (what the residual samples, late and intermittently);
- the tracking error r - y.

The logging wraps the scenario's estimator (:class:`ResidualLog`) and runs the ordinary
loop, :func:`twin.sim.loop.simulate` with pre-assembled parts; nothing in the loop changes.

Each quantity is summarised as RMS before the change (after the warm-up) and after it.
A run with the same scenario but no schedule (the plant that does not change) is the
reference.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.feedback import FeedbackEstimator

__all__ = ["ResidualLog", "DriftRun", "run_drift_case", "run_drift", "plot_drift", "summary_table"]


class ResidualLog(FeedbackEstimator):
    """Wraps a Smith predictor; records model output, residual samples and em^ per cycle."""

    def __init__(self, inner, n_cycles: int):
        self.inner = inner
        self.model_mm = np.full((n_cycles, 2), np.nan)
        self.feedback_residual_mm = np.full((n_cycles, 2), np.nan)
        self.samples: list = []           # (release cycle, capture cycle, em x mm, em y mm)

    def reset(self, position_m) -> None:
        self.inner.reset(position_m)
        self.model_mm[:] = np.nan
        self.feedback_residual_mm[:] = np.nan
        self.samples.clear()

    def estimate(self, k: int, released: list, encoder_m=None) -> np.ndarray:
        y_hat = self.inner.estimate(k, released, encoder_m)
        ym = np.asarray(self.inner.model_output_mm, dtype=float)
        if k < len(self.model_mm):
            self.model_mm[k, : len(ym)] = ym
            self.feedback_residual_mm[k, : len(ym)] = self.inner.residual_mm
        for m in released:
            c = int(m.capture_cycle)
            if m.valid and 0 <= c <= k and c < len(self.model_mm) and np.all(np.isfinite(self.model_mm[c])):
                em = np.asarray(m.position_m, dtype=float) * 1e3 - self.model_mm[c]
                self.samples.append((k, c, float(em[0]), float(em[1])))
        return y_hat

    def after_control(self, k: int, voltage_v) -> None:
        self.inner.after_control(k, voltage_v)

    def __getattr__(self, name):          # label, kp2, ... of the wrapped predictor
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


@dataclass
class DriftRun:
    """One run: its label, corrector gain, time series (mm, um) and window summaries."""

    label: str
    kp2: float
    changes: bool
    t_s: np.ndarray
    drift_um: np.ndarray               # y - ym, planar (x axis for 1-D trajectories)
    feedback_residual_um: np.ndarray
    sample_t_s: np.ndarray             # capture times of the residual samples
    sample_um: np.ndarray
    error_um: np.ndarray               # |r - y|
    summary: dict = field(default_factory=dict)


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def change_time(s) -> float | None:
    sched = s.machine.friction_schedule
    return float(sched[0][0]) if sched else None


def run_drift_case(s, kp2: float, changes: bool = True, label: str = "") -> DriftRun:
    """Run ``s`` with corrector gain ``kp2`` (and without the friction schedule if not ``changes``)."""
    from ..sim.assembly import assemble  # noqa: PLC0415
    from ..sim.loop import simulate  # noqa: PLC0415
    sc = s.replace(controller={"corrector_gain": float(kp2)},
                   **({} if changes else {"machine": {"friction_schedule": []}}))
    parts = assemble(sc)
    log = ResidualLog(parts.controller.estimator, sc.n_cycles)
    parts.controller.estimator = log
    r = simulate(sc, parts=parts)
    n = r.n
    axes = [0, 1] if sc.trajectory.axis == "xy" or sc.trajectory.kind == "circle" else [0 if sc.trajectory.axis == "x" else 1]
    drift = (r.true_m[:, axes] * 1e3 - log.model_mm[:n][:, axes]) * 1e3
    fb = log.feedback_residual_mm[:n][:, axes] * 1e3
    samp = np.array(log.samples, dtype=float).reshape(-1, 4)
    st = samp[:, 1] * sc.control_period_s
    su = samp[:, 2 + np.array(axes)] * 1e3
    err = (r.reference_m - r.true_m)[:, axes] * 1e6
    one = lambda a: np.linalg.norm(a, axis=1) if a.ndim == 2 else a  # noqa: E731
    run = DriftRun(label or f"Kp2 = {kp2:g} V/mm", float(kp2), changes, r.t_s, one(drift), one(fb), st, one(su),
                   one(err))
    tc = change_time(s) or 0.5 * sc.run.duration_s
    w = sc.run.warmup_s
    before, after = (r.t_s >= w) & (r.t_s < tc), r.t_s >= tc
    sb, sa = (st >= w) & (st < tc), st >= tc
    run.summary = {
        "label": run.label, "kp2_v_per_mm": run.kp2, "plant_changes": changes, "change_s": tc,
        "residual_rms_um": {"before": _rms(run.sample_um[sb]), "after": _rms(run.sample_um[sa])},
        "model_drift_rms_um": {"before": _rms(run.drift_um[before]), "after": _rms(run.drift_um[after])},
        "tracking_rms_um": {"before": _rms(run.error_um[before]), "after": _rms(run.error_um[after])},
        "max_abs_voltage_v": float(np.abs(r.voltage_v).max()),
    }
    return run


def run_drift(s, kp2_values=None, baseline: bool = True, workers: int = 1) -> list[DriftRun]:
    """Without the corrector, with it (the scenario's Kp2, or 1 V/mm), and the unchanged plant."""
    from .reproduce import CORRECTOR_GAIN_V_PER_MM  # noqa: PLC0415
    if s.controller.kind == "pi":
        s = s.replace(controller={"kind": "smith"})
    if kp2_values is None:
        gain = s.controller.corrector_gain or CORRECTOR_GAIN_V_PER_MM
        kp2_values = (0.0, gain)
    if s.controller.kind == "smith" and any(k > 0 for k in kp2_values):
        s = s.replace(controller={"kind": "modified-smith", "path_prediction": "zoh"})
    cases = [(s, k, True, f"{'no corrector' if k == 0 else f'corrector Kp2 = {k:g} V/mm'}") for k in kp2_values]
    if baseline and change_time(s) is not None:
        cases += [(s, k, False, f"{'no corrector' if k == 0 else f'Kp2 = {k:g}'}, plant unchanged")
                  for k in kp2_values]
    from .engine import Pool  # noqa: PLC0415
    with Pool(workers) as pool:
        return pool.map(_case, cases)


def _case(c) -> DriftRun:
    s, k, changes, label = c
    return run_drift_case(s, k, changes, label)


def summary_table(runs: list[DriftRun]) -> str:
    lines = [f"  {'run':36s} {'residual RMS um':>21s} {'model drift y-ym um':>21s} {'tracking RMS um':>21s}",
             f"  {'':36s} {'before':>10s} {'after':>10s} {'before':>10s} {'after':>10s} {'before':>10s} {'after':>10s}"]
    for r in runs:
        m = r.summary
        lines.append(f"  {r.label:36s} {m['residual_rms_um']['before']:10.1f} {m['residual_rms_um']['after']:10.1f} "
                     f"{m['model_drift_rms_um']['before']:10.1f} {m['model_drift_rms_um']['after']:10.1f} "
                     f"{m['tracking_rms_um']['before']:10.1f} {m['tracking_rms_um']['after']:10.1f}")
    return "\n".join(lines)


def plot_drift(runs: list[DriftRun], path: Path, title: str = "", change_s: float | None = None) -> None:
    from .plotting import plt, save_figure  # noqa: PLC0415
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, r in enumerate(runs):
        c = colors[i % len(colors)]
        ls = "-" if r.changes else ":"
        axes[0].plot(r.sample_t_s, r.sample_um, ls, color=c, marker="." if r.changes else None, ms=3, lw=1,
                     label=f"{r.label}: RMS {r.summary['residual_rms_um']['before']:.0f} -> "
                           f"{r.summary['residual_rms_um']['after']:.0f} um")
        axes[1].plot(r.t_s, r.drift_um, ls, color=c, lw=1, label=r.label)
        axes[2].plot(r.t_s, r.error_um, ls, color=c, lw=1,
                     label=f"{r.label}: RMS {r.summary['tracking_rms_um']['before']:.0f} -> "
                           f"{r.summary['tracking_rms_um']['after']:.0f} um")
    axes[0].set_ylabel("|residual em = y - ym|\nat each vision sample [um]")
    axes[1].set_ylabel("|model drift y - ym|\nevery cycle [um]")
    axes[2].set_ylabel("|tracking error r - y| [um]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        if change_s is not None:
            ax.axvline(change_s, color="k", ls="--", lw=1)
        ax.set_yscale("log")
        ax.set_ylim(bottom=1.0 if ax is not axes[2] else 0.1)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_title(title, fontsize=9)
    save_figure(fig, path)


def add_arguments(q, scenario_args) -> None:
    q.add_argument("scenario", nargs="?", default="drifting-plant", metavar="SCENARIO",
                   help="a scenario with machine.friction_schedule (default drifting-plant)")
    q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key")
    q.add_argument("--kp2", default=None, metavar="K1,K2,...",
                   help="corrector gains to compare (default 0 and the scenario's, or 1 V/mm)")
    q.add_argument("--no-baseline", action="store_true", help="skip the runs with the plant unchanged")
    q.add_argument("--workers", type=int, default=2)
    q.add_argument("--out", metavar="DIR", help="output folder (default results/drift-SCENARIO)")


def run_command(args) -> int:
    from ..errors import UsageError  # noqa: PLC0415
    from ..sim.metrics import atomic_write_text  # noqa: PLC0415
    from ..scenario import load_scenario  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    if s.sensor.kind == "encoder":
        raise UsageError(f"twin drift: {s.name} uses sensor.kind = 'encoder'; the residual needs vision "
                         "(set sensor.kind = \"emulated\" or \"camera\")")
    kp2 = None
    if args.kp2:
        try:
            kp2 = [float(v) for v in args.kp2.split(",") if v.strip()]
        except ValueError:
            raise UsageError(f"--kp2 {args.kp2!r}: expected numbers, e.g. 0,1,2") from None
    tc = change_time(s)
    sched = ", ".join(f"{p} at {t:g} s" for t, p in s.machine.friction_schedule) or "none (the plant does not change)"
    print(f"twin drift {s.name}: {s.plant.kind} plant, lubrication {s.machine.friction}, then {sched}; "
          f"model {s.controller.model} (fixed), {s.sensor.kind} vision {s.sensor.delay_ms:g} ms | {s.interval} cycles")
    runs = run_drift(s, kp2, baseline=not args.no_baseline, workers=args.workers)
    print(f"  RMS before / after t = {tc if tc is not None else 0.5 * s.run.duration_s:g} s "
          f"(before: from the {s.run.warmup_s:g} s warm-up)")
    print(summary_table(runs))
    changed = [r for r in runs if r.changes]
    if len(changed) >= 2:
        a, b = changed[0].summary, changed[-1].summary
        print(f"  the plant change multiplies the residual by {a['residual_rms_um']['after'] / a['residual_rms_um']['before']:.1f}"
              f" without the corrector; {changed[-1].label} leaves {b['residual_rms_um']['after']:.0f} um of "
              f"{a['residual_rms_um']['after']:.0f} um after the change "
              f"({100 * (1 - b['residual_rms_um']['after'] / a['residual_rms_um']['after']):.0f} % less)")
    from ..sim.provenance import default_output_dir, write_provenance  # noqa: PLC0415
    out = Path(args.out) if args.out else default_output_dir(s, "drift-")
    write_provenance(out, s, args)
    plot_drift(runs, out / "drift.png", f"{s.name}: {s.machine.friction} -> {sched}; {s.controller_label}", tc)
    atomic_write_text(out / "drift.json", json.dumps([r.summary for r in runs], indent=2) + "\n")
    print(f"  wrote {out / 'drift.png'}, {out / 'drift.json'}")
    return 0
