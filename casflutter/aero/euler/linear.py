"""Linearised Euler operators for a pitch-plunge aerofoil in the AeroModel form.

With the semi-discrete system ``d(V w)/dt* + R(w, X, Xdot) = 0`` (nondimensional time
``t* = t a_inf / c``), grid ``X = X(q)``, ``q = S_q x_if = (h / (2b), alpha)`` and convective
time ``tau = t U / b`` (so ``d/dt* = 2M d/dtau``), perturbing about a steady ``w0`` at ``q0``::

    w'    = A_ff w + B0 x_if + B1 x_if'
    A_ff  = -(1/2M) V^-1 dR/dw
    B0    = -(1/2M) V^-1 dR/dX X_q S_q
    B1    = -V^-1 (dR/dXdot X_q + w0 (dV/dX X_q)) S_q          (GCL-consistent)
    f_if  = q_inf b^2 (C w + D0 x_if + D1 x_if')
    C     = G dF*/dw,  D0 = G dF*/dX X_q S_q,  D1 = 2M G dF*/dXdot X_q S_q

With the far-field vortex correction the circulation is held at its steady value: the
vortex models the steady far field of the lifting aerofoil, and the unsteady waves leave
through the characteristic boundary condition.

``F* = (F_h, M)`` the nondimensional wall force along e_h and nose-up moment about the
(moving) elastic axis, ``G = diag(4 / (M^2 b), 8 / M^2)`` (from rho a^2 = 2 q / M^2, chord
2b). ``w`` is the perturbation of the nondimensional conserved state (rho/rho_inf, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from casflutter.aero.euler.fv import EulerFV
from casflutter.aero.euler.motion import PitchPlungeMotion

__all__ = ["LinearisedEuler", "fluid_operators", "linearise"]


@dataclass(frozen=True)
class LinearisedEuler:
    """Operators of the module docstring (shapes: A_ff (n, n) CSC; B0, B1 (n, 2);
    C (2, n); D0, D1 (2, 2)); ``semichord`` b in m; ``mach``."""

    A_ff: sp.csc_matrix
    B0: np.ndarray
    B1: np.ndarray
    C: sp.csr_matrix
    D0: np.ndarray
    D1: np.ndarray
    semichord: float
    mach: float
    #: -(1/2M) V^-1 dR1/dw of the first-order scheme (only when asked: the Krylov
    #: backend's preconditioner)
    A_ff_approx: sp.csc_matrix | None = None


def fluid_operators(fv, w0, mach: float, alpha_deg: float, X, Xq, Sq, *,
                    circulation: float = 0.0, approx: bool = False,
                    antisymmetric: bool = False):
    """``(A_ff, A_ff_approx or None, B0, B1)`` of the module docstring for any
    :class:`~casflutter.aero.euler.fv.FiniteVolume` (2D or 3D): node directions ``Xq``
    (dX/dq_k, shaped like ``X``), ``Sq`` (n_q, n_if) scaling the interface to q.
    ``antisymmetric``: perturbations anti-mirrored at the symmetry plane (3D half wing
    under antisymmetric motion; the motion must leave the plane in place, so B0 and B1 are
    those of the symmetric half model)."""
    w0 = np.asarray(w0, dtype=float).reshape(fv.n_cells, fv.nv)
    vinv = 1.0 / np.repeat(fv.volumes(X), fv.nv)
    Rw = fv.jacobian(w0, mach, alpha_deg, X, circulation=circulation,
                     antisymmetric=antisymmetric)
    A = -(0.5 / mach) * sp.diags(vinv) @ Rw
    A1 = None
    if approx:
        A1 = sp.csc_matrix(-(0.5 / mach) * sp.diags(vinv) @ fv.jacobian(
            w0, mach, alpha_deg, X, order=1, circulation=circulation,
            antisymmetric=antisymmetric))
    dRx, dRv = fv.geometric_derivatives(w0, mach, alpha_deg, X, Xq, Xq,
                                        circulation=circulation)
    dV = np.stack([(w0 * fv.volumes_derivative(X, d)[:, None]).ravel() for d in Xq], 1)
    B0 = -(0.5 / mach) * vinv[:, None] * dRx @ Sq
    B1 = -vinv[:, None] * (dRv + dV) @ Sq
    return sp.csc_matrix(A), A1, B0, B1


def linearise(fv: EulerFV, w0, mach: float, alpha_deg: float, motion: PitchPlungeMotion,
              q0=(0.0, 0.0), semichord: float = 1.0, circulation: float = 0.0,
              approx: bool = False) -> LinearisedEuler:
    """Exact linearisation about the steady state ``w0`` (n_cells, 4) at ``q0``, at the fixed
    far-field vortex ``circulation`` of that state; ``approx``: also the first-order
    A_ff (preconditioner of the Krylov backend)."""
    q0 = np.asarray(q0, dtype=float)
    b = float(semichord)
    X = motion.positions(q0)
    Xq = motion.directions(q0)
    Sq = np.diag([1.0 / (2.0 * b), 1.0])
    G = np.diag([4.0 / (mach**2 * b), 8.0 / mach**2])
    w0 = np.asarray(w0, dtype=float).reshape(fv.n_cells, 4)
    A, A1, B0, B1 = fluid_operators(fv, w0, mach, alpha_deg, X, Xq, Sq,
                                    circulation=circulation, approx=approx)
    Cw, DX, DXd = fv.force_derivatives(w0, mach, alpha_deg, X, motion.pivot(q0), motion.e_h,
                                       Xq, Xq, [motion.e_h, np.zeros(2)])
    return LinearisedEuler(A_ff=A, B0=B0, B1=B1, C=sp.csr_matrix(G @ Cw),
                           D0=G @ DX @ Sq, D1=2.0 * mach * G @ DXd @ Sq, semichord=b,
                           mach=mach, A_ff_approx=A1)
