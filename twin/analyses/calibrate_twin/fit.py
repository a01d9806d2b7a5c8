"""The fit: training cells -> parameters with uncertainties (and the validation's view of them).

**Why least squares in log space, and what its uncertainty means.**  The hardware's
published errors scatter by a *fraction* from run to run: the same set-up printed in two
tables differs by 15-20 % (0 ms | 0: 17.03 and 14.20 um; 0 | 50: 23.52 and 20.19; 0 | 100:
25.93 and 31.64, all three pairs inside the training tables), and a 15 um cell and an 85 um
cell are measured no better than each other in relative terms.  So each residual is
ln(ours / published), and minimising their squares is the maximum-likelihood fit under
log-normal scatter.  With flat priors inside the bounds the posterior near the optimum is
Gaussian with covariance s^2 (J^T J)^-1 (the Laplace approximation of a Bayesian fit; J the
Jacobian of the residuals, s^2 their variance per degree of freedom, which carries the
model's own misfit as well as the hardware's scatter).  A full sampler would need
thousands of 20-cell evaluations (hours on two cores); the Laplace form needs one Jacobian.

**Finite differences.**  Sticking friction makes the errors rough on a fine scale, so the
Jacobian is taken by forward differences with wide steps (:attr:`Parameter.step`: 15-20 %
for the friction terms, 0.5 um of noise, 1 ms of latency), all perturbed points of one
Jacobian run as one batch on the engine's pool, and the covariance at the optimum by
central differences.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..reproduce.cases import DIVERGED_UM, Case, canonical_method, freeze_overrides, run_cases
from ..reproduce.published import distinct_cells, training_rows
from .parameters import PARAMETERS, bounds, to_overrides

__all__ = ["Evaluator", "FitResult", "fit", "chord_fit", "forward_jacobian", "cell_residuals", "covariance", "FIT_DURATION_S",
           "fit_rows", "merge_overrides"]

#: simulated time per cell during the fit: the 20 s `twin reproduce` runs.  Shorter cells are
#: cheaper and see less: with the earlier prototype (Ti = 0.05 s) values searched at 6 s gave a
#: training rms ln-error of 0.385 at 20 s against 0.284 at 6 s, the third-order extrapolation
#: at 0 ms | 50 rising from 25 to 54 um (a residual loop that grows slowly is only seen over
#: several periods), so the prototype's values are searched at 20 s
#: (docs/prototype-calibration-rule.json).  ``--max-nfev 0`` checks given values without a search.
FIT_DURATION_S = 20.0


def fit_rows() -> list:
    """The cells the fit sees: the hardware's training cells, each distinct cell once (25; a
    reprint of the same set-up and value is the same run: :mod:`~twin.analyses.reproduce.published`)."""
    return distinct_cells(training_rows())


def merge_overrides(fixed: dict, params: dict) -> dict:
    """A structural reading held fixed (``fixed``, e.g. ``{"machine": {"backlash_um": 20}}``) beneath the
    fitted parameters' overrides."""
    out = {sec: dict(kv) for sec, kv in (fixed or {}).items()}
    for sec, kv in params.items():
        out.setdefault(sec, {}).update(kv)
    return out


def cell_residuals(rows: list, results: dict) -> np.ndarray:
    """ln(ours / published) per row; a diverged run counts as :data:`DIVERGED_UM`."""
    out = []
    for r in rows:
        res = results[(r["delay_ms"], r["interval_cycles"], canonical_method(r["method"]))]
        ours = res["rms_um"] if res["status"] == "ok" else DIVERGED_UM
        out.append(np.log(ours / r["published_um"]))
    return np.array(out)


