"""Sparse normal modes and their parameter derivatives for large affine structures (plates).

:class:`~casflutter.structure.modes.ModeMap` differentiates the modes through a CasADi
rootfinder on all m (n + 1) unknowns: general, any order, but for a 2000-DOF plate it
takes tens of seconds (docs/validation.md, plates). Here the first derivatives come
from the same equations solved directly with sparse algebra (Nelson's bordered form):
with lambda = omega^2, dK = sum_t c_t'(theta) A_t and dM likewise,

    d lambda = phi^T (dK - lambda dM) phi
    [K - lambda M, M phi; phi^T M, 0] [d phi; 0] = [-(dK - lambda dM) phi + d lambda M phi;
                                                    -phi^T dM phi / 2]

one sparse LU per mode, every parameter a right-hand side. Distinct eigenvalues only.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from casflutter.errors import NonPhysicalError
from casflutter.results import Result

__all__ = ["ModeDerivatives", "sparse_matrices", "sparse_modes", "mode_derivatives"]


@dataclass(frozen=True)
class ModeDerivatives(Result):
    """Modes and first derivatives at one parameter point.

    omega (m,) rad/s; phi (n, m) mass-normalised; names (p,) of the parameters;
    domega (m, p) rad/s per unit parameter; dphi (n, m, p).
    """

    omega: np.ndarray
    phi: np.ndarray
    names: tuple
    domega: np.ndarray
    dphi: np.ndarray
    theta: np.ndarray   # (p,) values of the named parameters

    def summary(self) -> str:
        """Frequencies and the logarithmic sensitivities d f / d ln(theta_k) in Hz."""
        lines = [" mode    f [Hz]   d f / d ln(parameter) [Hz]"]
        lines += [f"   {k + 1}: {n}" for k, n in enumerate(self.names)]
        for j, w in enumerate(self.omega):
            row = " ".join(f"{v:10.4g}" for v in self.domega[j] * self.theta / (2 * np.pi))
            lines.append(f" {j + 1:4d}  {w / (2 * np.pi):9.4f}  {row}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"omega": self.omega.tolist(), "names": list(self.names),
                "domega": self.domega.tolist()}


def _coefficients(terms, names_all, theta):
    """Values (t,) and gradients (t, p) of the terms' coefficients at packed theta."""
    sym = ca.SX.sym("theta", len(names_all))
    named = {n: sym[i] for i, n in enumerate(names_all)}
    c = ca.vertcat(*[ca.SX(t.coefficient(named)) for t in terms])
    f = ca.Function("c", [sym], [c, ca.jacobian(c, sym)])
    value, grad = f(theta)
    return np.asarray(value).ravel(), np.asarray(grad)


def sparse_matrices(structure, theta=None):
    """(K, M) sparse CSC (n, n) of a ParametricStructure at packed ``theta``."""
    theta = structure.pack() if theta is None else np.asarray(theta, float)
    named = structure.unpack(theta)
    K = sum(float(t.coefficient(named)) * t.matrix for t in structure.stiffness_terms)
    M = sum(float(t.coefficient(named)) * t.matrix for t in structure.mass_terms)
    return sp.csc_matrix(K), sp.csc_matrix(M)


def sparse_modes(structure, theta=None, n_modes: int = 6):
    """Lowest ``n_modes`` (omega (m,), phi (n, m)) by shift-invert Lanczos about 0.

    Mass-normalised, the largest component of each mode positive (as ``normal_modes``).
    Needs a restrained structure (K non-singular).
    """
    K, M = sparse_matrices(structure, theta)
    lam, vec = spla.eigsh(K, n_modes, M, sigma=0.0, which="LM", tol=1e-13)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    if np.any(lam <= 0):
        raise NonPhysicalError(f"non-positive eigenvalue {lam.min():.3g} (omega^2)")
    vec = vec / np.sqrt(np.einsum("im,im->m", vec, M @ vec))
    vec = vec * np.sign(vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])])
    return np.sqrt(lam), vec


def mode_derivatives(structure, theta=None, n_modes: int = 6, *, names=None,
                     phi=None, omega=None) -> ModeDerivatives:
    """d omega / d theta and d phi / d theta of the lowest modes (module doc).

    ``names``: parameters to differentiate by (default all); ``omega, phi``: modes to use
    (default :func:`sparse_modes`), e.g. a reference-matched ModalBasis's.
    """
    theta = structure.pack() if theta is None else np.asarray(theta, float)
    names = tuple(structure.names if names is None else names)
    cols = [structure.index(n) for n in names]
    if phi is None:
        omega, phi = sparse_modes(structure, theta, n_modes)
    omega, phi = np.asarray(omega, float), np.asarray(phi, float)
    K, M = sparse_matrices(structure, theta)
    _, gk = _coefficients(structure.stiffness_terms, structure.names, theta)
    _, gm = _coefficients(structure.mass_terms, structure.names, theta)
    gk, gm = gk[:, cols], gm[:, cols]
    # A_t phi for every term (n, m) once; dK phi = sum_t g_t A_t phi for every parameter
    Akphi = np.stack([t.matrix @ phi for t in structure.stiffness_terms])      # (t, n, m)
    Amphi = np.stack([t.matrix @ phi for t in structure.mass_terms])
    dKphi = np.einsum("tp,tnm->nmp", gk, Akphi)
    dMphi = np.einsum("tp,tnm->nmp", gm, Amphi)
    lam = omega**2
    dlam = (np.einsum("nm,nmp->mp", phi, dKphi)
            - lam[:, None] * np.einsum("nm,nmp->mp", phi, dMphi))
    n, m = phi.shape
    dphi = np.empty((n, m, len(names)))
    Mphi = M @ phi
    for j in range(m):   # one sparse LU per mode (a handful), every parameter at once
        border = sp.csc_matrix(Mphi[:, j:j + 1])
        A = sp.bmat([[K - lam[j] * M, border], [border.T, None]], format="csc")
        rhs = np.vstack([-(dKphi[:, j] - lam[j] * dMphi[:, j]) + Mphi[:, j:j + 1] * dlam[j],
                         -0.5 * (phi[:, j] @ dMphi[:, j])[None, :]])
        dphi[:, j] = spla.splu(A).solve(rhs)[:n]
    return ModeDerivatives(omega=omega, phi=phi, names=names, domega=dlam / (2 * omega[:, None]),
                           dphi=dphi, theta=theta[cols])
