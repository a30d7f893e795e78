"""The 3D finite-volume operator on a tiny O-H wing grid: topology, geometry, discrete GCL,
exact Jacobians and geometric derivatives against finite differences of the residual."""

import numpy as np
import pytest

from casflutter.aero.euler.fv import cons_to_prim, prim_to_cons
from casflutter.aero.euler.fv3d import EulerFV3D
from casflutter.aero.euler.wing_grid import WingPlanform, make_wing_grid

MACH, ALPHA = 0.6, 2.0


@pytest.fixture(scope="module")
def fv():
    # swept, tapered, twisted: no symmetry hides a wrong index map
    plan = WingPlanform(semi_span=2.0, taper=0.6, sweep_le_deg=20.0, twist_tip_deg=-2.0)
    return EulerFV3D(make_wing_grid(plan, "naca0012", level="tiny"))


def _wavy_state(fv, seed=0, amp=0.03):
    """Free stream with smooth waves and cell noise: the limiter sees extrema everywhere."""
    rng = np.random.default_rng(seed)
    P = np.tile(fv.freestream_primitives(MACH, ALPHA), (fv.n_cells, 1))
    xc = fv.grid.cell_centres().reshape(-1, 3, order="F")
    for k in range(5):
        P[:, k] *= 1 + amp * np.sin(xc @ rng.standard_normal(3)) * (1 if k != 2 else 0)
    P[:, 2] += amp * np.cos(xc @ rng.standard_normal(3))
    P *= 1 + 1e-3 * rng.standard_normal(P.shape)
    return prim_to_cons(P)


def _smooth_motion(fv, seed, amp=1e-2):
    """Smooth displacement field vanishing at the far field, keeping cut copies equal."""
    rng = np.random.default_rng(seed)
    X0 = fv.X0
    r = np.linalg.norm(X0 - X0.mean(axis=(0, 1, 2)), axis=-1)
    D = np.zeros_like(X0)
    for c in range(3):
        D[..., c] = np.sin(X0 @ rng.standard_normal(3)) * np.exp(-r / 3.0)
    return amp * D


def test_closed_cells_and_volumes(fv):
    S, _ = fv.geometry()
    # every cell's outward face vectors sum to zero, through cuts, slit and boundaries
    assert np.abs(fv.scatter @ S).max() < 1e-12
    assert np.allclose(fv.volumes(), fv.grid.cell_volumes().ravel(order="F"), rtol=0,
                       atol=1e-15)
    assert fv.volumes().min() > 0
    # each kind sees only the cells the patches name: all cells reached
    touched = np.zeros(fv.n_cells, bool)
    for fs in fv.sets.values():
        touched[fs.left[fs.left >= 0]] = touched[fs.right[fs.right >= 0]] = True
    assert touched.all()


@pytest.mark.parametrize("seed", [0, 1])
def test_discrete_gcl(fv, seed):
    """sum_faces vS = dV/dt exactly, so uniform flow on a moving grid stays uniform."""
    D = _smooth_motion(fv, seed)
    X = fv.X0 + D
    Xd = _smooth_motion(fv, seed + 10, amp=0.1)
    _, vS = fv.geometry(X, Xd)
    dVdt = fv.volumes_derivative(X, Xd)
    assert np.abs(fv.scatter @ vS - dVdt).max() < 1e-10 * np.abs(dVdt).max()
    # V is cubic along Xd: the 5-point derivative is exact for it
    V = {s: fv.volumes(X + s * Xd) for s in (-2, -1, 1, 2)}
    exact = (8 * (V[1] - V[-1]) - (V[2] - V[-2])) / 12
    assert np.abs(exact - dVdt).max() < 1e-10 * np.abs(dVdt).max()
    w = fv.uniform_state(MACH, ALPHA)
    R = fv.residual(w, MACH, ALPHA, X, Xd) + dVdt[:, None] * w
    Rc = R.reshape(fv.cell_shape + (5,), order="F")
    # rows j < 2 and the symmetry layers k < 2 see mirror ghosts: uniform flow is no
    # solution at a wall (the symmetry plane moves here too)
    assert np.abs(Rc[:, 2:, 2:]).max() < 1e-11


def _directional_fd(f, x, v, h=1e-6):
    return (f(x + h * v) - f(x - h * v)) / (2 * h)


@pytest.mark.parametrize("order", [2, 1])
def test_exact_jacobian(fv, order):
    w = _wavy_state(fv)
    P = cons_to_prim(w)
    assert P[:, 0].min() > 0.8
    rng = np.random.default_rng(5)
    X = fv.X0 + _smooth_motion(fv, 3)
    Xd = _smooth_motion(fv, 4, amp=0.05)
    A = fv.jacobian(w, MACH, ALPHA, X, Xd, order=order)
    for _ in range(6):
        v = rng.standard_normal(fv.n) * np.tile([1, 0.5, 0.5, 0.5, 2], fv.n_cells)
        fd = _directional_fd(lambda x: fv.residual(x, MACH, ALPHA, X, Xd, order=order).ravel(),
                             w.ravel(), v, h=1e-7)
        # the 2D test's tolerance: the van Albada epsilon and the C1 entropy-fix switch
        # bound the central difference's accuracy, not the Jacobian's
        assert np.abs(A @ v - fd).max() <= 1e-6 * np.abs(fd).max()


def test_geometric_derivatives(fv):
    w = _wavy_state(fv, 1)
    X = fv.X0 + _smooth_motion(fv, 6)
    Xd = _smooth_motion(fv, 7, amp=0.05)
    dX = [_smooth_motion(fv, 8, amp=1.0), _smooth_motion(fv, 9, amp=1.0)]
    dXd = [_smooth_motion(fv, 11, amp=1.0), _smooth_motion(fv, 12, amp=1.0)]
    RX, RV = fv.geometric_derivatives(w, MACH, ALPHA, X, dX, dXd, Xd=Xd)
    for k in range(2):
        fx = _directional_fd(lambda s: fv.residual(w, MACH, ALPHA, X + s * dX[k], Xd).ravel(),
                             0.0, 1.0, h=1e-6)
        fvv = _directional_fd(lambda s: fv.residual(w, MACH, ALPHA, X, Xd + s * dXd[k]).ravel(),
                              0.0, 1.0, h=1e-6)
        assert np.abs(RX[:, k] - fx).max() <= 1e-6 * np.abs(fx).max()
        assert np.abs(RV[:, k] - fvv).max() <= 1e-6 * np.abs(fvv).max()
