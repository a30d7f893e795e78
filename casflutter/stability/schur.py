"""The interface resolvent H(sigma) = C (A_ff - sigma I)^-1 [B0, B1] and its series.

Numeric side (:class:`Resolvent`): one LU per shift (cached by
:class:`casflutter.linalg.ShiftedSolver`), 2 n_if solves per shift; the Taylor coefficients
``H_k = C R0^{k+1} [B0, B1]`` about a shift lam0 give the shifted series
``H(lam) ~ sum_k (lam - lam0)^k H_k``, convergent for |lam - lam0| < d with d the distance
from lam0 to the nearest eigenvalue of A_ff.

CasADi side (:class:`InterfaceResolventCallback`): sigma = (Re, Im) -> (Re H, Im H), a
Callback with small input and modest output (docs/architecture.md §7) and an exact Jacobian
(dH/dsigma = C R^2 [B0, B1], analytic in sigma).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from casflutter.krylov import fgmres
from casflutter.linalg import ShiftedSolver

__all__ = ["Resolvent", "SeriesCoefficients", "ProjectedSeries", "InterfaceResolventCallback",
           "ProjectedResolventCallback", "series_expression"]


class _Taylor:
    """Value and lam-derivative of sum_k (lam - shift)^k coefficients[k]."""

    def evaluate(self, lam: complex) -> np.ndarray:
        dl = lam - self.shift
        return sum(dl**k * Ck for k, Ck in enumerate(self.coefficients))

    def derivative(self, lam: complex) -> np.ndarray:
        dl = lam - self.shift
        return sum(k * dl ** (k - 1) * Ck for k, Ck in enumerate(self.coefficients) if k)


@dataclass(frozen=True)
class SeriesCoefficients(_Taylor):
    """Taylor coefficients H_k (K, n_if, 2 n_if) about ``shift``; ``radius`` = d."""

    shift: complex
    coefficients: np.ndarray
    radius: float

    @property
    def terms(self) -> int:
        return self.coefficients.shape[0]

    def ratio(self, lam: complex) -> float:
        """|lam - lam0| / d: the series error decays like ratio^K."""
        return abs(lam - self.shift) / self.radius


#: relative residual of the LU-free "exact" solves of :meth:`Resolvent.solve_near` (the LU
#: solves they stand in for are checked to a backward error of 1e-8 and reach ~1e-15)
NEAR_RTOL = 1e-13

#: an exact solve at lam is preconditioned by the LU of a series' shift (no new LU) when
#: FGMRES is predicted to need at most this many iterations (a sparse LU costs ~20-60
#: solves on the benchmarks' fluid blocks), otherwise it is factored at lam
CHECK_ITERATIONS = 12

#: the most terms a modal series grows to before its shift is moved instead
MAX_SERIES_TERMS = 24


@dataclass
class ProjectedSeries(_Taylor):
    """Taylor coefficients G_k = Phi_if^T C R0^{k+1} [B0 Phi_if, B1 Phi_if] (m, 2m) of the
    modal resolvent about ``shift``, extensible term by term.

    The modal-space series for fixed mode shapes, instead of the interface one (2 n_if
    solves a term). The powers of R0 are carried on the left, G_k = Y_k^T X with
    X = R0 [B0 Phi_if, B1 Phi_if] (2m solves, once) and Y_k = (R0^T)^k C^T Phi_if, so a
    term costs m transposed solves rather than the 2m of the right-hand recursion (same
    coefficients to round-off). ``extend`` adds terms with the LU of the shift (no new
    factorisation); ``truncation_error(lam)`` estimates the neglected tail from the ratio of
    the last two terms (geometric tail), inf where the terms do not decay.
    """

    resolvent: "Resolvent"
    shift: complex
    phi_if: np.ndarray
    coefficients: list = field(default_factory=list)
    _right: np.ndarray | None = field(default=None, repr=False)   # X (n_f, 2m)
    _left: np.ndarray | None = field(default=None, repr=False)    # Y_K (n_f, m)

    def __post_init__(self):
        if self._left is None:
            self._left = np.asarray(self.resolvent._C.T @ self.phi_if)   # Y_0 = C^T Phi_if
        if self._right is None:
            self._right = self.resolvent.modal_solution(self.shift, self.phi_if)

    @property
    def terms(self) -> int:
        return len(self.coefficients)

    def extend(self, terms: int) -> "ProjectedSeries":
        """Add ``terms`` coefficients (m transposed solves each after the first, no
        factorisation)."""
        for _ in range(terms):
            if self.coefficients:
                self._left = self.resolvent.solver.solve(self.shift, self._left, trans="T")
            self.coefficients.append(self._left.T @ self._right)
        return self

    def decay(self, lam: complex) -> float:
        """|lam - shift| ||G_K-1|| / ||G_K-2||: the measured ratio of the series' terms."""
        if self.terms < 2:
            return float("inf")
        last, before = (np.linalg.norm(G) for G in self.coefficients[-1:-3:-1])
        return abs(lam - self.shift) * last / before if before > 0 else 0.0

    def refine(self, lam: complex, tolerance: float) -> bool | None:
        """Make the series good to ``tolerance`` (2-norm of G) at ``lam`` if terms can.

        True: it already is; False: it was extended (solves, no LU) and the caller should
        iterate again; None: its terms do not decay fast enough (ratio >= 1/2) or it has
        MAX_SERIES_TERMS terms: move the shift.
        """
        tail = self.truncation_error(lam)
        if tail <= tolerance:
            return True
        ratio = self.decay(lam)
        if ratio >= 0.5 or self.terms >= MAX_SERIES_TERMS:
            return None
        extra = int(np.ceil(np.log(tolerance / tail) / np.log(ratio)))
        self.extend(int(np.clip(extra, 1, MAX_SERIES_TERMS - self.terms)))
        return False

    def check_anchor(self, lam: complex, max_iterations: int = CHECK_ITERATIONS):
        """The shift, if its LU can serve an exact solve at ``lam`` without a new one
        (:meth:`Resolvent.solve_near` predicted to need at most ``max_iterations``
        FGMRES iterations, each contracting the error by |lam - shift| / d), else None."""
        ratio = self.decay(lam)
        if ratio == 0.0:
            return self.shift
        if not 0.0 < ratio < 1.0:
            return None
        return self.shift if np.log(NEAR_RTOL) / np.log(ratio) <= max_iterations else None

    def truncation_error(self, lam: complex) -> float:
        """Estimated ||G(lam) - series(lam)|| (2-norm of the tail)."""
        r = self.decay(lam)
        if r >= 1.0:
            return float("inf")
        last = np.linalg.norm(self.coefficients[-1]) * abs(lam - self.shift) ** (self.terms - 1)
        return float(last * r / (1.0 - r))


