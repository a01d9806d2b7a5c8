"""controller.model_gain_scale: a Smith model whose speed per volt is off the drive's."""

import numpy as np
import pytest

from twin.control.friction_model import CoulombTF
from twin.errors import ScenarioError
from twin.lti import EQ_5_3
from twin.scenario import load_scenario
from twin.sim.assembly import build_model
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics

# the transfer-function plant (Eq. 5.1) and its Eq. 5.3 model: no identification sweep
TF = ["plant.kind=\"transfer-function\"", "sensor.kind=\"emulated\"", "sensor.noise_um=0.0",
      "controller.kind=\"smith\"", "run.duration_s=6.0"]


def test_the_gain_scales_the_speed_per_volt_and_keeps_the_poles_and_the_friction():
    model = build_model(load_scenario("default", TF + ["controller.model_gain_scale=1.2"]))
    assert model.velocity_gain() == pytest.approx(1.2 * EQ_5_3.velocity_gain(), rel=1e-12)
    np.testing.assert_allclose(model.poles(), EQ_5_3.poles())
    np.testing.assert_array_equal(build_model(load_scenario("default", TF)).num, EQ_5_3.num)   # 1: as identified
    fm = CoulombTF(EQ_5_3.num, EQ_5_3.den, coulomb_v=0.05).with_gain_scale(0.8)
    assert fm.coulomb_v == 0.05 and fm.linear().velocity_gain() == pytest.approx(0.8 * EQ_5_3.velocity_gain())
    with pytest.raises(ScenarioError, match="model_gain_scale"):
        load_scenario("default", ["controller.model_gain_scale=3"])


def _rms(extra):
    return compute_metrics(simulate(load_scenario("default", TF + extra)))["rms_planar_error_um"]


def test_a_model_off_the_drives_speed_costs_only_under_delay():
    """With every-cycle, undelayed feedback the Smith feedback is the measurement whatever the
    model (x' = ym + y - ym); under 100 ms of delay the residual carries the model's speed
    error, late, and a model 30 % fast costs a good deal more."""
    fast = ["controller.model_gain_scale=1.3"]
    assert _rms(fast) == pytest.approx(_rms([]), rel=1e-6)
    delayed = ["sensor.delay_ms=100.0"]
    assert _rms(delayed + fast) > 1.3 * _rms(delayed)
