"""The drive's latency and a measured sliding friction: the plant shows them, identification sees them."""

import numpy as np
import pytest

from twin.machine.drive import ActuationDelay
from twin.machine.table import XYTable
from twin.scenario import MachineConfig

DT = 0.002


def _step_response(latency_ms: float) -> np.ndarray:
    table = XYTable(MachineConfig(actuation_delay_ms=latency_ms), DT)
    table.remove_end_stops()
    table.reset([0.0, 0.0])
    return table.open_loop_x(np.full(200, 5.0), "true")


@pytest.mark.parametrize("latency_ms", [2.0, 5.0, 7.5])
def test_a_latency_shifts_the_step_response_by_itself(latency_ms):
    """A whole number of cycles is an exact shift; a fraction of one is the time average of the
    physics step that holds the switch, so the response lies between the neighbouring shifts."""
    base = _step_response(0.0)
    late = _step_response(latency_ms)
    q, frac = divmod(latency_ms * 1e-3 / DT, 1.0)
    q = int(round(q)) if frac < 1e-9 else int(q)
    assert np.all(late[: q + 1] == 0.0)                      # nothing moves before the voltage arrives
    if frac < 1e-9:
        assert np.allclose(late[q:], base[: len(base) - q], atol=1e-12)
    else:
        lo, hi = base[: len(base) - q - 1], base[1: len(base) - q]   # shifted by q + 1 and by q
        mid = late[q + 1:]
        assert np.all(mid <= hi + 1e-12) and np.all(mid >= lo - 1e-12)
        assert np.max(hi - mid) > 0 and np.max(mid - lo) > 0


def test_delay_segments_integrate_like_the_delayed_signal():
    d = ActuationDelay(0.0035, DT, 4)             # 1.75 cycles: 3 old steps and a half step
    volts = [0.0, 1.0, 3.0, -2.0, 0.5, 0.5]
    applied = []
    for u in volts:
        applied.append(sum(n * v[0] for n, v in d.segments([u, 0.0])) / 4)
    # mean voltage over period k of u delayed by 1.75 T: 0.25 u(k-1) + 0.75 u(k-2)
    expect = [0.25 * (volts[k - 1] if k >= 1 else 0) + 0.75 * (volts[k - 2] if k >= 2 else 0) for k in range(len(volts))]
    assert applied == pytest.approx(expect)


def _breakaway_v(volts: float) -> float:
    table = XYTable(MachineConfig(coulomb_friction_v=volts), DT)
    table.reset([0.0, 0.0])
    u = np.linspace(0.0, 2.0, 2000)                       # 0.5 V/s from rest
    x = table.open_loop_x(u, "true")
    return float(u[np.flatnonzero(np.abs(x) > 0.5e-6)[0]])


def test_a_measured_sliding_friction_replaces_the_preset():
    """coulomb_friction_v: the screw breaks away that many volts later (the guideway's own 1 N
    friction and the first 0.5 um of motion come on top, the same for both)."""
    low, high = _breakaway_v(0.3), _breakaway_v(0.9)
    assert high - low == pytest.approx(0.6, abs=0.03)
    assert low < 1.25 / 2                                 # not the light preset's 1.25 V


def test_identification_sees_latency_and_friction_level():
    from twin.sim.identification import _cache_key
    base = _cache_key(MachineConfig())
    assert _cache_key(MachineConfig(actuation_delay_ms=4.0)) != base
    assert _cache_key(MachineConfig(coulomb_friction_v=0.1)) != base


def test_a_fitted_sliding_friction_holds_in_its_own_state_only():
    """coulomb_friction_v replaces machine.friction's preset; a schedule's other states take theirs."""
    from twin.machine.drive import FRICTION_PRESETS
    table = XYTable(MachineConfig(friction="light", coulomb_friction_v=0.05, friction_schedule=[[0.5, "dry"]]))
    assert table._sliding_friction_n == pytest.approx(table.drive.force_per_volt * 0.05)
    table.set_friction("dry")
    assert table._sliding_friction_n == pytest.approx(table.drive.torque_to_force(FRICTION_PRESETS["dry"].coulomb_nm))
    table.set_friction("light")
    assert table._sliding_friction_n == pytest.approx(table.drive.force_per_volt * 0.05)
