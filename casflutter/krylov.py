"""Krylov solves of shifted operators ``(A - sigma V) x = b``, for operators too big to factor.

A direct LU of a 3D second-order Euler Jacobian does not fit in memory at ~60k cells
(docs/theory.md, linear solves), so the exact operator is only applied, never factored:
right-preconditioned flexible GMRES (FGMRES) minimises the *true* residual of the exact
operator, and the preconditioner is built from something that does fit:

``"lu1"``
    LU (PARDISO, else SuperLU) of an approximate operator shifted by the same sigma; for the
    Euler model the first-order Jacobian (5-point stencil in 2D, 7-point in 3D, against 13
    / 25 blocks for the second-order one). Measured the fastest in 2D (benchmarks/krylov.py).
``"lu1s"``
    ``"lu1"`` factored in single precision by PARDISO: half the memory, the same FGMRES
    iterations (the preconditioner only steers the Krylov space; the residual checked is
    the double-precision one of the exact operator). The 3D choice (benchmarks/README.md,
    krylov_block.py).
``"ilu0"``
    ILU(0) on the sparsity pattern of the operator itself. The Euler operators are stored
    with dense 4x4 (2D) / 5x5 (3D) cell blocks, so ILU(0) on that pattern keeps all fill
    inside the block pattern: it is block ILU(0). Needs numba (``casflutter[krylov]``).
``"spilu"``
    SciPy's SuperLU ILUTP of the operator itself (kept for the record: at default fill it
    fails "exactly singular" on the exact Euler Jacobian, see benchmarks/README.md).

Every solve is checked by its true relative residual ``|b - A x| / |b| <= rtol``; a solve
that does not reach it raises :class:`~casflutter.errors.ConvergenceError` with the
iteration count and the residual reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from casflutter.errors import ConvergenceError

__all__ = ["KrylovCounter", "KrylovSolver", "PRECONDITIONERS", "build_preconditioner",
           "fgmres", "fgmres_block", "ILU0", "FirstOrderLU", "FirstOrderLUSingle", "SpILU"]

#: relative residual of every Krylov solve. Measured on the Isogai tiny case
#: (benchmarks/krylov.py, rtol_sweep): the Schur eigenvalue differs from the direct one by
#: 8e-8 (relative) at rtol 1e-6, 6e-10 at 1e-8, 8e-12 at 1e-10, 1e-13 at 1e-12, for 1096,
#: 1348, 1583, 1803 iterations; 1e-10 keeps it to ~1e-10 with margin at +17 % iterations.
DEFAULT_RTOL = 1e-10


@dataclass
class KrylovCounter:
    """Totals of the Krylov work: iterations (= preconditioned matrix-vector products inside
    the Arnoldi process), all operator products (including the true-residual checks),
    preconditioner builds and applications. :class:`casflutter.linalg.SolveCounter` extends
    it, so a ShiftedSolver's one counter holds both kinds of work."""

    iterations: int = 0
    matvecs: int = 0
    preconditioner_builds: int = 0
    preconditioner_applies: int = 0

    def snapshot(self) -> dict:
        return dict(self.__dict__)


# -- preconditioners ---------------------------------------------------------------------------


class FirstOrderLU:
    """Direct LU of an approximate operator (the first-order Jacobian, shifted).

    ``single``: factored in single precision by PARDISO (SuperLU has none: double there),
    half the memory of the double factor; answers returned in double.
    """

    name = "lu1"

    def __init__(self, matrix, single: bool = False):
        from casflutter.linalg import _Pardiso, _SuperLU, has_pardiso

        if has_pardiso():
            self._f = _Pardiso(matrix, single=single)
            self.nnz_factor = self._f.nnz_factor
        else:
            self._f = _SuperLU(matrix)
            self.nnz_factor = int(self._f._lu.L.nnz + self._f._lu.U.nnz)
        self.nbytes = self._f.nbytes

    def solve(self, v, trans="N"):
        return self._f.solve(v, trans)


def _numba():
    try:
        import numba
    except ImportError:
        raise ImportError("the ilu0 preconditioner needs numba "
                          "(pip install casflutter[krylov])") from None
    return numba


_ILU_KERNELS = {}


