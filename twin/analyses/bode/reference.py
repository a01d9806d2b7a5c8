"""The linear bandwidth beside the measured one: the same loops on the linear plant.

On the MuJoCo table the dissertation's 2 mm p-p dwell is not a linear measurement near
the bandwidth: the loop's +8 dB resonance near 5.4 Hz asks for more than the drive's
10 V, so the dwells there sit at the voltage limit or are held by anti-windup, and at
amplitudes small enough to stay off the limit the screw's 1.27 V of Coulomb friction is
a sixth of the drive voltage and damps the response (at 9.6 Hz the gain is -5.1 dB at
1 mm p-p and -6.8 dB at 0.7 mm p-p, where the linear loop has -2.8 dB: the gain depends
on the amplitude, so no amplitude makes the table linear there).

The **linear reference** is therefore the same set-ups (PI, the same sensor timing, the
same predictor) on the linear plant, Eq. 5.1 (``plant.kind = "transfer-function"``), at
:data:`LINEAR_AMPLITUDE_MM`, with the -3 dB crossing located by extra dwells
(:func:`~twin.analyses.bode.curve.refine_bandwidth`).  For the baseline it is checked
against the closed loop computed from the transfer functions with ``freqz``
(:mod:`~twin.analyses.bode.linear`): the dwells, the fits and the bandwidth location are
then verified by an independent calculation.
"""

from __future__ import annotations

from .curve import BodeCurve, bode
from .linear import closed_loop, linear_bandwidth_hz

__all__ = ["LINEAR_AMPLITUDE_MM", "linear_plant_scenario", "linear_reference", "freqz_baseline"]

#: the linear plant's dwell amplitude (0.1 mm p-p): far below the 10 V limit at every
#: frequency of the loop (its largest PI output per mm of reference is 32 V/mm, near 5.9 Hz:
#: 1.6 V here; the dissertation's 1 mm amplitude would need 32 V, three times the limit)
LINEAR_AMPLITUDE_MM = 0.05


def linear_plant_scenario(base):
    """``base`` on the linear plant: Eq. 5.1, fault-free emulated vision, the predictor's
    model left to ``auto`` (Eq. 5.3 there) and no friction compensation (no friction)."""
    from ...scenario import no_vision_faults  # noqa: PLC0415
    return base.replace(plant={"kind": "transfer-function"}, sensor={"kind": "emulated", **no_vision_faults()},
                        controller={"model": "auto", "model_friction_scale": 1.0, "friction_adaptation": 0.0,
                                    "friction_feedforward": False},
                        machine={"friction_schedule": []})


def freqz_baseline(s) -> tuple:
    """(b, a, dt) of the baseline's linear closed loop, PI + Eq. 5.1 (:func:`closed_loop`)."""
    return closed_loop(s.controller.kc, s.controller.ti_s, s.control_period_s)


def linear_reference(base, setups, frequencies=None, workers: int = 2, progress: bool = True,
                     **kw) -> tuple[list[BodeCurve], float | None]:
    """The set-ups on the linear plant, refined at -3 dB; and the freqz bandwidth of the baseline.

    ``kw`` are :func:`~twin.analyses.bode.curve.bode`'s set-up and plan arguments (the
    camera is not used: the linear plant has no table to film).
    """
    from ...lti import EQ_5_1  # noqa: PLC0415
    s = linear_plant_scenario(base)
    if abs(s.control_period_s - EQ_5_1.dt) > 1e-12:
        return [], None                 # Eq. 5.1 is identified at 2 ms only
    kw = {k: v for k, v in kw.items() if k not in ("camera", "amplitude_mm", "refine", "warn")}
    curves = bode(s, setups, frequencies, LINEAR_AMPLITUDE_MM, False, workers, progress, warn=False,
                  refine=True, **kw)
    for c in curves:
        c.linear_plant = True
        c.label = f"{c.setup} on the linear plant (Eq. 5.1), {2 * LINEAR_AMPLITUDE_MM:g} mm p-p"
    return curves, linear_bandwidth_hz(*freqz_baseline(s))
