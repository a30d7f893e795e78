"""The 3D Euler Krylov resolvent with the "lu1" preconditioner (the LU of the shifted
first-order operator) against the direct solve.

Default run: a wing grid smaller than "tiny" (16 x 6 x (4 + 2 + 3) cells, 4 320 unknowns:
seconds); the tiny grid (25 600 unknowns, whose direct complex LU takes ~1 GB and half a
minute) is the ``slow`` variant. The operators are taken about a wavy (non-steady) state:
the linearisation and the preconditioner do not need a steady one."""

import numpy as np
import pytest
import scipy.sparse as sp

from casflutter.aero.euler.fv import prim_to_cons
from casflutter.aero.euler.wing import EulerWing
from casflutter.api import EULER3D_LU1_MAX, resolvent_preconditioner
from casflutter.krylov import DEFAULT_RTOL
from casflutter.linalg import ShiftedSolver, has_pardiso, pardiso_analysis
from casflutter.stability.schur import Resolvent

M = 0.5


@pytest.fixture(scope="module", params=[(16, 6, 4, 2, 3),
                                        pytest.param("tiny", marks=pytest.mark.slow)])
def ops(request):
    """(wing, state, operators) about a wavy state."""
    wing = EulerWing(6.096, 1.8288, 0.33, level=request.param, alpha_deg=1.0)
    fv = wing.fv
    rng = np.random.default_rng(0)
    P = np.tile(fv.freestream_primitives(M, wing.alpha_deg), (fv.n_cells, 1))
    xc = fv.grid.cell_centres().reshape(-1, 3, order="F")
    P[:, 0] *= 1 + 0.02 * np.sin(xc @ rng.standard_normal(3))
    P[:, 4] *= 1 + 0.02 * np.cos(xc @ rng.standard_normal(3))
    state = wing.state_at(M, prim_to_cons(P), None)
    return wing, state, wing.operators(state)


def test_first_order_operator_is_the_seven_block_stencil(ops):
    wing, state, o = ops
    A, A1 = sp.csr_matrix(o.A_ff), sp.csr_matrix(o.A_ff_approx)
    fv = wing.fv
    nv = fv.nv
    assert A1.shape == A.shape == (nv * fv.n_cells,) * 2
    # at most 7 dense 5x5 blocks a cell row (the cell and its 6 face neighbours), stored
    # without the zeros of the second-order pattern: those would be fill for the LU
    assert np.diff(A1.indptr).max() <= 7 * nv and np.count_nonzero(A1.data) == A1.nnz
    assert A1.nnz < 0.6 * A.nnz          # tiny: 30 against 54 entries a row
    # it is -(1/2M) V^-1 dR1/dw, the first-order Jacobian of the same state
    X = wing.motion.positions(np.zeros(wing.motion.n_q))
    w = np.asarray(state.w0).reshape(fv.n_cells, nv)
    J1 = fv.jacobian(w, M, wing.alpha_deg, X, order=1)
    ref = -(0.5 / M) * sp.diags(1.0 / np.repeat(fv.volumes(X), nv)) @ J1
    assert abs(A1 - ref).max() <= 1e-12 * abs(ref).max()


@pytest.mark.parametrize("precond", ["lu1", "lu1s"])
def test_lu1_resolvent_equals_the_direct_solve(ops, precond):
    """FGMRES with the double ("lu1") or single ("lu1s") precision first-order LU gives the
    direct solution of the exact operator, plain and transposed (one preconditioner)."""
    _, _, o = ops
    rng = np.random.default_rng(1)
    b = (np.asarray(o.B0 @ rng.standard_normal((o.B0.shape[1], 3)))
         + 1j * rng.standard_normal((o.A_ff.shape[0], 3)))
    sigma = -0.01 + 0.3j
    direct = ShiftedSolver(o.A_ff, backend="pardiso" if has_pardiso() else "superlu")
    kry = ShiftedSolver(o.A_ff, backend="krylov", preconditioner=o.A_ff_approx,
                        krylov={"precond": precond})
    a = (o.A_ff - sigma * sp.identity(o.A_ff.shape[0])).tocsc()
    for trans, op in (("N", a), ("T", a.T)):
        x, xd = kry.solve(sigma, b, trans=trans), direct.solve(sigma, b, trans=trans)
        assert np.all(np.linalg.norm(op @ x - b, axis=0) / np.linalg.norm(b, axis=0)
                      <= DEFAULT_RTOL)
        assert np.linalg.norm(x - xd) <= 1e-9 * np.linalg.norm(xd)
    c = kry.counter
    assert c.factorizations == 0 and c.preconditioner_builds == 1 and c.solves == 6
    # the first-order LU keeps FGMRES short (measured 39 / 59 per column, plain /
    # transposed, on tiny; block ILU(0) 63 and 174 on tiny and coarse)
    assert c.iterations / 6 < 70


def test_lu1_is_reused_within_reuse_and_rebuilt_beyond(ops):
    """One lu1 built at 0.30i serves 0.35i and 0.38i (|d sigma| <= reuse = 0.1); 0.6i gets
    its own. Every solve still meets the residual (ShiftedSolver checks it)."""
    _, _, o = ops
    b = o.B0[:, :1].toarray()
    s = Resolvent(o, backend="krylov").solver
    assert s.krylov["precond"] == "lu1"           # the default when A_ff_approx is given
    its = []
    for sigma in (0.30j, 0.35j, 0.38j):
        before = s.counter.iterations
        s.solve(sigma, b)
        its.append(s.counter.iterations - before)
    assert s.counter.preconditioner_builds == 1 and s.counter.solves == 3
    assert max(its) <= 1.3 * its[0] + 4
    s.solve(0.6j, b)
    assert s.counter.preconditioner_builds == 2


def test_preconditioner_choice_from_the_case_key():
    assert resolvent_preconditioner("ilu0", 1000) == "ilu0"
    assert resolvent_preconditioner("lu1", 10**7) == "lu1"
    assert resolvent_preconditioner("auto", EULER3D_LU1_MAX) == (
        "lu1s" if has_pardiso() else "ilu0")
    assert resolvent_preconditioner("auto", EULER3D_LU1_MAX + 1) == "ilu0"


@pytest.mark.skipif(not has_pardiso(), reason="pypardiso not installed")
def test_pardiso_analysis_predicts_the_factor_it_builds(ops):
    from casflutter.krylov import build_preconditioner

    _, _, o = ops
    a1 = (o.A_ff_approx - 0.3j * sp.identity(o.A_ff.shape[0])).tocsr()
    pred = pardiso_analysis(a1)
    built = build_preconditioner("lu1", a1)
    assert pred["nnz_factor"] == built.nnz_factor > a1.nnz
    assert pred["factor_gb"] == pytest.approx(16 * built.nnz_factor / 1e9)
    assert pred["memory_gb"] >= pred["factor_gb"]
