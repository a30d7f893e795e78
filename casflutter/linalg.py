"""Sparse linear solves for shifted operators, with an LU cache keyed on the shift.

The stability layer needs ``(A - sigma I)^{-1} b`` for many right-hand sides, in plain,
transposed and conjugate-transposed form, at a handful of complex shifts ``sigma`` that CasADi
revisits (nominal, forward and reverse evaluations come separately). :class:`ShiftedSolver`
factors each shift once and counts factorisations and solves, so benchmarks can report them.

Backends are chosen by name from :data:`BACKENDS`; every backend's solution is checked by its
residual (some direct solvers have been seen to return garbage without an error). ``"auto"``
picks dense LAPACK for small operators, MKL PARDISO when pypardiso is installed, SuperLU
otherwise.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import ctypes
import itertools
import os
import threading
import weakref

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from casflutter.errors import ConvergenceError
from casflutter.krylov import KrylovCounter

__all__ = ["ShiftedSolver", "SolveCounter", "BACKENDS", "available_backends", "factorize",
           "has_pardiso", "limit_blas_threads", "pardiso_analysis", "cached_bytes_total"]

#: share of the machine's memory that the cached factorisations, shifted matrices and
#: preconditioners of every live ShiftedSolver may hold together (each solver also has its
#: own ``cache_gb``): a script that builds one model per altitude or sample would otherwise
#: keep each model's factors until it drops the model (a complex LU of the tiny 3D Euler
#: operator is ~1 GB)
PROCESS_CACHE_FRACTION = 0.5

_SOLVERS: weakref.WeakSet = weakref.WeakSet()
_RECENCY = itertools.count()         # use stamps shared by all solvers (LRU across them)

_SET_THREADS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_",
                "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                "MKL_Set_Num_Threads")


def limit_blas_threads(threads: int = 1) -> list[str]:
    """Set the thread count of every OpenBLAS/MKL already loaded in this process.

    The solves here are small and many: threaded OpenBLAS was measured 80x slower on a
    40 x 40 complex LU solve with 80 right-hand sides on 2 cores (11.8 ms vs 0.14 ms).
    Environment variables only work before numpy is imported, so this calls the
    libraries' own setters (Linux: found through /proc/self/maps; elsewhere a no-op).
    Returns the libraries it changed.
    """
    import ctypes
    import os

    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps
                     if ("blas" in line.lower() or "mkl" in line.lower()) and ".so" in line}
    except OSError:
        return []
    changed = []
    for path in sorted(paths):
        if not os.path.exists(path):
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for symbol in _SET_THREADS:
            setter = getattr(lib, symbol, None)
            if setter is not None:
                setter(int(threads))
                changed.append(path)
                break
    return changed


@dataclass
class SolveCounter(KrylovCounter):
    """Running totals of factorisations and right-hand sides solved; for the ``"krylov"``
    backend also the Krylov work of :class:`casflutter.krylov.KrylovCounter` (iterations,
    operator products, preconditioner builds/applies; ``factorizations`` then stays 0: the
    exact operator is never factored)."""

    factorizations: int = 0
    solves: int = 0

    def snapshot(self) -> tuple[int, int]:
        return self.factorizations, self.solves


_MKL = {}
_MKL_LOCK = threading.Lock()


def _sparse_bytes(a) -> int:
    return int(a.data.nbytes + a.indices.nbytes + a.indptr.nbytes) if sp.issparse(a) else 0


def _physical_memory_gb() -> float:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (ValueError, OSError, AttributeError):   # not POSIX: assume a small machine
        return 8.0


def _mkl_pardiso():
    """MKL's ``pardiso`` entry point, located through pypardiso (None when unavailable)."""
    with _MKL_LOCK:
        if "fn" not in _MKL:
            try:
                import pypardiso

                # pypardiso finds mkl_rt in the environment and declares the argument types
                _MKL["fn"] = pypardiso.PyPardisoSolver()._mkl_pardiso
                # MKL is loaded only now, after the import-time limit: limit it too.
                # Measured on the fine 2D Euler operator (65k unknowns): 1 thread factors
                # 5 % slower than 2 on an idle machine, while a threaded solve on cores
                # shared with other work was measured 17x slower (1.6 vs 28 ms)
                import os

                limit_blas_threads(int(os.environ.get("CASFLUTTER_BLAS_THREADS", "1")))
            except (ImportError, OSError, AttributeError):
                _MKL["fn"] = None
        return _MKL["fn"]


