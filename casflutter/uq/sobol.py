"""Global sensitivity: Sobol' first- and total-order indices by route.

Saltelli's design (:func:`casflutter.uq.sampling.saltelli_design`, n (p + 2) rows) is
evaluated by the Monte Carlo machinery, so a Sobol' run is seeded, resumable, parallel and
route-switchable like any Monte Carlo run. The estimators (Saltelli 2010: first order
from f(B) (f(AB_i) - f(A)), total order from (f(A) - f(AB_i))^2 / 2, with a bootstrap
confidence interval) are SciPy's ``scipy.stats.sobol_indices`` given the evaluated design
(the ``func`` dict form), resampled by ``scipy.stats.bootstrap`` with a seeded generator
for the intervals, so no estimator code is ours and no further dependency is needed.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from casflutter.errors import ConvergenceError
from casflutter.results import Result, format_number
from casflutter.uq.montecarlo import monte_carlo
from casflutter.uq.parameters import UncertainSet
from casflutter.uq.sampling import saltelli_design

__all__ = ["SobolResult", "sobol"]


@dataclass(frozen=True)
class SobolResult(Result):
    """Sobol' indices of one quantity by one route.

    ``first_order``, ``total_order`` (p,) and their ``*_interval`` (2, p) bootstrap bounds
    at ``confidence``; ``n`` base samples, ``evaluations`` = n (p + 2); ``mean`` and
    ``variance`` of the quantity over A and B.
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    n: int
    evaluations: int
    first_order: np.ndarray
    total_order: np.ndarray
    first_order_interval: np.ndarray
    total_order_interval: np.ndarray
    confidence: float
    mean: float
    variance: float
    elapsed_s: float

    def summary(self) -> str:
        level = f"{100 * self.confidence:.0f} %"
        lines = [f"Sobol' indices, route {self.route}, {self.quantity} of mode {self.mode}: "
                 f"{self.n} base samples, {self.evaluations} evaluations, "
                 f"{self.elapsed_s:.3g} s; mean {format_number(self.mean, '.8g')}, std "
                 f"{format_number(np.sqrt(self.variance), '.4g')}",
                 f"  {'parameter':>22s} {'first order':>12s} {level + ' interval':>22s} "
                 f"{'total order':>12s} {level + ' interval':>22s}"]
        for i, name in enumerate(self.names):
            lo1, hi1 = self.first_order_interval[:, i]
            lot, hit = self.total_order_interval[:, i]
            lines.append(f"  {name:>22s} {format_number(self.first_order[i], '.4f'):>12s} "
                         f"{'[' + format_number(lo1, '.3f') + ', ' + format_number(hi1, '.3f') + ']':>22s} "
                         f"{format_number(self.total_order[i], '.4f'):>12s} "
                         f"{'[' + format_number(lot, '.3f') + ', ' + format_number(hit, '.3f') + ']':>22s}")
        return "\n".join(lines)


def _intervals(f_A, f_B, f_AB, confidence: float, seed: int):
    """Bootstrap intervals (2, p) of the first- and total-order indices.

    SciPy's ``SobolResult.bootstrap`` draws from an unseeded generator, so the same run
    would report different intervals each time; this resamples the same statistic (SciPy's
    estimators on the resampled rows) through ``scipy.stats.bootstrap`` with a seeded one
    (its keyword is "rng" in recent SciPy, "random_state" before).
    """
    from scipy.stats import bootstrap, sobol_indices

    p, n = f_AB.shape[0], f_A.shape[1]

    def statistic(rows):
        rows = np.asarray(rows, int)
        r = sobol_indices(func={"f_A": f_A[:, rows], "f_B": f_B[:, rows],
                                "f_AB": f_AB[..., rows]}, n=rows.size)
        return np.concatenate([np.ravel(r.first_order), np.ravel(r.total_order)])

    keyword = "rng" if "rng" in inspect.signature(bootstrap).parameters else "random_state"
    # percentile intervals: BCa's jackknife would call the estimator on n - 1 rows, and
    # SciPy's Sobol' estimator takes powers of 2 only
    res = bootstrap([np.arange(n)], statistic, method="percentile", n_resamples=999,
                    confidence_level=confidence, vectorized=False,
                    **{keyword: np.random.default_rng(seed)})
    lo, hi = np.ravel(res.confidence_interval.low), np.ravel(res.confidence_interval.high)
    return np.vstack([lo[:p], hi[:p]]), np.vstack([lo[p:], hi[p:]])


def sobol(model, uset: UncertainSet, n: int, *, route="2", quantity: str = "damping",
          seed: int = 0, method: str = "random", flight=None, mode: int = 2, path=None,
          resume: bool = False, workers: int = 1, scheduler=None, progress=None,
          builder=None, confidence: float = 0.95, start=None) -> SobolResult:
    """Sobol' indices of ``quantity`` by ``route`` from ``n`` base samples (n (p + 2)
    evaluations; a power of 2 suits SciPy's estimator). Arguments as
    :func:`casflutter.uq.montecarlo.monte_carlo`. Raises ConvergenceError when a sample
    fails: Saltelli's estimators need every row of the design.
    """
    from scipy.stats import sobol_indices

    p = uset.size
    if n < 2 or n & (n - 1):
        raise ValueError(f"Sobol' indices need a power of 2 base samples (SciPy's "
                         f"estimator), got {n}")
    if p < 2:
        raise ValueError("Sobol' indices need at least two uncertain parameters (one "
                         "parameter carries all the variance)")
    design = saltelli_design(uset, n, method=method, seed=seed)
    run = monte_carlo(model, uset, design.shape[0], route=route, quantity=quantity,
                      seed=seed, method=f"saltelli-{method}", flight=flight, mode=mode,
                      path=path, resume=resume, workers=workers, scheduler=scheduler,
                      progress=progress, builder=builder, design=design, start=start)
    if not run.success or run.n_converged < design.shape[0]:
        raise ConvergenceError(f"Sobol' indices: {run.message}; every row of Saltelli's "
                               f"design is needed (see the result file for the failures)")
    values = run.values
    f_A, f_B = values[:n][None], values[n:2 * n][None]
    f_AB = values[2 * n:].reshape(p, 1, n)
    result = sobol_indices(func={"f_A": f_A, "f_B": f_B, "f_AB": f_AB}, n=n)
    first_interval, total_interval = _intervals(f_A, f_B, f_AB, confidence, seed)
    both = np.concatenate([f_A.ravel(), f_B.ravel()])
    return SobolResult(
        success=True, message=f"{design.shape[0]} evaluations converged",
        quantity=quantity, route=run.route, mode=int(mode), names=tuple(uset.names), n=int(n),
        evaluations=int(design.shape[0]),
        first_order=np.asarray(result.first_order).ravel(),
        total_order=np.asarray(result.total_order).ravel(),
        first_order_interval=first_interval, total_order_interval=total_interval,
        confidence=float(confidence), mean=float(both.mean()),
        variance=float(both.var(ddof=1)), elapsed_s=float(run.elapsed_s))
