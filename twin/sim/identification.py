"""System identification of the twin, as the dissertation did its motor (ch. 5, p.60).

Stimulus: a sine sweep 0.01-10 Hz, 20 V peak-to-peak, sampled at 2 ms, open loop on one
axis; output: the axis position in mm (the encoder, as on the hardware).  An ARX model
with an integrator and Eq. 5.1's numerator form, z^-2 b (z^2 + 2 z + 1) / ((z - 1)(z - p)),
is fitted by least squares and compared with Eq. 5.1.

At 0.01 Hz and 10 V a 3.5 mm/s/V drive travels metres, so, like a motor on a test
bench, the sweep runs with the guideway end stops removed.

Two models come out of the same sweep: the dissertation's linear ARX (checked against
Eq. 5.1) and the same structure with a Coulomb friction term
(:class:`~twin.control.friction_model.CoulombTF`), which is what the Smith predictor uses on the
MuJoCo plant by default (``controller.model = "identified"``; ``"identified-linear"``
is the dissertation's choice).  Both are cached per drive/friction configuration in
``~/.cache/twin`` so a run does not repeat the sweep.

This is the part of identification a run needs (the Smith predictor's model);
``twin identify``'s report is :mod:`twin.analyses.identify`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.friction_model import CoulombTF, fit_coulomb_arx
from ..lti import EQ_5_1, ArxFit, DiscreteTF, fit_arx
from ..paths import atomic_write_text, cache_dir
from ..scenario import AxesConfig, DriveConfig, MachineConfig, Scenario

__all__ = ["sweep_stimulus", "IdentificationReport", "identify", "identified_model",
           "POLE_TOLERANCE", "GAIN_TOLERANCE"]

# Eq. 5.1 tolerances the twin is calibrated to (issue: pole +-0.02, velocity gain +-15 %)
POLE_TOLERANCE = 0.02
GAIN_TOLERANCE = 0.15


def sweep_stimulus(duration_s: float = 120.0, f0_hz: float = 0.01, f1_hz: float = 10.0,
                   amplitude_v: float = 10.0, dt: float = 0.002) -> np.ndarray:
    """Exponential sine sweep (equal time per decade), the dissertation's stimulus."""
    t = np.arange(int(round(duration_s / dt))) * dt
    k = np.log(f1_hz / f0_hz) / duration_s
    phase = 2 * np.pi * f0_hz * (np.exp(k * t) - 1.0) / k
    return amplitude_v * np.sin(phase)


@dataclass
class IdentificationReport:
    fit: ArxFit
    validation_rms_mm: float      # free-run model vs twin on a second, different sweep
    velocity_gain_mm_s_v: float
    mechanical_pole: float
    within_tolerance: bool        # the linear fit within Eq. 5.1's tolerances
    friction_model: CoulombTF
    friction_fit: ArxFit
    friction_validation_rms_mm: float
    #: what the drive's own parameters give (motor, screw, moving mass; no Coulomb friction)
    drive_gain_mm_s_v: float = float("nan")
    drive_pole: float = float("nan")
    dissertation_drive: bool = True   # the scenario's [drive] and [axes] are the defaults

    @property
    def matches_drive(self) -> bool:
        """The friction model's sliding gain and pole against the drive's parameters (+-15 %, +-0.02)."""
        gain = self.friction_model.linear().velocity_gain()
        pole = float(np.real(self.friction_model.poles()[-1]))
        return abs(gain / self.drive_gain_mm_s_v - 1) <= GAIN_TOLERANCE and abs(pole - self.drive_pole) <= POLE_TOLERANCE

    @property
    def ok(self) -> bool:
        """The verdict: Eq. 5.1's tolerances for the dissertation's drive, else the drive's own parameters."""
        return self.within_tolerance and self.matches_drive if self.dissertation_drive else self.matches_drive

    @property
    def model(self) -> DiscreteTF:
        return self.fit.model


def _bench_table(machine: MachineConfig, dt: float, drive: DriveConfig | None, axes: AxesConfig | None):
    from ..machine.drive import DriveParameters  # noqa: PLC0415 - keeps this module importable without MuJoCo
    from ..machine.table import XYTable  # noqa: PLC0415
    return XYTable(dataclasses.replace(machine, friction_schedule=[]), dt,
                   drive=DriveParameters.from_config(drive or DriveConfig()), axes=axes)


def drive_expectation(drive: DriveConfig | None = None, axes: AxesConfig | None = None,
                      dt: float = 0.002) -> tuple[float, float]:
    """(velocity gain mm/s/V, discrete pole) of the X axis from its parameters, friction aside."""
    table = _bench_table(MachineConfig(), dt, drive, axes)
    mass, damping = table.axis_load("x")
    d = table.drive
    return d.velocity_gain_m_s_per_v(damping) * 1e3, float(np.exp(-dt / d.time_constant_s(mass, damping)))


def _open_loop_response(machine: MachineConfig, u: np.ndarray, dt: float, drive: DriveConfig | None = None,
                        axes: AxesConfig | None = None) -> np.ndarray:
    table = _bench_table(machine, dt, drive, axes)
    table.remove_end_stops()
    table.reset([0.0, 0.0])
    return table.open_loop_x(u, "encoder") * 1e3


