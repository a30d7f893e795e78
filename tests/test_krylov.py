"""The Krylov backend (casflutter.krylov) against the direct solves, on small Euler Jacobians."""

import dataclasses
import importlib.util

import numpy as np
import pytest
import scipy.sparse as sp

from casflutter.aero.euler import EulerFV, make_ogrid, solve_steady
from casflutter.errors import ConvergenceError
from casflutter.krylov import DEFAULT_RTOL, KrylovSolver, build_preconditioner
from casflutter.linalg import ShiftedSolver

HAS_NUMBA = importlib.util.find_spec("numba") is not None
MACH = 0.85


@pytest.fixture(scope="module")
def euler_ops():
    """A_ff (second order) and its first-order counterpart, NACA 64A010 M 0.85, tiny grid."""
    fv = EulerFV(make_ogrid("naca64a010", "tiny"))
    res = solve_steady(fv, MACH, 0.0)
    assert res.success
    scale = -(0.5 / MACH) * sp.diags(1.0 / np.repeat(fv.volumes(), 4))
    A = sp.csc_matrix(scale @ fv.jacobian(res.w, MACH, 0.0))
    A1 = sp.csc_matrix(scale @ fv.jacobian(res.w, MACH, 0.0, order=1))
    return fv, res, A, A1


def _solvers(A, A1, precond, **opts):
    direct = ShiftedSolver(A, backend="superlu")
    kry = ShiftedSolver(A, backend="krylov", preconditioner=A1 if precond == "lu1" else None,
                        krylov={"precond": precond, **opts})
    return direct, kry


def _residual(A, sigma, x, b, trans):
    a = (A - sigma * sp.identity(A.shape[0])).tocsc()
    a = {"N": a, "T": a.T, "H": a.conj().T}[trans]
    return np.linalg.norm(a @ x - b, axis=0) / np.linalg.norm(b, axis=0)


@pytest.mark.parametrize("precond", ["lu1", pytest.param("ilu0", marks=pytest.mark.skipif(
    not HAS_NUMBA, reason="numba not installed"))])
@pytest.mark.parametrize("sigma", [0.0, 0.3j, 0.05 + 0.45j])
@pytest.mark.parametrize("trans", ["N", "T", "H"])
def test_krylov_equals_direct(euler_ops, precond, sigma, trans):
    _, _, A, A1 = euler_ops
    rng = np.random.default_rng(1)
    b = rng.standard_normal((A.shape[0], 4)) + 1j * rng.standard_normal((A.shape[0], 4))
    direct, kry = _solvers(A, A1, precond)
    for rhs in (b[:, 0].real, b):                  # one real rhs, then a block of 2m = 4
        x = kry.solve(sigma, rhs, trans=trans)
        xd = direct.solve(sigma, rhs, trans=trans)
        assert x.shape == rhs.shape
        assert np.all(_residual(A, sigma, x.reshape(len(x), -1), rhs.reshape(len(x), -1),
                                trans) <= DEFAULT_RTOL)
        # the condition number of A - sigma I is ~1e2 here: 1e-10 residual, 1e-8 solution
        assert np.linalg.norm(x - xd) <= 1e-8 * np.linalg.norm(xd)
    assert kry.counter.factorizations == 0 and kry.counter.preconditioner_builds == 1


