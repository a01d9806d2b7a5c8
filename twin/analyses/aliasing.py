"""Aliasing: a reference faster than half the vision rate (dissertation p.115-116).

A vision sensor that captures one frame every P control cycles samples the tool at
fs = 1 / (P T); by Shannon a reference component above fs / 2 cannot be resolved and
shows up, in the measurement, as a false lower frequency |f - n fs|.  At the
dissertation's 100 ms interval (10 Hz) a 7 Hz sine is measured as 3 Hz, and the
closed loop, fed that 3 Hz residual, moves with 7 Hz and 3 Hz at once: a beat across
cycles (its Fig. 6-27).

This module holds (the start-up check every command runs is
:mod:`twin.sim.checks`)

- :func:`alias_frequency` and :func:`dominant_frequency`, the arithmetic and the
  measurement of it;
- :func:`aliasing_demo` / :func:`plot_aliasing`, ``twin aliasing``: a 7 Hz reference
  against 10 Hz vision, the sampled signal's spectrum, the beat in the true output.

Examples
--------
>>> alias_frequency(7.0, 10.0)
3.0
>>> alias_frequency(3.0, 10.0)
3.0
>>> alias_frequency(12.5, 10.0)
2.5
>>> import numpy as np
>>> t = np.arange(200) * 0.1                       # 10 Hz samples of a 7 Hz sine
>>> round(dominant_frequency(t, np.sin(2 * np.pi * 7.0 * t)), 2)
3.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..sim.checks import aliasing_message, vision_sample_rate_hz, warn_aliasing

__all__ = [
    "alias_frequency",
    "dominant_frequency",
    "amplitude_at",
    "AliasingDemo",
    "DEMO_SETUP",
    "demo_scenario",
    "aliasing_demo",
    "plot_aliasing",
    "format_demo",
]


def alias_frequency(f_hz: float, fs_hz: float) -> float:
    """The frequency at which ``f_hz`` appears when sampled at ``fs_hz`` (in [0, fs/2])."""
    return float(abs(f_hz - fs_hz * round(f_hz / fs_hz)))


def _dtft_amplitude(t: np.ndarray, x: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Amplitude of the sinusoid at each frequency (least-squares sense for a long record)."""
    x = np.asarray(x, float) - np.mean(x)
    ph = np.exp(-2j * np.pi * np.outer(freqs, t))
    return 2.0 * np.abs(ph @ x) / len(x)


def dominant_frequency(t: np.ndarray, x: np.ndarray, f_max: float | None = None,
                       resolution_hz: float = 0.002) -> float:
    """The strongest frequency in samples ``x(t)`` (mean removed), searched up to ``f_max``.

    For uniformly spaced samples ``f_max`` defaults to their Nyquist frequency: whatever
    the signal was, that is all the samples can say.
    """
    t = np.asarray(t, float)
    if f_max is None:
        f_max = 0.5 / float(np.median(np.diff(t)))
    coarse = np.arange(resolution_hz * 5, f_max + 1e-12, resolution_hz * 5)
    a = _dtft_amplitude(t, x, coarse)
    f0 = coarse[int(np.argmax(a))]
    fine = np.arange(max(resolution_hz, f0 - 10 * resolution_hz), min(f_max, f0 + 10 * resolution_hz) + 1e-12,
                     resolution_hz / 10)
    return float(fine[int(np.argmax(_dtft_amplitude(t, x, fine)))])


def amplitude_at(t: np.ndarray, x: np.ndarray, f_hz: float) -> float:
    """Least-squares amplitude of the f_hz component of x(t) (with an offset)."""
    w = 2 * np.pi * f_hz * np.asarray(t, float)
    a = np.column_stack([np.sin(w), np.cos(w), np.ones_like(w)])
    c, *_ = np.linalg.lstsq(a, np.asarray(x, float), rcond=None)
    return float(np.hypot(c[0], c[1]))


# -- the demonstration ------------------------------------------------------------------------

