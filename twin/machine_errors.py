"""As-built machine errors and lubrication, as numbers the MJCF model takes.

Nothing here touches MuJoCo: these functions turn a scenario's ``[machine]`` keys into
polynomial coefficients, axis directions, ranges and friction forces, so the geometry
each error predicts can be checked on its own (the tests compare the twin's truth with
these predictions).

Conventions: positions in metres measured from the home (centre of travel); the screw
coordinate s is the rotor angle times the *nominal* lead / 2 pi.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "DriveParameters",
    "FrictionPreset",
    "FRICTION_PRESETS",
    "lead_polycoef",
    "periodic_lead_error_m",
    "local_lead_polycoef",
    "bow_polycoef",
    "friction_multiplier",
    "y_guideway_axis",
    "predicted_true_position",
]


@dataclass(frozen=True)
class DriveParameters:
    """One axis: brushed DC motor + leadscrew (see models/README.md for the sources).

    The MJCF holds these in linear units (armature, damping, gear); this record keeps the
    rotary values they were derived from, so both can be checked against each other.
    """

    lead_m: float = 0.002                # 2 mm/rev rolled leadscrew
    torque_constant_nm_per_a: float = 0.064
    back_emf_v_s_per_rad: float = 0.064  # = Kt in SI
    resistance_ohm: float = 4.0
    rotor_inertia_kg_m2: float = 2.5e-5  # rotor + screw + coupling
    viscous_nm_s_per_rad: float = 2.4e-4
    voltage_limit_v: float = 10.0

    @property
    def radians_per_metre(self) -> float:
        return 2.0 * np.pi / self.lead_m

    @property
    def force_per_volt(self) -> float:
        """Actuator gear: (Kt / R)(2 pi / lead), N per V at the nut."""
        return self.torque_constant_nm_per_a / self.resistance_ohm * self.radians_per_metre

    @property
    def reflected_mass_kg(self) -> float:
        return self.rotor_inertia_kg_m2 * self.radians_per_metre ** 2

    @property
    def reflected_damping_n_s_per_m(self) -> float:
        b = self.viscous_nm_s_per_rad + self.torque_constant_nm_per_a * self.back_emf_v_s_per_rad / self.resistance_ohm
        return b * self.radians_per_metre ** 2

    def torque_to_force(self, torque_nm: float) -> float:
        return torque_nm * self.radians_per_metre


@dataclass(frozen=True)
class FrictionPreset:
    """Screw/nut Coulomb friction torque and extra viscous loss for one lubrication state."""

    coulomb_nm: float
    viscous_nm_s_per_rad: float


# App. F: the open-loop swing under a 20 V p-p, 0.5 Hz sine grows with lubrication
# (6 / 8 / 13 / 14 mm p-p from none to heavy).  A dry nut has the most Coulomb friction; the
# grease film adds a little viscous drag but lowers breakaway friction much more.
FRICTION_PRESETS = {
    "dry": FrictionPreset(coulomb_nm=0.060, viscous_nm_s_per_rad=0.0),
    "light": FrictionPreset(coulomb_nm=0.020, viscous_nm_s_per_rad=0.0),
    "medium": FrictionPreset(coulomb_nm=0.012, viscous_nm_s_per_rad=0.5e-5),
    "heavy": FrictionPreset(coulomb_nm=0.008, viscous_nm_s_per_rad=1.0e-5),
}


def thermal_strain(machine, t_s: float) -> float:
    """Screw growth (dimensionless) at time t."""
    return (machine.thermal_growth_ppm + machine.thermal_ramp_ppm_per_s * t_s) * 1e-6


def lead_polycoef(machine, t_s: float = 0.0) -> np.ndarray:
    """nut = c0 + c1 s: cumulative lead error over the travel plus thermal growth.

    The screw's fixed bearing is at the motor end (s = -travel/2), so thermal growth moves
    the nut by strain * (s + travel/2), which is not zero at home.
    """
    travel = machine.travel_mm * 1e-3
    eps = thermal_strain(machine, t_s)
    c1 = 1.0 + machine.lead_error_um * 1e-6 / travel + eps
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


def local_lead_polycoef(machine, t_s: float, screw_m: float, lead_m: float = DriveParameters.lead_m) -> np.ndarray:
    """nut = c0 + c1 s + c2 s^2 about the screw position ``screw_m``: the lead of
    :func:`lead_polycoef` plus the once-per-revolution error expanded to second order.

    A MuJoCo joint coupling is a polynomial, and a sine over the whole travel is not; the
    twin re-expands it about the current screw position every control period.  The
    third-order remainder is A (w ds)^3 / 6 for a screw travel ds in that period: at 20 mm/s
    (ds = 40 um of a 2 mm lead) 3.3e-4 A, i.e. 1 nm for A = 3 um, 33 nm for the 100 um cap.
    """
    c = lead_polycoef(machine, t_s)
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


def friction_multiplier(machine, velocity_m_s, screw_m):
    """Screw/nut friction over the lubrication preset's sliding value, here and now.

    (1 + (r - 1) exp(-(v / vs)^2)) (1 + p sin(2 pi s / period)): a Stribeck curve (r the
    breakaway ratio, vs the Stribeck velocity) times a ripple along the screw (nut preload
    and alignment varying with position, p the fraction).  Both are what a Coulomb model
    identified from a fast sweep does not hold.

    >>> from twin.scenario import MachineConfig
    >>> m = MachineConfig(stiction_ratio=1.5, friction_ripple_pct=20.0)
    >>> round(float(friction_multiplier(m, 0.0, 0.0)), 6), round(float(friction_multiplier(m, 1.0, 0.5e-3)), 6)
    (1.5, 1.2)
    """
    v = np.asarray(velocity_m_s, dtype=float)
    stribeck = 1.0 + (machine.stiction_ratio - 1.0) * np.exp(-(v / (machine.stribeck_velocity_mm_s * 1e-3)) ** 2)
    phase = 2.0 * np.pi * np.asarray(screw_m, dtype=float) / (machine.friction_ripple_period_mm * 1e-3)
    return stribeck * (1.0 + machine.friction_ripple_pct * 1e-2 * np.sin(phase))


def friction_varies(machine) -> bool:
    """True when the screw/nut friction depends on velocity or position (see above)."""
    return machine.stiction_ratio != 1.0 or machine.friction_ripple_pct != 0.0


def bow_polycoef(machine) -> np.ndarray:
    """Perpendicular deviation = S (2 q / travel)^2: zero at home, S at both ends."""
    travel = machine.travel_mm * 1e-3
    return np.array([0.0, 0.0, machine.straightness_um * 1e-6 * 4.0 / travel ** 2, 0.0, 0.0])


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
    c0, c1 = eps * travel / 2.0, 1.0 + machine.lead_error_um * 1e-6 / travel + eps
    qx = c0 + c1 * screw[..., 0] + periodic_lead_error_m(machine, screw[..., 0], lead_m) + nut_offset_m[0]
    qy = c0 + c1 * screw[..., 1] + periodic_lead_error_m(machine, screw[..., 1], lead_m) + nut_offset_m[1]
    b = bow_polycoef(machine)[2]
    axis = y_guideway_axis(machine)
    x = qx + axis[0] * qy + b * qy ** 2   # y carriage's bow is along x
    y = b * qx ** 2 + axis[1] * qy
    return np.stack([x, y], axis=-1)
