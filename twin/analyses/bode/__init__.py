"""``twin bode``: closed-loop frequency response by sine dwell (dissertation p.111-114).

For each frequency f the scenario runs a sine of ``amplitude_mm`` (default 1 mm = the
dissertation's 2 mm peak-to-peak) on X; after a settling time the **true** tool output
and the reference are each fitted by least squares with sin, cos, an offset and a linear
trend at f over a whole number of periods, and

    gain = |Y(f)| / |R(f)|,    phase = arg Y(f) - arg R(f).

The -3 dB bandwidth is where the gain first falls through -3 dB, interpolated linearly in
dB against log f between the two dwell frequencies around it, after extra dwells have
narrowed them to neighbouring whole-cycle periods (about 2 % apart near 10 Hz).  It is
**never interpolated across a flagged dwell**.  Two set-ups on one figure:

- ``baseline``: PI on the encoder, continuous feedback (the classic system, Fig. 6-23/24);
- ``direct-sensing``: vision with 100 ms delay and a 50-cycle interval, modified Smith
  predictor with second-order interpolation and the model input corrector at 1 V/mm
  (Fig. 6-25/26).  ``sensor.kind = "emulated"`` unless ``camera=True``.

The dissertation found 4.5 Hz for both.

**Dwell length.**  Transients of these loops die in well under a second, independent of
the dwell frequency, so every dwell settles for ``settle_s`` (3 s) and then measures whole
periods: at least ``min_periods`` (3) and at least ``min_window_s`` (2 s), but no more
than ``max_window_s`` (100 s), and never less than one period.  At 0.01 Hz that is one
100 s period (103 s simulated); the whole default sweep is about 420 s of simulated time
per set-up.  Each frequency is moved to the nearest one whose period is a whole number
of control cycles (10 Hz stays 10 Hz; 7 Hz becomes 7.04 Hz), so the window holds whole
periods exactly.

**When it is not linear: the flags.**  A dwell is flagged (table, CSV, plot) when

- ``voltage-limit``: the voltage sat at its limit, or the PI's integrator was held by
  anti-windup (the output then stays just under the limit, 9.99 V, yet the loop is not
  linear), at any cycle of the window;
- ``distortion``: the output is no sine, e.g. friction, not the loop, shaped it (stick-slip): the table stood still for
  half the window or more (a small dwell that never breaks away reads -120 dB), or the
  fit leaves 15 % or more of the fundamental's RMS;
- ``above-nyquist``: a vision set-up above its Nyquist frequency (aliased; ``twin
  aliasing``);
- ``stopped``: the dwell ended in a safe stop.

**Amplitude.**  The default is the dissertation's 2 mm p-p.  On this loop (+8 dB of
resonance near 5.4 Hz, up to 32 V of PI output per mm) the drive cannot follow it near
the bandwidth: the dwells there are voltage-limited and the report says the bandwidth
is *amplitude-limited*.  Beside it, the **linear reference** (:mod:`~twin.analyses.bode.reference`):
the same set-ups on the linear plant at 0.1 mm p-p, where nothing is limited, with the
baseline checked against PI + Eq. 5.1 computed from its transfer function by ``freqz``
(:mod:`~twin.analyses.bode.linear`).  On the MuJoCo table itself no amplitude is linear
near 10 Hz: what stays off the limit is small enough for the screw's friction to damp it.

A dwell's following-error limit is raised to 3x its amplitude: above the bandwidth a
sine asks for errors of that order by design.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0, 2.0, 0.002)
>>> y = 0.5 * np.sin(2 * np.pi * 3.0 * t - 0.3) + 0.1
>>> p = fit_fundamental(t, y, 3.0)
>>> round(abs(p.phasor), 6), round(float(np.angle(p.phasor)), 6)
(0.5, -0.3)
>>> round(snap_frequency(7.0, 0.002), 4)       # 71 cycles a period
7.0423
>>> dwell_plan(0.01, 0.002)
(3.0, 1)
"""

from .command import add_arguments, run_command
from .curve import BodeCurve, bandwidth_hz, bode, crossing_bracket, refine_bandwidth, warn_aliased_dwells
from .dwell import (
    DISSERTATION_BANDWIDTH_HZ,
    FLAGS,
    SETUPS,
    DwellPoint,
    Fundamental,
    default_frequencies,
    dwell_plan,
    dwell_scenario,
    fit_fundamental,
    parse_frequencies,
    run_dwell,
    setup_scenario,
    snap_frequency,
)
from .linear import closed_loop, closed_loop_response, linear_bandwidth_hz
from .reference import LINEAR_AMPLITUDE_MM, linear_reference
from .report import format_table, plot_bode, read_csv, write_csv

__all__ = [
    "DISSERTATION_BANDWIDTH_HZ",
    "FLAGS",
    "SETUPS",
    "LINEAR_AMPLITUDE_MM",
    "closed_loop",
    "closed_loop_response",
    "linear_bandwidth_hz",
    "linear_reference",
    "crossing_bracket",
    "refine_bandwidth",
    "default_frequencies",
    "parse_frequencies",
    "snap_frequency",
    "dwell_plan",
    "Fundamental",
    "fit_fundamental",
    "setup_scenario",
    "dwell_scenario",
    "DwellPoint",
    "run_dwell",
    "BodeCurve",
    "bandwidth_hz",
    "bode",
    "warn_aliased_dwells",
    "format_table",
    "write_csv",
    "read_csv",
    "plot_bode",
    "add_arguments",
    "run_command",
]
