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


def test_pce_of_the_store_damping_against_gauss_hermite_quadrature():
    """goland_store (store.x normal), route 2 damping: the degree-3 expansion on 8 Sobol'
    evaluations gives the mean and std that 12-point Gauss-Hermite quadrature of the same
    evaluations gives (the response is smooth: 1e-6 of the std)."""
    from pathlib import Path

    from casflutter.api import build_model, track_case
    from casflutter.uq.adapt import uncertain_set
    from casflutter.uq.pce import polynomial_chaos
    from casflutter.uq.perturbation import context

    model = build_model(Path(__file__).resolve().parents[1] / "cases" / "goland_store.yaml")
    tracked = track_case(model)
    onset = next(c for c in tracked.crossings if c.kind == "onset")
    flight = model.flight.with_parameter("speed", onset.on_unstable_side(0.02))
    uset = uncertain_set(model.case)
    ctx = context(model, uset, route="2", quantity="damping", flight=flight,
                  mode=onset.mode)
    result = polynomial_chaos(model, uset, 3, route="2", flight=flight, mode=onset.mode,
                              seed=1, ctx=ctx)
    assert result.success and result.n_train == 8 and result.n_failed == 0
    x, w = np.polynomial.hermite_e.hermegauss(12)
    w = w / w.sum()
    (p,) = uset.parameters
    values = np.array([ctx.evaluate(np.array([p.mean + p.std * xi]))[0] for xi in x])
    mean = w @ values
    std = np.sqrt(w @ (values - mean) ** 2)
    assert result.mean == pytest.approx(mean, abs=1e-6 * std)
    assert result.std == pytest.approx(std, rel=1e-5)
    assert result.loo_rms < 1e-6 * std
    assert "polynomial chaos, route 2" in result.summary()


def test_pce_command_line(tmp_path, capsys):
    from pathlib import Path

    from casflutter.cli import main

    case = Path(__file__).resolve().parents[1] / "cases" / "goland_store.yaml"
    assert main(["uq", str(case), "--method", "pce", "--route", "1", "--degree", "2",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "polynomial chaos, route 1, damping of mode 2: degree 2 (3 terms), 8 Sobol'" in out
    assert (tmp_path / "pce_route1.json").is_file()
    assert main(["uq", str(case), "--method", "montecarlo", "--degree", "2",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--degree: applies to --method pce only" in err[0]
