"""Polynomial chaos (casflutter/uq/pce.py): orthonormal basis, exact fits, moments."""

import numpy as np
import pytest

from casflutter.uq.parameters import Normal, Uniform, UncertainSet
from casflutter.uq.pce import (PolynomialChaos, hermite_orthonormal, sobol_normal_design,
                               total_degree_indices, training_size)


def test_hermite_basis_is_orthonormal_under_the_normal():
    """Gauss-Hermite (probabilists') quadrature of He_j He_k / sqrt(j! k!) is the identity."""
    x, w = np.polynomial.hermite_e.hermegauss(20)
    H = hermite_orthonormal(x, 8)
    gram = (H * (w / np.sqrt(2 * np.pi))[:, None]).T @ H
    np.testing.assert_allclose(gram, np.eye(9), atol=1e-12)


def test_total_degree_indices_count_and_order():
    idx = total_degree_indices(4, 3)
    assert len(idx) == 35 and idx[0].sum() == 0 and np.all(np.diff(idx.sum(axis=1)) >= 0)
    assert len({tuple(r) for r in idx}) == 35


def test_pce_is_exact_for_a_polynomial_and_gives_its_moments():
    """f = 3 + 2 z1 - z1 z2 + 0.5 (z2^2 - 1) of standard normals z: mean 3, variance
    4 + 1 + 0.5^2 * 2; a degree-2 fit on Sobol' points reproduces f and the moments."""
    uset = UncertainSet((Normal("a", 10.0, 2.0), Normal("b", -1.0, 0.5)))
    theta = sobol_normal_design(uset, training_size(6), seed=3)
    z = (theta - [10.0, -1.0]) / [2.0, 0.5]
    f = lambda z: 3 + 2 * z[:, 0] - z[:, 0] * z[:, 1] + 0.5 * (z[:, 1] ** 2 - 1)
    pce = PolynomialChaos([10.0, -1.0], [2.0, 0.5], 2).fit(theta, f(z))
    assert pce.mean == pytest.approx(3.0, abs=1e-12)
    assert pce.std == pytest.approx(np.sqrt(4 + 1 + 0.5), abs=1e-12)
    check = np.random.default_rng(0).normal(size=(50, 2))
    np.testing.assert_allclose(pce(np.array([10.0, -1.0]) + check * [2.0, 0.5]), f(check),
                               atol=1e-11)


def test_design_checks():
    assert training_size(6) == 16 and training_size(8) == 16 and training_size(9) == 32
    with pytest.raises(ValueError, match="power of two"):
        sobol_normal_design(UncertainSet((Normal("a", 0.0, 1.0),)), 12, seed=0)
    with pytest.raises(ValueError, match="normal parameters only"):
        sobol_normal_design(UncertainSet((Uniform("a", 0.0, 1.0),)), 8, seed=0)
