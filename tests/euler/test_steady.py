"""Steady solves: convergence on the CI grid; validation on three levels (slow)."""

import numpy as np
import pytest

from casflutter.aero.euler import EulerFV, make_ogrid, solve_steady
from casflutter.aero.euler.steady import prolong_nested, solve_steady_sequenced


def test_subsonic_coarse_converges_quadratically():
    fv = EulerFV(make_ogrid("naca0012", "coarse"))
    r = solve_steady(fv, 0.5, 0.0)
    assert r.success and r.relative_residual <= 1e-10
    assert r.n_steps <= 15
    assert abs(r.cl) < 1e-8 and abs(r.cm) < 1e-8          # symmetric section, alpha 0
    assert 0 < r.cd < 0.02                                   # spurious drag, coarse grid


def test_transonic_tiny(tiny_transonic):
    _, r = tiny_transonic
    assert r.relative_residual <= 1e-10
    assert r.cl > 0.1


def test_failure_policy():
    fv = EulerFV(make_ogrid("naca0012", "tiny"))
    r = solve_steady(fv, 0.8, 1.25, maxiter=2)
    assert not r.success and len(r.residual_history) == 3
    from casflutter.errors import ConvergenceError
    with pytest.raises(ConvergenceError):
        solve_steady(fv, 0.8, 1.25, maxiter=2, on_failure="raise")


def test_grid_sequencing_tiny_to_coarse():
    levels = [EulerFV(make_ogrid("naca0012", lv)) for lv in ("tiny", "coarse")]
    w = levels[0].uniform_state(0.8, 1.25)
    np.testing.assert_array_equal(prolong_nested(w, *levels), levels[1].uniform_state(0.8, 1.25))
    rs = solve_steady_sequenced(levels, 0.8, 1.25)
    assert all(r.success for r in rs)
    direct = solve_steady(levels[1], 0.8, 1.25)
    assert rs[1].cl == pytest.approx(direct.cl, abs=1e-9)
    assert rs[1].n_steps < direct.n_steps


def test_line_search_replaces_rejections():
    """Newton from free stream at CFL 1e6 without the positivity cap: three steps are
    rejected (CFL cut tenfold each); with the line search none are, and the answer is the
    same. On the default PTC path it never engages (measured: 22 steps either way)."""
    fv = EulerFV(make_ogrid("naca0012", "coarse"))
    kw = dict(exact_switch=2.0, cfl0=1e6, max_change=10.0, growth_reject=3.0)
    plain = solve_steady(fv, 0.8, 1.25, **kw)
    searched = solve_steady(fv, 0.8, 1.25, max_backtracks=3, **kw)
    assert plain.success and searched.success
    assert plain.n_rejected >= 2 and searched.n_rejected < plain.n_rejected
    assert searched.timings["backtracks"] > 0
    assert searched.cl == pytest.approx(plain.cl, abs=1e-9)
    default = solve_steady(fv, 0.8, 1.25, max_backtracks=3)
    assert default.timings["backtracks"] == 0


def test_best_residual_cfl_law_does_not_stall_on_strong_shocks():
    """64A010 at M 0.9 (the Isogai section's strongest shocks), coarse, from free stream:
    the previous law (per-step residual ratio, |dP|/P <= 0.3) needs 34 steps, the default
    ("best" CFL, log cap 0.5) 23 (measured); same converged state."""
    fv = EulerFV(make_ogrid("naca64a010", "coarse"))
    old = solve_steady(fv, 0.9, 0.0, cfl_law="ser", cap="relative", max_change=0.3)
    new = solve_steady(fv, 0.9, 0.0)
    assert old.success and new.success
    assert new.n_steps <= 25 < old.n_steps
    assert new.cd == pytest.approx(old.cd, abs=1e-10)
    np.testing.assert_allclose(new.w, old.w, atol=1e-8)
    # the CFL never falls without a rejection (the per-step law cuts it after an increase)
    assert new.n_rejected == 0 and np.all(np.diff(new.cfl_history) >= 0)
    assert np.any(np.diff(old.cfl_history) < 0)


def test_positivity_cap_measures():
    from casflutter.aero.euler.fv import prim_to_cons
    from casflutter.aero.euler.steady import _max_change

    fv = EulerFV(make_ogrid("naca0012", "tiny"))
    P = np.tile([1.0, 0.5, 0.1, 1 / 1.4], (fv.n_cells, 1))
    w = prim_to_cons(P)
    for factor, log_cap, rel_cap in ((0.5, 0.5, 0.5), (2.0, 0.5, 1.0), (1.25, 0.2, 0.25)):
        Q = P.copy()
        Q[7, 3] *= factor                   # one cell's pressure scaled
        dw = prim_to_cons(Q) - w
        assert _max_change(fv, w, dw, "log") == pytest.approx(log_cap, rel=1e-12)
        assert _max_change(fv, w, dw, "relative") == pytest.approx(rel_cap, rel=1e-12)
    dw = np.zeros_like(w)
    dw[3, 0] = -2.0                         # negative density
    assert _max_change(fv, w, dw) == np.inf


def test_bad_law_and_failure_message():
    from casflutter.errors import CaseError, ConvergenceError

    fv = EulerFV(make_ogrid("naca0012", "tiny"))
    with pytest.raises(CaseError, match="cfl_law"):
        solve_steady(fv, 0.8, 1.25, cfl_law="fast")
    with pytest.raises(CaseError, match="cap"):
        solve_steady(fv, 0.8, 1.25, cap="none")
    with pytest.raises(ConvergenceError, match=r"after 2 steps .*\|R\|/\|R0\| of the last"):
        solve_steady(fv, 0.8, 1.25, maxiter=2, on_failure="raise")


@pytest.mark.slow
def test_naca0012_subsonic_drag_vanishes():
    cds = []
    for lv in ("coarse", "medium", "fine"):
        r = solve_steady(EulerFV(make_ogrid("naca0012", lv)), 0.5, 0.0)
        assert r.success
        cds.append(r.cd)
    assert cds[0] > cds[1] > cds[2] > 0
    order = np.log2((cds[0]) / (cds[1]))
    assert order > 1.5


@pytest.mark.slow
def test_naca0012_transonic_agard():
    """AGARD AR-211 test case: NACA 0012, M 0.8, alpha 1.25 deg; CL ~ 0.35, CD ~ 0.022."""
    names = ("coarse", "medium", "fine")
    rs = solve_steady_sequenced([EulerFV(make_ogrid("naca0012", lv)) for lv in names],
                                0.8, 1.25)
    assert all(r.success for r in rs)
    res = dict(zip(names, rs))
    assert res["fine"].cl == pytest.approx(0.35, abs=0.03)
    assert res["fine"].cd == pytest.approx(0.0225, abs=0.003)


def test_ptc_benchmark_smoke(tmp_path):
    """benchmarks/ptc.py on the tiny grid: both laws run from the same start and agree."""
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "ptc.py"
    spec = importlib.util.spec_from_file_location("bench_ptc", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "ptc.json"
    module.main(["--rows", "naca0012:tiny", "--out", str(out)])
    (row,) = json.loads(out.read_text())["rows"]
    assert set(row["runs"]) == {"baseline", "default"}
    assert all(r["converged"] for r in row["runs"].values())
    assert row["dcl"] < 1e-8 and row["dcd"] < 1e-8