def test_counts(euler_ops):
    _, _, A, A1 = euler_ops
    _, kry = _solvers(A, A1, "lu1")
    b = np.random.default_rng(2).standard_normal((A.shape[0], 3))
    kry.solve(0.3j, b)
    kry.solve(0.3j, b[:, 0], trans="T")
    c = kry.counter
    assert c.solves == 4 and c.factorizations == 0 and c.preconditioner_builds == 1
    # right preconditioning: one preconditioner application per Arnoldi step, and one extra
    # operator product per restart cycle for the true residual
    assert c.preconditioner_applies == c.iterations > 0
    assert c.iterations < c.matvecs <= c.iterations + 4 * (1 + c.iterations // 60 + 1)


def test_preconditioner_reused_across_nearby_shifts(euler_ops):
    """Built at 0.30i, it serves 0.38i (inside reuse = 0.1) and still converges; 0.5i (far)
    gets its own."""
    _, _, A, A1 = euler_ops
    direct, kry = _solvers(A, A1, "lu1")
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    kry.solve(0.30j, b)
    its0 = kry.counter.iterations
    x = kry.solve(0.38j, b)
    assert kry.counter.preconditioner_builds == 1
    assert np.linalg.norm(x - direct.solve(0.38j, b)) <= 1e-8 * np.linalg.norm(x)
    assert kry.counter.iterations - its0 < 2 * its0       # the growth the rule allows
    kry.solve(0.5j, b)
    assert kry.counter.preconditioner_builds == 2


def test_non_convergence_raises_with_the_residual(euler_ops):
    _, _, A, A1 = euler_ops
    _, kry = _solvers(A, A1, "lu1", maxiter=1)
    with pytest.raises(ConvergenceError, match=r"after 1 iterations") as info:
        kry.solve(0.3j, np.ones(A.shape[0]))
    assert info.value.iterations == 1 and info.value.residual > DEFAULT_RTOL
    assert f"{info.value.residual:.2e}" in str(info.value)


def test_flexible_gmres_restarts_to_the_same_answer(euler_ops):
    """A short restart (many cycles) converges to the same solution as the default."""
    _, _, A, A1 = euler_ops
    a = (A - 0.3j * sp.identity(A.shape[0])).tocsc()
    prec = build_preconditioner("lu1", (A1 - 0.3j * sp.identity(A.shape[0])).tocsc())
    b = np.random.default_rng(4).standard_normal(A.shape[0])
    x1 = KrylovSolver(a, prec, restart=10, maxiter=2000).solve(b)
    x2 = KrylovSolver(a, prec).solve(b)
    assert np.linalg.norm(x1 - x2) <= 1e-8 * np.linalg.norm(x2)


def test_ilu0_needs_numba_and_says_which_extra(monkeypatch):
    import sys

    from casflutter import krylov

    monkeypatch.setattr(krylov, "_ILU_KERNELS", {})
    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(ImportError, match=r"casflutter\[krylov\]"):
        build_preconditioner("ilu0", sp.identity(4, format="csr"))


def test_steady_newton_krylov_matches_direct(euler_ops):
    fv, res, _, _ = euler_ops
    r = solve_steady(fv, MACH, 0.0, backend="krylov")
    assert r.success and r.backend == "krylov"
    assert r.timings["preconditioner_builds"] < r.n_exact       # reused across steps
    assert r.cl == pytest.approx(res.cl, abs=1e-10) and r.cd == pytest.approx(res.cd, abs=1e-10)


def test_isogai_schur_eigenvalue_through_krylov_equals_direct():
    """One Schur Newton eigenvalue of the Isogai tiny case, direct vs Krylov resolvent."""
    from casflutter.api import build_model
    from casflutter.case import load_case
    from casflutter.stability.eigen import initial_guess, solve_eigen

    case = load_case("cases/isogai_a.yaml")
    case = dataclasses.replace(case, flight=dataclasses.replace(case.flight, mach=MACH))
    lams = []
    for backend in ("auto", "krylov"):
        model = build_model(dataclasses.replace(
            case, aero=dataclasses.replace(case.aero, level="tiny", backend=backend)))
        system, b = model.system, model.basis
        assert system.resolvent.solver.backend == backend
        blocks = system.blocks(b.omega, b.phi, b.damping, model.flight)
        lam0, p0 = initial_guess(blocks, 0)
        sol = solve_eigen(system, blocks, lam0, p0, tol=1e-12)
        assert sol.success
        lams.append(sol.eigenvalue)
        if backend == "krylov":
            c = system.resolvent.counter
            assert c.factorizations == 0 and c.iterations > 0
    assert abs(lams[1] - lams[0]) <= 1e-8 * abs(lams[0])


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("trans", ["N", "T", "H"])
def test_block_ilu0_sweeps_equal_the_single_ones(euler_ops, trans):
    _, _, A, _ = euler_ops
    P = build_preconditioner("ilu0", (A - (0.05 + 0.4j) * sp.identity(A.shape[0])).tocsc())
    rng = np.random.default_rng(7)
    V = rng.standard_normal((A.shape[0], 3)) + 1j * rng.standard_normal((A.shape[0], 3))
    block = P.solve(V, trans)
    for j in range(3):
        single = P.solve(V[:, j], trans)
        assert np.abs(block[:, j] - single).max() <= 1e-13 * np.abs(single).max()


def test_block_fgmres_takes_each_column_its_own_iterations(euler_ops):
    """Lockstep block FGMRES = one FGMRES per column: same solutions to the tolerance and the
    same iteration count per column (the columns do not share a Krylov space), one block
    product per step; a zero column stays zero, and a column that converges leaves."""
    from casflutter.krylov import fgmres, fgmres_block

    _, _, A, A1 = euler_ops
    sigma = 0.3j
    a = (A - sigma * sp.identity(A.shape[0])).tocsr()
    prec = build_preconditioner("lu1", (A1 - sigma * sp.identity(A.shape[0])).tocsc())
    rng = np.random.default_rng(5)
    B = rng.standard_normal((A.shape[0], 3)) + 0j
    B[:, 1] = a @ np.ones(A.shape[0])          # a smooth solution: another iteration count
    B[:, 2] = 0.0
    calls = []

    def matvec(V):
        calls.append(V.shape[1])
        return a @ V

    X, its, res = fgmres_block(matvec, B, lambda V: prec.solve(V), restart=15, dtype=complex)
    assert np.all(res <= DEFAULT_RTOL) and its[2] == 0 and np.all(X[:, 2] == 0)
    for j in (0, 1):
        x, k, r = fgmres(lambda v: a @ v, B[:, j], prec.solve, restart=15, dtype=complex)
        assert k == its[j]
        assert np.linalg.norm(X[:, j] - x) <= 1e-9 * np.linalg.norm(x)
    assert its[0] != its[1]
    # the zero column never enters the block; the first to converge leaves it
    assert max(calls) == 2 and min(calls) == 1


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_ilu0_is_built_from_the_exact_operator_even_with_an_approximation(euler_ops):
    """precond "ilu0" with A1 given: the ILU(0) of A - sigma I, not of A1 - sigma I (the
    approximation is lu1's only), so the counts equal those without A1."""
    _, _, A, A1 = euler_ops
    b = np.random.default_rng(5).standard_normal((A.shape[0], 2))
    with_a1 = ShiftedSolver(A, backend="krylov", preconditioner=A1, krylov={"precond": "ilu0"})
    without = ShiftedSolver(A, backend="krylov")
    x1, x2 = with_a1.solve(0.3j, b), without.solve(0.3j, b)
    assert with_a1.counter.iterations == without.counter.iterations
    assert np.array_equal(x1, x2)


def test_lu1_needs_the_approximate_operator(euler_ops):
    _, _, A, _ = euler_ops
    with pytest.raises(ValueError, match="lu1.*approximate operator"):
        ShiftedSolver(A, backend="krylov", krylov={"precond": "lu1"})
