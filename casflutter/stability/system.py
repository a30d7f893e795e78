"""The coupled aeroelastic system in convective time (docs/theory.md, coupled system).

State ``w = [w_f, eta, eta']`` with eta the amplitudes of m mass-normalised modes. With
``Phi_if = T Phi`` (n_if, m), ``c = (L/U)^2 q L^2 = rho L^4 / 2`` and
``Mt = I - c Phi_if^T D2 Phi_if``::

    A_fs = [B0 Phi_if, B1 Phi_if]                 A_sf = [0; c Mt^-1 Phi_if^T C]
    A_ss = [[0, I], [Mt^-1 (-(L/U)^2 Omega^2 + c Phi_if^T D0 Phi_if),
                     Mt^-1 (-2 zeta Omega L/U + c Phi_if^T D1 Phi_if)]]

The Schur complement ``S(lam) = A_ss - A_sf (A_ff - lam I)^-1 A_fs`` equals
``A_ss - [0, 0; c Mt^-1 G0(lam), c Mt^-1 G1(lam)]`` with the small block
``G(lam) = Phi_if^T H(lam) blockdiag(Phi_if, Phi_if)`` and the interface resolvent
``H(lam) = C (A_ff - lam I)^-1 [B0, B1]`` (n_if, 2 n_if).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from casflutter.stability.schur import Resolvent

__all__ = ["ModalBlocks", "CoupledSystem", "assemble_sparse"]


@dataclass(frozen=True)
class ModalBlocks:
    """Flight-dependent small blocks for one modal basis (all dense, real)."""

    A_ss: np.ndarray          # (2m, 2m)
    coupling: np.ndarray      # (m, m) = c Mt^-1, multiplies G0, G1 in the eta'' rows
    phi_if: np.ndarray        # (n_if, m)
    c: float                  # rho L^4 / 2
    time_scale: float         # L / U (s)


def assemble_sparse(operators, blocks: ModalBlocks) -> sp.csc_matrix:
    """[[A_ff, A_fs], [A_sf, A_ss]] as a sparse matrix: the baseline for
    scipy.sparse.linalg.eigs shift-invert and checks on large fluid blocks."""
    ops, b = operators, blocks
    m = b.phi_if.shape[1]
    A_fs = sp.csr_matrix(np.hstack([np.asarray(ops.B0 @ b.phi_if),
                                    np.asarray(ops.B1 @ b.phi_if)]))
    A_sf = sp.vstack([sp.csr_matrix((m, ops.n_fluid)),
                      sp.csr_matrix(b.coupling @ np.asarray((ops.C.T @ b.phi_if).T))])
    return sp.bmat([[ops.A_ff, A_fs], [A_sf, sp.csr_matrix(b.A_ss)]], format="csc")


@dataclass
class CoupledSystem:
    """Aerodynamic operators + the structure's interface transfer T (n_if, ndof).

    The fluid block (A_ff, B0, B1, C) does not depend on the flight condition at fixed
    Mach; the structural rows carry it (through c and L/U).
    """

    operators: object
    transfer: sp.spmatrix
    backend: str = "auto"
    #: options of the "krylov" backend (:class:`casflutter.linalg.ShiftedSolver`), e.g.
    #: ``{"precond": "ilu0"}``; None: its defaults
    krylov: dict | None = None
    _resolvent: Resolvent | None = field(default=None, repr=False)

    def __post_init__(self):
        self.transfer = sp.csr_matrix(self.transfer)
        if self.transfer.shape[0] != self.operators.n_interface:
            raise ValueError(f"transfer has {self.transfer.shape[0]} rows but the aero "
                             f"interface has {self.operators.n_interface} DOFs")

    @property
    def resolvent(self) -> Resolvent:
        if self._resolvent is None:
            self._resolvent = Resolvent(self.operators, backend=self.backend,
                                        krylov=self.krylov)
        return self._resolvent

    @property
    def ref_length(self) -> float:
        return self.operators.ref_length

    def blocks(self, omega, phi, damping, flight) -> ModalBlocks:
        """Structural-row blocks for modes (omega (m,), phi (ndof, m)) at a flight condition."""
        ops = self.operators
        L = ops.ref_length
        tl = L / flight.speed
        c = 0.5 * flight.density * L**4
        phi_if = np.asarray(self.transfer @ phi)
        m = phi_if.shape[1]
        project = lambda D: phi_if.T @ (D @ phi_if)
        Mt = np.eye(m) - c * project(ops.D2)
        Mt_inv = np.linalg.inv(Mt)
        omega = np.asarray(omega, float)
        damping = np.broadcast_to(np.asarray(damping, float), omega.shape)
        K_eff = Mt_inv @ (-np.diag((tl * omega) ** 2) + c * project(ops.D0))
        C_eff = Mt_inv @ (-np.diag(2 * damping * omega * tl) + c * project(ops.D1))
        A_ss = np.block([[np.zeros((m, m)), np.eye(m)], [K_eff, C_eff]])
        return ModalBlocks(A_ss=A_ss, coupling=c * Mt_inv, phi_if=phi_if, c=c, time_scale=tl)

    def full_matrix(self, omega, phi, damping, flight) -> np.ndarray:
        """The assembled coupled Jacobian (dense; small problems and tests only)."""
        ops = self.operators
        b = self.blocks(omega, phi, damping, flight)
        m = b.phi_if.shape[1]
        A_fs = np.hstack([ops.B0 @ b.phi_if, ops.B1 @ b.phi_if])
        A_sf = np.vstack([np.zeros((m, ops.n_fluid)),
                          b.coupling @ (b.phi_if.T @ ops.C.toarray())])
        return np.block([[ops.A_ff.toarray(), A_fs], [A_sf, b.A_ss]])

    def full_sparse(self, blocks: ModalBlocks) -> sp.csc_matrix:
        """The assembled coupled Jacobian for ``blocks`` as a sparse matrix."""
        return assemble_sparse(self.operators, blocks)

    def schur_from_G(self, blocks: ModalBlocks, G) -> np.ndarray:
        """S = A_ss - [0, 0; c Mt^-1 G0, c Mt^-1 G1] from G (m, 2m) (complex)."""
        m = blocks.phi_if.shape[1]
        S = blocks.A_ss.astype(complex)
        S[m:, :] -= blocks.coupling @ G
        return S

    def project(self, blocks: ModalBlocks, H) -> np.ndarray:
        """G = Phi_if^T H blockdiag(Phi_if, Phi_if) for H (n_if, 2 n_if) -> (m, 2m)."""
        n_if = blocks.phi_if.shape[0]
        left = blocks.phi_if.T @ H
        return np.hstack([left[:, :n_if] @ blocks.phi_if, left[:, n_if:] @ blocks.phi_if])

    def eigen_residual(self, lam: complex, blocks: ModalBlocks, p, *,
                       anchor: complex | None = None) -> np.ndarray:
        """S(lam) p - lam p (2m,) by the exact resolvent with one solve: only the vector
        (A_ff - lam I)^-1 A_fs p is needed, not the 2m columns of S (the check of a
        series solution). With ``anchor`` that vector is solved without an LU at lam
        (:meth:`Resolvent.solve_near`, preconditioned by the anchor's LU)."""
        ops = self.operators
        m = blocks.phi_if.shape[1]
        p = np.asarray(p, complex)
        a_fs_p = ops.B0 @ (blocks.phi_if @ p[:m]) + ops.B1 @ (blocks.phi_if @ p[m:])
        w = (self.resolvent.solver.solve(lam, a_fs_p) if anchor is None
             else self.resolvent.solve_near(lam, a_fs_p, anchor))
        out = blocks.A_ss @ p - lam * p
        out[m:] -= blocks.coupling @ (blocks.phi_if.T @ (ops.C @ w))
        return out

    def schur(self, lam: complex, blocks: ModalBlocks, *, derivative: bool = False):
        """S(lam) (2m, 2m) by the exact resolvent; with ``derivative`` also dS/dlam.

        Uses the interface resolvent H (2 n_if solves, reusable for any modes) when the
        interface is small, else the projected block G (2m + m solves).
        """
        m = blocks.phi_if.shape[1]
        if self.operators.n_interface <= m:
            H = self.resolvent.interface(lam)
            S = self.schur_from_G(blocks, self.project(blocks, H))
            if not derivative:
                return S
            dG = self.project(blocks, self.resolvent.interface_derivative(lam))
        else:
            out = self.resolvent.projected(lam, blocks.phi_if, derivative=derivative)
            if not derivative:
                return self.schur_from_G(blocks, out)
            G, dG = out
            S = self.schur_from_G(blocks, G)
        dS = np.zeros_like(S)
        dS[m:, :] = -blocks.coupling @ dG
        return S, dS