class Evaluator:
    """Runs a set of hardware cells for many parameter vectors, in batches, and remembers them.

    Parameters
    ----------
    rows : list of dict
        Published hardware rows (:func:`~twin.analyses.reproduce.published.published_rows`).
    duration_s : float
    workers : int
    log : callable, optional
        ``log(text)`` after every batch.
    fixed : dict, optional
        A structural reading held fixed beneath the parameters (``twin calibrate-twin --set``).
    """

    def __init__(self, rows: list, duration_s: float = FIT_DURATION_S, workers: int = 2, log=None,
                 fixed: dict | None = None):
        self.rows = rows
        self.fixed = fixed or {}
        self.duration_s = float(duration_s)
        self.workers = workers
        self.log = log
        self.keys = sorted({(r["delay_ms"], r["interval_cycles"], canonical_method(r["method"])) for r in rows})
        self.memo: dict = {}
        self.n_runs = 0

    def _cases(self, frozen, keys=None) -> list:
        return [Case(d, i, m, self.duration_s, "recording", None, "hw", False, frozen)
                for d, i, m in (self.keys if keys is None else keys)]

    def results(self, xs, rows=None) -> list[dict]:
        """``{(delay, interval, method): result}`` per fit-space vector (for the cells of ``rows`` only,
        default every row); what is not yet run runs in one batch."""
        frozen = [freeze_overrides(merge_overrides(self.fixed, to_overrides(x))) for x in xs]
        keys = self.keys if rows is None else sorted({(r["delay_ms"], r["interval_cycles"],
                                                         canonical_method(r["method"])) for r in rows})
        self._run([c for f in frozen for c in self._cases(f, keys)])
        return [self.memo[f] for f in frozen]

    def prefetch(self, pairs) -> None:
        """Run, in one batch, what ``[(x, rows), ...]`` will ask for (each vector on its own rows)."""
        cases = []
        for x, rows in pairs:
            f = freeze_overrides(merge_overrides(self.fixed, to_overrides(x)))
            cases += self._cases(f, sorted({(r["delay_ms"], r["interval_cycles"], canonical_method(r["method"]))
                                            for r in rows}))
        self._run(cases)

    def _run(self, cases) -> None:
        todo = list(dict.fromkeys(c for c in cases if c.key not in self.memo.get(c.overrides, {})))
        if todo:
            done = run_cases(todo, self.workers)
            self.n_runs += len(done)
            for case, res in done.items():
                self.memo.setdefault(case.overrides, {})[case.key] = res
            if self.log:
                self.log(f"  ran {len(todo)} cells for {len(set(c.overrides for c in todo))} parameter sets")

    def residuals(self, xs, rows=None) -> list[np.ndarray]:
        """ln(ours / published) of ``rows`` (default every row) per fit-space vector."""
        return [cell_residuals(self.rows if rows is None else rows, res) for res in self.results(xs, rows)]


@dataclass
class FitResult:
    x: np.ndarray                 # fit space
    values: dict                  # name -> value (key units)
    sigma: dict                   # name -> 1-sigma (key units, delta method)
    sigma_fit: np.ndarray         # fit space
    correlation: np.ndarray
    residuals: np.ndarray         # ln(ours / published) per training row at the optimum
    rms_log: float
    s: float                      # residual standard deviation per degree of freedom
    dof: int
    nfev: int
    n_runs: int
    status: str
    training_rows: list = field(default_factory=list)
    results: dict = field(default_factory=dict)   # the optimum's runs
    jacobian: np.ndarray | None = None            # d residual / d x at the optimum (central differences)


def covariance(evaluator: Evaluator, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, int]:
    """(covariance in the fit space, Jacobian, s, dof) at ``x`` by central differences."""
    lo, hi = bounds()
    steps = np.array([p.step for p in PARAMETERS])
    plus, minus = [], []
    for i, h in enumerate(steps):
        e = np.zeros_like(x)
        e[i] = h
        plus.append(np.minimum(x + e, hi))
        minus.append(np.maximum(x - e, lo))
    r0, *rest = evaluator.residuals([x] + plus + minus)
    n = len(PARAMETERS)
    jac = np.column_stack([(rest[i] - rest[n + i]) / (plus[i][i] - minus[i][i]) for i in range(n)])
    dof = max(len(r0) - n, 1)
    s = float(np.sqrt(np.sum(r0 ** 2) / dof))
    cov = s ** 2 * np.linalg.pinv(jac.T @ jac)
    return cov, jac, s, dof


def forward_jacobian(ev, x: np.ndarray) -> np.ndarray:
    """d residual / d x by forward differences (:attr:`Parameter.step`, stepping inwards at an upper
    bound), every point in one batch."""
    _, hi = bounds()
    pts = []
    for i, h in enumerate(p.step for p in PARAMETERS):
        e = np.zeros_like(x)
        e[i] = h if x[i] + h <= hi[i] else -h
        pts.append(x + e)
    r0, *rs = ev.residuals([x] + pts)
    return np.column_stack([(r - r0) / (p[i] - x[i]) for i, (r, p) in enumerate(zip(rs, pts))])


