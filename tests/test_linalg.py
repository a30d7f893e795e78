"""Linear-solver backends: every backend against a dense reference, and the checked fallback."""

import numpy as np
import pytest
import scipy.sparse as sp

from casflutter.errors import ConvergenceError
from casflutter.linalg import BACKENDS, ShiftedSolver, auto_backend, factorize, has_pardiso


def _unsymmetric(n, seed=0):
    """A sparse, unsymmetric, well-conditioned convection-diffusion-like matrix (n, n)."""
    rng = np.random.default_rng(seed)
    main = 4.0 + rng.random(n)
    A = sp.diags([main, -1.0 - rng.random(n - 1), -0.3 * rng.random(n - 1),
                  0.5 * rng.random(n - 7)], [0, 1, -1, 7], format="csr")
    return A


DIRECT = ["superlu", "dense"] + (["pardiso"] if has_pardiso() else [])


@pytest.mark.parametrize("backend", DIRECT)
@pytest.mark.parametrize("shift", [0.0, 0.7j, 0.2 + 1.3j])
@pytest.mark.parametrize("trans", ["N", "T", "H"])
def test_backend_solves_match_dense(backend, shift, trans):
    A = _unsymmetric(600)
    a = (A - shift * sp.identity(600)).tocsr() if shift else A
    rng = np.random.default_rng(1)
    rhs = rng.standard_normal((600, 3)) + 1j * rng.standard_normal((600, 3))
    dense = a.toarray()
    op = {"N": dense, "T": dense.T, "H": dense.conj().T}[trans]
    x = factorize(a, backend).solve(rhs, trans)
    np.testing.assert_allclose(x, np.linalg.solve(op, rhs), rtol=1e-11, atol=1e-12)
    x1 = factorize(a, backend).solve(rhs[:, 0], trans)       # single right-hand side
    assert x1.shape == (600,)
    np.testing.assert_allclose(x1, x[:, 0], rtol=1e-11, atol=1e-12)


def test_auto_backend_choice():
    assert auto_backend(100) == "dense"
    assert auto_backend(10_000) == ("pardiso" if has_pardiso() else "superlu")


class _Garbage:
    """A backend that returns a wrong answer without complaint."""

    name = "garbage"

    def __init__(self, matrix):
        self.n = matrix.shape[0]

    def solve(self, rhs, trans):
        return np.ones_like(rhs)


def test_failed_check_falls_back_to_superlu(monkeypatch):
    monkeypatch.setitem(BACKENDS, "garbage", _Garbage)
    A = _unsymmetric(500)
    solver = ShiftedSolver(A, backend="garbage")
    rhs = np.random.default_rng(3).standard_normal(500)
    x = solver.solve(0.5j, rhs)
    np.testing.assert_allclose((A - 0.5j * sp.identity(500)) @ x, rhs, atol=1e-12)
    assert solver.fallbacks == 1 and solver.counter.factorizations == 2
    solver.solve(0.5j, rhs, "T")                # the replacement factor is cached
    assert solver.fallbacks == 1


def test_singular_operator_raises():
    A = sp.csr_matrix(_unsymmetric(500).toarray() * 0 + 1e-300)
    with pytest.raises((ConvergenceError, RuntimeError)):
        ShiftedSolver(A, backend="superlu").solve(0.0, np.ones(500))


@pytest.mark.parametrize("backend", ["superlu", pytest.param("pardiso", marks=pytest.mark.skipif(
    not has_pardiso(), reason="pypardiso not installed"))])
def test_factor_cache_keeps_to_its_memory_budget(backend):
    """The cache drops least recently used factorisations beyond ``cache_gb`` (the newest
    always stays) and reports the bytes it holds."""
    n = 2000
    rng = np.random.default_rng(0)
    A = (sp.random(n, n, density=2e-3, random_state=rng) + 4 * sp.identity(n)).tocsc()
    roomy = ShiftedSolver(A, backend=backend)
    for sigma in (0.1j, 0.2j, 0.3j):
        roomy.solve(sigma, np.ones(n))
    one = roomy.cached_bytes / 3
    assert len(roomy._cache) == 3 and one > 0
    tight = ShiftedSolver(A, backend=backend, cache_gb=1.5 * one / 1e9)
    for sigma in (0.1j, 0.2j, 0.3j):
        tight.solve(sigma, np.ones(n))
    assert list(tight._cache) == [0.3j] and tight.counter.factorizations == 3
    tight.solve(0.3j, np.ones(n))             # the kept one is reused
    assert tight.counter.factorizations == 3
    nothing = ShiftedSolver(A, backend=backend, cache_gb=0.0)
    nothing.solve(0.1j, np.ones(n))
    assert len(nothing._cache) == 1           # never below one


