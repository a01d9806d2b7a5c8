"""Stribeck breakaway and friction ripple along the screw: the plant shows them, open loop."""

import numpy as np
import pytest

from twin.machine.drive import FRICTION_PRESETS, DriveParameters
from twin.scenario import MachineConfig
from twin.machine.table import XYTable

DT = 0.002
SLIDING_V = FRICTION_PRESETS["light"].coulomb_nm * DriveParameters().resistance_ohm / DriveParameters().torque_constant_nm_per_a


def _breakaway_voltage(machine: MachineConfig) -> float:
    """Ramp the X motor voltage slowly from rest; the voltage at which the screw first moves."""
    table = XYTable(machine, DT)
    table.reset([0.0, 0.0])
    u = np.linspace(0.0, 3.0, 1500)                     # 1 V/s
    x = table.open_loop_x(u, "true")
    moved = np.flatnonzero(np.abs(x - x[0]) > 0.5e-6)
    return float(u[moved[0]])


@pytest.mark.parametrize("ratio", [1.0, 1.5])
def test_the_screw_breaks_away_at_the_stiction_voltage(ratio):
    assert _breakaway_voltage(MachineConfig(stiction_ratio=ratio)) == pytest.approx(ratio * SLIDING_V, abs=0.08)


def test_friction_ripple_modulates_the_velocity_with_its_period():
    """At a constant 2 V the sliding friction 1.25 V (1 + 0.2 sin(2 pi s / 2 mm)) leaves
    0.75 V -/+ 0.25 V to move the screw: the velocity swings by a third about its mean,
    in antiphase with the ripple, once per 2 mm of travel."""
    table = XYTable(MachineConfig(friction_ripple_pct=20.0, friction_ripple_period_mm=2.0), DT)
    table.remove_end_stops()
    table.reset([0.0, 0.0])
    x = table.open_loop_x(np.full(4000, 2.0), "true")
    v = np.gradient(x, DT)[1000:]                      # after the start-up transient
    s = x[1000:]
    phase = 2 * np.pi * s / 2e-3
    coef, *_ = np.linalg.lstsq(np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(s)]), v, rcond=None)
    mean, swing = coef[2], np.hypot(coef[0], coef[1])
    assert coef[0] < 0                                  # more friction, less speed
    assert swing / mean == pytest.approx(0.25 / 0.75, rel=0.2)


def test_identification_sees_the_friction_shape():
    """A rough screw is a different drive: it gets its own identified model."""
    from twin.sim.identification import _cache_key
    assert _cache_key(MachineConfig()) != _cache_key(MachineConfig(friction_ripple_pct=20.0))
    assert _cache_key(MachineConfig()) != _cache_key(MachineConfig(stiction_ratio=1.5))
    assert _cache_key(MachineConfig()) == _cache_key(MachineConfig(squareness_urad=300.0))   # geometry is not


def test_friction_the_model_cannot_hold_costs_the_smith_predictor():
    """On the rough screw (stiction + ripple) the identified Coulomb model misses what the
    friction does at 1 mm/s: plain Smith on 10 Hz vision 100 ms late falls well behind the
    same controller on continuous vision (the clean screw: equal, see test_friction_model)."""
    from twin.analyses.compare import compare
    from twin.scenario import load_scenario
    s = load_scenario("rough-screw", ['sensor.kind="emulated"', "run.duration_s=6.0"])
    rows = {n: m["rms_planar_error_um"] for n, _, m in compare(s, ["smith", "smith@continuous"])}
    assert rows["smith"] > 3 * rows["smith@continuous"]