def _ilu_kernels():
    """numba kernels (compiled once per process): ILU(0) in place on CSR, and the four
    triangular sweeps (L, U forward/backward; their transposes column-oriented on the same
    CSR arrays, so no transposed copy is stored)."""
    if _ILU_KERNELS:
        return _ILU_KERNELS
    nb = _numba()

    @nb.njit(cache=True)
    def factor(indptr, indices, data, diag, n):
        iw = -np.ones(n, dtype=np.int64)
        for i in range(n):
            for p in range(indptr[i], indptr[i + 1]):
                iw[indices[p]] = p
            for kk in range(indptr[i], diag[i]):
                k = indices[kk]
                piv = data[diag[k]]
                if piv == 0:
                    return k
                data[kk] = data[kk] / piv
                lik = data[kk]
                for p in range(diag[k] + 1, indptr[k + 1]):
                    q = iw[indices[p]]
                    if q >= 0:
                        data[q] -= lik * data[p]
            for p in range(indptr[i], indptr[i + 1]):
                iw[indices[p]] = -1
            if data[diag[i]] == 0:
                return i
        return -1

    @nb.njit(cache=True)
    def solve_n(indptr, indices, data, diag, b):
        n = b.shape[0]
        y = b.copy()
        for i in range(n):                       # L y = b, unit diagonal
            s = y[i]
            for p in range(indptr[i], diag[i]):
                s -= data[p] * y[indices[p]]
            y[i] = s
        for i in range(n - 1, -1, -1):           # U x = y
            s = y[i]
            for p in range(diag[i] + 1, indptr[i + 1]):
                s -= data[p] * y[indices[p]]
            y[i] = s / data[diag[i]]
        return y

    @nb.njit(cache=True)
    def solve_t(indptr, indices, data, diag, b):
        n = b.shape[0]
        w = b.copy()
        for i in range(n):                       # U^T y = b, column sweep over rows of U
            w[i] = w[i] / data[diag[i]]
            for p in range(diag[i] + 1, indptr[i + 1]):
                w[indices[p]] -= data[p] * w[i]
        for i in range(n - 1, -1, -1):           # L^T x = y, unit diagonal
            for p in range(indptr[i], diag[i]):
                w[indices[p]] -= data[p] * w[i]
        return w

    # the same sweeps on k right-hand sides at once (b: (n, k) C-contiguous): one pass over
    # the factor for all of them. The single-vector sweeps above stay: with k = 1 these
    # measured 1.5-1.6x slower (tiny 3D operator), and the steady Newton-Krylov steps
    # apply the preconditioner to one vector at a time
    @nb.njit(cache=True)
    def solve_n_block(indptr, indices, data, diag, b):
        n, k = b.shape
        y = b.copy()
        for i in range(n):
            for p in range(indptr[i], diag[i]):
                d, c = data[p], indices[p]
                for r in range(k):
                    y[i, r] -= d * y[c, r]
        for i in range(n - 1, -1, -1):
            for p in range(diag[i] + 1, indptr[i + 1]):
                d, c = data[p], indices[p]
                for r in range(k):
                    y[i, r] -= d * y[c, r]
            piv = data[diag[i]]
            for r in range(k):
                y[i, r] /= piv
        return y

    @nb.njit(cache=True)
    def solve_t_block(indptr, indices, data, diag, b):
        n, k = b.shape
        w = b.copy()
        for i in range(n):
            piv = data[diag[i]]
            for r in range(k):
                w[i, r] /= piv
            for p in range(diag[i] + 1, indptr[i + 1]):
                d, c = data[p], indices[p]
                for r in range(k):
                    w[c, r] -= d * w[i, r]
        for i in range(n - 1, -1, -1):
            for p in range(indptr[i], diag[i]):
                d, c = data[p], indices[p]
                for r in range(k):
                    w[c, r] -= d * w[i, r]
        return w

    _ILU_KERNELS.update(factor=factor, solve_n=solve_n, solve_t=solve_t,
                        solve_n_block=solve_n_block, solve_t_block=solve_t_block)
    return _ILU_KERNELS


class FirstOrderLUSingle(FirstOrderLU):
    """:class:`FirstOrderLU` in single precision ("lu1s")."""

    name = "lu1s"

    def __init__(self, matrix):
        super().__init__(matrix, single=True)


