"""The map the fusion's loop applies: the filter's estimate, less the terms the data does not ask for.

Two kinds of term in the map (:mod:`~twin.control.error_map`) are there for machines that
have them and must cost nothing on those that do not: the screw's cyclic harmonics and the
residual surface.  Each is applied once it stands out of its uncertainty (chi-square of its
block beyond the 0.1 % point: 13.8 for a (sine, cosine) pair), a cyclic pair only once the
frames have seen the screw turn ``turns`` times (unless a table measured it, its prior
tight).  Zeroing a block alone would not do: over a short stretch of travel such a term
trades with the offset, the slope and the lost motion still being learned, and the applied
part of such a split jumps by micrometres from frame to frame (it did in the first seconds
of every run); the rest is **conditioned** on the block being zero (x_r - P_rc P_cc^-1 x_c),
so the map is what the frames say under the hypothesis of no such error.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import chdtri

__all__ = ["applied_state"]


@lru_cache(maxsize=None)
def _bound(dof: int) -> float:
    return float(chdtri(dof, 0.001))         # the chi-square's 0.1 % upper point


def _stands_out(x: np.ndarray, p: np.ndarray, rows: slice) -> bool:
    block = x[rows]
    return float(block @ np.linalg.solve(p[rows, rows], block)) > _bound(rows.stop - rows.start)


def applied_state(x: np.ndarray, p: np.ndarray, p0: np.ndarray, error_map, seen_m: float,
                  turns: float, known_m: float) -> np.ndarray:
    """x with the cyclic pairs and the residual the data does not ask for set to zero, the
    rest conditioned on that (module doc).

    Parameters
    ----------
    x, p, p0 : the filter's estimate, its covariance and its prior covariance
    error_map : ErrorMap
    seen_m : float
        How much of the axis's screw the frames have seen.
    turns : float
        Screw turns to have seen before a cyclic pair may be applied.
    known_m : float
        A cyclic pair whose prior spread is below this was measured (a table): applied as it is.
    """
    off = []
    start = error_map.cyclic_slice.start
    seen = seen_m >= turns * error_map.lead_m
    for h in range(error_map.harmonics):
        sl = slice(start + 2 * h, start + 2 * h + 2)
        known = float(np.max(np.diag(p0[sl, sl]))) < known_m ** 2
        if not (seen or known) or not _stands_out(x, p, sl):
            off += [sl.start, sl.start + 1]
    r = error_map.residual_slice
    if r.stop > r.start and not _stands_out(x, p, r):
        off += list(range(r.start, r.stop))
    if not off:
        return x
    rest = np.setdiff1d(np.arange(len(x)), off)
    out = x.copy()
    out[rest] -= p[np.ix_(rest, off)] @ np.linalg.solve(p[np.ix_(off, off)], x[off])
    out[off] = 0.0
    return out
