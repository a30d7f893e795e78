"""The 3D Euler wing as an AeroModel: grid motion, operators B0, B1, C, D0, D1 against
finite differences of the nonlinear residual and generalised forces (tiny grid)."""

import numpy as np
import pytest

from casflutter.aero.euler.fv import prim_to_cons
from casflutter.aero.euler.wing import EulerWing

M = 0.6


@pytest.fixture(scope="module")
def wing():
    # Goland-like: 6.096 m semispan, 1.8288 m chord, elastic axis 33 %; a 2 deg free-stream
    # angle and a tip twist so nothing is symmetric
    return EulerWing(6.096, 1.8288, 0.33, level="tiny", alpha_deg=2.0, twist_tip_deg=-1.0)


def _state(wing, seed=0):
    """A wavy state: the linearisation formulas hold about any state, not only steady."""
    rng = np.random.default_rng(seed)
    fv = wing.fv
    P = np.tile(fv.freestream_primitives(M, wing.alpha_deg), (fv.n_cells, 1))
    xc = fv.grid.cell_centres().reshape(-1, 3, order="F")
    P[:, 0] *= 1 + 0.02 * np.sin(xc @ rng.standard_normal(3))
    P[:, 4] *= 1 + 0.02 * np.cos(xc @ rng.standard_normal(3))
    P[:, 3] += 0.02 * np.sin(xc @ rng.standard_normal(3))
    return prim_to_cons(P)


def test_motion_is_rigid_sections_and_keeps_cuts_closed(wing):
    mo, g = wing.motion, wing.grid
    q = np.random.default_rng(1).standard_normal(mo.n_q) * 1e-2
    X = mo.positions(q)
    D = X - g.nodes
    # the root plane stays a plane, nodes keep their y, the periodic copy and slit stay shut
    assert np.abs(D[..., 1]).max() == 0.0
    assert np.array_equal(X[0], X[-1])
    kc = g.k_cap
    nic = g.cell_shape[0]
    assert np.array_equal(D[1:nic, 0, kc:], D[nic - 1:0:-1, 0, kc:])
    # a wall node of station s moves as the section's rigid (linearised) motion
    s = 3
    h, a = q[2 * s], q[2 * s + 1]
    p = mo.axis_points[s]
    foot = g.nodes[:, 0, s]
    np.testing.assert_allclose(D[:, 0, s, 2], h - a * (foot[:, 0] - p[0]), atol=1e-15)
    np.testing.assert_allclose(D[:, 0, s, 0], a * (foot[:, 2] - p[2]), atol=1e-15)
    # the far field does not move
    assert np.abs(D[:, -1]).max() == 0.0 and np.abs(D[:, :, -1]).max() == 0.0


def _rhs(wing, w0, x, xdot, q0):
    fv, mo = wing.fv, wing.motion
    Sq = wing._sq
    q, qd = q0 + Sq * x, 2 * M * Sq * xdot
    X = mo.positions(q)
    Xd = mo.velocities(q, qd)
    R = fv.residual(w0, M, wing.alpha_deg, X, Xd) + w0 * fv.volumes_derivative(X, Xd)[:, None]
    return (-(0.5 / M) * R / fv.volumes(mo.positions(q0))[:, None]).ravel()


def _forces(wing, w, x, xdot, q0):
    Sq = wing._sq
    q, qd = q0 + Sq * x, 2 * M * Sq * xdot
    X = wing.motion.positions(q)
    Xd = wing.motion.velocities(q, qd)
    return wing._G(M) * wing.fv.generalised_forces(w, M, wing.alpha_deg, X, Xd,
                                                    wing._phi_faces)