def test_superlu_hint_is_logged_once_for_euler_cases(monkeypatch, caplog):
    """Without pypardiso an Euler case logs one line (once per process) naming the fast
    extra; strip theory, a backend chosen in the case, or PARDISO present: no hint."""
    import dataclasses
    import logging
    from pathlib import Path

    import casflutter.api as api
    import casflutter.linalg as linalg
    from casflutter.case import load_case

    cases = Path(__file__).resolve().parents[1] / "cases"
    euler = load_case(cases / "naca0012_steady.yaml")
    monkeypatch.setattr(linalg, "has_pardiso", lambda: False)
    monkeypatch.setattr(api, "_SUPERLU_HINT", {"given": False})
    monkeypatch.setattr("platform.machine", lambda: "x86_64")
    monkeypatch.setattr("sys.platform", "linux")
    with caplog.at_level(logging.INFO, logger="casflutter"):
        first = api.superlu_hint(euler)
        second = api.superlu_hint(euler)
    assert first == second and 'pip install "casflutter[fast]"' in first
    assert [r.getMessage() for r in caplog.records] == [first] and "\n" not in first
    assert api.superlu_hint(load_case(cases / "goland.yaml")) is None
    chosen = dataclasses.replace(euler, aero=dataclasses.replace(euler.aero, backend="superlu"))
    assert api.superlu_hint(chosen) is None
    monkeypatch.setattr(linalg, "has_pardiso", lambda: True)
    assert api.superlu_hint(euler) is None


def test_clear_releases_the_cached_factorisations():
    import numpy as np
    import scipy.sparse as sp

    from casflutter.linalg import ShiftedSolver

    n = 600
    A = sp.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.2)], [-1, 0, 1],
                 format="csc")
    solver = ShiftedSolver(A, backend="superlu")
    b = np.ones(n)
    x = solver.solve(0.3j, b)
    assert solver.cached_bytes > 0 and solver.counter.factorizations == 1
    solver.clear()
    assert solver.cached_bytes == 0
    np.testing.assert_allclose(solver.solve(0.3j, b), x, rtol=1e-12)
    assert solver.counter.factorizations == 2          # factored again after clear()


def test_live_solvers_share_one_process_budget(monkeypatch):
    """Beyond PROCESS_CACHE_FRACTION of the memory, the least recently used factorisation
    of *any* live solver goes (here the other model's), never the one just made; the
    solves stay right, the dropped one is factored again when it is needed."""
    import casflutter.linalg as linalg

    n = 2000
    rng = np.random.default_rng(1)
    A = (sp.random(n, n, density=2e-3, random_state=rng) + 4 * sp.identity(n)).tocsc()
    b = np.ones(n)
    probe = ShiftedSolver(A, backend="superlu")
    probe.solve(0.1j, b)
    one = probe.cached_bytes
    del probe
    # room for 2.5 factorisations in the whole process (the other tests' solvers are
    # garbage by now; anything left alive counts against the budget too)
    import gc

    gc.collect()
    room = 2.5 * one + linalg.cached_bytes_total()
    monkeypatch.setattr(linalg, "_physical_memory_gb",
                        lambda: room / linalg.PROCESS_CACHE_FRACTION / 1e9)
    # (their own budgets roomy: the process one is under test)
    first, second = (ShiftedSolver(A, backend="superlu", cache_gb=10.0) for _ in range(2))
    x1 = first.solve(0.1j, b)
    first.solve(0.2j, b)
    first.solve(0.1j, b)                      # 0.1j used more recently than 0.2j
    second.solve(0.3j, b)                     # a third factorisation: 0.2j of `first` goes
    assert list(first._cache) == [0.1j] and list(second._cache) == [0.3j]
    assert first.evictions == 1 and second.evictions == 0
    assert linalg.cached_bytes_total() <= room
    np.testing.assert_allclose(first.solve(0.1j, b), x1, rtol=1e-12)
    assert first.counter.factorizations == 2  # 0.1j kept: no new factorisation
    first.solve(0.2j, b)                      # dropped: factored again
    assert first.counter.factorizations == 3