@dataclass
class Resolvent:
    """Exact and series interface resolvents of one set of aerodynamic operators."""

    operators: object
    backend: str = "auto"
    #: "krylov" backend options (:class:`casflutter.linalg.ShiftedSolver`); None: defaults
    krylov: dict | None = None
    solver: ShiftedSolver = field(init=False)
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        ops = self.operators
        approx = getattr(ops, "A_ff_approx", None) if self.backend == "krylov" else None
        self.solver = ShiftedSolver(ops.A_ff, backend=self.backend, preconditioner=approx,
                                    krylov=self.krylov if self.backend == "krylov" else None)
        self._rhs = sp.hstack([ops.B0, ops.B1]).toarray()
        self._C = sp.csr_matrix(ops.C)

    @property
    def counter(self):
        return self.solver.counter

    def _first(self, sigma):
        key = ("X", complex(sigma))
        if key not in self._cache:
            if len(self._cache) > 32:
                self._cache.clear()
            self._cache[key] = self.solver.solve(sigma, self._rhs)
        return self._cache[key]

    def interface(self, sigma: complex) -> np.ndarray:
        """H(sigma) (n_if, 2 n_if), complex."""
        return np.asarray(self._C @ self._first(sigma))

    def interface_derivative(self, sigma: complex) -> np.ndarray:
        """dH/dsigma = C (A_ff - sigma I)^-2 [B0, B1]."""
        key = ("dX", complex(sigma))
        if key not in self._cache:
            self._cache[key] = self.solver.solve(sigma, self._first(sigma))
        return np.asarray(self._C @ self._cache[key])

    def series(self, shift: complex, terms: int = 2) -> SeriesCoefficients:
        """Taylor coefficients of H about ``shift`` (one LU, terms * 2 n_if solves)."""
        X = self._first(shift)
        coefficients = [np.asarray(self._C @ X)]
        for _ in range(1, terms):
            X = self.solver.solve(shift, X)
            coefficients.append(np.asarray(self._C @ X))
        return SeriesCoefficients(shift=complex(shift), coefficients=np.array(coefficients),
                                  radius=self.radius(shift))

    def radius(self, shift: complex) -> float:
        """Distance d from ``shift`` to the nearest eigenvalue of A_ff.

        Dense eigenvalues for small A_ff; otherwise the largest eigenvalue of the shifted
        inverse by ARPACK with a bounded effort (the series only needs d to ~1e-3 to
        decide shift refreshes), falling back to power iteration if ARPACK stalls.
        """
        A = self.operators.A_ff
        if A.shape[0] <= 600:
            return float(np.min(np.abs(np.linalg.eigvals(A.toarray()) - shift)))
        solve = lambda v: self.solver.solve(shift, v)
        op = spla.LinearOperator(A.shape, matvec=solve, dtype=complex)
        try:
            mu = spla.eigs(op, k=1, which="LM", return_eigenvectors=False, tol=1e-3,
                           maxiter=50, ncv=20)
            return float(1.0 / np.abs(mu[0]))
        except spla.ArpackNoConvergence:
            v = np.random.default_rng(0).standard_normal(A.shape[0]) + 0j
            growth = 1.0
            for _ in range(30):
                w = solve(v)
                growth = np.linalg.norm(w) / np.linalg.norm(v)
                v = w / np.linalg.norm(w)
            return float(1.0 / growth)

    def projected_series(self, shift: complex, phi_if, terms: int = 4) -> ProjectedSeries:
        """Modal series G_k about ``shift`` for mode shapes ``phi_if`` (n_if, m): one LU,
        2m solves and then m transposed solves per term (see :class:`ProjectedSeries`)."""
        return ProjectedSeries(self, complex(shift), np.asarray(phi_if)).extend(terms)

    def solve_near(self, sigma: complex, rhs, anchor: complex, *, x0=None,
                   rtol: float = NEAR_RTOL, maxiter: int = 40) -> np.ndarray:
        """(A_ff - sigma I)^-1 rhs (n_f,) without a factorisation at sigma: FGMRES on the
        exact shifted operator, right-preconditioned by the LU of the nearby ``anchor``
        (one solve an iteration; the error contracts like |sigma - anchor| / d per
        iteration, d the anchor's distance to the spectrum). The true relative residual is
        checked (``rtol``); a solve that misses it is done by an LU at sigma instead, as is
        every solve of the Krylov backend (its LU-free solve needs no anchor)."""
        sigma, anchor = complex(sigma), complex(anchor)
        rhs = np.asarray(rhs)
        if sigma == anchor or self.backend == "krylov":
            return self.solver.solve(sigma, rhs)
        shifted = self.solver.shifted(sigma)
        x, _, residual = fgmres(lambda v: shifted @ v, rhs,
                                lambda v: self.solver.solve(anchor, v), rtol=rtol,
                                restart=maxiter, maxiter=maxiter, x0=x0, dtype=complex)
        if not residual <= rtol:
            return self.solver.solve(sigma, rhs)
        return x

    def modal_solution(self, sigma: complex, phi_if) -> np.ndarray:
        """X = (A_ff - sigma I)^-1 [B0 Phi_if, B1 Phi_if] (n_f, 2m): 2m solves, cached per
        (sigma, Phi_if), so a series moved to a shift where G was just evaluated reuses it."""
        ops = self.operators
        phi_if = np.asarray(phi_if)
        key = ("P", complex(sigma), phi_if.shape, phi_if.tobytes())
        if key not in self._cache:
            if len(self._cache) > 32:
                self._cache.clear()
            rhs = np.hstack([ops.B0 @ phi_if, ops.B1 @ phi_if])
            self._cache[key] = self.solver.solve(sigma, rhs)
        return self._cache[key]

    def projected(self, sigma: complex, phi_if, *, derivative: bool = False):
        """G(sigma) = Phi_if^T C R [B0 Phi_if, B1 Phi_if] (m, 2m) with 2m solves
        (and dG/dsigma with m transposed solves more); cheaper than
        :meth:`interface` when 2m < 2 n_if."""
        phi_if = np.asarray(phi_if)
        X = self.modal_solution(sigma, phi_if)
        left = np.asarray((self._C.T @ phi_if))                     # C^T Phi_if (n_f, m)
        G = left.T @ X
        if not derivative:
            return G
        lam_t = self.solver.solve(sigma, left, trans="T")           # R^T C^T Phi_if
        return G, lam_t.T @ X


