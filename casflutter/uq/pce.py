"""Polynomial chaos surrogates of a scalar quantity of independent normal parameters.

Total-degree expansions in probabilists' Hermite polynomials He_k(z)/sqrt(k!) (orthonormal
under the standard normal) of the standardised parameters z = (theta - mean)/std, fitted
by least squares (numpy) on scrambled Sobol' points (scipy.stats.qmc) mapped through the
normal inverse CDF. The mean is c_0 and the variance the sum of the other c_k^2 (exact for
the expansion). numpy/scipy only. benchmarks/surrogate.py measures when this beats the
interface-basis Monte Carlo (benchmarks/README.md); :func:`polynomial_chaos` is
``casflutter uq --method pce``: the training evaluations go through the Monte Carlo
machinery (:func:`casflutter.uq.montecarlo.monte_carlo` with the Sobol' design), the fit's
own accuracy is its leave-one-out error (exact for least squares, no extra evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations_with_replacement
from math import comb, factorial

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from casflutter.results import Result, format_number
from casflutter.uq.parameters import Normal, UncertainSet

__all__ = ["hermite_orthonormal", "total_degree_indices", "pce_matrix", "PolynomialChaos",
           "training_size", "sobol_normal_design", "PCEResult", "polynomial_chaos"]


def hermite_orthonormal(z, degree: int) -> np.ndarray:
    """He_k(z)/sqrt(k!) for k = 0..degree at points z (n,): (n, degree + 1).

    Probabilists' Hermite by the recurrence He_{k+1} = z He_k - k He_{k-1}; orthonormal
    under the standard normal density."""
    z = np.asarray(z, float)
    out = np.zeros((z.size, degree + 1))
    out[:, 0] = 1.0
    if degree >= 1:
        out[:, 1] = z
    for k in range(1, degree):
        out[:, k + 1] = z * out[:, k] - k * out[:, k - 1]
    return out / np.sqrt([factorial(k) for k in range(degree + 1)])


def total_degree_indices(p: int, degree: int) -> np.ndarray:
    """Multi-indices (P, p) of total degree <= degree, graded (constant term first)."""
    rows = [np.zeros(p, int)]
    for d in range(1, degree + 1):
        for combo in combinations_with_replacement(range(p), d):
            rows.append(np.bincount(combo, minlength=p))
    return np.array(rows)


def pce_matrix(z, indices) -> np.ndarray:
    """Design matrix (n, P): products of the orthonormal Hermite factors of z (n, p)."""
    z = np.atleast_2d(z)
    degree = int(indices.max()) if indices.size else 0
    tables = [hermite_orthonormal(z[:, j], degree) for j in range(z.shape[1])]
    out = np.ones((z.shape[0], len(indices)))
    for j, table in enumerate(tables):
        out *= table[:, indices[:, j]]
    return out


class PolynomialChaos:
    """Least-squares PCE of a scalar function of independent normal parameters."""

    def __init__(self, means, stds, degree: int):
        self.means, self.stds = np.asarray(means, float), np.asarray(stds, float)
        self.indices = total_degree_indices(self.means.size, degree)
        self.coefficients = None

    def standardise(self, theta):
        return (np.atleast_2d(theta) - self.means) / self.stds

    def fit(self, theta, values) -> "PolynomialChaos":
        A = pce_matrix(self.standardise(theta), self.indices)
        values = np.asarray(values, float)
        self.coefficients = np.linalg.lstsq(A, values, rcond=None)[0]
        # leave-one-out residuals of least squares: r_i / (1 - h_ii), h = diag(A A^+)
        Q, _ = np.linalg.qr(A)
        leverage = np.einsum("ij,ij->i", Q, Q)
        self.loo_residuals = (values - A @ self.coefficients) / np.maximum(1 - leverage,
                                                                           1e-12)
        return self

    def __call__(self, theta):
        return pce_matrix(self.standardise(theta), self.indices) @ self.coefficients

    @property
    def mean(self) -> float:
        return float(self.coefficients[0])

    @property
    def std(self) -> float:
        return float(np.linalg.norm(self.coefficients[1:]))


def training_size(terms: int) -> int:
    """2P rounded up to a power of two (Sobol' points keep their balance only then)."""
    return 1 << int(np.ceil(np.log2(2 * terms)))


def sobol_normal_design(uset: UncertainSet, n: int, seed: int) -> np.ndarray:
    """n (a power of two) scrambled Sobol' points as normal parameter rows (n, p)."""
    if not all(isinstance(p, Normal) for p in uset.parameters):
        raise ValueError("polynomial chaos here needs normal parameters only")
    if uset.correlation is not None and not np.allclose(uset.correlation, np.eye(uset.size)):
        raise ValueError("polynomial chaos here needs independent parameters")
    m = int(np.log2(n))
    if 1 << m != n:
        raise ValueError(f"Sobol' design size must be a power of two, not {n}")
    u = qmc.Sobol(d=uset.size, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)
    u = np.clip(u, 1e-12, 1 - 1e-12)
    return uset.mean + uset.std * ndtri(u)


@dataclass(frozen=True)
class PCEResult(Result):
    """A polynomial chaos expansion of one quantity by one route.

    ``degree``/``terms`` of the total-degree Hermite basis (``indices`` (P, p)),
    ``coefficients`` (P,), ``n_train`` Sobol' evaluations of which ``n_failed`` did not
    converge (the fit uses the others), ``mean``/``std`` of the expansion, ``loo_rms`` its
    leave-one-out RMS error (same unit as the quantity).
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    degree: int
    terms: int
    n_train: int
    n_failed: int
    mean: float
    std: float
    loo_rms: float
    coefficients: np.ndarray
    indices: np.ndarray
    seed: int
    speed: float
    density: float
    elapsed_s: float

    def summary(self) -> str:
        head = (f"polynomial chaos, route {self.route}, {self.quantity} of mode {self.mode}: "
                f"degree {self.degree} ({self.terms} terms), {self.n_train} Sobol' "
                f"evaluations (seed {self.seed}), {self.n_failed} failed")
        if not self.success:
            return f"{head}: NOT fitted: {self.message}"
        return (f"{head}; mean {format_number(self.mean, '.8g')}, std "
                f"{format_number(self.std, '.4g')}; leave-one-out RMS error "
                f"{format_number(self.loo_rms, '.2g')} ({self.message}); "
                f"{self.elapsed_s:.3g} s")

    def to_dict(self) -> dict:
        d = dict(vars(self))
        d["names"] = list(self.names)
        d["coefficients"] = np.asarray(self.coefficients).tolist()
        d["indices"] = np.asarray(self.indices).tolist()
        return d


def polynomial_chaos(model, uset: UncertainSet, degree: int, *, route="2",
                     quantity: str = "damping", seed: int = 0, flight=None, mode: int = 2,
                     ctx=None, start=None) -> PCEResult:
    """Fit a degree-``degree`` Hermite PCE of ``quantity`` by ``route`` (normal,
    independent parameters) on ``training_size(P)`` Sobol' evaluations.

    Not fitted (success False) when fewer converged samples than terms remain; the
    message says so. The leave-one-out error over the std says how well the expansion
    represents the quantity (benchmarks/surrogate.py: below 0.1 std the expansion's
    statistics matched a 1000-sample Monte Carlo's).
    """
    import time

    from casflutter.uq.montecarlo import monte_carlo

    if int(degree) < 1:
        raise ValueError(f"degree must be >= 1, not {degree}")
    terms = comb(uset.size + int(degree), int(degree))
    n = training_size(terms)
    design = sobol_normal_design(uset, n, seed)
    t0 = time.perf_counter()
    mc = monte_carlo(model, uset, n, route=route, quantity=quantity, seed=seed,
                     method="sobol-pce", flight=flight, mode=mode, ctx=ctx, design=design,
                     start=start)
    ok = mc.converged
    pce = PolynomialChaos(uset.mean, uset.std, int(degree))
    common = dict(quantity=quantity, route=mc.route, mode=int(mode), names=uset.names,
                  degree=int(degree), terms=terms, n_train=n, n_failed=int(n - ok.sum()),
                  indices=pce.indices, seed=int(seed), speed=mc.speed, density=mc.density)
    if ok.sum() < terms:
        return PCEResult(success=False, message=f"{int(ok.sum())} converged samples for "
                         f"{terms} terms", mean=np.nan, std=np.nan, loo_rms=np.nan,
                         coefficients=np.full(terms, np.nan),
                         elapsed_s=time.perf_counter() - t0, **common)
    pce.fit(design[ok], mc.values[ok])
    loo = float(np.sqrt(np.mean(pce.loo_residuals ** 2)))
    ratio = loo / pce.std if pce.std > 0 else np.inf
    return PCEResult(success=True, message=f"{ratio:.2g} of the std", mean=pce.mean,
                     std=pce.std, loo_rms=loo, coefficients=pce.coefficients,
                     elapsed_s=time.perf_counter() - t0, **common)
