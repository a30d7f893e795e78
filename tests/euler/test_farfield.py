"""The far-field boundary state: the sharp inflow/outflow switch and its C1 blend.

On a 3D wing grid the spanwise side of the far field runs along the free stream, so the
boundary-normal velocity there is a perturbation and the sharp switch picks the interior's
or the free stream's entropy and tangential velocity by its sign: a jump in the residual
that a Newton solve to 1e-12 cannot cross (the transport wing's static equilibrium stalled
at 6 km on the tiny grid). ``SchemeOptions.farfield_blend`` makes the choice C1.
"""

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casflutter.aero.euler.flux import riemann_farfield

GAMMA = 1.4
# free stream with a_inf = 1 in the x-z plane; the face normal is spanwise (outward +y)
PINF = [1.0, 0.84, 0.0, 0.015, 1.0 / GAMMA]
NORMAL = [0.0, 1.0, 0.0]


def boundary_state(blend):
    P = ca.SX.sym("P", 5)
    W = ca.vertcat(*riemann_farfield([P[k] for k in range(5)], PINF, NORMAL, 0.0, GAMMA,
                                     blend))
    return ca.Function("wb", [P], [W]), ca.Function("dwb", [P], [ca.jacobian(W, P)])


def interior(v):
    """An interior state off the free stream (density, u, pressure) with normal velocity v."""
    return np.array([1.0002, 0.8398, v, 0.0151, 1.0001 / GAMMA])


def test_sharp_switch_jumps_and_blend_is_continuous():
    sharp, _ = boundary_state(0.0)
    blend, _ = boundary_state(1e-3)
    # the normal velocity at which the boundary's u_n crosses zero for this interior state
    # (R+ = u_n + 2a/(g-1) from inside, R- from the free stream)
    a_i = np.sqrt(GAMMA * interior(0.0)[4] / interior(0.0)[0])
    v0 = -2.0 * (a_i - 1.0) / (GAMMA - 1.0)
    def change(f, h):
        return np.abs(np.asarray(f(interior(v0 + h)) - f(interior(v0 - h)))).max()

    jump = change(sharp, 1e-9)
    assert jump > 1e-4              # the tangential velocity and entropy of either side
    assert change(sharp, 5e-10) == pytest.approx(jump, rel=1e-3)
    # the blend changes in proportion to the step: continuous (and C1, next test)
    step = change(blend, 1e-9)
    assert step < 1e-4 * jump
    assert change(blend, 5e-10) == pytest.approx(0.5 * step, rel=1e-2)
    # beyond the blend's half-width (|u_n| >= 1e-3 a_inf) both are the same state
    for v in (v0 + 3e-3, v0 - 3e-3):
        assert np.array_equal(np.asarray(sharp(interior(v))), np.asarray(blend(interior(v))))


def test_blend_jacobian_matches_finite_differences_inside_the_blend():
    f, df = boundary_state(1e-3)
    a_i = np.sqrt(GAMMA * interior(0.0)[4] / interior(0.0)[0])
    v0 = -2.0 * (a_i - 1.0) / (GAMMA - 1.0)
    x = interior(v0 + 4e-4)
    J = np.asarray(df(x))
    h = 1e-7
    fd = np.column_stack([(np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))).ravel()
                          / (2 * h) for e in np.eye(5)])
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("blend", [0.0, 1e-3])
def test_blend_option_enters_the_scheme_key_only_when_set(blend):
    from casflutter.aero.euler.flux import SchemeOptions

    key = SchemeOptions(farfield_blend=blend).key()
    assert (len(key) == 6) == bool(blend)
    assert SchemeOptions(*key) == SchemeOptions(farfield_blend=blend)


def test_transport_wing_equilibrium_with_the_blend():
    """Micro grid: with the blend the equilibrium still converges to 1e-12, and moves the
    lift by little against the sharp switch (the side boundary is 20 chords out)."""
    from casflutter.api import build_model, euler_wing
    from casflutter.case import load_case
    from casflutter.stability.equilibrium import solve_equilibrium

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "transport_wing.yaml")
    lifts = []
    for blend in (0.0, 1e-3):
        aero = dataclasses.replace(case.aero, cache_dir=None, farfield_blend=blend)
        c = dataclasses.replace(case, aero=aero)
        model = build_model(c, aero=lambda s, a=aero: euler_wing(a, s, level=(16, 6, 4, 1, 2)))
        assert model.aero.fv.opts.farfield_blend == blend
        eq = solve_equilibrium(model)
        assert eq.converged, eq.summary()
        lifts.append(eq.lift)
    assert lifts[0] != lifts[1]
    assert abs(lifts[1] - lifts[0]) <= 1e-4 * abs(lifts[0])
