"""Static aeroelastic equilibrium and route 1+2+3 on a 3D Euler wing.

The transport wing (cases/transport_wing.yaml: swept, tapered wing box with fuel, systems
and an engine; SC(2)-0714 section; M 0.85, alpha 1 deg; its weight at 1 g) on a micro grid
(16 x 6 cells around and out, 4 + 1 + 2 spanwise) so that every linearisation is a small
direct solve: the equilibrium balances, the weight is the wing's mass, the
implicit-function derivatives match re-solved equilibria, and the first-order route 3
matches finite differences of the exact route (re-solved equilibrium, re-linearised).
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from casflutter.api import build_model, euler_wing
from casflutter.case import load_case
from casflutter.stability.equilibrium import GRAVITY, solve_equilibrium
from casflutter.stability.routes import get_route

CASE = Path(__file__).resolve().parents[2] / "cases" / "transport_wing.yaml"
MICRO = (16, 6, 4, 1, 2)


def _case(**flight):
    # at 6 km, the altitude of the numbers in docs/validation.md (the case's is 7 km)
    flight = {"altitude_km": 6.0, **flight}
    case = load_case(CASE)
    return dataclasses.replace(case, aero=dataclasses.replace(case.aero, cache_dir=None),
                               flight=dataclasses.replace(case.flight, **flight))


def _model(case):
    return build_model(case, aero=lambda s: euler_wing(case.aero, s, level=MICRO))


@pytest.fixture(scope="module")
def model():
    return _model(_case())


@pytest.fixture(scope="module")
def eq(model):
    return solve_equilibrium(model)


def test_equilibrium_balances_aero_and_weight(model, eq):
    assert eq.converged, eq.summary()
    assert eq.fluid_history[-1] < 1e-12 and eq.structural_history[-1] < 1e-12
    K = model.structure.matrices(eq.theta)[0]
    scale = np.abs(eq.aero_force).max()
    assert np.abs(K @ eq.u - eq.aero_force - eq.weight_force).max() < 1e-10 * scale
    # the interface force is the model's own steady force at the deflected shape
    _, g = model.aero.static_residual(eq.steady.w0, eq.x_if, eq.mach)
    f_if = eq.dynamic_pressure * model.aero.semichord**2 * g
    np.testing.assert_allclose(model.system.transfer.T @ f_if, eq.aero_force, rtol=1e-12,
                               atol=1e-12 * scale)
    # lift up bends the tip up; the swept wing's bending washes the tip out (nose down)
    assert eq.lift > 0 and eq.tip_deflection > 0.01 and eq.tip_twist < 0
    assert "converged" in eq.summary()


def test_the_weight_unloads_the_wing(model, eq):
    """The weight (1 g) bends the wing down against the lift: weightless, the tip rises
    further; the weight load is the structure's own (tests/test_wingbox.py)."""
    W = np.asarray(model.structure.weight_function()(eq.theta)).ravel()
    np.testing.assert_allclose(eq.weight_force, -GRAVITY * W, rtol=1e-14)
    # the same model (grid, flow, operators) with the case's load factor set to 0
    weightless = dataclasses.replace(
        model, case=dataclasses.replace(model.case, flight=dataclasses.replace(
            model.case.flight, load_factor=0.0)))
    zero = solve_equilibrium(weightless)
    assert not np.any(zero.weight_force) and zero.tip_deflection > eq.tip_deflection


def test_a_stiff_box_converges_at_the_round_off_level_of_its_structure():
    """A box 4x stiffer in E and G: |K||u| is ~1e4 times the force it balances, so the
    structural residual cannot go below ~1e-12 (measured floor 1.2-1.9e-12); Newton
    stops at that round-off level instead of wandering there until its line search or
    the continuation gives up (it failed from the jig shape and needed 3 solves)."""
    case = _case()
    stiff = dataclasses.replace(case, structure=case.structure.with_parameters(
        {"E": 280.0e9, "G": 108.0e9}))
    model = _model(stiff)
    eq = solve_equilibrium(model, model.flight.with_parameter("altitude", 6.3))
    assert eq.converged and eq.message == "converged", eq.message
    assert eq.fluid_history[-1] < 1e-12 and eq.structural_history[-1] < 1e-10
    assert eq.n_iterations <= 12


def test_ift_derivatives_against_resolved_equilibria(model, eq):
    names = list(model.structure.names)
    for name in ("E", "rho"):
        k = names.index(name)
        h = 1e-4 * eq.theta[k]
        us = []
        for sgn in (1, -1):
            t = eq.theta.copy()
            t[k] += sgn * h
            us.append(solve_equilibrium(model, theta=t, start=eq).u)
        fd = (us[0] - us[1]) / (2 * h)
        scale = np.abs(fd).max()
        # E moves the shape through K, rho through the weight
        assert scale > 0
        np.testing.assert_allclose(eq.d_u_dtheta[:, k], fd, atol=1e-5 * scale)
    q, h = eq.dynamic_pressure, 1e-4 * eq.dynamic_pressure
    fd = (solve_equilibrium(model, dynamic_pressure=q + h, start=eq).u
          - solve_equilibrium(model, dynamic_pressure=q - h, start=eq).u) / (2 * h)
    np.testing.assert_allclose(eq.d_u_dq, fd, atol=1e-5 * np.abs(fd).max())


@pytest.fixture(scope="module")
def mean3(model):
    return get_route("3", model).mean_state(model, model.flight, mode=0)


def _first_order_against_exact(model, mean3, name):
    r3 = get_route("3", model)
    sens, info = r3.sensitivity(mean3)
    k = list(model.structure.names).index(name)
    h = 1e-4 * mean3.theta[k]
    lam = []
    for sgn in (1, -1):
        t = mean3.theta.copy()
        t[k] += sgn * h
        sol = r3.eigen(mean3, t)
        assert sol.success, sol.message
        lam.append(sol.eigenvalue_physical)
    fd = (lam[0] - lam[1]) / (2 * h)
    first = complex(sens.d_real[k], sens.d_imag[k])
    assert abs(first - fd) <= 1e-5 * abs(fd), (name, first, fd)
    return info["static_real"][k] / sens.d_real[k]


def test_first_order_route3_in_density_matches_the_exact_route(model, mean3):
    # the density moves the equilibrium through the weight only: a small but nonzero part
    # of d Re lam / d rho (0.3 % here; the founding study's large route-3 effect on the
    # density does not arise on this wing: docs/validation.md, transport wing)
    assert abs(_first_order_against_exact(model, mean3, "rho")) > 1e-3


@pytest.mark.slow
def test_first_order_route3_in_modulus_matches_the_exact_route(model, mean3):
    # E moves the equilibrium through K: a measurable part of the derivative
    assert abs(_first_order_against_exact(model, mean3, "E")) > 1e-2
