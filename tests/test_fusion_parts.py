"""The pieces of the fusion controller, each against what it claims (no MuJoCo needed but for the last)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.control.compensation import CompensationTable, fit_error_map
from twin.control.error_map import ErrorMap, knots_over
from twin.control.fusion import FusionPrior
from twin.control.kalman import CaptureTimeKalman
from twin.control.reversal import Play, ReversalPlan
from twin.errors import ScenarioError, UsageError
from twin.machine.as_built import predicted_true_position
from twin.scenario import load_scenario


def _map(span_mm=10.0, spacing_mm=2.5):
    k = knots_over(-span_mm * 1e-3, span_mm * 1e-3, spacing_mm * 1e-3, 0.0)
    return ErrorMap(k, k)


def test_capture_time_filter_is_the_batch_posterior():
    """With no drift the filter on the capture timeline is exact: its estimate after every
    late measurement equals the batch Bayesian least squares over all of them."""
    rng = np.random.default_rng(3)
    n, m, r = 6, 40, 0.04
    h = rng.normal(size=(m, n))
    x_true = rng.normal(size=n)
    z = h @ x_true + rng.normal(0, np.sqrt(r), m)
    p0 = np.eye(n) * 4.0
    kf = CaptureTimeKalman(np.zeros(n), p0, np.zeros(n), dt=0.002)
    for c in range(m):
        assert kf.update(50 * c, z[c], h[c], r)
    batch = np.linalg.solve(np.linalg.inv(p0) + h.T @ h / r, h.T @ z / r)
    np.testing.assert_allclose(kf.x, batch, rtol=1e-9, atol=1e-9)


def test_filter_drifts_between_captures_and_never_back_in_time():
    kf = CaptureTimeKalman(np.zeros(1), np.eye(1) * 1e-6, np.array([1.0]), dt=0.01)
    kf.predict_to(100)
    kf.predict_to(200)
    assert kf.p[0, 0] == pytest.approx(1e-6 + 1.0)        # 100 cycles of 10 ms at 1 per second
    kf.predict_to(150)                                     # an older capture: no prediction backwards
    assert kf.p[0, 0] == pytest.approx(1e-6 + 1.0) and kf.cycle == 200


def test_error_map_holds_the_as_built_geometry():
    """Squareness, lead error, straightness and thermal growth are all inside the model: a
    noiseless fit over the visited square leaves nanometres."""
    s = load_scenario("as-built")
    em = _map(10.0, 2.5)
    rng = np.random.default_rng(0)
    q = rng.uniform(-10e-3, 10e-3, (400, 2))
    delta = predicted_true_position(s.machine, q, 30.0) - q
    for axis in (0, 1):
        h = np.array([em.regressor(axis, qi, 1.0) for qi in q])
        h = h[:, :-1]                                      # no play here: drop the lost motion
        theta, *_ = np.linalg.lstsq(h, delta[:, axis], rcond=None)
        assert np.max(np.abs(h @ theta - delta[:, axis])) < 0.03e-6


def test_play_operator_holds_the_carriage_while_the_nut_crosses():
    play = Play(1)
    play.reset([0.0])
    b = [20e-6]
    states = [play.update([q], b)[0] for q in np.r_[np.linspace(0, 50e-6, 51), np.linspace(50e-6, 35e-6, 16)]]
    assert states[5] == pytest.approx(0.5)                 # 5 um into a 10 um half-play
    assert states[50] == pytest.approx(1.0)                # pushed: moving +
    assert play.z[0] == pytest.approx(40e-6)               # the carriage stopped where the nut turned
    assert states[-1] == pytest.approx(-0.5)               # 15 um back: half-way through the play


def test_reversal_plan_crosses_the_play_at_each_reversal():
    dt = 0.002
    t = np.arange(0, 4.0, dt)
    r = np.column_stack([1e-3 * np.sin(np.pi * t), np.zeros_like(t)])
    plan = ReversalPlan(r, dt, traverse_s=0.03)
    assert [round(k * dt, 3) for k, _ in plan.reversals[0]] == [0.0, 0.5, 1.5, 2.5, 3.5]
    assert plan.reversals[1] == []                          # y never moves: no direction, no traverse
    k = int(0.5 / dt)
    assert plan.direction[k - 20, 0] == 1.0 and plan.direction[k + 20, 0] == -1.0
    # the planned rate integrates to the jump of the play state
    assert np.sum(plan.rate[k - 20:k + 20, 0]) * dt == pytest.approx(-2.0, abs=1e-3)


def test_compensation_table_round_trip_and_its_map():
    em = _map()
    rng = np.random.default_rng(1)
    theta = rng.normal(0, 3e-6, (2, em.n_params))
    theta[:, em.SCALE] = 0.0
    theta[:, em.lost_motion_index] = [18e-6, 22e-6]
    table = CompensationTable.from_parameters(em, theta, {"frames": 3})
    again = CompensationTable.from_dict(json.loads(json.dumps(table.to_dict())))
    for q in rng.uniform(-10e-3, 10e-3, (20, 2)):
        d = rng.uniform(-1, 1, 2)
        direct = np.array([em.regressor(a, q, d[a]) @ theta[a] for a in (0, 1)])
        np.testing.assert_allclose(again.delta_m(q, d), direct, atol=1e-9)     # 1e-4 um rounding in the file
    np.testing.assert_allclose(again.parameters(em), table.parameters(em), atol=1e-9)


@pytest.mark.parametrize("text, words", [
    ("not json", "not JSON"),
    ('{"format": "something else"}', "not a compensation table"),
    ('{"format": "twin-compensation/1", "knots": {}}', "missing or malformed"),
])
def test_a_bad_compensation_file_is_a_usage_error(tmp_path, text, words):
    from twin.sim.assembly import load_compensation
    f = tmp_path / "compensation.json"
    f.write_text(text)
    with pytest.raises(UsageError, match=words):
        load_compensation(str(f))


@pytest.mark.parametrize("overrides, words", [
    (["controller.kind='fusion'"], "learns from vision"),
    (["controller.compensation='/no/such/compensation.json'"], "file not found"),
    (["sensor.kind='emulated'", "controller.compensation='x.json'"], "applies to the encoder path"),
    (["sensor.blackouts=[[3.0, 1.0]]"], "t0_s < t1_s"),
    (["sensor.blackouts=[3.0, 1.0]"], "each entry must be"),
])
def test_scenario_refuses_what_cannot_work(overrides, words):
    with pytest.raises(ScenarioError, match=words):
        load_scenario("default", overrides)


def test_fit_recovers_backlash_and_map_from_frames():
    """fit_error_map on a synthetic pass: an axis going out and back over the play."""
    em = _map()
    prior = FusionPrior(em)
    t = np.arange(0, 8.0, 0.002)
    q = np.column_stack([8e-3 * np.sin(2 * np.pi * t / 8.0), 5e-3 * np.sin(2 * np.pi * t / 4.0)])
    b = np.array([20e-6, 12e-6])
    play = Play(2)
    play.reset(q[0])
    d = np.array([play.update(qi, b) for qi in q])
    true_delta = np.column_stack([2e-6 + 4e-4 * q[:, 0] - 3e-4 * q[:, 1], -1e-6 + 2e-4 * q[:, 1]]) - 0.5 * b * d
    caps = np.arange(0, len(t), 50)
    theta = fit_error_map(em, q, caps, q[caps] + true_delta[caps], prior.mean, prior.covariance, 0.2e-6)
    np.testing.assert_allclose(theta[:, em.lost_motion_index], b, atol=0.5e-6)
    table = CompensationTable.from_parameters(em, theta, visited_m=q[caps])
    assert table.squareness_rad == pytest.approx(3e-4, rel=0.05)