class ILU0:
    """ILU(0) on the operator's own pattern (block ILU(0) for dense cell blocks), numba."""

    name = "ilu0"

    def __init__(self, matrix):
        k = _ilu_kernels()
        a = sp.csr_matrix(matrix, copy=True)
        a.sum_duplicates()
        a.sort_indices()
        n = a.shape[0]
        # every diagonal entry must be stored (the Euler pattern has full diagonal blocks)
        diag = np.full(n, -1, dtype=np.int64)
        rows = np.repeat(np.arange(n), np.diff(a.indptr))
        hit = np.flatnonzero(rows == a.indices)
        diag[rows[hit]] = hit
        if (diag < 0).any():
            raise ValueError("ilu0 needs a stored diagonal")
        self._data = a.data.astype(np.result_type(a.dtype, float))
        self._indptr = a.indptr.astype(np.int64)
        self._indices = a.indices.astype(np.int64)
        self._diag = diag
        bad = k["factor"](self._indptr, self._indices, self._data, self._diag, n)
        if bad >= 0:
            raise ConvergenceError(f"ILU(0) hit a zero pivot in row {bad}")
        self._k = k
        self.nnz_factor = int(a.nnz)
        self.nbytes = int(self._data.nbytes + self._indices.nbytes + self._indptr.nbytes)

    def solve(self, v, trans="N"):
        v = np.asarray(v)
        data = self._data
        if np.iscomplexobj(v) and not np.iscomplexobj(data):
            return self.solve(v.real, trans) + 1j * self.solve(v.imag, trans)
        dtype = np.result_type(v.dtype, data.dtype)
        v = np.ascontiguousarray(v, dtype=dtype)
        data = data.astype(dtype, copy=False)
        if trans == "H":
            data = data.conj()
        kind = ("solve_n" if trans == "N" else "solve_t") + ("_block" if v.ndim == 2 else "")
        return self._k[kind](self._indptr, self._indices, data, self._diag, v)


class SpILU:
    """SciPy spilu (SuperLU ILUTP) of the operator itself."""

    name = "spilu"

    def __init__(self, matrix, drop_tol=1e-4, fill_factor=10.0):
        self._ilu = spla.spilu(sp.csc_matrix(matrix), drop_tol=drop_tol,
                               fill_factor=fill_factor)
        self.nnz_factor = int(self._ilu.L.nnz + self._ilu.U.nnz)

    def solve(self, v, trans="N"):
        if np.iscomplexobj(v) and not np.iscomplexobj(self._ilu.L.data):
            return self.solve(v.real, trans) + 1j * self.solve(v.imag, trans)
        return self._ilu.solve(v, trans=trans)


PRECONDITIONERS = {"lu1": FirstOrderLU, "lu1s": FirstOrderLUSingle, "ilu0": ILU0,
                   "spilu": SpILU}


def build_preconditioner(kind: str, matrix):
    try:
        cls = PRECONDITIONERS[kind]
    except KeyError:
        raise ValueError(f"unknown preconditioner {kind!r}; "
                         f"available: {', '.join(PRECONDITIONERS)}") from None
    return cls(matrix)


# -- FGMRES ------------------------------------------------------------------------------------


_DGKS = 1.0 / np.sqrt(2.0)


def fgmres(matvec, b, psolve, *, rtol=DEFAULT_RTOL, restart=60, maxiter=600, x0=None,
           dtype=None):
    """Right-preconditioned flexible GMRES(restart), classical Gram-Schmidt with DGKS
    reorthogonalisation.

    Right preconditioning makes the least-squares residual the true residual of the exact
    operator (left preconditioning would check ``|M^-1 r|``), and the flexible form allows
    a preconditioner that changes between iterations (kept for a future inner-Krylov or AMG
    preconditioner). Returns (x, iterations, true relative residual); the true residual is
    recomputed at every restart and at the end, so the reported value is never the
    recurrence's estimate. ``dtype``: of the operator (complex for a complex shift even when
    ``b`` is real). One right-hand side of :func:`fgmres_block`.
    """
    b = np.asarray(b)
    X, its, res = fgmres_block(lambda V: matvec(V[:, 0])[:, None], b[:, None],
                               lambda V: psolve(V[:, 0])[:, None], rtol=rtol, restart=restart,
                               maxiter=maxiter, x0=None if x0 is None else np.asarray(x0)[:, None],
                               dtype=dtype)
    return X[:, 0], int(its[0]), float(res[0])