# the bode direct-sensing set-up: 100 ms delay, 50-cycle interval, interpolation + corrector
DEMO_SETUP = {"controller": {"kind": "modified-smith", "path_prediction": "interp2", "corrector_gain": 1.0},
              "sensor": {"delay_ms": 100.0, "interval_cycles": 50}}


@dataclass
class AliasingDemo:
    """What :func:`aliasing_demo` found (frequencies in Hz, amplitudes in mm)."""

    scenario: object
    result: object
    reference_hz: float
    sample_rate_hz: float
    expected_alias_hz: float
    measured_dominant_hz: float          # of the vision samples
    samples_t_s: np.ndarray
    samples_mm: np.ndarray
    output_reference_amp_mm: float       # true output at the reference frequency
    output_alias_amp_mm: float           # true output at the alias frequency (the beat)
    reference_amp_mm: float
    max_abs_voltage_v: float
    warning: str | None
    extra: dict = field(default_factory=dict)


def demo_scenario(base, frequency_hz: float = 7.0, interval_cycles: int | None = None,
                  delay_ms: float | None = None, duration_s: float = 6.0, camera: bool = False,
                  amplitude_mm: float | None = None, controller: str | None = None):
    """The demo's scenario: ``base`` with a sine of ``frequency_hz`` on X under vision feedback."""
    from .compare import setup_overrides  # noqa: PLC0415
    sensor = dict(DEMO_SETUP["sensor"])
    if interval_cycles is not None:
        sensor["interval_cycles"] = int(interval_cycles)
    if delay_ms is not None:
        sensor["delay_ms"] = float(delay_ms)
    if camera:
        sensor["kind"] = "camera"
    elif base.sensor.kind == "encoder":
        sensor["kind"] = "emulated"
    traj = {"kind": "sine", "frequency_hz": float(frequency_hz), "axis": "x"}
    if amplitude_mm is not None:
        traj["amplitude_mm"] = float(amplitude_mm)
    ctrl = dict(DEMO_SETUP["controller"])
    if controller:
        probe = base.replace(sensor={"kind": sensor.get("kind", base.sensor.kind)})
        ctrl = setup_overrides(controller, probe)["controller"]
    from ..sim.safety import sine_test_limit_um  # noqa: PLC0415
    s = base.replace(run={"duration_s": float(duration_s), "warmup_s": min(1.0, 0.5 * duration_s)},
                     trajectory=traj, sensor=sensor, controller=ctrl)
    # a sine the loop cannot follow, on purpose: the following-error limit of a test signal
    return s.replace(controller={"following_error_limit_um": sine_test_limit_um(s, s.trajectory.amplitude_mm)})


def aliasing_demo(s, warmup_s: float | None = None) -> AliasingDemo:
    """Run scenario ``s`` (a vision sensor, a sine reference) and measure the alias."""
    from ..errors import UsageError  # noqa: PLC0415
    from ..sim.loop import simulate  # noqa: PLC0415
    fs = vision_sample_rate_hz(s)
    if fs is None:
        raise UsageError("aliasing needs a vision sensor: sensor.kind = 'emulated' or 'camera'")
    f = s.trajectory.frequency_hz
    r = simulate(s)
    warm = s.run.warmup_s if warmup_s is None else warmup_s
    log = r.measurements
    dt = s.control_period_s
    ok = (log[:, 6] > 0.5) & (log[:, 0] * dt >= warm) if log.size else np.zeros(0, bool)
    ts = log[ok, 0] * dt
    xs = log[ok, 2] * 1e3
    if len(ts) < 8:
        raise UsageError(f"run.duration_s = {s.run.duration_s:g}: too short for the aliasing demo "
                         f"({len(ts)} vision samples after the warm-up; need 8)")
    fa = alias_frequency(f, fs)
    dom = dominant_frequency(ts, xs, f_max=0.5 * fs)
    keep = r.t_s >= warm
    t, y = r.t_s[keep], r.true_m[keep, 0] * 1e3
    a_ref = amplitude_at(t, y, f)
    a_alias = amplitude_at(t, y, fa) if fa > 0 else float("nan")
    return AliasingDemo(s, r, f, fs, fa, dom, ts, xs, a_ref, a_alias, s.trajectory.amplitude_mm,
                        float(np.abs(r.voltage_v[keep, 0]).max()), aliasing_message(s))


