"""The Goland wing on the 3D Euler model through the case file and the API: the Schur
eigenpair is an eigenpair of the assembled coupled Jacobian.

The case is built through ``build_model`` with the aero section replaced by a grid smaller
than "tiny" (16 x 6 x 9 cells), so the direct solver keeps this test to seconds; the
tiny and coarse grids are exercised by the benchmark and the study."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from casflutter import api
from casflutter.aero.euler.wing import EulerWing
from casflutter.case import load_case
from casflutter.stability.eigen import solve_eigen

CASE = Path(__file__).resolve().parents[2] / "cases" / "goland_euler.yaml"


@pytest.fixture(scope="module")
def model():
    case = load_case(CASE)
    aero = dataclasses.replace(case.aero, backend="auto", cache_dir=None)
    flight = dataclasses.replace(case.flight, altitude_km=2.0)
    case = dataclasses.replace(case, aero=aero, flight=flight)
    build = api.build_aero

    def small_grid(spec, structural):
        wing = build(spec, structural)
        assert isinstance(wing, EulerWing)       # the case's own planform and settings
        return EulerWing(structural.semispan, structural.chord, wing.ea_fraction,
                         level=(16, 6, 4, 2, 3), backend="auto")

    api.build_aero = small_grid
    try:
        return api.build_model(case)
    finally:
        api.build_aero = build


def test_steady_state_and_interface(model):
    aero = model.aero
    assert aero.interface.size == 2 * (aero.grid.k_tip + 1)
    # a symmetric section at zero incidence: no lift
    steady = aero.steady(model.flight)
    assert steady.converged and abs(steady.info["cl"]) < 1e-8


@pytest.mark.parametrize("mode", [0, 1])
def test_schur_eigenpair_is_an_eigenpair_of_the_full_matrix(model, mode):
    b, system, flight = model.basis, model.system, model.flight
    blocks = system.blocks(b.omega, b.phi, b.damping, flight)
    L_over_U = system.ref_length / flight.speed
    lam0 = 1j * b.omega[mode] * L_over_U
    p0 = np.zeros(2 * b.n_modes, complex)
    p0[mode], p0[b.n_modes + mode] = 1.0, lam0
    sol = solve_eigen(system, blocks, lam0, p0, fluid=True)
    assert sol.success
    full = system.full_sparse(blocks)
    x = np.concatenate([sol.fluid_vector, sol.eigenvector])
    r = full @ x - sol.eigenvalue * x
    assert np.linalg.norm(r) <= 1e-9 * abs(sol.eigenvalue) * np.linalg.norm(x)
    # the two modes are distinct eigenvalues (bending and torsion approach each other
    # near flutter, so their frequencies are not close to the in-vacuo ones here)
    assert abs(sol.eigenvalue - lam0) < 0.5 * abs(lam0)