def pardiso_analysis(matrix, *, single: bool = False) -> dict:
    """PARDISO's ordering and symbolic factorisation of ``matrix`` (real or complex) without
    the numerical one: ``nnz_factor`` (L + U), ``factor_gb`` (their values),
    ``memory_gb`` (PARDISO's report for factoring and solving) and ``gflop`` (the
    factorisation's floating-point operations, 1e9; real ones: a complex operation counts
    once), so a factor can be sized before it is built. Needs pypardiso."""
    p = _Pardiso(matrix, analyse_only=True, single=single)
    return {"nnz_factor": p.nnz_factor, "factor_gb": p.nbytes / 1e9,
            "memory_gb": p.memory_bytes / 1e9, "gflop": p.gflop}


def has_pardiso() -> bool:
    """True when MKL PARDISO can be called here (``pip install casflutter[fast]``)."""
    return _mkl_pardiso() is not None


class _Pardiso:
    """MKL PARDISO, real (mtype 11) or complex (mtype 13) unsymmetric, called directly.

    pypardiso's own wrapper is real-only and leaves every iparm at MKL's defaults, whose
    weighted matching + scaling returned wrong solutions on Euler Jacobians (backward error
    1e-2, 8 perturbed pivots, medium O-grid); without them the same matrix factors 8x
    faster with backward error 1e-17. Complex matrices are factored as complex (5x faster
    than SuperLU on the shifted medium-grid operator) rather than in a 2n real block form.
    """

    name = "pardiso"
    # 1-based indices as in the MKL manual: user iparm, METIS ordering, no iterative
    # refinement (set after the factorisation, see __init__), pivot perturbation 1e-13, no
    # scaling, no weighted matching
    _IPARM = {1: 1, 2: 2, 8: 0, 10: 13, 11: 0, 13: 0, 18: -1}   # 18: report the factor's nnz
    _TRANS = {"N": 0, "H": 1, "T": 2}    # iparm(12)

    def __init__(self, matrix, *, analyse_only: bool = False, single: bool = False):
        self._fn = _mkl_pardiso()
        if self._fn is None:
            raise ImportError("the pardiso backend needs pypardiso (pip install casflutter[fast])")
        a = sp.csr_matrix(matrix)
        self.complex = np.iscomplexobj(a.data)
        #: single precision (iparm(28) = 1): half the factor's memory, for preconditioners
        self.single = bool(single)
        if self.single:
            a = a.astype(np.complex64 if self.complex else np.float32)
        else:
            a = a.astype(complex if self.complex else float)
        a.sum_duplicates()
        a.sort_indices()
        self._data = np.ascontiguousarray(a.data)
        self._ia = (a.indptr + 1).astype(np.int32)
        self._ja = (a.indices + 1).astype(np.int32)
        self._n = a.shape[0]
        self._mtype = 13 if self.complex else 11
        self._pt = np.zeros(64, dtype=np.int64)
        self._iparm = np.zeros(64, dtype=np.int32)
        for k, v in self._IPARM.items():
            self._iparm[k - 1] = v
        if analyse_only:
            self._iparm[18] = -1           # iparm(19) < 0: report the factorisation's Mflop
        if self.single:
            self._iparm[27] = 1
        self._alive = True     # from here on __del__ releases MKL's memory, even on failure
        # analyse_only: phase 11 (ordering and symbolic factorisation), which already reports
        # the factor's size and memory, so a factor too big to hold can be refused unbuilt
        self._call(11 if analyse_only else 12, np.zeros((self._n, 1), dtype=self._data.dtype))
        self.perturbed_pivots = int(self._iparm[13])
        #: nonzeros of L + U (iparm(18), a 32-bit field read as unsigned: valid below 2^32)
        self.nnz_factor = int(np.uint32(self._iparm[17]))
        #: bytes held by the factor (its nonzeros; MKL's integer work arrays not counted)
        self.nbytes = self.nnz_factor * self._data.itemsize
        #: PARDISO's own report of the memory of the factorisation and solves, bytes
        #: (iparm(16) + iparm(17), KB)
        self.memory_bytes = 1024 * (int(self._iparm[15]) + int(self._iparm[16]))
        if analyse_only:
            self.gflop = int(np.uint32(self._iparm[18])) / 1e3
            return
        # refinement only when pivots were perturbed: otherwise the backward error is 1e-18
        # already and two refinement steps triple the solve time (medium Euler operator)
        # (none in single precision: a preconditioner, its accuracy is not the point)
        self._iparm[7] = 2 if self.perturbed_pivots and not self.single else 0

    def _call(self, phase, b):
        x = np.zeros_like(b)
        err = ctypes.c_int32(0)
        i32 = ctypes.POINTER(ctypes.c_int32)
        one = ctypes.c_int32(1)
        self._fn(self._pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ctypes.byref(one),
                 ctypes.byref(one), ctypes.byref(ctypes.c_int32(self._mtype)),
                 ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(self._n)),
                 self._data.ctypes.data_as(ctypes.c_void_p), self._ia.ctypes.data_as(i32),
                 self._ja.ctypes.data_as(i32), None,
                 ctypes.byref(ctypes.c_int32(b.shape[1] if b.ndim == 2 else 1)),
                 self._iparm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(0)),
                 b.ctypes.data_as(ctypes.c_void_p), x.ctypes.data_as(ctypes.c_void_p),
                 ctypes.byref(err))
        if err.value != 0:
            raise ConvergenceError(f"PARDISO phase {phase} failed (error {err.value})")
        return x

    def solve(self, rhs, trans):
        rhs = np.asarray(rhs)
        if not self.complex and np.iscomplexobj(rhs):
            return self.solve(rhs.real, trans) + 1j * self.solve(rhs.imag, trans)
        b = np.asfortranarray(rhs, dtype=self._data.dtype)
        self._iparm[11] = self._TRANS[trans]
        x = self._call(33, b)
        if self.single:         # answers in double, like every other backend
            x = x.astype(complex if self.complex else float)
        return np.ascontiguousarray(x)

    def __del__(self):
        if getattr(self, "_alive", False):
            self._alive = False
            try:
                self._call(-1, np.zeros((self._n, 1), dtype=self._data.dtype))
            except Exception:  # interpreter shutdown: MKL may already be gone
                pass