def test_operators_against_finite_differences(wing):
    from casflutter.aero.base import SteadyState

    w0 = _state(wing)
    n_if = wing.interface.size
    x0 = np.random.default_rng(2).standard_normal(n_if) * 1e-3
    steady = SteadyState(mach=M, x_if0=x0, w0=w0.ravel())
    ops = wing.operators(steady)
    q0 = wing._q(x0)
    rng = np.random.default_rng(3)
    z = np.zeros(n_if)
    for _ in range(2):
        v = rng.standard_normal(n_if) * np.tile([0.1, 0.02], n_if // 2)
        for h, mat, args in ((1e-5, ops.B0, lambda t: (x0 * 0 + t * v, z)),
                             (1e-5, ops.B1, lambda t: (z, t * v))):
            fd = (_rhs(wing, w0, *args(h), q0) - _rhs(wing, w0, *args(-h), q0)) / (2 * h)
            got = mat @ v
            assert np.abs(got - fd).max() <= 1e-6 * np.abs(fd).max()
        for h, mat, args in ((1e-5, ops.D0, lambda t: (t * v, z)),
                             (1e-5, ops.D1, lambda t: (z, t * v))):
            fd = (_forces(wing, w0, *args(h), q0) - _forces(wing, w0, *args(-h), q0)) / (2 * h)
            assert np.abs(mat @ v - fd).max() <= 1e-6 * np.abs(fd).max()
    dw = rng.standard_normal(w0.size)
    h = 1e-6
    fd = (_forces(wing, w0 + h * dw.reshape(w0.shape), z, z, q0)
          - _forces(wing, w0 - h * dw.reshape(w0.shape), z, z, q0)) / (2 * h)
    assert np.abs(ops.C @ dw - fd).max() <= 1e-6 * np.abs(fd).max()
    # the fluid Jacobian is the residual's (a smaller step: the limiter's epsilon)
    h = 1e-7
    fd = (_rhs(wing, w0 + h * dw.reshape(w0.shape), z, z, q0)
          - _rhs(wing, w0 - h * dw.reshape(w0.shape), z, z, q0)) / (2 * h)
    assert np.abs(ops.A_ff @ dw - fd).max() <= 1e-6 * np.abs(fd).max()


def test_uniform_pressure_does_no_virtual_work(wing):
    """At rest at free-stream pressure the generalised forces and their geometric
    derivatives vanish: the loads are gauge, so the second-order volume change of the
    linear "rotations" adds no spurious stiffness (with absolute pressure D0 on the pitch
    DOFs was 2 p_inf V)."""
    fv = wing.fv
    P = np.tile([1.0, 0.0, 0.0, 0.0, 1.0 / 1.4], (fv.n_cells, 1))
    w = prim_to_cons(P)
    Xq = wing.motion.directions()
    g = fv.generalised_forces(w, M, wing.alpha_deg, fv.X0, None, wing._phi_faces)
    _, DX, _ = fv.generalised_force_derivatives(w, M, wing.alpha_deg, fv.X0,
                                                wing._phi_faces, Xq, Xq)
    assert np.abs(g).max() < 1e-14 and np.abs(DX).max() < 1e-13


def test_pitch_moment_is_the_moment_about_the_elastic_axis(wing):
    """Sum of the pitch generalised forces = the wall moment about the elastic axis."""
    w = _state(wing, 4)
    fv = wing.fv
    g = fv.generalised_forces(w, M, wing.alpha_deg, fv.X0, None, wing._phi_faces)
    # the tip twist moves the axis off z = 0 only at second order; root axis point
    f = fv.forces(w, M, wing.alpha_deg, pivot=wing.motion.axis_points[0])
    assert g[0::2].sum() == pytest.approx(f.force[2], rel=1e-12)
    assert g[1::2].sum() == pytest.approx(f.moment[1], rel=1e-3)


def test_antisymmetric_wing_changes_only_the_fluid_rows_at_the_root_plane(wing):
    """The anti-mirrored perturbation touches A_ff in the two cell layers next to the
    symmetry plane and nothing else (the root section does not move); route 3 is refused."""
    from casflutter.aero.base import SteadyState

    anti = EulerWing(6.096, 1.8288, 0.33, level="tiny", alpha_deg=2.0, twist_tip_deg=-1.0,
                     symmetry="antisymmetric")
    assert wing.supports_route3 and not anti.supports_route3
    steady = SteadyState(mach=M, x_if0=np.zeros(wing.interface.size),
                         w0=_state(wing).ravel())
    sym, asym = wing.operators(steady), anti.operators(steady)
    for name in ("B0", "B1", "C", "D0", "D1"):
        assert abs(getattr(sym, name) - getattr(asym, name)).max() == 0.0, name
    diff = abs(sym.A_ff - asym.A_ff).tocoo()
    rows = np.unique(diff.row[diff.data > 1e-12 * abs(sym.A_ff).max()]) // 5
    k = np.unravel_index(rows, wing.fv.cell_shape, order="F")[2]
    assert rows.size > 0 and set(np.unique(k)) == {0, 1}
    with pytest.raises(Exception, match="symmetry"):
        EulerWing(6.096, 1.8288, 0.33, level="tiny", symmetry="mirror")
