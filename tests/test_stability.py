"""Coupled stability: Schur Newton vs assembled matrices, series, tracking, Hopf, IFT."""

import casadi as ca
import numpy as np
import pytest

from casflutter.api import build_model, flutter_case, track_case
from casflutter.aero.strip import StripTheory
from casflutter.flight import FlightCondition
from casflutter.stability.eigen import initial_guess, solve_eigen
from casflutter.stability.flutter import eigen_sensitivity, solve_flutter, start_from_track
from casflutter.stability.residual import SchurResidual
from casflutter.stability.schur import InterfaceResolventCallback
from casflutter.stability.system import CoupledSystem
from casflutter.stability.tracking import track
from casflutter.structure.modes import normal_modes
from casflutter.structure.section import TypicalSection


def hodges_pierce():
    """Hodges & Pierce section: a=-1/5, e=-1/10, mu=20, r^2=6/25, sigma=2/5."""
    ts = TypicalSection(semichord=1.0, a=-0.2, x_alpha=0.1, r2=0.24, sigma=0.4, mu=20.0,
                        omega_alpha=100.0)
    basis = normal_modes(ts.structure(), None, 2)
    aero = StripTheory.section(1.0, ts.x_elastic_axis)
    flight = FlightCondition.from_speed_density(100.0, 1.225)
    ops = aero.operators(aero.steady(flight))
    return ts, basis, CoupledSystem(ops, ts.transfer(ops.interface)), flight


@pytest.fixture(scope="module")
def goland():
    model = build_model("cases/goland.yaml")
    return model, track_case(model)


def _check_against_full(system, basis, flight):
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    full = np.linalg.eigvals(system.full_matrix(basis.omega, basis.phi, basis.damping, flight))
    for j in range(basis.n_modes):
        lam0, p0 = initial_guess(blocks, j)
        sol = solve_eigen(system, blocks, lam0, p0, tol=1e-12)
        assert sol.success
        err = np.min(np.abs(full - sol.eigenvalue)) / abs(sol.eigenvalue)
        assert err <= 1e-10


@pytest.mark.parametrize("speed", [50.0, 150.0, 210.0, 260.0])
def test_schur_equals_full_matrix_typical_section(speed):
    _, basis, system, flight = hodges_pierce()
    _check_against_full(system, basis, flight.with_parameter("speed", speed))


@pytest.mark.parametrize("speed", [60.0, 120.0, 140.0])
def test_schur_equals_full_matrix_goland(goland, speed):
    model, _ = goland
    _check_against_full(model.system, model.basis, model.flight.with_parameter("speed", speed))


def test_series_error_decays_like_ratio_power_K():
    _, basis, system, flight = hodges_pierce()
    res = system.resolvent
    shift = 0.4j
    exact_at = lambda lam: res.interface(lam)
    for terms in (1, 2, 3):
        series = res.series(shift, terms)
        deltas = np.array([0.01, 0.02, 0.04]) * series.radius
        errors = [np.linalg.norm(series.evaluate(shift + d) - exact_at(shift + d))
                  for d in deltas]
        slopes = np.diff(np.log(errors)) / np.diff(np.log(deltas))
        np.testing.assert_allclose(slopes, terms, atol=0.1)


def test_fluid_part_completes_the_full_eigenvector(goland):
    model, _ = goland
    b, system = model.basis, model.system
    flight = model.flight.with_parameter("speed", 130.0)
    blocks = system.blocks(b.omega, b.phi, b.damping, flight)
    lam0, p0 = initial_guess(blocks, 1)
    sol = solve_eigen(system, blocks, lam0, p0, tol=1e-12, fluid=True)
    full = system.full_matrix(b.omega, b.phi, b.damping, flight)
    w = np.concatenate([sol.fluid_vector, sol.eigenvector])
    assert np.linalg.norm(full @ w - sol.eigenvalue * w) <= 1e-10 * np.linalg.norm(w)