class _SuperLU:
    """SciPy SuperLU; always available."""

    name = "superlu"

    def __init__(self, matrix):
        # A small diagonal pivot threshold keeps the fill-reducing ordering (measured: with
        # the default threshold SuperLU is unusable on Euler Jacobians). Minimum degree on
        # A^T + A: against COLAMD, 1.45x faster and 22 % less fill on the shifted medium
        # Euler operator, 25 % less fill (factor 1.2x slower) on the synthetic 1e5 block of
        # benchmarks/stability.py.
        self._lu = spla.splu(sp.csc_matrix(matrix), permc_spec="MMD_AT_PLUS_A",
                             diag_pivot_thresh=0.01, options={"SymmetricMode": False})
        self.nbytes = int(self._lu.L.nnz + self._lu.U.nnz) * self._lu.L.dtype.itemsize

    def solve(self, rhs, trans):
        if np.iscomplexobj(rhs) and not np.iscomplexobj(self._lu.L.data):
            return self.solve(rhs.real, trans) + 1j * self.solve(rhs.imag, trans)
        # column by column: SuperLU's blocked multi-RHS solve was measured 5-10x slower
        # than single-vector solves at n = 1e5 with 80 right-hand sides
        if rhs.ndim == 1:
            return self._lu.solve(rhs, trans=trans)
        out = np.empty(rhs.shape, dtype=np.result_type(rhs.dtype, self._lu.L.dtype))
        for j in range(rhs.shape[1]):
            out[:, j] = self._lu.solve(np.ascontiguousarray(rhs[:, j]), trans=trans)
        return out


class _Dense:
    """LAPACK LU of the densified matrix: the fastest choice for small operators (n < ~400)."""

    name = "dense"

    def __init__(self, matrix):
        import scipy.linalg as sla

        self._lu = sla.lu_factor(matrix.toarray() if sp.issparse(matrix) else np.asarray(matrix))
        self._sla = sla
        self.nbytes = int(self._lu[0].nbytes)

    def solve(self, rhs, trans):
        code = {"N": 0, "T": 1, "H": 2}[trans]
        return self._sla.lu_solve(self._lu, rhs, trans=code)