class InterfaceResolventCallback(ca.Callback):
    """CasADi Callback (sigma_re, sigma_im) -> (Re H, Im H) with an exact Jacobian."""

    def __init__(self, resolvent: Resolvent, name: str = "interface_resolvent",
                 derivative_order: int = 0):
        ca.Callback.__init__(self)
        self._res = resolvent
        self._order = derivative_order
        n_if = resolvent.operators.n_interface
        self._shape = (n_if, 2 * n_if)
        self._children = []   # keep references to Jacobian Callbacks (docs/architecture.md §7)
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(*self._shape)

    def _value(self, sigma):
        if self._order == 0:
            return self._res.interface(sigma)
        if self._order == 1:
            return self._res.interface_derivative(sigma)
        raise NotImplementedError("resolvent derivatives above first order are not provided")

    def eval(self, args):
        sigma = complex(float(args[0]), float(args[1]))
        H = self._value(sigma)
        return [ca.DM(H.real), ca.DM(H.imag)]

    def has_jacobian(self):
        return self._order == 0

    def get_jacobian(self, name, inames, onames, opts):
        # H analytic in sigma: dH/dRe = H', dH/dIm = i H'
        child = InterfaceResolventCallback(self._res, name + "_d", derivative_order=1)
        self._children.append(child)
        s_re, s_im = ca.MX.sym("s_re"), ca.MX.sym("s_im")
        out_re = ca.MX.sym("o_re", *self._shape)
        out_im = ca.MX.sym("o_im", *self._shape)
        d_re, d_im = child(s_re, s_im)
        vec = lambda x: ca.vec(x)
        jac = [vec(d_re), vec(-d_im), vec(d_im), vec(d_re)]   # dRe/dRe, dRe/dIm, dIm/dRe, dIm/dIm
        return ca.Function(name, [s_re, s_im, out_re, out_im], jac, inames, onames, opts)