def test_newton_methods_agree_and_chord_converges():
    _, basis, system, flight = hodges_pierce()
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    lam0, p0 = initial_guess(blocks, 1)
    exact = solve_eigen(system, blocks, lam0, p0, method="exact", tol=1e-12)
    chord = solve_eigen(system, blocks, lam0, p0, method="chord", tol=1e-12)
    assert exact.success and chord.success
    assert exact.iterations <= 6
    assert abs(chord.eigenvalue - exact.eigenvalue) <= 1e-10 * abs(exact.eigenvalue)
    series = solve_eigen(system, blocks, lam0, p0, method="series", terms=4, tol=1e-12)
    assert series.success and series.factorizations <= 2


def test_non_convergence_is_reported():
    _, basis, system, flight = hodges_pierce()
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    lam0, p0 = initial_guess(blocks, 0)
    sol = solve_eigen(system, blocks, lam0, p0, maxiter=1, tol=1e-14)
    assert not sol.success and len(sol.residual_history) == 2
    from casflutter.errors import ConvergenceError

    with pytest.raises(ConvergenceError):
        solve_eigen(system, blocks, lam0, p0, maxiter=1, tol=1e-14, on_failure="raise")


def test_typical_section_flutter_jones_wagner():
    # Hodges & Pierce, Introduction to Structural Dynamics and Aeroelasticity (2011),
    # R.T. Jones two-lag Wagner: U/(b omega_theta) = 2.170, omega/omega_theta = 0.644
    ts, basis, system, flight = hodges_pierce()
    tr = track(system, basis, flight, "speed", np.linspace(50, 300, 26))
    onset = [c for c in tr.crossings if c.kind == "onset"]
    assert len(onset) == 1
    assert onset[0].value / 100.0 == pytest.approx(2.170, rel=5e-3)
    mu0, p0, j, k = start_from_track(tr, onset[0])
    lam0 = tr.eigenvalues[k, j] * 1.0 / mu0
    res = SchurResidual(system, ts.structure(), basis, route="2")
    fp = solve_flutter(res, flight, "speed", mu0, lam0, p0)
    assert fp.success
    assert fp.value / 100.0 == pytest.approx(2.170, rel=5e-3)
    assert fp.frequency / 100.0 == pytest.approx(0.644, rel=5e-3)


def test_tracking_keeps_identity_through_coalescence():
    _, basis, system, flight = hodges_pierce()
    coarse_values = np.linspace(50, 300, 11)
    coarse = track(system, basis, flight, "speed", coarse_values)
    fine = track(system, basis, flight, "speed", np.linspace(50, 300, 251))
    assert coarse.success and fine.success
    np.testing.assert_allclose(coarse.eigenvalues, fine.eigenvalues[::25], rtol=1e-8)
    # the two frequencies approach each other (coalescence) before flutter
    gap = np.abs(np.diff(fine.frequency, axis=1)).ravel()
    assert gap.min() < 0.3 * gap[0]


def test_goland_flutter_by_tracking_and_hopf(goland):
    # Goland (1945): 137.2 m/s, 70.7 rad/s at sea level
    model, tr = goland
    onset = [c for c in tr.crossings if c.kind == "onset"]
    assert onset and onset[0].value == pytest.approx(137.2, rel=0.02)
    assert onset[0].frequency == pytest.approx(70.7, rel=0.02)
    (fp,) = flutter_case(model, tr)
    assert fp.success
    assert fp.value == pytest.approx(137.2, rel=0.02)
    assert fp.frequency == pytest.approx(70.7, rel=0.02)
    # the Hopf eigenvalue lies on the imaginary axis of the assembled matrix
    flight = model.flight.with_parameter("speed", fp.value)
    b = model.basis
    full = np.linalg.eigvals(model.system.full_matrix(b.omega, b.phi, b.damping, flight))
    kappa = fp.frequency * model.system.ref_length / fp.value
    nearest = full[np.argmin(np.abs(full - 1j * kappa))]
    assert abs(nearest.real) <= 1e-8
    assert abs(nearest.imag - kappa) <= 1e-8