def identify(machine: MachineConfig | None = None, duration_s: float = 120.0, dt: float = 0.002, *,
             drive: DriveConfig | None = None, axes: AxesConfig | None = None) -> IdentificationReport:
    """Sweep the twin's X axis (the scenario's drive and axes), fit the ARX model, validate on a second sweep."""
    machine = machine or MachineConfig()
    u = sweep_stimulus(duration_s, dt=dt)
    y = _open_loop_response(machine, u, dt, drive, axes)
    # validation on a sweep the fit has not seen (downward, shorter): a free-run residual
    u_val = sweep_stimulus(duration_s / 2, f0_hz=10.0, f1_hz=0.05, dt=dt)
    y_val = _open_loop_response(machine, u_val, dt, drive, axes)
    # Eq. 5.1's structure and its two-sample input delay; a drive with a latency
    # (machine.actuation_delay_ms) answers later, and the dissertation chose its model "based
    # on the residual analyses" (p.60), so the delay is then chosen by validation among 2 and
    # the later ones the latency can reach (a drive without latency keeps exactly Eq. 5.1's 2)
    late = int(np.ceil(machine.actuation_delay_ms * 1e-3 / dt - 1e-9))
    linear = []
    for delay in range(2, 3 + late):
        f = fit_arx(u, y, na=2, nb=3, delay=delay, dt=dt, integrator=True, symmetric_numerator=True)
        linear.append((float(np.sqrt(np.mean((f.model.simulate(u_val, y0=y_val[0]) - y_val) ** 2))), delay, f))
    val, _, fit = min(linear, key=lambda c: c[0])
    # the same structure with Coulomb friction; encoder counts (0.25 um) below one count
    # per sample are taken as sticking.  Eq. 5.1's two-sample input delay belongs to the
    # dissertation's hardware; the twin's drive answers within one sample, so the input
    # delay is chosen by validation (the better model is the one the predictor should use)
    candidates = []
    for delay in range(1, 3 + late):
        fm, ff = fit_coulomb_arx(u, y, delay=delay, dt=dt, moving_threshold=1e-3)
        fv = float(np.sqrt(np.mean((fm.simulate(u_val, y0=y_val[0]) - y_val) ** 2)))
        candidates.append((fv, delay, fm, ff))
    friction_val, _, friction_model, friction_fit = min(candidates, key=lambda c: c[0])
    gain = fit.model.velocity_gain()
    pole = float(np.real(fit.model.poles()[-1]))
    ref_gain = EQ_5_1.velocity_gain()
    ok = abs(pole - 0.889583) <= POLE_TOLERANCE and abs(gain / ref_gain - 1) <= GAIN_TOLERANCE
    drive_gain, drive_pole = drive_expectation(drive, axes, dt)
    default = (drive or DriveConfig()) == DriveConfig() and (axes or AxesConfig()) == AxesConfig()
    return IdentificationReport(fit, val, gain, pole, ok, friction_model, friction_fit, friction_val,
                                drive_gain, drive_pole, default)


#: bumped when the cached file's contents change meaning (2: the friction model keeps its own delay;
#: 3: a drive with latency may get a later linear model)
CACHE_FORMAT = 3

#: machine keys of the drive itself (friction level and shape, latency): what identification sees
DRIVE_KEYS = ("coulomb_friction_v", "stiction_ratio", "stribeck_velocity_mm_s", "friction_ripple_pct",
              "friction_ripple_period_mm", "actuation_delay_ms")


def _cache_key(machine: MachineConfig, drive: DriveConfig | None = None, axes: AxesConfig | None = None) -> str:
    drive, axes = drive or DriveConfig(), axes or AxesConfig()
    from ..machine import MODEL_PATH  # noqa: PLC0415
    from ..machine.drive import FRICTION_PRESETS, DriveParameters  # noqa: PLC0415
    twin_dir = Path(__file__).resolve().parents[1]
    sources = [twin_dir / "machine" / "table.py", twin_dir / "machine" / "drive.py",
               twin_dir / "control" / "friction_model.py", twin_dir / "sim" / "identification.py", MODEL_PATH]
    key_src = json.dumps([CACHE_FORMAT, dataclasses.asdict(DriveParameters.from_config(drive)), dataclasses.asdict(axes),
                          dataclasses.asdict(FRICTION_PRESETS[machine.friction]),
                          {k: getattr(machine, k) for k in DRIVE_KEYS},
                          [hashlib.sha1(p.read_bytes()).hexdigest() for p in sources]], sort_keys=True)
    return hashlib.sha1(key_src.encode()).hexdigest()[:12]


def identified_model(s: Scenario, with_friction: bool = True) -> DiscreteTF:
    """The model ``twin identify`` fits to this scenario's drive and lubrication (cached).

    Machine *errors* (geometry) are not part of a motor model, so only the drive, the axes
    (masses, guideway friction), the lubrication, the shape of its friction (Stribeck,
    ripple), its latency and the model's source files key the cache.  ``with_friction`` selects
    the Coulomb-friction model (default) or the dissertation's linear ARX.
    """
    mc = s.machine
    machine = MachineConfig(friction=mc.friction, **{k: getattr(mc, k) for k in DRIVE_KEYS})
    path = cache_dir() / f"identified-{_cache_key(machine, s.drive, s.axes)}.json"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        rep = identify(machine, drive=s.drive, axes=s.axes)
        lin, fr = rep.model, rep.friction_model
        d = {"num": lin.num.tolist(), "den": lin.den.tolist(), "delay": lin.delay, "dt": lin.dt,
             "friction": {"num": fr.num.tolist(), "den": fr.den.tolist(), "delay": fr.delay,
                          "coulomb_v": fr.coulomb_v}}
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(d))
    if with_friction:
        f = d["friction"]
        # the friction model's input delay is its own (chosen by validation), not the ARX's
        return CoulombTF(f["num"], f["den"], f["delay"], d["dt"], f["coulomb_v"])
    return DiscreteTF(d["num"], d["den"], d["delay"], d["dt"])
