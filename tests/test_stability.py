"""twin stability: the monodromy matrix, the Kp2 bound, App. B and the simulations either side."""

import math

import numpy as np
import pytest

from twin.lti import EQ_5_1, EQ_5_3
from twin.analyses.stability import (DEFAULT_SETUP, LoopSetup, analytic_continuous_radius, appendix_b, confirm,
                            kp2_bound, mismatched_model, monodromy, robustness_map, spectral_radius)


@pytest.mark.parametrize("kp2", [0.0, 1.0, 30.0, 100.0])
def test_monodromy_matches_the_characteristic_polynomials_for_continuous_feedback(kp2):
    setup = LoopSetup(delay_cycles=0, interval_cycles=1, kp2=kp2)
    assert spectral_radius(setup) == pytest.approx(analytic_continuous_radius(setup), abs=1e-9)


def test_monodromy_state_holds_the_delay_line_and_the_held_residual():
    m, names = monodromy(DEFAULT_SETUP.with_(kp2=1.0))
    assert m.shape == (len(names), len(names))
    assert any(n.startswith("in_flight") for n in names)
    assert "pi.integral" in names and "plant_samples[0]" in names


def test_model_integrator_is_marginal_without_corrector_and_eq53_rounds_it_unstable():
    exact = DEFAULT_SETUP.with_(model=mismatched_model(EQ_5_1, 1.0, 1.0))
    assert spectral_radius(exact) == pytest.approx(1.0, abs=1e-9)
    # Eq. 5.3's published coefficients put its integrator at 1.0000422 per cycle
    assert max(abs(EQ_5_3.poles())) > 1.0
    assert 1.0 < spectral_radius(DEFAULT_SETUP) < 1.01
    assert spectral_radius(DEFAULT_SETUP.with_(kp2=0.5)) < 1.0      # the corrector pulls it back


def test_kp2_bound_and_simulation_either_side():
    b = kp2_bound(DEFAULT_SETUP, n_scan=13, rtol=1e-3)
    assert 1.0 < b.kp2_max < 5.0
    assert 0.0 < b.kp2_min < 0.1
    assert spectral_radius(DEFAULT_SETUP.with_(kp2=0.99 * b.kp2_max)) < 1.0
    assert spectral_radius(DEFAULT_SETUP.with_(kp2=1.01 * b.kp2_max)) > 1.0
    below, above = confirm(DEFAULT_SETUP, b.kp2_max, factors=(0.9, 1.1))
    assert below["verdict"] == "bounded" and below["late_max_error_um"] < 50.0
    assert above["verdict"] == "diverging" and above["late_max_error_um"] > 1000.0
    # the simulated growth before saturation is the one the poles predict
    assert above["measured_growth_per_s"] == pytest.approx(above["predicted_growth_per_s"], rel=0.2)


def test_appendix_b_bound_reproduced_from_its_polynomial():
    ab = appendix_b()
    assert ab["appb_polynomial_bound_v_per_mm"] == pytest.approx(10.77505, abs=1e-4)
    # the Fig. 6-13 structure without delay: Kp2 only moves the model's own (stable) poles
    assert ab["twin_structure_corrector_rightmost_pole_max_over_kp2"] < 0.0


def test_robustness_map_small_grid():
    rob = robustness_map(DEFAULT_SETUP, {"zoh_m": ("zoh", 1.0)}, gains=[0.5, 1.0, 2.0], taus=[0.5, 1.0, 4.0],
                         workers=1)
    r = rob["rho"]["zoh_m"]
    assert r.shape == (3, 3)
    assert r[1, 1] < 1.0                      # the exact model is stable
    assert r[2, 1] > 1.0                      # a 4x too slow model is not
    assert rob["tolerance"]["zoh_m"]["gain_ratio"] is not None


def test_mismatched_model_keeps_the_structure():
    m = mismatched_model(EQ_5_1, 1.0, 2.0)
    tau = -m.dt / math.log(float(np.real(m.poles()[1])))
    tau0 = -EQ_5_1.dt / math.log(float(np.real(EQ_5_1.poles()[1])))
    assert tau == pytest.approx(2 * tau0)
    assert m.velocity_gain() == pytest.approx(EQ_5_1.velocity_gain(), rel=1e-3)


def test_cli_set_without_scenario_is_bad_input(capsys):
    from twin.cli import main
    assert main(["stability", "--set", "sensor.delay_ms=100"]) == 2
    assert "needs a SCENARIO" in capsys.readouterr().err


def test_tracking_error_interp1_has_the_zoh_loop():
    """interp1 with the tracking-error anchor holds the residual (the reference cancels),
    so its periodic loop is the ZOH loop, eigenvalue for eigenvalue."""
    zoh = DEFAULT_SETUP.with_(kp2=1.0)
    interp1 = zoh.with_(path_prediction="interp1", interpolation_anchor="tracking-error")
    assert spectral_radius(interp1) == pytest.approx(spectral_radius(zoh), abs=1e-12)
    assert spectral_radius(interp1.with_(interpolation_anchor="reference")) != pytest.approx(
        spectral_radius(zoh), abs=1e-6)


def test_scenario_keys_reach_the_analysis():
    from twin.scenario import load_scenario
    from twin.analyses.stability import setups_from_scenario
    s = load_scenario("default", ['controller.kind="modified-smith"', 'controller.path_prediction="interp2"',
                                  'controller.interpolation_anchor="tracking-error"', "sensor.delay_ms=100",
                                  "sensor.interval_cycles=50"])
    main = setups_from_scenario(s)[0]
    assert (main.path_prediction, main.interpolation_anchor, main.delay_cycles) == ("interp2", "tracking-error", 50)