def _fd(f, theta, i, rel=2e-3):
    h = rel * max(abs(theta[i]), 1e-3)
    vals = []
    for k in (2, 1, -1, -2):
        t = theta.copy()
        t[i] += k * h
        vals.append(f(t))
    return (8 * (vals[1] - vals[2]) - (vals[0] - vals[3])) / (12 * h)


def test_flutter_speed_sensitivities_match_finite_differences(goland):
    model, tr = goland
    (fp,) = flutter_case(model, tr)
    res = model.residual("2")
    crossing = [c for c in tr.crossings if c.kind == "onset"][0]
    mu0, p0, j, k = start_from_track(tr, crossing)
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / mu0
    theta = model.structure.pack()
    value = lambda t: solve_flutter(res, model.flight, "speed", mu0, lam0, p0, theta=t,
                                    sensitivities=False).value
    for name in ("GJ", "mass_per_length", "centre_of_gravity", "I_alpha"):
        i = model.structure.index(name)
        fd = _fd(value, theta, i)
        assert fp.sensitivities[name][0] == pytest.approx(fd, rel=1e-6, abs=1e-12)


def test_flutter_altitude_and_its_sensitivity():
    model = build_model("cases/goland.yaml")
    flight = FlightCondition.from_mach_altitude(0.5, 5.0)
    tr = track(model.system, model.basis, flight, "altitude", np.linspace(12.0, 0.0, 25),
               modes=[0, 1])
    onset = [c for c in tr.crossings]
    assert onset, tr.summary()
    mu0, p0, j, k = start_from_track(tr, onset[0])
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / flight.with_parameter(
        "altitude", mu0).speed
    res = model.residual("2")
    fp = solve_flutter(res, flight, "altitude", mu0, lam0, p0)
    assert fp.success and 0.0 < fp.value < 12.0
    theta = model.structure.pack()
    i = model.structure.index("GJ")
    fd = _fd(lambda t: solve_flutter(res, flight, "altitude", mu0, lam0, p0, theta=t,
                                     sensitivities=False).value, theta, i)
    assert fp.sensitivities["GJ"][0] == pytest.approx(fd, rel=1e-6)


def test_damping_sensitivity_matches_finite_differences():
    ts, basis, system, flight = hodges_pierce()
    flight = flight.with_parameter("speed", 200.0)
    res = SchurResidual(system, ts.structure(), basis, route="2")
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    lam0, p0 = initial_guess(blocks, 1)
    sol = solve_eigen(system, blocks, lam0, p0, tol=1e-13)
    sens = eigen_sensitivity(res, flight, sol)
    structure = ts.structure()
    theta = structure.pack()
    from casflutter.structure.modes import ModeMap

    mode_map = ModeMap(structure, basis)

    def real_part(t):
        b = mode_map.numeric(t)
        bl = system.blocks(b.omega, b.phi, b.damping, flight)
        return solve_eigen(system, bl, sol.eigenvalue, sol.eigenvector, tol=1e-14
                           ).eigenvalue_physical.real

    for i, name in enumerate(structure.names):
        fd = _fd(real_part, theta, i, rel=1e-5)
        assert sens.d_real[i] == pytest.approx(fd, rel=1e-6, abs=1e-9), name


