import numpy as np
import pytest

from twin.errors import ScenarioError
from twin.lti import EQ_5_1, EQ_5_3, DiscreteTF, fit_arx
from twin.scenario import load_scenario, parse_override
from twin.sensing.timing import MeasurementSchedule
from twin.trajectories import make_trajectory


def test_defaults_are_the_dissertations():
    s = load_scenario("default")
    assert s.control_period_s == 0.002 and s.controller.kc == 10.0 and s.controller.ti_s == 0.05
    assert s.trajectory.frequency_hz == 0.2 and 2 * s.trajectory.amplitude_mm == 2.0


def test_override_parsing_and_checks():
    assert parse_override('controller.kind="smith"') == ("controller", "kind", "smith")
    assert parse_override("controller.kind=smith")[2] == "smith"
    s = load_scenario("default", ["trajectory.center_mm=[1, 2]", "sensor.interval_cycles=0"])
    assert s.trajectory.center_mm == [1.0, 2.0] and s.interval == 1
    with pytest.raises(ScenarioError, match="integer"):
        load_scenario("default", ["sensor.interval_cycles=2.5"])
    with pytest.raises(ScenarioError, match="warmup"):
        load_scenario("default", ["run.warmup_s=20"])


def test_eq51_is_an_integrator_and_a_17ms_pole():
    p = EQ_5_1.poles()
    assert abs(p[0] - 1) < 1e-4 and abs(p[1] - 0.8896) < 1e-3
    assert EQ_5_1.velocity_gain() == pytest.approx(3.46, rel=0.01)
    assert EQ_5_3.velocity_gain() == pytest.approx(3.70, rel=0.01)


def test_arx_recovers_a_known_system(rng):
    g = DiscreteTF(0.000191 * np.array([1.0, 2.0, 1.0]), np.convolve([1, -1], [1, -0.889583]), delay=2)
    u = rng.normal(size=4000)
    fit = fit_arx(u, g.simulate(u), symmetric_numerator=True)
    np.testing.assert_allclose(fit.model.den, g.den, atol=1e-9)
    np.testing.assert_allclose(fit.model.num, g.num, rtol=1e-6)


def test_schedule_delay_and_interval_are_independent():
    s = MeasurementSchedule(interval_cycles=50, delay_cycles=20)
    released = []
    for k in range(200):
        if s.closes_measurement(k):
            s.submit(k, [k, 0.0])
        released += [(m.capture_cycle, m.release_cycle) for m in s.release(k)]
    assert released == [(0, 20), (50, 70), (100, 120), (150, 170)]


def test_trajectories_start_where_they_say():
    for kind in ("sine", "circle", "ramp", "random", "hold"):
        s = load_scenario("default", [f'trajectory.kind="{kind}"'])
        r = make_trajectory(s.trajectory, seed=3)(np.linspace(0, 10, 2001))
        assert r.shape == (2001, 2) and np.all(np.isfinite(r))
        step = np.max(np.abs(np.diff(r, axis=0)))
        assert step < 1e-4, f"{kind} jumps"