def format_demo(d: AliasingDemo) -> str:
    s = d.scenario
    lines = [
        f"aliasing: {d.reference_hz:g} Hz reference ({2 * d.reference_amp_mm:g} mm p-p on X), vision every "
        f"{s.interval} cycles = {d.sample_rate_hz:g} Hz (Nyquist {0.5 * d.sample_rate_hz:g} Hz), "
        f"{s.sensor.delay_ms:g} ms delay, {s.sensor.kind} sensor, {s.controller_label}, plant {s.plant.kind}",
        f"  expected alias |f - n fs|              {d.expected_alias_hz:8.3f} Hz",
        f"  dominant frequency of the vision samples {d.measured_dominant_hz:6.3f} Hz",
        f"  true output at {d.reference_hz:g} Hz                 {d.output_reference_amp_mm:8.3f} mm amplitude",
        f"  true output at the {d.expected_alias_hz:g} Hz alias           {d.output_alias_amp_mm:8.3f} mm amplitude"
        f" (the beat: {d.reference_hz:g} Hz and {d.expected_alias_hz:g} Hz together)",
        f"  max |u| {d.max_abs_voltage_v:.2f} V" + ("  (at the voltage limit)" if d.max_abs_voltage_v >= 9.999 else ""),
    ]
    return "\n".join(lines)


def plot_aliasing(d: AliasingDemo, path: Path, window_s: float = 3.0) -> None:
    """Reference, true output and vision samples over time; the samples' and output's spectra."""
    from .plotting import plt, save_figure  # noqa: PLC0415
    r = d.result
    s = d.scenario
    fig, (ax, ax_f) = plt.subplots(2, 1, figsize=(11, 7.5), gridspec_kw={"height_ratios": [1.5, 1]})
    t0 = s.run.warmup_s
    t1 = min(r.t_s[-1], t0 + window_s)
    sel = (r.t_s >= t0) & (r.t_s <= t1)
    ax.plot(r.t_s[sel], r.reference_m[sel, 0] * 1e3, color="0.6", lw=0.9, label=f"reference {d.reference_hz:g} Hz")
    ax.plot(r.t_s[sel], r.true_m[sel, 0] * 1e3, color="tab:blue", lw=1.2, label="true output (beat)")
    ss = (d.samples_t_s >= t0) & (d.samples_t_s <= t1)
    ax.plot(d.samples_t_s[ss], d.samples_mm[ss], "o", color="tab:red", ms=5,
            label=f"vision samples ({d.sample_rate_hz:g} Hz, shown at capture time)")
    # the sine the samples look like: fit at the alias frequency
    if d.expected_alias_hz > 0:
        w = 2 * np.pi * d.expected_alias_hz
        a = np.column_stack([np.sin(w * d.samples_t_s), np.cos(w * d.samples_t_s), np.ones_like(d.samples_t_s)])
        c, *_ = np.linalg.lstsq(a, d.samples_mm, rcond=None)
        tt = r.t_s[sel]
        ax.plot(tt, c[0] * np.sin(w * tt) + c[1] * np.cos(w * tt) + c[2], "--", color="tab:red", lw=1,
                label=f"what the samples show: {d.expected_alias_hz:g} Hz alias")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (mm)")
    ax.set_title(f"{d.reference_hz:g} Hz reference against {d.sample_rate_hz:g} Hz vision "
                 f"({s.sensor.delay_ms:g} ms delay, {s.controller_label}, {s.plant.kind} plant)")
    ax.legend(fontsize=8, loc="upper right", ncol=2)
    # spectra
    keep = r.t_s >= t0
    fmax = max(d.reference_hz * 1.5, d.sample_rate_hz)
    freqs = np.linspace(0.05, fmax, 1200)
    ay = _dtft_amplitude(r.t_s[keep][::2], r.true_m[keep, 0][::2] * 1e3, freqs)
    ax_f.plot(freqs, ay, color="tab:blue", lw=1, label="true output")
    fs_n = np.linspace(0.02, 0.5 * d.sample_rate_hz, 600)
    ax_f.plot(fs_n, _dtft_amplitude(d.samples_t_s, d.samples_mm, fs_n), color="tab:red", lw=1.2,
              label="vision samples (0 to Nyquist)")
    ax_f.axvline(0.5 * d.sample_rate_hz, color="k", ls=":", lw=1)
    ax_f.text(0.5 * d.sample_rate_hz, ax_f.get_ylim()[1] * 0.9, " Nyquist", fontsize=8)
    ax_f.axvline(d.measured_dominant_hz, color="tab:red", ls="--", lw=0.8)
    ax_f.text(d.measured_dominant_hz, ax_f.get_ylim()[1] * 0.75, f" {d.measured_dominant_hz:.2f} Hz",
              color="tab:red", fontsize=8)
    ax_f.set_xlabel("frequency (Hz)")
    ax_f.set_ylabel("amplitude (mm)")
    ax_f.set_title("spectra: the samples see the alias; the output carries both (the beat)")
    ax_f.legend(fontsize=8)
    save_figure(fig, path, dpi=120)