def fgmres_block(matvec, B, psolve, *, rtol=DEFAULT_RTOL, restart=60, maxiter=600, x0=None,
                 dtype=None):
    """:func:`fgmres` on the k columns of ``B`` (n, k) at once: k independent Arnoldi
    processes in lockstep, so every operator product and preconditioner application is one
    call on the (n, k_active) block of the columns still iterating -- the operator's and
    the factor's entries are read once per step for all of them (the saving; the Krylov
    spaces are not shared, so each column takes the iterations it would alone).

    ``matvec``, ``psolve``: (n, j) -> (n, j). Columns stop when their least-squares
    residual reaches ``rtol`` and leave the block; all restart together. Returns
    (X (n, k), iterations (k,), true relative residuals (k,)).
    """
    B = np.asarray(B)
    n, k = B.shape
    dtype = np.result_type(B.dtype, float, dtype or float)
    bnorm = np.linalg.norm(B, axis=0)
    X = np.zeros((n, k), dtype) if x0 is None else np.array(x0, dtype=dtype).reshape(n, k)
    R = B.astype(dtype, copy=True)
    if x0 is not None:
        R -= matvec(X)
    beta = np.linalg.norm(R, axis=0)
    its = np.zeros(k, dtype=np.int64)
    zero = bnorm == 0.0
    X[:, zero] = 0.0
    beta[zero] = 0.0
    safe = np.where(zero, 1.0, bnorm)
    while True:
        act = np.flatnonzero((beta > rtol * safe) & (its < maxiter))
        if act.size == 0:
            return X, its, beta / safe
        m = int(min(restart, maxiter - its[act].max()))
        a = act.size
        # bases by rows (contiguous vectors); V^H w formed as conj(V conj(w)) (no copies)
        V = np.zeros((a, m + 1, n), dtype)
        Z = np.zeros((a, m, n), dtype)
        H = np.zeros((a, m + 1, m), dtype)
        cs = np.zeros((a, m), dtype)
        sn = np.zeros((a, m), dtype)
        g = np.zeros((a, m + 1), dtype)
        g[:, 0] = beta[act]
        V[:, 0] = (R[:, act] / beta[act]).T
        steps = np.zeros(a, dtype=np.int64)         # Arnoldi steps taken this cycle
        live = np.ones(a, dtype=bool)
        for j in range(m):
            cur = np.flatnonzero(live)
            if cur.size == 0:
                break
            Zj = np.asarray(psolve(np.ascontiguousarray(V[cur, j].T)))
            Z[cur, j] = Zj.T
            W = np.asarray(matvec(Zj), dtype=dtype).T.copy()        # (c, n)
            its[act[cur]] += 1
            steps[cur] += 1
            Hc = np.zeros((cur.size, j + 2), dtype)
            for q, c in enumerate(cur):
                # classical Gram-Schmidt, per column on a view of its basis (BLAS-2; gathering
                # the bases of all columns would copy them every step), and a second pass
                # only when the first cancelled more than 1 - 1/sqrt(2) of the norm (the
                # DGKS criterion: "twice is enough", and once is when little cancels)
                Vc, w = V[c, :j + 1], W[q]
                before = np.linalg.norm(w)
                h = (Vc @ w.conj()).conj()
                w -= h @ Vc
                if np.linalg.norm(w) < _DGKS * before:
                    h2 = (Vc @ w.conj()).conj()
                    w -= h2 @ Vc
                    h = h + h2
                Hc[q, :j + 1] = h
            hn = np.linalg.norm(W, axis=1)
            Hc[:, j + 1] = hn
            nz = hn > 0
            V[cur[nz], j + 1] = W[nz] / hn[nz, None]
            for i in range(j):                                        # previous rotations
                t = cs[cur, i] * Hc[:, i] + sn[cur, i] * Hc[:, i + 1]
                Hc[:, i + 1] = -np.conj(sn[cur, i]) * Hc[:, i] + cs[cur, i] * Hc[:, i + 1]
                Hc[:, i] = t
            a_, b_ = Hc[:, j], Hc[:, j + 1]
            den = np.hypot(np.abs(a_), np.abs(b_))
            ok = den > 0
            phase = np.where(np.abs(a_) > 0, a_ / np.where(np.abs(a_) > 0, np.abs(a_), 1.0), 1.0)
            cs_j = np.where(ok, np.abs(a_) / np.where(ok, den, 1.0), 1.0)
            sn_j = np.where(ok, phase * np.conj(b_) / np.where(ok, den, 1.0), 0.0)
            cs[cur, j], sn[cur, j] = cs_j, sn_j
            Hc[:, j] = cs_j * a_ + sn_j * b_
            Hc[:, j + 1] = 0.0
            H[cur, :j + 2, j] = Hc
            g[cur, j + 1] = -np.conj(sn_j) * g[cur, j]
            g[cur, j] = cs_j * g[cur, j]
            done = (np.abs(g[cur, j + 1]) <= 0.5 * rtol * safe[act[cur]]) | ~nz
            live[cur[done]] = False
        for c in range(a):
            kc = int(steps[c])
            if kc:
                y = np.linalg.solve(np.triu(H[c, :kc, :kc]), g[c, :kc])
                X[:, act[c]] += y @ Z[c, :kc]
        R[:, act] = B[:, act] - matvec(np.ascontiguousarray(X[:, act]))
        beta[act] = np.linalg.norm(R[:, act], axis=0)