def fit(x0=None, workers: int = 2, duration_s: float = FIT_DURATION_S, max_nfev: int = 30, log=None,
        rows=None, evaluator=None, fixed: dict | None = None, method: str = "least-squares") -> FitResult:
    """Least-squares fit of :data:`PARAMETERS` to the hardware cells ``rows`` (default
    :func:`fit_rows`: the training rule's 25 distinct cells), ``fixed`` a structural reading
    held beneath them.

    ``method``: "least-squares" (scipy's trust region, a Jacobian per iteration, the
    covariance by central differences at the optimum) or "chord" (one forward-difference
    Jacobian at ``x0``, held for at most ``max_nfev`` damped Gauss-Newton steps and for the
    covariance: :func:`chord_fit`; a seventh of the runs, for a shared machine).

    ``evaluator``: anything with ``rows``, ``residuals(xs)``, ``results(xs)`` and ``n_runs``
    (default: an :class:`Evaluator` running the twin).
    """
    from scipy.optimize import least_squares  # noqa: PLC0415
    from .parameters import start_vector, to_values  # noqa: PLC0415
    ev = evaluator or Evaluator(fit_rows() if rows is None else rows, duration_s, workers, log, fixed)
    rows = ev.rows
    lo, hi = bounds()
    x0 = start_vector() if x0 is None else np.clip(np.asarray(x0, dtype=float), lo, hi)
    steps = np.array([p.step for p in PARAMETERS])
    if method == "chord":
        return chord_fit(ev, x0, forward_jacobian(ev, x0), max_nfev, log)

    def fun(x):
        r = ev.residuals([x])[0]
        if log:
            log(f"  {_describe(x)}: rms ln-error {np.sqrt(np.mean(r ** 2)):.3f}")
        return r

    def jac(x, *_):
        return forward_jacobian(ev, x)

    if max_nfev == 0:
        # no search: the covariance and the validation at the start itself (e.g. the
        # prototype's values, checked at another duration than the one they were fitted at)
        x_opt, nfev, message = x0, 0, "not searched (max_nfev 0): covariance at the start values"
    else:
        sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), x_scale=steps, max_nfev=max_nfev,
                            diff_step=None, xtol=0.02, ftol=1e-3)
        x_opt, nfev, message = sol.x, sol.nfev, sol.message
    cov, jacobian, s, dof = covariance(ev, x_opt)
    sig_fit = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(np.where(sig_fit > 0, sig_fit, 1), np.where(sig_fit > 0, sig_fit, 1))
    values = to_values(x_opt)
    sigma = {p.name: (values[p.name] * sig if p.scale == "log" else sig) for p, sig in zip(PARAMETERS, sig_fit)}
    r = ev.residuals([x_opt])[0]
    return FitResult(x_opt, values, sigma, sig_fit, corr, r, float(np.sqrt(np.mean(r ** 2))), s, dof, nfev,
                     ev.n_runs, message, rows, ev.results([x_opt])[0], jacobian)


def chord_fit(ev, x0: np.ndarray, jacobian: np.ndarray, steps: int = 3, log=None) -> FitResult:
    """A refit by damped Gauss-Newton steps with a Jacobian held fixed (the chord method): how a
    structural reading is refitted from the text reading's fit (``twin calibrate-twin --set KEY=VALUE
    --step-from DIR``), at one batch of the training cells per step instead of a Jacobian's
    worth.  Each step is bounded (a bounded linear least squares: a parameter at its bound stays
    there rather than being clipped after the step) and kept only if it lowers the training
    error; the covariance is
    ``s^2 (J^T J)^-1`` with the held Jacobian.
    """
    from .crossval import gauss_newton_step  # noqa: PLC0415
    from .parameters import to_values  # noqa: PLC0415
    lo, hi = bounds()
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    r = ev.residuals([x])[0]
    taken = 0
    for _ in range(steps):
        x1 = np.clip(x + gauss_newton_step(jacobian, r, lower=lo - x, upper=hi - x), lo, hi)
        r1 = ev.residuals([x1])[0]
        if log:
            log(f"  chord step {taken + 1}: {_describe(x1)}: rms ln-error {np.sqrt(np.mean(r1 ** 2)):.3f}")
        if np.mean(r1 ** 2) >= np.mean(r ** 2):
            break
        x, r, taken = x1, r1, taken + 1
    dof = max(len(r) - len(PARAMETERS), 1)
    s = float(np.sqrt(np.sum(r ** 2) / dof))
    cov = s ** 2 * np.linalg.pinv(jacobian.T @ jacobian)
    sig_fit = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(np.where(sig_fit > 0, sig_fit, 1), np.where(sig_fit > 0, sig_fit, 1))
    values = to_values(x)
    sigma = {p.name: (values[p.name] * sg if p.scale == "log" else sg) for p, sg in zip(PARAMETERS, sig_fit)}
    return FitResult(x, values, sigma, sig_fit, corr, r, float(np.sqrt(np.mean(r ** 2))), s, dof, 1 + taken,
                     ev.n_runs, f"chord method: {taken} of at most {steps} steps kept (Jacobian held)", ev.rows,
                     ev.results([x])[0], np.asarray(jacobian))


def _describe(x) -> str:
    from .parameters import to_values  # noqa: PLC0415
    return ", ".join(f"{k} {v:.4g}" for k, v in to_values(x).items())
