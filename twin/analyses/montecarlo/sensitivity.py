"""Which varied key drives a set-up's error: a rank-based first-order sensitivity index.

For each key ``x`` and the error ``y`` over the machines that ran to the end:

- ``S1``: the share of the variance of ``rank(y)`` that the key explains on its own,
  ``Var(E[rank y | x]) / Var(rank y)``, with ``E[. | x]`` estimated over ``B`` equal-count
  bins of ``x`` (a first-order Sobol index, on ranks).  Unlike a rank correlation it sees
  an effect of any shape: an error that grows with ``|squareness|`` for squareness drawn
  around 0 has a rank correlation near 0 and a large ``S1``.  On ranks, one run that
  diverged cannot dominate it.  It needs no extra runs (Saltelli's estimator of the same
  index needs ``N (k + 2)`` runs for ``k`` keys).
- ``p``: its significance.  ``(n - 1) S1`` is the Kruskal-Wallis statistic of ``rank(y)``
  grouped by the bins, chi-square with ``B - 1`` degrees of freedom when the key has no
  effect; so even a key with no effect shows ``S1`` about ``(B - 1) / (n - 1)``.
- ``rho``: Spearman's rank correlation, for the direction of a monotonic effect.

The key that drives a set-up is the one with the largest ``S1`` among those with
``p < ALPHA``; none when no key passes.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> x = rng.normal(0, 1, 400)
>>> y = x ** 2 + rng.normal(0, 0.1, 400)            # symmetric: no monotonic trend
>>> s = sensitivity(x, y)
>>> s["s1"] > 0.6, abs(s["rho"]) < 0.15, s["p"] < 1e-6
(True, True, True)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["sensitivity", "drivers", "n_bins", "ALPHA"]

ALPHA = 0.01


def n_bins(n: int) -> int:
    """Bins of ``x``: about sqrt(n), at least 2, at most 10 (at least ~10 machines a bin below 100)."""
    return int(max(2, min(10, math.floor(math.sqrt(n)))))


def sensitivity(x, y, bins: int | None = None) -> dict:
    """``{"s1", "p", "rho", "bins", "n"}`` of one key ``x`` against the error ``y``."""
    from scipy.stats import chi2, rankdata, spearmanr  # noqa: PLC0415
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    nan = {"s1": float("nan"), "p": float("nan"), "rho": float("nan"), "bins": 0, "n": n}
    if n < 4 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return nan
    b = n_bins(n) if bins is None else int(bins)
    ry = rankdata(y)
    groups = np.array_split(ry[np.argsort(x, kind="stable")], b)
    mean = ry.mean()
    between = sum(len(g) * (g.mean() - mean) ** 2 for g in groups)
    s1 = float(between / np.sum((ry - mean) ** 2))
    return {"s1": s1, "p": float(chi2.sf((n - 1) * s1, b - 1)), "rho": float(spearmanr(x, y)[0]),
            "bins": b, "n": n}


def drivers(values: dict, y) -> tuple[str | None, dict]:
    """``(the driving key or None, {key: sensitivity})`` for ``values = {key: x}``."""
    table = {k: sensitivity(x, y) for k, x in values.items()}
    passing = [k for k, s in table.items() if np.isfinite(s["p"]) and s["p"] < ALPHA]
    best = max(passing, key=lambda k: table[k]["s1"]) if passing else None
    return best, table