def series_expression(coefficients: SeriesCoefficients, lam_re, lam_im):
    """CasADi (Re H_s, Im H_s) of the series at lam = lam_re + i lam_im."""
    d_re = lam_re - coefficients.shift.real
    d_im = lam_im - coefficients.shift.imag
    p_re, p_im = 1.0, 0.0
    h_re, h_im = 0, 0
    for Hk in coefficients.coefficients:
        h_re = h_re + p_re * ca.DM(Hk.real) - p_im * ca.DM(Hk.imag)
        h_im = h_im + p_re * ca.DM(Hk.imag) + p_im * ca.DM(Hk.real)
        p_re, p_im = p_re * d_re - p_im * d_im, p_re * d_im + p_im * d_re
    return h_re, h_im


class ProjectedResolventCallback(ca.Callback):
    """CasADi Callback (sigma_re, sigma_im, Phi) -> (Re G, Im G), the Schur block

        G(sigma, Phi) = Phi^T T^T C (A_ff - sigma I)^-1 [B0 T Phi, B1 T Phi]   (m, 2m),

    for interface spaces too large for :class:`InterfaceResolventCallback`. Phi (n_fe, m) is
    a small input and G a small output (docs/architecture.md §7). Forward derivatives take any
    number of directions in one multi-RHS solve; reverse derivatives use m conjugate-
    transposed solves. Factorisations are cached on sigma by the Resolvent's solver.
    """

    def __init__(self, resolvent: Resolvent, transfer, n_modes: int,
                 name: str = "projected_resolvent", kind: str = "value", count: int = 1):
        ca.Callback.__init__(self)
        ops = resolvent.operators
        self._res = resolvent
        self._T = sp.csr_matrix(transfer)
        self._m = n_modes
        self._n_fe = self._T.shape[1]
        self._kind, self._count = kind, count
        self._Q = sp.hstack([ops.B0 @ self._T, ops.B1 @ self._T]).tocsc()   # (n_f, 2 n_fe)
        self._P = (self._T.T @ sp.csr_matrix(ops.C)).tocsr()                # (n_fe, n_f)
        self._children = []
        self.construct(name, {"enable_fd": False})

    # -- shapes: value (3 in, 2 out); forward (3 + 2 + 3 in, 2 out); reverse (3 + 2 + 2, 3)
    def _in_shapes(self):
        base = [(1, 1), (1, 1), (self._n_fe, self._m)]
        outs = [(self._m, 2 * self._m)] * 2
        k = self._count
        if self._kind == "value":
            return base
        if self._kind == "forward":
            return base + outs + [(r, c * k) for r, c in base]
        return base + outs + [(r, c * k) for r, c in outs]

    def _out_shapes(self):
        k = self._count
        if self._kind == "value":
            return [(self._m, 2 * self._m)] * 2
        if self._kind == "forward":
            return [(self._m, 2 * self._m * k)] * 2
        return [(1, k), (1, k), (self._n_fe, self._m * k)]

    def get_n_in(self):
        return len(self._in_shapes())

    def get_n_out(self):
        return len(self._out_shapes())

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(*self._in_shapes()[i])

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(*self._out_shapes()[i])

    def _spread(self, phi):
        """[B0 T phi, B1 T phi] (n_f, 2k) for phi (n_fe, k)."""
        n = self._n_fe
        return np.hstack([self._Q[:, :n] @ phi, self._Q[:, n:] @ phi])

    def eval(self, args):
        sigma = complex(float(args[0]), float(args[1]))
        phi = np.asarray(args[2])
        m, solver = self._m, self._res.solver
        X = solver.solve(sigma, self._spread(phi))                 # R [B0 T Phi, B1 T Phi]
        if self._kind == "value":
            G = phi.T @ (self._P @ X)
            return [ca.DM(G.real), ca.DM(G.imag)]
        # Lambda^T = R^T P^T Phi (n_f, m): left vectors, shared by both derivative kinds
        lam_t = solver.solve(sigma, np.asarray(self._P.T @ phi), trans="T")
        W = np.asarray(self._P @ X)                                # (n_fe, 2m)
        D = lam_t.T @ X                                            # Phi^T P R X (m, 2m)
        k = self._count
        if self._kind == "forward":
            d_re = np.asarray(args[5]).ravel()
            d_im = np.asarray(args[6]).ravel()
            d_phi = np.asarray(args[7])
            blocks = [d_phi[:, j * m:(j + 1) * m] for j in range(k)]
            spread = solver.solve(sigma, np.hstack([self._spread(b) for b in blocks]))
            left = np.asarray(self._P.T @ phi)                      # (Phi^T P)^T
            out = []
            for j, b in enumerate(blocks):
                term = (b.T @ W + left.T @ spread[:, 2 * m * j:2 * m * (j + 1)]
                        + complex(d_re[j], d_im[j]) * D)
                out.append(term)
            G = np.hstack(out)
            return [ca.DM(G.real), ca.DM(G.imag)]
        # reverse: seeds on (Re G, Im G) -> adjoints of sigma_re, sigma_im, Phi
        s_re, s_im = np.asarray(args[5]), np.asarray(args[6])
        n = self._n_fe
        a_re, a_im, a_phi = [], [], []
        for j in range(k):
            Gbar = s_re[:, 2 * m * j:2 * m * (j + 1)] + 1j * s_im[:, 2 * m * j:2 * m * (j + 1)]
            a_re.append(np.real(np.sum(np.conj(Gbar) * D)))
            a_im.append(np.real(np.sum(np.conj(Gbar) * 1j * D)))
            # from Phi^T in front, then from [B0 T Phi, B1 T Phi] behind the resolvent
            phi_bar = np.real(W @ Gbar.conj().T
                              + self._Q[:, :n].T @ (lam_t @ np.conj(Gbar[:, :m]))
                              + self._Q[:, n:].T @ (lam_t @ np.conj(Gbar[:, m:])))
            a_phi.append(phi_bar)
        return [ca.DM(np.array(a_re)[None, :]), ca.DM(np.array(a_im)[None, :]),
                ca.DM(np.hstack(a_phi))]

    def has_forward(self, nfwd):
        return self._kind == "value"

    def has_reverse(self, nadj):
        return self._kind == "value"

    def get_forward(self, nfwd, name, inames, onames, opts):
        child = ProjectedResolventCallback(self._res, self._T, self._m, name + "_cb",
                                           kind="forward", count=nfwd)
        self._children.append(child)
        return self._wrap(child, name, inames, onames, opts)

    def get_reverse(self, nadj, name, inames, onames, opts):
        child = ProjectedResolventCallback(self._res, self._T, self._m, name + "_cb",
                                           kind="reverse", count=nadj)
        self._children.append(child)
        return self._wrap(child, name, inames, onames, opts)

    @staticmethod
    def _wrap(child, name, inames, onames, opts):
        syms = [ca.MX.sym(f"i{i}", child.get_sparsity_in(i)) for i in range(child.n_in())]
        return ca.Function(name, syms, child(*syms), inames, onames, opts)
