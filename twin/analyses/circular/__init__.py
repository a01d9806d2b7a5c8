"""``twin circular-test``: the ISO 230-4 circular (ballbar) test and its diagnosis.

Each controller set-up runs the circle counter-clockwise and clockwise
(:mod:`~twin.analyses.circular.runs`): from rest on a lead-in arc (default 180 deg), one
evaluated revolution from the circle's bottom point, a lead-out arc (45 deg); the lead
arcs are not evaluated.  Each set-up is read twice, from the same runs:

- **true**: the tool point about the least-squares centre, what a ballbar between the tool
  and a pivot on the table measures;
- **encoder-believed**: the encoders through the nominal kinematics, what the control's
  own circularity check would show.

Figures (:mod:`~twin.analyses.circular.evaluation`): ``G_um`` {ccw, cw, bidirectional}
(circular deviation: radial range about the least-squares centre), ``H_um`` (circular
hysteresis: the largest radial difference between the directions at one angle),
``F_max_um`` / ``F_min_um`` (radial deviation from the nominal radius).

Diagnosis (:mod:`~twin.analyses.circular.diagnosis`, where each formula is derived): one
linear least-squares fit of both directions' radial deviation ``dr(theta)`` with the
reversal windows left out:

- ``squareness_urad``: the sin 2 theta term common to both directions, ``-2 A_s / R``
  (positive: the Y axis leans towards -X, as ``machine.squareness_urad``);
- ``scale_mismatch_ppm``: the cos 2 theta term common to both, ``2 A_c / R`` (x longer
  than y positive; a lead error on x alone is one);
- ``servo_mismatch_ms``: the sin 2 theta term that turns over with the direction,
  ``2 B_s / (R omega)``: how much longer x's servo lags than y's;
- ``backlash_um`` {x, y}: the step at each axis' reversals, opposite in the two directions
  (``h (d / 2) sgn(sin theta) cos theta`` for x);
- ``cyclic_error_um`` {x, y}: the amplitude of a term once per screw revolution along each
  axis (the screw lead's period in x and in y);
- ``reversal_spike_um``: in a window after each reversal (half a second of travel, or
  twice the play's take-up angle), the largest residual against the fit with the backlash
  step taken up geometrically; per reversal point and the largest, outward positive.

A servo mismatch needs a loop that lags: with the dissertation's PI (Kc = 10 V/mm,
Ti = 0.05 s) the loop is of type 2 (the PI's integrator and the motor's), so it has no
steady lag on a ramp, and with velocity feedforward none on the circle either; a gain
difference then shows as a small scale mismatch (the in-phase error differs per axis)
more than as a lag.  The plain encoder PI (no feedforward) still shows it with the right
sign through its reversals: the axis with the lower gain recovers more slowly.

Output: ``DIR/circular.json`` = ``{"test": {...}, "setups": {NAME: {G_um, H_um, F_max_um,
F_min_um, squareness_urad, scale_mismatch_ppm, backlash_um, reversal_spike_um,
servo_mismatch_ms, cyclic_error_um, status, runs, encoder_believed, unseen_by_encoder}},
"injected": {...}}``, ``DIR/circular.csv`` and a polar plot per set-up
(:mod:`~twin.analyses.circular.plots`).  A run that diverged or saturated is a status
(``setups[NAME]["status"]``), its figures null.

Examples
--------
>>> plan = CirclePlan(radius_mm=10.0, feed_mm_min=188.49556)
>>> round(plan.frequency_hz, 4), round(plan.duration_s, 2)
(0.05, 32.5)
"""

from .command import DEFAULT_SETUPS, add_arguments, circular_test, format_report, run_command, write_csv
from .diagnosis import REVERSALS_DEG, diagnose
from .evaluation import Trace, circle_figures, evaluation_window, lsq_circle, radial_deviation, reverse_direction
from .plots import plot_circular, polar_traces, ring_scale
from .report import evaluate_setup, injected_values, unseen_by_encoder
from .runs import DEFAULT_FEED_MM_MIN, DIRECTIONS, CirclePlan, circle_scenario, run_direction, run_status

__all__ = [
    "DEFAULT_SETUPS",
    "DEFAULT_FEED_MM_MIN",
    "DIRECTIONS",
    "REVERSALS_DEG",
    "CirclePlan",
    "circle_scenario",
    "run_direction",
    "run_status",
    "Trace",
    "lsq_circle",
    "radial_deviation",
    "circle_figures",
    "evaluation_window",
    "reverse_direction",
    "diagnose",
    "evaluate_setup",
    "injected_values",
    "unseen_by_encoder",
    "plot_circular",
    "polar_traces",
    "ring_scale",
    "circular_test",
    "format_report",
    "write_csv",
    "add_arguments",
    "run_command",
]