# -- command line ---------------------------------------------------------------------------

def add_arguments(q, scenario_args) -> None:
    """``twin aliasing SCENARIO [--frequency-hz 7] [--interval-cycles 50] [--delay-ms 100] ...``"""
    scenario_args(q)
    q.add_argument("--frequency-hz", type=float, default=7.0, help="reference sine frequency (default 7)")
    q.add_argument("--amplitude-mm", type=float, default=None, help="sine amplitude (default the scenario's)")
    q.add_argument("--interval-cycles", type=int, default=None, help="cycles between frames (default 50 = 10 Hz)")
    q.add_argument("--delay-ms", type=float, default=None, help="image processing time (default 100)")
    q.add_argument("--controller", default=None, metavar="SETUP",
                   help="a `twin compare` set-up, e.g. smith or vision-pi (default modified-smith/interp2+corrector)")
    q.add_argument("--duration-s", type=float, default=6.0, help="simulated time (default 6 s)")
    q.add_argument("--camera", action="store_true", help="the rendered camera instead of the emulated sensor")
    q.add_argument("--out", metavar="DIR", help="output folder (default results/aliasing-SCENARIO)")


def run_command(args) -> int:
    import os  # noqa: PLC0415
    from ..paths import check_writable  # noqa: PLC0415
    from ..scenario import load_scenario  # noqa: PLC0415
    from ..errors import UsageError  # noqa: PLC0415
    base = load_scenario(args.scenario, args.set)
    if args.controller in ("encoder-pi",):
        raise UsageError("--controller encoder-pi has no vision to alias; use vision-pi, smith or modified-smith/...")
    s = demo_scenario(base, args.frequency_hz, args.interval_cycles, args.delay_ms, args.duration_s, args.camera,
                      args.amplitude_mm, args.controller)
    from ..sim.provenance import default_output_dir, write_provenance  # noqa: PLC0415
    out = Path(args.out) if args.out else default_output_dir(base, "aliasing-")
    check_writable(out, "--out")
    warn_aliasing(s)
    d = aliasing_demo(s)
    write_provenance(out, base, args)
    print(format_demo(d))
    plot_aliasing(d, out / "aliasing.png")
    tmp = out / "aliasing.csv.tmp"
    np.savetxt(tmp, np.column_stack([d.samples_t_s, d.samples_mm]), delimiter=",", comments="", fmt="%.9g",
               header="capture_s,measured_x_mm")
    os.replace(tmp, out / "aliasing_samples.csv")
    print(f"wrote {out / 'aliasing.png'}, {out / 'aliasing_samples.csv'}")
    return 0
