"""As-built machine errors, as numbers the MJCF model takes.

Nothing here touches MuJoCo: these functions turn a scenario's ``[machine]`` error keys
(lead error, once-per-revolution error, thermal growth, straightness, squareness) into
polynomial coefficients and axis directions, so the geometry each error predicts can be
checked on its own (the tests compare the twin's truth with these predictions).

Conventions: positions in metres measured from the home (centre of travel); the screw
coordinate s is the rotor angle times the *nominal* lead / 2 pi.  ``axis`` is 0 (X) or 1
(Y): lead error, straightness and backlash may differ per axis (``[x, y]`` in the
scenario; one number is both), and one axis' lead error alone is a scale mismatch.
"""

from __future__ import annotations

import numpy as np

from ..scenario import axis_pair
from .drive import DriveParameters

__all__ = [
    "thermal_strain",
    "lead_polycoef",
    "periodic_lead_error_m",
    "local_lead_polycoef",
    "bow_polycoef",
    "y_guideway_axis",
    "predicted_true_position",
]


def thermal_strain(machine, t_s: float) -> float:
    """Screw growth (dimensionless) at time t."""
    return (machine.thermal_growth_ppm + machine.thermal_ramp_ppm_per_s * t_s) * 1e-6


def lead_polycoef(machine, axis: int, t_s: float = 0.0) -> np.ndarray:
    """nut = c0 + c1 s on one axis: its cumulative lead error over the travel plus thermal growth.

    The screw's fixed bearing is at the motor end (s = -travel/2), so thermal growth moves
    the nut by strain * (s + travel/2), which is not zero at home.
    """
    travel = machine.travel_mm * 1e-3
    eps = thermal_strain(machine, t_s)
    c1 = 1.0 + axis_pair(machine.lead_error_um)[axis] * 1e-6 / travel + eps
    c0 = eps * travel / 2.0
    return np.array([c0, c1, 0.0, 0.0, 0.0])


def periodic_lead_error_m(machine, screw_m, lead_m: float = DriveParameters.lead_m):
    """The once-per-revolution part of the lead error: A sin(2 pi s / lead).

    A screw whose thread axis wobbles against its bearings (runout, a bent screw) or whose
    nut rocks advances the nut unevenly within each turn ("drunkenness" in the gauging
    literature): a few um on a rolled screw.  The encoder on the motor cannot see it.
    """
    amp = machine.periodic_lead_error_um * 1e-6
    return amp * np.sin(2.0 * np.pi * np.asarray(screw_m, dtype=float) / lead_m)


def local_lead_polycoef(machine, axis: int, t_s: float, screw_m: float,
                        lead_m: float = DriveParameters.lead_m) -> np.ndarray:
    """nut = c0 + c1 s + c2 s^2 about the screw position ``screw_m``: the lead of
    :func:`lead_polycoef` plus the once-per-revolution error expanded to second order.

    A MuJoCo joint coupling is a polynomial, and a sine over the whole travel is not; the
    twin re-expands it about the current screw position every control period.  The
    third-order remainder is A (w ds)^3 / 6 for a screw travel ds in that period: at 20 mm/s
    (ds = 40 um of a 2 mm lead) 3.3e-4 A, i.e. 1 nm for A = 3 um, 33 nm for the 100 um cap.
    """
    c = lead_polycoef(machine, axis, t_s)
    amp = machine.periodic_lead_error_um * 1e-6
    if amp == 0.0:
        return c
    w = 2.0 * np.pi / lead_m
    s0 = float(screw_m)
    f0, f1, f2 = amp * np.sin(w * s0), amp * w * np.cos(w * s0), -0.5 * amp * w * w * np.sin(w * s0)
    # f0 + f1 (s - s0) + f2 (s - s0)^2 in powers of s
    c = c.copy()
    c[0] += f0 - f1 * s0 + f2 * s0 * s0
    c[1] += f1 - 2.0 * f2 * s0
    c[2] += f2
    return c


def bow_polycoef(machine, axis: int) -> np.ndarray:
    """One axis' deviation perpendicular to its motion = S (2 q / travel)^2: zero at home,
    S at both ends (X's bow is along y, Y's along x)."""
    travel = machine.travel_mm * 1e-3
    return np.array([0.0, 0.0, axis_pair(machine.straightness_um)[axis] * 1e-6 * 4.0 / travel ** 2, 0.0, 0.0])


def y_guideway_axis(machine) -> np.ndarray:
    """The Y guideway direction in the X carriage frame: tilted towards -X by Sxy."""
    s = machine.squareness_urad * 1e-6
    return np.array([-np.sin(s), np.cos(s), 0.0])


def predicted_true_position(machine, screw_m, t_s: float = 0.0, nut_offset_m=(0.0, 0.0),
                            lead_m: float = DriveParameters.lead_m) -> np.ndarray:
    """Where geometry puts the tool for given screw coordinates (no servo dynamics).

    ``nut_offset_m`` is the carriage's position inside the backlash, per axis.
    """
    screw = np.asarray(screw_m, dtype=float)
    travel = machine.travel_mm * 1e-3
    eps = thermal_strain(machine, np.asarray(t_s, dtype=float))   # vectorised lead_polycoef
    lead_x, lead_y = axis_pair(machine.lead_error_um)
    c0 = eps * travel / 2.0
    qx = (c0 + (1.0 + lead_x * 1e-6 / travel + eps) * screw[..., 0]
          + periodic_lead_error_m(machine, screw[..., 0], lead_m) + nut_offset_m[0])
    qy = (c0 + (1.0 + lead_y * 1e-6 / travel + eps) * screw[..., 1]
          + periodic_lead_error_m(machine, screw[..., 1], lead_m) + nut_offset_m[1])
    bx, by = bow_polycoef(machine, 0)[2], bow_polycoef(machine, 1)[2]
    axis = y_guideway_axis(machine)
    x = qx + axis[0] * qy + by * qy ** 2   # the Y carriage's bow is along x
    y = bx * qx ** 2 + axis[1] * qy
    return np.stack([x, y], axis=-1)
