"""Polynomial chaos surrogates of a scalar quantity of independent normal parameters.

Total-degree expansions in probabilists' Hermite polynomials He_k(z)/sqrt(k!) (orthonormal
under the standard normal) of the standardised parameters z = (theta - mean)/std, fitted
by least squares (numpy) on scrambled Sobol' points (scipy.stats.qmc) mapped through the
normal inverse CDF. The mean is c_0 and the variance the sum of the other c_k^2 (exact for
the expansion). numpy/scipy only. benchmarks/surrogate.py measures when this beats the
interface-basis Monte Carlo (benchmarks/README.md).
"""

from __future__ import annotations

from itertools import combinations_with_replacement
from math import factorial

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from casflutter.uq.parameters import Normal, UncertainSet

__all__ = ["hermite_orthonormal", "total_degree_indices", "pce_matrix", "PolynomialChaos",
           "training_size", "sobol_normal_design"]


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
        self.coefficients = np.linalg.lstsq(A, np.asarray(values, float), rcond=None)[0]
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
    means = np.array([p.mean for p in uset.parameters])
    stds = np.array([p.std for p in uset.parameters])
    return means + stds * ndtri(u)
