"""The drive of one axis (DC motor + leadscrew) and the screw/nut friction.

Nothing here touches MuJoCo: the rotary parameters the MJCF's linear-unit armature,
damping and gear are derived from (``models/README.md`` gives the sources), the
lubrication presets of App. F, and the velocity- and position-dependent shape of the
friction that :class:`~twin.machine.table.XYTable` applies every control period.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = ["DriveParameters", "FrictionPreset", "FRICTION_PRESETS", "friction_multiplier", "friction_varies",
           "ActuationDelay"]


@dataclass(frozen=True)
class DriveParameters:
    """One axis: brushed DC motor + leadscrew (see models/README.md for the sources).

    The MJCF holds these in linear units (armature, damping, gear); this record keeps the
    rotary values they were derived from, so both can be checked against each other.
    The defaults are the dissertation's table; :meth:`from_config` takes a scenario's ``[drive]``.
    """

    lead_m: float = 0.002                # 2 mm/rev rolled leadscrew
    torque_constant_nm_per_a: float = 0.064
    back_emf_v_s_per_rad: float = 0.064  # = Kt in SI
    resistance_ohm: float = 4.0
    rotor_inertia_kg_m2: float = 2.5e-5  # rotor + screw + coupling
    viscous_nm_s_per_rad: float = 2.4e-4
    voltage_limit_v: float = 10.0
    nut_friction_scale: float = 1.0      # screw/nut Coulomb friction over the lubrication preset's

    @classmethod
    def from_config(cls, cfg) -> "DriveParameters":
        """From a :class:`twin.scenario.DriveConfig` (mm and the -1 = "Ke equal to Kt" of the keys)."""
        ke = cfg.torque_constant_nm_per_a if cfg.back_emf_v_s_per_rad < 0 else cfg.back_emf_v_s_per_rad
        # lead / 1000 (not * 1e-3): correctly rounded, so 2 mm is exactly the default's 0.002 m
        return cls(lead_m=cfg.lead_mm / 1000.0, torque_constant_nm_per_a=cfg.torque_constant_nm_per_a,
                   back_emf_v_s_per_rad=ke, resistance_ohm=cfg.resistance_ohm,
                   rotor_inertia_kg_m2=cfg.rotor_inertia_kg_m2, viscous_nm_s_per_rad=cfg.viscous_nm_s_per_rad,
                   voltage_limit_v=cfg.voltage_limit_v, nut_friction_scale=cfg.nut_friction_scale)

    def velocity_gain_m_s_per_v(self, load_damping_n_s_per_m: float = 0.0) -> float:
        """Steady speed per volt without Coulomb friction: gear / (reflected damping + the load's)."""
        return self.force_per_volt / (self.reflected_damping_n_s_per_m + load_damping_n_s_per_m)

    def time_constant_s(self, load_kg: float = 0.0, load_damping_n_s_per_m: float = 0.0) -> float:
        """Mechanical time constant with ``load_kg`` moving on the nut (reflected through the screw)."""
        return (self.reflected_mass_kg + load_kg) / (self.reflected_damping_n_s_per_m + load_damping_n_s_per_m)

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


class ActuationDelay:
    """The drive's latency L: the voltage output at control cycle k reaches the motor at kT + L.

    With L = q T + s (0 <= s < T), the motor sees u(k-q-1) until kT + s and u(k-q) after
    it.  :meth:`segments` splits one control period of ``n_substeps`` physics steps into
    runs of one voltage; the physics step that holds the switch carries the time average of
    the two, so the applied voltage integrates over every physics step exactly as the
    delayed signal does, and the effect of L is continuous in L (a fit can vary it).

    Examples
    --------
    >>> d = ActuationDelay(delay_s=0.003, period_s=0.002, n_substeps=4)   # 1.5 cycles
    >>> d.segments([1.0, 0.0])
    [(2, [0.0, 0.0]), (2, [0.0, 0.0])]
    >>> d.segments([2.0, 0.0])
    [(2, [0.0, 0.0]), (2, [1.0, 0.0])]
    >>> d.segments([2.0, 0.0])
    [(2, [1.0, 0.0]), (2, [2.0, 0.0])]
    """

    def __init__(self, delay_s: float, period_s: float, n_substeps: int):
        substeps = round(float(delay_s) / (period_s / n_substeps), 9)   # the latency in physics steps
        self.cycles = int(substeps // n_substeps)                       # q
        rest = substeps - self.cycles * n_substeps
        self.n_old = int(rest)                                          # whole steps still on u(k-q-1)
        self.mix = rest - self.n_old                                    # share of the switching step
        self.n_substeps = int(n_substeps)
        self.reset()

    def reset(self) -> None:
        """At rest: the motor has seen zero volts for as long as the latency reaches back."""
        self._history = deque([[0.0, 0.0]] * (self.cycles + 2), maxlen=self.cycles + 2)

    def segments(self, voltage_v) -> list[tuple[int, list]]:
        """(physics steps, voltage per axis) for this control period, given this cycle's output."""
        self._history.append([float(v) for v in voltage_v])
        old, new = self._history[0], self._history[1]
        out = []
        if self.n_old:
            out.append((self.n_old, old))
        n_new = self.n_substeps - self.n_old
        if self.mix > 0:
            out.append((1, [self.mix * a + (1.0 - self.mix) * b for a, b in zip(old, new)]))
            n_new -= 1
        if n_new:
            out.append((n_new, new))
        return out