class KrylovSolver:
    """FGMRES on one shifted operator with a given preconditioner; a linalg backend.

    ``solve(rhs, trans)`` has the interface of the direct backends of
    :mod:`casflutter.linalg`; several right-hand sides are iterated together in blocks of
    ``block`` (:func:`fgmres_block`: one operator product and one preconditioner sweep per
    step for the block; a recycled-subspace GCROT(m,k) loop was measured slower,
    benchmarks/krylov.py).
    """

    name = "krylov"

    def __init__(self, matrix, preconditioner, *, rtol=DEFAULT_RTOL, restart=60,
                 maxiter=1500, counter: KrylovCounter | None = None, block: int = 8):
        self._a = sp.csr_matrix(matrix)
        self._at = None
        self.preconditioner = preconditioner
        self.rtol, self.restart, self.maxiter = float(rtol), int(restart), int(maxiter)
        # maxiter: the coarse 3D Euler resolvent takes ~174 iterations per right-hand side
        # and its higher modal-series terms (R^k B) up to ~600 (measured,
        # benchmarks/krylov_block.py and the M 0.5 Hopf), so 600 failed at 2.7e-10
        self.counter = KrylovCounter() if counter is None else counter
        #: right-hand sides iterated together (:func:`fgmres_block`); memory 2 (restart + 1)
        #: n * block values for the bases
        self.block = int(block)
        self.last_iterations = 0

    @property
    def nbytes(self) -> int:
        """Bytes of the operator copies this solver holds (its own CSR and the transpose)."""
        return sum(int(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes)
                   for m in (self._a, self._at) if m is not None)

    def _op(self, trans):
        if trans == "N":
            return self._a
        if self._at is None:
            self._at = self._a.T.tocsr()
        return self._at if trans == "T" else self._at.conj()

    def solve(self, rhs, trans="N"):
        rhs = np.asarray(rhs)
        a = self._op(trans)
        cnt = self.counter
        prec = self.preconditioner

        def matvec(v):
            cnt.matvecs += v.shape[1] if v.ndim == 2 else 1
            return a @ v

        def psolve(v):
            cnt.preconditioner_applies += v.shape[1] if v.ndim == 2 else 1
            return prec.solve(v, trans)

        cols = rhs.reshape(rhs.shape[0], -1)
        out = np.empty(cols.shape, dtype=np.result_type(cols.dtype, a.dtype, float))
        its_total = 0
        for j0 in range(0, cols.shape[1], self.block):
            sl = slice(j0, j0 + self.block)
            x, its, res = fgmres_block(matvec, cols[:, sl], psolve, rtol=self.rtol,
                                       restart=self.restart, maxiter=self.maxiter,
                                       dtype=out.dtype)
            cnt.iterations += int(its.sum())
            its_total += int(its.sum())
            bad = np.flatnonzero(~(res <= self.rtol))
            if bad.size:
                b = bad[0]
                err = ConvergenceError(
                    f"FGMRES ({getattr(prec, 'name', 'custom')} preconditioner) did not reach "
                    f"relative residual {self.rtol:.1e}: {res[b]:.2e} after {its[b]} "
                    f"iterations (right-hand side {j0 + b})")
                err.iterations, err.residual = int(its[b]), float(res[b])
                raise err
            out[:, sl] = x
        self.last_iterations = its_total
        return out.reshape(rhs.shape)
