"""The classic Smith predictor robustness picture: rho over model velocity-gain x time-constant mismatch."""

from __future__ import annotations

import math

import numpy as np

from ...lti import DiscreteTF
from .lifted_loop import DEFAULT_SETUP, MARGINAL_TOL, LoopSetup, spectral_radius

__all__ = ["mismatched_model", "ROBUSTNESS_CONTROLLERS", "robustness_map"]


def mismatched_model(plant: DiscreteTF, gain_ratio: float, tau_ratio: float) -> DiscreteTF:
    """The plant with its velocity gain x gain_ratio and its mechanical time constant x tau_ratio.

    >>> from twin.lti import EQ_5_1
    >>> m = mismatched_model(EQ_5_1, 2.0, 1.0)
    >>> round(m.velocity_gain() / EQ_5_1.velocity_gain(), 2)
    2.0
    """
    p0 = float(np.real(plant.poles()[1]))
    tau0 = -plant.dt / math.log(p0)
    p = math.exp(-plant.dt / (tau0 * tau_ratio))
    num = plant.num * gain_ratio * (1.0 - p) / (1.0 - p0)
    return DiscreteTF(num, np.convolve([1.0, -1.0], [1.0, -p]), plant.delay, plant.dt)


#: controllers of the robustness map: label -> (path_prediction, Kp2)
ROBUSTNESS_CONTROLLERS = {"smith (zoh)": ("zoh", 0.0), "zoh_m (Kp2 1)": ("zoh", 1.0),
                          "interp2_m (Kp2 1)": ("interp2", 1.0)}


def _rho_row(args):
    """rho along one row of the map (one time-constant ratio, every gain ratio): one task."""
    setup, gains, t = args
    return [spectral_radius(setup.with_(model=mismatched_model(setup.plant, g, t))) for g in gains]


def robustness_map(setup: LoopSetup = DEFAULT_SETUP, controllers: dict | None = None,
                   gains=None, taus=None, workers: int = 2, progress: bool = False) -> dict:
    """rho over a grid of model mismatch (velocity gain ratio x time-constant ratio) per controller.

    Returns ``{"gains", "taus", "rho": {label: (n_tau, n_gain) array}, "tolerance": {...}}``
    where ``tolerance[label]`` gives the stable gain-ratio range at the true time constant
    and the stable tau-ratio range at the true gain (grid resolution).
    """
    controllers = controllers or ROBUSTNESS_CONTROLLERS
    gains = np.geomspace(0.5, 2.0, 13) if gains is None else np.asarray(gains, dtype=float)
    taus = np.geomspace(0.25, 4.0, 13) if taus is None else np.asarray(taus, dtype=float)
    cases, keys = [], []
    for label, (pp, kp2) in controllers.items():
        s = setup.with_(path_prediction=pp, kp2=kp2)
        for i, t in enumerate(taus):
            cases.append((s, [float(g) for g in gains], float(t)))
            keys.append((label, i))
    bar = None
    if progress:
        from ...progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(cases), "robustness", "row")
    rho = {label: np.full((len(taus), len(gains)), np.nan) for label in controllers}
    from ..engine import Pool  # noqa: PLC0415
    with Pool(workers) as pool:
        for (label, i), row in zip(keys, pool.map(_rho_row, cases, progress=bar.update if bar else None)):
            rho[label][i, :] = row
    if bar:
        bar.close()
    tol = {}
    ig = int(np.argmin(np.abs(np.log(gains))))
    it = int(np.argmin(np.abs(np.log(taus))))
    for label, r in rho.items():
        ok = r < 1.0 + MARGINAL_TOL
        tol[label] = {"gain_ratio": _stable_range(gains, ok[it, :], ig),
                      "tau_ratio": _stable_range(taus, ok[:, ig], it),
                      "stable_fraction": float(ok.mean())}
    return {"gains": gains, "taus": taus, "rho": rho, "tolerance": tol, "setup": setup.describe()}


def _stable_range(values, ok, centre):
    """The contiguous stable stretch of a grid line through the centre (None if the centre fails)."""
    if not ok[centre]:
        return None
    lo = hi = centre
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(ok) - 1 and ok[hi + 1]:
        hi += 1
    return [float(values[lo]), float(values[hi]), lo == 0, hi == len(ok) - 1]