class _GmresILU:
    """GMRES preconditioned by an incomplete LU; for operators too big to factor."""

    name = "gmres"

    def __init__(self, matrix, drop_tol=1e-5, fill_factor=10, rtol=1e-12, maxiter=500):
        self._a = sp.csc_matrix(matrix)
        self._ilu = spla.spilu(self._a, drop_tol=drop_tol, fill_factor=fill_factor)
        self._rtol, self._maxiter = rtol, maxiter

    def solve(self, rhs, trans):
        a = {"N": self._a, "T": self._a.T, "H": self._a.conj().T}[trans]
        ilu = self._ilu
        prec = spla.LinearOperator(a.shape, dtype=a.dtype,
                                   matvec=lambda v: ilu.solve(v, trans=trans))
        rhs2 = rhs.reshape(rhs.shape[0], -1)
        out = np.empty_like(rhs2, dtype=np.result_type(a.dtype, rhs2.dtype))
        for j in range(rhs2.shape[1]):
            x, info = spla.gmres(a, rhs2[:, j], M=prec, rtol=self._rtol, atol=0.0,
                                 restart=100, maxiter=self._maxiter)
            if info != 0:
                raise ConvergenceError(f"GMRES did not converge (info={info})")
            out[:, j] = x
        return out.reshape(rhs.shape)


def _krylov_backend(matrix):
    """``factorize(a, "krylov")``: FGMRES on ``a`` with an ILU(0) of ``a`` itself (no
    approximate operator is known here; :class:`ShiftedSolver` passes one when it has it)."""
    from casflutter.krylov import KrylovSolver, build_preconditioner

    return KrylovSolver(matrix, build_preconditioner("ilu0", matrix))


_krylov_backend.name = "krylov"

BACKENDS = {"pardiso": _Pardiso, "superlu": _SuperLU, "dense": _Dense, "gmres": _GmresILU,
            "krylov": _krylov_backend}


def available_backends() -> list[str]:
    """Names of the backends usable on this machine."""
    return [name for name in BACKENDS if name != "pardiso" or has_pardiso()]


def auto_backend(n: int) -> str:
    """The backend ``"auto"`` means for an n x n operator."""
    if n <= 400:
        return "dense"
    return "pardiso" if has_pardiso() else "superlu"


def factorize(matrix, backend: str = "auto"):
    """Factor a sparse (or dense) matrix with the named backend."""
    if backend == "auto":
        backend = auto_backend(matrix.shape[0])
    try:
        cls = BACKENDS[backend]
    except KeyError:
        raise ValueError(f"unknown linear-solver backend {backend!r}; "
                         f"available: {', '.join(BACKENDS)}") from None
    return cls(matrix)


def cached_bytes_total() -> int:
    """Bytes cached by every live :class:`ShiftedSolver` of the process."""
    return sum(solver.cached_bytes for solver in list(_SOLVERS))


def _enforce_process_budget(newest: ShiftedSolver, newest_key) -> None:
    """Drop the least recently used factorisations and preconditioners of any live solver
    while all of them together hold more than PROCESS_CACHE_FRACTION of the memory (never
    the entry just made: the caller is about to use it)."""
    budget = PROCESS_CACHE_FRACTION * _physical_memory_gb() * 1e9
    solvers = list(_SOLVERS)
    total = sum(s.cached_bytes for s in solvers)
    while total > budget:
        entries = [(stamp, s, k) for s in solvers for k, stamp in s._used.items()
                   if not (s is newest and k == newest_key)]
        if not entries:
            return
        _, solver, (kind, shift) = min(entries, key=lambda e: e[0])
        before = solver.cached_bytes
        (solver._cache if kind == "f" else solver._pcache).pop(shift, None)
        solver._used.pop((kind, shift))
        solver.evictions += 1
        total -= before - solver.cached_bytes


