"""The detector on synthetic frames (no rendering): sub-pixel accuracy and "target lost"."""

import numpy as np
import pytest
from scipy.special import erfc

from twin.sensing.vision import METHODS, TargetDetector


def soft_disc(u, v, radius=40.0, shape=(240, 320), level=200.0, edge=4.0, noise=0.0, seed=0):
    """An erf-edged disc like the rendered target, with optional Gaussian noise, as uint8."""
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    img = level * 0.5 * erfc((np.hypot(xx - u, yy - v) - radius) / (np.sqrt(2) * edge))
    if noise:
        img = img + np.random.default_rng(seed).normal(0, noise, shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("method", ["moments", "fit", "template"])
def test_subpixel_accuracy_on_soft_disc(method):
    det = TargetDetector(method=method)
    if method == "template":
        det.set_template(soft_disc(160.0, 120.0).astype(np.float32), center_uv=(160.0, 120.0))
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(8):
        u, v = 160 + rng.uniform(-30, 30), 120 + rng.uniform(-20, 20)
        d = det.detect(soft_disc(u, v, noise=2.0, seed=int(rng.integers(1000))))
        assert d.valid, d.reason
        errs.append(np.hypot(d.u - u, d.v - v))
    # template matching with parabolic peaks is the least precise of the three
    assert max(errs) < (0.1 if method == "template" else 0.02)


def test_moments_is_unbiased_by_subpixel_phase():
    det = TargetDetector()
    offsets = np.linspace(0, 1, 11)
    err = [det.detect(soft_disc(150 + f, 110 + f / 2)).u - (150 + f) for f in offsets]
    assert np.ptp(err) < 0.01


@pytest.mark.parametrize("case,reason", [
    ("blank", "no target"),
    ("two", "several targets"),
    ("edge", "touches the border"),
    ("small", "wrong size"),
])
def test_target_lost_rather_than_a_wrong_number(case, reason):
    det = TargetDetector(expected_area_px=np.pi * 40 ** 2)
    if case == "blank":
        img = soft_disc(160, 120, level=0.0, noise=2.0)
    elif case == "two":
        img = np.maximum(soft_disc(90, 120), soft_disc(230, 120))
    elif case == "edge":
        img = soft_disc(20, 120)
    else:
        img = soft_disc(160, 120, radius=15)
    d = det.detect(img)
    assert not d.valid and d.reason == reason
    assert np.isnan(d.u) and np.isnan(d.v)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="allowed"):
        TargetDetector(method="magic")
    assert "moments" in METHODS
