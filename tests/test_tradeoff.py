"""twin tradeoff: timing and accuracy models, and the optimal number of frames averaged."""

import pytest

from twin.scenario import load_scenario
from twin.analyses.tradeoff import CameraAccuracy, TimingModel, model_accuracy, run_tradeoff
from twin.analyses.tradeoff.vision_error import _fit_accuracy


def test_timing_model_puts_two_frames_at_the_dissertations_operating_point():
    t = TimingModel()
    assert t.processing_ms(2) == 100.0
    assert t.interval_cycles(2, 0.002) == 50
    assert t.processing_ms(4) > t.processing_ms(1)


def test_accuracy_fit_separates_the_floor_from_the_noise():
    ns = [1, 4, 16]
    truth = CameraAccuracy("x", sigma_sys_um=0.3, sigma_rand_um=2.0)
    sys_um, rand_um = _fit_accuracy(ns, [truth.sigma_um(n) for n in ns])
    assert sys_um == pytest.approx(0.3, rel=1e-6)
    assert rand_um == pytest.approx(2.0, rel=1e-6)


def test_model_accuracy_follows_the_camera_file_and_read_noise():
    base = model_accuracy(640, 480, 2.0)
    assert base.sigma_um(1) == pytest.approx(0.22, rel=0.5)
    assert model_accuracy(320, 240, 2.0).sigma_um(1) > base.sigma_um(1)
    assert model_accuracy(640, 480, 20.0).sigma_um(1) > 5 * base.sigma_um(1)
    assert base.sigma_um(4) == pytest.approx(base.sigma_um(1) / 2)


def test_tradeoff_optimum_interior_for_a_noisy_camera_and_one_frame_for_the_default():
    s = load_scenario("default").replace(plant={"kind": "transfer-function"})
    cams = [model_accuracy(640, 480, 2.0), model_accuracy(640, 480, 20.0)]
    ns = (1, 2, 3, 4)
    res = run_tradeoff(s, ns, cams, seeds=2, duration_s=5.0, workers=2)
    # prediction error grows with the processing time, vision error falls with N
    assert all(b > a for a, b in zip(res.prediction_um, res.prediction_um[1:]))
    assert all(b < a for a, b in zip(res.vision_um[1], res.vision_um[1][1:]))
    default, noisy = res.optimum
    # the default camera (~0.2 um per axis) is already far better than the prediction: no averaging
    assert default["N"] == 1
    # a noisier camera (20 DN read noise, ~1.8 um per axis) has an interior optimum (Fig. 7-1)
    assert noisy["N"] not in (ns[0], ns[-1])
    assert not noisy["at_edge"]
    assert noisy["total_um"] < noisy["total_at_N1_um"]
    assert all(r < 1.0 for r in res.rho)
    assert res.notes  # the encoder PI default was switched to vision + a predictor


def test_tradeoff_cli_bad_n_is_bad_input(capsys):
    from twin.cli import main
    assert main(["tradeoff", "default", "--n", "one,two"]) == 2
    assert "--n" in capsys.readouterr().err