@dataclass(eq=False)          # identity: solvers are kept in a WeakSet
class ShiftedSolver:
    """Solves ``(A - sigma V) x = b`` for complex shifts ``sigma``; LU cached per shift.

    Parameters
    ----------
    matrix : sparse (n, n)
        The operator A (real).
    mass : sparse (n, n), optional
        V; identity when omitted.
    backend : str
        Key of :data:`BACKENDS`, or ``"auto"``.
    cache_size : int
        Number of factorisations kept (least recently used are dropped).
    cache_gb : float, optional
        Memory the kept factorisations may hold together (GB); the least recently used
        are dropped beyond it, the newest always kept. Default: a quarter of the
        machine's memory (a complex LU of the tiny 3D Euler operator is ~1 GB, so eight
        of them were 8-10 GB). All live solvers together keep at most
        :data:`PROCESS_CACHE_FRACTION` of it (least recently used dropped first, in any
        solver; counted in ``evictions``).
    check_rtol : float
        Backward-error bound every solve is checked against.
    preconditioner : sparse (n, n), optional
        ``"krylov"`` backend only: an approximation of A (the first-order Euler Jacobian)
        whose shifted LU preconditions FGMRES on the exact ``A - sigma V`` (``precond``
        "lu1", the default when it is given). Without it, or with ``precond`` "ilu0" /
        "spilu", the preconditioner is built from the exact shifted operator.
    krylov : dict, optional
        ``"krylov"`` options: ``precond`` ("lu1", "lu1s": lu1 in single precision, "ilu0",
        "spilu"), ``rtol`` (relative
        residual, default :data:`casflutter.krylov.DEFAULT_RTOL`), ``restart``, ``maxiter``,
        ``reuse`` (a preconditioner built at sigma_p serves every sigma with
        ``|sigma - sigma_p| <= reuse``; default 0.1: the FGMRES iteration count with the lu1
        preconditioner is flat to |sigma - sigma_p| = 0.1 and grows 25-30 % at 0.2 on the
        tiny, coarse and medium Euler operators, benchmarks/krylov.py), ``block``
        (right-hand sides iterated together, default 8).
    """

    matrix: sp.spmatrix
    mass: sp.spmatrix | None = None
    backend: str = "auto"
    cache_size: int = 8
    cache_gb: float | None = None
    check_rtol: float = 1e-8
    counter: SolveCounter = field(default_factory=SolveCounter)
    preconditioner: sp.spmatrix | None = None
    krylov: dict | None = None

    def __post_init__(self):
        self.matrix = sp.csc_matrix(self.matrix)
        n = self.matrix.shape[0]
        self.mass = sp.identity(n, format="csc") if self.mass is None else sp.csc_matrix(self.mass)
        self._cache: OrderedDict = OrderedDict()
        self._used: dict = {}                            # ("f"|"p", shift) -> use stamp
        self.evictions = 0                               # dropped for the process budget
        _SOLVERS.add(self)
        if self.cache_gb is None:
            self.cache_gb = 0.25 * _physical_memory_gb()
        self._pcache: OrderedDict = OrderedDict()      # preconditioners by their shift
        self.fallbacks = 0
        opts = dict(self.krylov or {})
        unknown = set(opts) - {"precond", "rtol", "restart", "maxiter", "reuse", "block"}
        if unknown:
            raise ValueError(f"unknown krylov option(s) {sorted(unknown)}")
        opts.setdefault("precond", "lu1" if self.preconditioner is not None else "ilu0")
        opts.setdefault("reuse", 0.1)
        if opts["precond"] in ("lu1", "lu1s") and self.preconditioner is None:
            # the LU of the exact shifted operator would be the direct solve itself
            raise ValueError(f'krylov precond "{opts["precond"]}" needs the approximate '
                             'operator (preconditioner=)')
        self.krylov = opts
        if self.preconditioner is not None:
            self.preconditioner = sp.csc_matrix(self.preconditioner)

    def _preconditioner_for(self, sigma: complex):
        """A preconditioner for ``A - sigma V``: the cached one of the nearest shift when it
        lies within ``reuse``, else a new one of the shifted approximate operator."""
        from casflutter.krylov import build_preconditioner

        if self._pcache:
            near = min(self._pcache, key=lambda s: abs(s - sigma))
            if abs(near - sigma) <= self.krylov["reuse"]:
                self._pcache.move_to_end(near)
                self._used[("p", near)] = next(_RECENCY)
                return self._pcache[near]
        # lu1/lu1s factor the approximate operator (a complete LU of the exact one would be
        # the direct solve); ilu0 and spilu are incomplete factorisations of the exact one
        base = (self.preconditioner if self.krylov["precond"] in ("lu1", "lu1s")
                else self.matrix)
        sigma = complex(sigma)
        approx = ((base - sigma.real * self.mass) if sigma.imag == 0.0
                  else (base.astype(complex) - sigma * self.mass)).tocsc()
        prec = build_preconditioner(self.krylov["precond"], approx)
        self.counter.preconditioner_builds += 1
        self._pcache[sigma] = prec
        self._used[("p", sigma)] = next(_RECENCY)
        while len(self._pcache) > 1 and (len(self._pcache) > self.cache_size
                                         or self.cached_bytes > self.cache_gb * 1e9):
            self._used.pop(("p", self._pcache.popitem(last=False)[0]), None)
        _enforce_process_budget(self, ("p", sigma))
        return prec

    @property
    def n(self) -> int:
        return self.matrix.shape[0]

    def shifted(self, sigma: complex):
        """The matrix ``A - sigma V`` (complex unless sigma is real)."""
        sigma = complex(sigma)
        if sigma.imag == 0.0:
            return (self.matrix - sigma.real * self.mass).tocsc()
        return (self.matrix.astype(complex) - sigma * self.mass).tocsc()

    def _factor(self, sigma: complex):
        """(factor, shifted matrix, its Frobenius norm) for this shift, cached."""
        key = complex(sigma)
        if key in self._cache:
            self._cache.move_to_end(key)
            self._used[("f", key)] = next(_RECENCY)
            return self._cache[key]
        a = self.shifted(key)
        if self.backend == "krylov":
            from casflutter.krylov import KrylovSolver

            o = self.krylov
            kw = {k: o[k] for k in ("rtol", "restart", "maxiter", "block") if k in o}
            entry = [KrylovSolver(a, self._preconditioner_for(key), counter=self.counter, **kw),
                     a, spla.norm(a)]
        else:
            entry = [factorize(a, self.backend), a, spla.norm(a)]
            self.counter.factorizations += 1
        self._cache[key] = entry
        self._used[("f", key)] = next(_RECENCY)
        budget = self.cache_gb * 1e9
        while len(self._cache) > 1 and (len(self._cache) > self.cache_size
                                        or self.cached_bytes > budget):
            self._used.pop(("f", self._cache.popitem(last=False)[0]), None)
        _enforce_process_budget(self, ("f", key))
        return entry

    def clear(self) -> None:
        """Drop every cached factorisation, shifted matrix and preconditioner (the cache
        budget is per solver: a script that moves on to another system frees this one's)."""
        self._cache.clear()
        self._pcache.clear()
        self._used.clear()

    @property
    def cached_bytes(self) -> int:
        """Bytes held by the cached factorisations (those that report it), the shifted
        matrices kept for the residual checks and the cached preconditioners."""
        return (sum(getattr(e[0], "nbytes", 0) + _sparse_bytes(e[1])
                    for e in self._cache.values())
                + sum(getattr(p, "nbytes", 0) for p in self._pcache.values()))

    def solve(self, sigma: complex, rhs, trans: str = "N"):
        """``(A - sigma V)^{-1} rhs`` (``trans`` "T": transpose, "H": conjugate transpose).

        ``rhs`` may be (n,) or (n, k); the result has its shape. A solve failing its
        backward-error check is redone once with SuperLU (counted in ``fallbacks``); if that
        fails too, :class:`ConvergenceError` is raised.
        """
        rhs = np.asarray(rhs)
        entry = self._factor(sigma)
        dtype = np.result_type(rhs.dtype, complex if complex(sigma).imag else float)
        rhs = rhs.astype(dtype, copy=False)
        x = entry[0].solve(rhs, trans)
        self.counter.solves += 1 if rhs.ndim == 1 else rhs.shape[1]
        err = self._backward_error(entry, rhs, x, trans)
        # no direct fallback for Krylov: it exists for operators too big to factor (it
        # checks its own true residual and raises ConvergenceError)
        if err > self.check_rtol and entry[0].name not in ("superlu", "krylov"):
            entry[0] = _SuperLU(entry[1])
            self.counter.factorizations += 1
            self.fallbacks += 1
            x = entry[0].solve(rhs, trans)
            err = self._backward_error(entry, rhs, x, trans)
        if err > self.check_rtol:
            raise ConvergenceError(
                f"linear solve with backend {entry[0].name!r} failed its residual check "
                f"(backward error {err:.1e} at shift {complex(sigma):.6g})")
        return x

    @staticmethod
    def _backward_error(entry, rhs, x, trans):
        a = entry[1]
        if trans == "T":
            a = a.T
        elif trans == "H":
            a = a.conj().T
        res = np.linalg.norm(a @ x - rhs)
        # backward error, not the relative residual: robust to ill-conditioning near an
        # eigenvalue of A
        scale = entry[2] * np.linalg.norm(x) + np.linalg.norm(rhs)
        return res / scale if scale > 0 else 0.0