def test_resolvent_callback_jacobian_matches_finite_differences():
    _, basis, system, flight = hodges_pierce()
    cb = InterfaceResolventCallback(system.resolvent)
    s_re, s_im = ca.MX.sym("a"), ca.MX.sym("b")
    h_re, h_im = cb(s_re, s_im)
    jac = ca.Function("j", [s_re, s_im], [ca.jacobian(ca.vec(h_re), ca.vertcat(s_re, s_im)),
                                          ca.jacobian(ca.vec(h_im), ca.vertcat(s_re, s_im))])
    x = (-0.05, 0.4)
    j_re, j_im = (np.array(v) for v in jac(*x))
    h = 1e-6
    H = lambda a, b: system.resolvent.interface(complex(a, b))
    d_re = (H(x[0] + h, x[1]) - H(x[0] - h, x[1])) / (2 * h)
    d_im = (H(x[0], x[1] + h) - H(x[0], x[1] - h)) / (2 * h)
    np.testing.assert_allclose(j_re[:, 0], d_re.real.T.ravel(), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(j_re[:, 1], d_im.real.T.ravel(), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(j_im[:, 0], d_re.imag.T.ravel(), rtol=1e-7, atol=1e-9)


def test_projected_resolvent_callback_derivatives_match_finite_differences(goland):
    from casflutter.stability.schur import ProjectedResolventCallback

    model, _ = goland
    system, phi = model.system, model.basis.phi[:, :3]
    cb = ProjectedResolventCallback(system.resolvent, system.transfer, 3)
    sigma = (-0.02, 0.45)
    a, b, P = ca.MX.sym("a"), ca.MX.sym("b"), ca.MX.sym("P", *phi.shape)
    g_re, g_im = cb(a, b, P)
    x = ca.vertcat(a, b, ca.vec(P))
    out = ca.vertcat(ca.vec(g_re), ca.vec(g_im))
    w = ca.MX.sym("w", out.shape[0])
    forward = ca.Function("f", [a, b, P], [ca.jacobian(out, x)])
    reverse = ca.Function("r", [a, b, P, w], [ca.gradient(ca.dot(w, out), x)])

    def value(xv):
        g = [np.array(v) for v in cb(xv[0], xv[1], xv[2:].reshape(phi.shape, order="F"))]
        return np.concatenate([g[0].ravel(order="F"), g[1].ravel(order="F")])

    x0 = np.concatenate([sigma, phi.ravel(order="F")])
    fd = np.zeros((out.shape[0], x0.size))
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = 1e-6 * max(1.0, abs(x0[i]))
        fd[:, i] = (value(x0 + e) - value(x0 - e)) / (2 * e[i])
    jf = np.array(forward(*sigma, phi))
    seeds = np.random.default_rng(0).standard_normal(out.shape[0])
    jr = np.array(reverse(*sigma, phi, seeds)).ravel()
    assert np.abs(jf - fd).max() <= 1e-7 * np.abs(fd).max()
    assert np.abs(jr - fd.T @ seeds).max() <= 1e-7 * np.abs(fd.T @ seeds).max()
    # CasADi picks forward or reverse mode itself: check both explicitly, several directions
    f = ca.Function("f", [x], [out])
    rng = np.random.default_rng(1)
    nominal = np.array(f(x0))
    for k in (1, 3):
        fwd_seeds = rng.standard_normal((x0.size, k))
        adj_seeds = rng.standard_normal((out.shape[0], k))
        fwd = np.array(f.forward(k)(x0, nominal, fwd_seeds))
        adj = np.array(f.reverse(k)(x0, nominal, adj_seeds))
        assert np.abs(fwd - fd @ fwd_seeds).max() <= 1e-7 * np.abs(fd @ fwd_seeds).max()
        assert np.abs(adj - fd.T @ adj_seeds).max() <= 1e-7 * np.abs(fd.T @ adj_seeds).max()
    # and its value equals the interface-space form
    phi_if = system.transfer @ phi
    H = system.resolvent.interface(complex(*sigma))
    n = phi_if.shape[0]
    G = np.hstack([phi_if.T @ H[:, :n] @ phi_if, phi_if.T @ H[:, n:] @ phi_if])
    g = [np.array(v) for v in cb(*sigma, phi)]
    np.testing.assert_allclose(g[0] + 1j * g[1], G, rtol=1e-12, atol=1e-15)


def test_hopf_same_with_projected_and_interface_resolvent(goland):
    model, tr = goland
    crossing = [c for c in tr.crossings if c.kind == "onset"][0]
    mu0, p0, j, k = start_from_track(tr, crossing)
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / mu0
    points = []
    for form in ("interface", "projected"):
        res = SchurResidual(model.system, model.structure, model.basis, route="2",
                            exact_form=form)
        points.append(solve_flutter(res, model.flight, "speed", mu0, lam0, p0))
    a, b = points
    assert a.success and b.success
    assert abs(a.value - b.value) <= 1e-9 * a.value
    for name in ("GJ", "centre_of_gravity"):
        assert a.sensitivities[name][0] == pytest.approx(b.sensitivities[name][0], rel=1e-8)


def test_sparse_assembly_equals_dense(goland):
    model, _ = goland
    b, system = model.basis, model.system
    flight = model.flight.with_parameter("speed", 120.0)
    dense = system.full_matrix(b.omega, b.phi, b.damping, flight)
    sparse = system.full_sparse(system.blocks(b.omega, b.phi, b.damping, flight))
    np.testing.assert_allclose(sparse.toarray(), dense, rtol=0, atol=1e-14 * np.abs(dense).max())


@pytest.mark.parametrize("case", ["goland.yaml", "typical_section.yaml"])
def test_series_hopf_equals_exact_newton_with_fewer_factorisations(case):
    model = build_model(f"cases/{case}")
    tr = track_case(model)
    crossing = [c for c in tr.crossings if c.kind == "onset"][0]
    mu0, p0, j, k = start_from_track(tr, crossing)
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / mu0
    res = model.residual("2")
    counter = model.system.resolvent.counter
    out = {}
    for method in ("newton", "series"):
        before = counter.snapshot()[0]
        out[method] = solve_flutter(res, model.flight, "speed", mu0, lam0, p0, method=method)
        out[method + "_lu"] = counter.snapshot()[0] - before
    a, b = out["newton"], out["series"]
    assert a.success and b.success and b.method == "hopf-series"
    assert b.value == pytest.approx(a.value, rel=1e-10)
    assert b.frequency == pytest.approx(a.frequency, rel=1e-10)
    for name, (dv, dw) in a.sensitivities.items():
        assert b.sensitivities[name][0] == pytest.approx(dv, rel=1e-7, abs=1e-12)
        assert b.sensitivities[name][1] == pytest.approx(dw, rel=1e-7, abs=1e-12)
    assert out["series_lu"] <= 3 < out["newton_lu"]
    assert b.residual_history[-1] <= 1e-10


def test_projected_series_matches_the_exact_modal_resolvent_and_its_error_estimate():
    model = build_model("cases/goland.yaml")
    resolvent = model.system.resolvent
    phi_if = np.asarray(model.system.transfer @ model.basis.phi)
    shift = -0.01 + 0.45j
    series = resolvent.projected_series(shift, phi_if, terms=3)
    lam = shift + 0.02 + 0.03j
    exact = resolvent.projected(lam, phi_if)
    error = np.linalg.norm(series.evaluate(lam) - exact, 2)
    estimate = series.truncation_error(lam)
    assert 0.1 * error <= estimate <= 10 * error
    series.extend(6)   # more terms, no more factorisations: the error falls geometrically
    assert np.linalg.norm(series.evaluate(lam) - exact, 2) < 1e-3 * error
    np.testing.assert_allclose(series.evaluate(shift), resolvent.projected(shift, phi_if),
                               rtol=1e-12, atol=1e-14 * np.abs(exact).max())


def test_series_track_equals_exact_track_with_few_factorisations():
    model = build_model("cases/goland.yaml")
    counter = model.system.resolvent.counter
    lu = {}
    tracks = {}
    for method in ("exact", "series"):
        before = counter.snapshot()[0]
        tracks[method] = track_case(model, method=method)
        lu[method] = counter.snapshot()[0] - before
    exact, series = tracks["exact"], tracks["series"]
    assert exact.success and series.success and exact.series_only is None
    np.testing.assert_allclose(series.eigenvalues, exact.eigenvalues, rtol=1e-8)
    (a,), (b,) = exact.crossings, series.crossings
    assert b.value == pytest.approx(a.value, rel=1e-9)
    # ends and the crossing's bracket are checked by the exact residual, the rest is not
    checked = ~series.series_only.any(axis=1)
    i = int(np.searchsorted(series.values, b.value))
    assert checked[0] and checked[-1] and checked[i - 1] and checked[i]
    assert checked.sum() == 4
    assert np.all(series.residuals[checked] <= 1e-9)
    assert lu["series"] < 0.1 * lu["exact"]


def test_series_hopf_falls_back_to_exact_newton(monkeypatch):
    import casflutter.stability.flutter as flutter_module

    model = build_model("cases/typical_section.yaml")
    tr = track_case(model)
    crossing = tr.crossings[0]
    mu0, p0, j, k = start_from_track(tr, crossing)
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / mu0
    reference = solve_flutter(model.residual("2"), model.flight, "speed", mu0, lam0, p0,
                              method="newton")

    def failing(problem, x0, par, **_):
        return x0, False, [1.0], 0, "forced failure"

    monkeypatch.setitem(flutter_module.FLUTTER_METHODS, "series", failing)
    point = solve_flutter(model.residual("2"), model.flight, "speed", mu0, lam0, p0)
    assert point.success and point.method == "hopf-series>newton"
    assert point.value == pytest.approx(reference.value, rel=1e-12)
    # asked for by name, the series method does not fall back: the failure is reported
    named = solve_flutter(model.residual("2"), model.flight, "speed", mu0, lam0, p0,
                          method="series")
    assert not named.success and "forced failure" in named.message


def test_left_series_equals_the_right_recursion_with_m_solves_a_term():
    """G_k = (R0^T^k C^T Phi)^T R0 [B0 Phi, B1 Phi]: the same coefficients as the powers of
    R0 on the 2m right-hand columns, for 2m + (K - 1) m solves instead of 2m K."""
    model = build_model("cases/goland.yaml")
    resolvent = model.system.resolvent
    phi_if = np.asarray(model.system.transfer @ model.basis.phi)
    m = phi_if.shape[1]
    shift = -0.01 + 0.45j
    before = resolvent.counter.snapshot()[1]
    series = resolvent.projected_series(shift, phi_if, terms=6)
    assert resolvent.counter.snapshot()[1] - before == 2 * m + 5 * m
    ops = model.system.operators
    X = resolvent.solver.solve(shift, np.hstack([ops.B0 @ phi_if, ops.B1 @ phi_if]))
    left = np.asarray(ops.C.T @ phi_if)
    for G in series.coefficients:
        np.testing.assert_allclose(G, left.T @ X, rtol=1e-12, atol=1e-14 * np.abs(G).max())
        X = resolvent.solver.solve(shift, X)


def test_single_solve_residual_equals_the_schur_matrix_residual(goland):
    model, _ = goland
    b = model.basis
    blocks = model.system.blocks(b.omega, b.phi, b.damping, model.flight)
    lam = -0.02 + 0.4j
    p = np.random.default_rng(3).standard_normal(2 * b.n_modes) + 0.5j
    S = model.system.schur(lam, blocks)
    np.testing.assert_allclose(model.system.eigen_residual(lam, blocks, p), S @ p - lam * p,
                               rtol=1e-12, atol=1e-13 * np.linalg.norm(S @ p))
    # without an LU at lam: FGMRES on the LU of a shift nearby
    near = model.system.eigen_residual(lam, blocks, p, anchor=lam + 0.01)
    np.testing.assert_allclose(near, S @ p - lam * p, rtol=1e-10,
                               atol=1e-12 * np.linalg.norm(S @ p))


def test_solve_near_checks_its_residual_and_factors_when_the_anchor_is_too_far(goland):
    model, _ = goland
    resolvent = model.system.resolvent
    rhs = np.random.default_rng(5).standard_normal(model.system.operators.n_fluid)
    sigma = -0.01 + 0.5j
    exact = resolvent.solver.solve(sigma, rhs)
    lu = resolvent.counter.snapshot()[0]
    near = resolvent.solve_near(sigma + 1e-3j, rhs, sigma)
    assert resolvent.counter.snapshot()[0] == lu        # no factorisation at sigma + 1e-3i
    shifted = resolvent.solver.shifted(sigma + 1e-3j)
    assert np.linalg.norm(shifted @ near - rhs) <= 1e-13 * np.linalg.norm(rhs)
    assert np.linalg.norm(near - exact) > 1e-6 * np.linalg.norm(exact)   # a different shift
    # one FGMRES iteration cannot reach 1e-13 (the strip lag block has two distinct
    # eigenvalues, so two would): the solve is factored at its shift instead
    far = resolvent.solve_near(sigma + 0.3, rhs, sigma, maxiter=1)
    assert resolvent.counter.snapshot()[0] == lu + 1
    np.testing.assert_allclose(far, resolvent.solver.solve(sigma + 0.3, rhs), rtol=1e-12)


def test_lagged_newton_from_a_2_percent_guess_finds_the_full_matrix_eigenvalue(goland):
    """One LU (at the guess) and exact residuals by FGMRES on it: the eigenvalue of the
    assembled matrix to 1e-10, the Schur residual at it below the tolerance."""
    model, _ = goland
    b = model.basis
    flight = model.flight.with_parameter("speed", 135.0)
    blocks = model.system.blocks(b.omega, b.phi, b.damping, flight)
    exact = solve_eigen(model.system, blocks, *initial_guess(blocks, 1), tol=1e-12)
    full = np.linalg.eigvals(model.system.full_matrix(b.omega, b.phi, b.damping, flight))
    reference = full[np.argmin(np.abs(full - exact.eigenvalue))]
    guess = reference * (1 + 0.02 * np.exp(0.7j))
    p0 = exact.eigenvector * (1 + 0.02 * np.random.default_rng(0).standard_normal(2 * b.n_modes))
    system = CoupledSystem(model.system.operators, model.system.transfer)   # no cached LU
    sol = solve_eigen(system, blocks, guess, p0, method="lagged", tol=1e-11)
    assert sol.success and sol.factorizations == 1
    assert abs(sol.eigenvalue - reference) <= 1e-10 * abs(reference)
    S = system.schur(sol.eigenvalue, blocks)
    p = sol.eigenvector
    assert np.linalg.norm(S @ p - sol.eigenvalue * p) <= 1e-11


def test_series_track_with_a_loose_series_is_exact_where_checked():
    """series_tol 1e-6: the series-only points are approximate (to ~1e-6), the checked
    points (ends, crossing bracket) and the crossing equal the exact track's."""
    model = build_model("cases/goland.yaml")
    values = model.case.flight.sweep.values()
    runs = {}
    for name, method, stol in (("exact", "exact", None), ("tight", "series", None),
                               ("loose", "series", 1e-6)):
        system = CoupledSystem(model.system.operators, model.system.transfer)
        runs[name] = track(system, model.basis, model.flight, "speed", values, method=method,
                           series_tol=stol)
    exact, tight, loose = runs["exact"], runs["tight"], runs["loose"]
    assert loose.success
    checked = ~loose.series_only.any(axis=1)
    assert checked.sum() == 4 and checked[0] and checked[-1]
    err = np.abs(loose.eigenvalues - exact.eigenvalues) / np.abs(exact.eigenvalues)
    assert np.all(err[checked] <= 1e-9) and np.all(loose.residuals[checked] <= 1e-10)
    assert np.all(err[~checked] <= 1e-5) and err[~checked].max() > 1e-10   # truly looser
    (a,), (c,) = exact.crossings, loose.crossings
    assert c.value == pytest.approx(a.value, rel=1e-9)
    assert loose.solves < tight.solves and loose.factorizations <= tight.factorizations
