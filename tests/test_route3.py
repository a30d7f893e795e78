"""Static aeroelastic equilibrium and route 1+2+3 on the Euler typical section (tiny grid).

Isogai case A at 1 deg incidence (cases/isogai_incidence.yaml) on the tiny grid: the
equilibrium's consistency and IFT derivatives against finite differences of re-solved
equilibria, first-order route 3 against finite differences of the exact route, and the
symmetric section at zero incidence, where route 3 must equal route 1+2.
"""

import dataclasses

import numpy as np
import pytest

from casflutter.api import build_model
from casflutter.case import load_case
from casflutter.stability.equilibrium import solve_equilibrium
from casflutter.stability.routes import ROUTES, RouteNotAvailableError, get_route
from casflutter.uq.adapt import uncertain_set
from casflutter.uq.perturbation import perturbation

CASE = "cases/isogai_incidence.yaml"


def tiny(alpha_deg):
    case = load_case(CASE)
    return build_model(dataclasses.replace(
        case, aero=dataclasses.replace(case.aero, level="tiny", alpha_deg=alpha_deg)))


@pytest.fixture(scope="module")
def model():
    return tiny(1.0)


@pytest.fixture(scope="module")
def eq(model):
    return solve_equilibrium(model)


@pytest.fixture(scope="module")
def mean3(model):
    return get_route("3", model).mean_state(model, model.flight, mode=1)


def test_equilibrium_converged_and_consistent(model, eq):
    assert eq.converged, eq.summary()
    assert eq.fluid_history[-1] < 1e-12 and eq.structural_history[-1] < 1e-12
    # springs against the aerodynamic force: K u = T^T f at the solution
    np.testing.assert_allclose(eq.spring_force, eq.aero_force, rtol=1e-10)
    K = model.structure.matrices(eq.theta)[0]
    np.testing.assert_allclose(K @ eq.u, [eq.lift, eq.moment], rtol=1e-10)
    # a measurable deflection at 1 deg: lift up, EA half a chord ahead of the LE so nose down
    assert eq.u[0] > 1e-3 and np.degrees(eq.u[1]) < -0.1
    # the force is the model's own steady force at the deflected shape
    q, b = eq.dynamic_pressure, model.aero.semichord
    _, g = model.aero.static_residual(eq.steady.w0, eq.x_if, eq.mach)
    np.testing.assert_allclose(q * b**2 * g, [eq.lift, eq.moment], rtol=1e-12)
    assert "converged" in eq.summary()


def test_zero_dynamic_pressure_gives_the_jig_shape(model):
    e0 = solve_equilibrium(model, dynamic_pressure=0.0)
    assert e0.converged and e0.n_iterations == 0
    assert np.all(e0.u == 0.0)
    assert e0.cl > 0.1      # the jig shape still carries the incidence's lift coefficient


def test_ift_derivatives_against_resolved_equilibria(model, eq):
    q = eq.dynamic_pressure
    h = 1e-4 * q
    up = solve_equilibrium(model, dynamic_pressure=q + h, start=eq).u
    um = solve_equilibrium(model, dynamic_pressure=q - h, start=eq).u
    np.testing.assert_allclose((up - um) / (2 * h), eq.d_u_dq, rtol=1e-6)
    assert eq.d_u_dq[1] < 0          # more dynamic pressure, more nose-down pitch
    k = model.structure.index("r2")
    d = 1e-4 * eq.theta[k]
    tp, tm = eq.theta.copy(), eq.theta.copy()
    tp[k] += d
    tm[k] -= d
    fd = (solve_equilibrium(model, theta=tp, start=eq).u
          - solve_equilibrium(model, theta=tm, start=eq).u) / (2 * d)
    np.testing.assert_allclose(fd, eq.d_u_dtheta[:, k], rtol=1e-6)
    # x_alpha does not enter K: the equilibrium does not move with it
    assert np.all(eq.d_u_dtheta[:, model.structure.index("x_alpha")] == 0.0)


def test_warm_start_without_the_jig_restart(model, eq):
    """restart=False: a warm start that fails is reported, not retried from the jig shape
    (a study following a branch down in altitude must see where it ends)."""
    q = 1.5 * eq.dynamic_pressure
    failed = solve_equilibrium(model, dynamic_pressure=q, start=eq, maxiter=1, restart=False)
    assert not failed.converged and failed.n_iterations == 1
    retried = solve_equilibrium(model, dynamic_pressure=q, start=eq, maxiter=1)
    assert retried.n_iterations > 1      # the jig-shape restart's own steps


def test_continuation_stops_where_the_branch_ends(model, monkeypatch):
    """A branch that ends at q*: the continuation in q from the jig shape stops within
    q / 256 of q* after a bounded number of Newton solves and says where it stalled
    (it crept towards q* in ever smaller steps, each a failed Newton solve: hours on a
    3D grid). The end is imposed on the real Newton so that only the control is tested."""
    from casflutter.stability import equilibrium as eqmod
    q = 1.5 * model.flight.dynamic_pressure
    q_end = 0.6137 * q
    L2 = model.aero.semichord ** 2
    real, calls = eqmod._Newton.solve, []

    def ending(self, w, u, c, **kw):
        calls.append(c / L2)
        out = real(self, w, u, c, **kw)
        if c / L2 > q_end:
            out = {**out, "converged": False, "message": "no equilibrium (imposed)"}
        return out

    monkeypatch.setattr(eqmod._Newton, "solve", ending)
    eq = solve_equilibrium(model, dynamic_pressure=q)
    assert not eq.converged and "continuation in q stalled at" in eq.message
    assert "no equilibrium (imposed)" in eq.message
    stalled = float(eq.message.split("stalled at ")[1].split(" Pa")[0])
    assert q_end - q / eqmod.CONTINUATION_STEPS < stalled <= q_end
    assert len(calls) <= 2 * np.log2(eqmod.CONTINUATION_STEPS) + 2


def test_newton_that_does_not_converge_stops_early(model, monkeypatch):
    """A Newton that is not converging (here: a fluid Jacobian 10x too large, steps a
    tenth of Newton's) stops once its residual has not halved in STALL_STEPS steps
    instead of spending maxiter factorisations; the exact Jacobian is unaffected."""
    from casflutter.stability import equilibrium as eqmod
    real = model.aero.operators

    def wrong(state):
        ops = real(state)
        return dataclasses.replace(ops, A_ff=10.0 * ops.A_ff)

    monkeypatch.setattr(model.aero, "operators", wrong)
    eq = solve_equilibrium(model, maxiter=20, restart=False,
                           start=solve_equilibrium(model, dynamic_pressure=0.0))
    assert not eq.converged and eq.message.startswith("stagnated")
    assert eq.n_iterations <= eqmod.STALL_STEPS + 2
    monkeypatch.undo()
    assert solve_equilibrium(model).converged


def test_warm_start_from_the_first_order_prediction(model, eq):
    """A warm start across a parameter or q step begins at the implicit-function
    prediction: one Newton step fewer (a factorisation each on a 3D grid), the same
    equilibrium."""
    k = model.structure.index("r2")
    theta = eq.theta.copy()
    theta[k] *= 1.01
    for kw in ({"theta": theta}, {"dynamic_pressure": 1.02 * eq.dynamic_pressure}):
        plain = solve_equilibrium(model, start=eq, predict=False, **kw)
        predicted = solve_equilibrium(model, start=eq, **kw)
        assert plain.converged and predicted.converged
        assert predicted.n_iterations < plain.n_iterations, kw
        np.testing.assert_allclose(predicted.u, plain.u, rtol=1e-9)


def _fd_exact(route, mean, k, rel=1e-4):
    """Fourth-order central difference of the exact route's physical eigenvalue."""
    th = mean.theta
    h = rel * th[k]

    def lam(step):
        t = th.copy()
        t[k] += step
        sol = route.eigen(mean, t)
        assert sol.success
        return sol.eigenvalue_physical

    return (8 * (lam(h) - lam(-h)) - (lam(2 * h) - lam(-2 * h))) / (12 * h)


def test_first_order_route3_matches_the_exact_route(model, mean3):
    r3 = ROUTES["3"]
    sens, info = r3.sensitivity(mean3)
    for name in ("r2", "x_alpha"):
        k = model.structure.index(name)
        first = complex(sens.d_real[k], sens.d_imag[k])
        exact = _fd_exact(r3, mean3, k)
        assert abs(first - exact) <= 1e-6 * abs(exact), (name, first, exact)
    # the static part itself (exact route 3 minus route 2 about the frozen equilibrium)
    k = model.structure.index("r2")
    static_fd = _fd_exact(r3, mean3, k) - _fd_exact(ROUTES["2"], mean3, k)
    static = complex(info["static_real"][k], info["static_imag"][k])
    # small against d lam (dominated by the frequency) but not against d Re lam
    assert abs(static.real) > 1e-3 * abs(sens.d_real[k])
    assert abs(static - static_fd) <= 1e-4 * abs(static)


def test_static_part_without_a_factorisation_equals_the_relinearised_schur(model, mean3):
    """The equilibrium's share y^H dS p from one forward and one adjoint solve on the mean
    factorisation equals the central difference of the Schur matrices of the re-linearised
    operators (each with its own LU), and factors nothing."""
    from casflutter import linalg
    from casflutter.stability import equilibrium as E

    eqm, sol = mean3.model, mean3.solution
    eq, system, basis, flight = eqm.equilibrium, eqm.system, mean3.basis, mean3.flight
    lam, p = sol.eigenvalue, sol.eigenvector
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    y, _ = E._left_right(system, blocks, lam, p)
    k = model.structure.index("r2")
    dw, du = eq.d_w_dtheta[:, k], eq.d_u_dtheta[:, k]
    # the mean's LU at lam (if the cache let it go) is the only factorisation
    system.resolvent.solver.solve(lam, np.ones(system.operators.n_fluid))
    before = sum(s.counter.factorizations for s in list(linalg._SOLVERS))
    got, n_lin = E._schur_along(system, basis, flight, eqm.aero, eq, lam, p, y, [(dw, du)],
                                1e-5)
    assert sum(s.counter.factorizations for s in list(linalg._SOLVERS)) == before
    assert n_lin == 2
    plus, minus, h = E._operators_along(eqm.aero, eq, dw, np.asarray(
        system.transfer @ du).ravel(), 1e-5)
    S = [E.CoupledSystem(o, system.transfer).schur(lam, E.CoupledSystem(
        o, system.transfer).blocks(basis.omega, basis.phi, basis.damping, flight))
        for o in (plus, minus)]
    expected = np.vdot(y, (S[0] - S[1]) @ p) * h
    assert abs(got[0] - expected) <= 1e-7 * abs(expected)


def test_first_order_route3_sample_on_the_interface_basis(model, mean3):
    """resolvent="series" of route 1+2+3 (route 1+2 about the mean equilibrium on its
    interface basis + the equilibrium's first-order share): its derivative at the mean is
    the first-order route 3; 2 sigma off in r2 it is much nearer the exact route than
    route 1+2 about the frozen equilibrium; a sample factors nothing."""
    from casflutter import linalg

    r3, r2 = ROUTES["3"], ROUTES["2"]
    k = model.structure.index("r2")
    th = mean3.theta
    h = 1e-4 * th[k]

    def at(delta, route=r3, resolvent="series"):
        t = th.copy()
        t[k] += delta
        sol = route.eigen(mean3, t, resolvent=resolvent)
        assert sol.success, sol.message
        return sol.eigenvalue_physical

    fd = (at(h) - at(-h)) / (2 * h)
    sens, _ = r3.sensitivity(mean3, names=["r2"])
    assert abs(fd - complex(sens.d_real[k], sens.d_imag[k])) <= 1e-5 * abs(fd)
    mean3.model.system.resolvent.solver.solve(mean3.solution.eigenvalue,
                                              np.ones(mean3.model.system.operators.n_fluid))
    before = sum(s.counter.factorizations for s in list(linalg._SOLVERS))
    at(3e-3 * th[k])
    assert sum(s.counter.factorizations for s in list(linalg._SOLVERS)) == before
    # second order in the step (r2 moves the torsion frequency, and with it the lam that
    # the equilibrium's share was linearised at: 30 % of Im lam at 5 % of r2), while
    # route 1+2 about the frozen equilibrium is first-order wrong
    err, err_frozen = [], []
    for rel in (1e-3, 2e-3):
        exact = at(rel * th[k], resolvent=None)
        err.append(abs(at(rel * th[k]) - exact))
        err_frozen.append(abs(at(rel * th[k], route=r2) - exact))
    assert 3.0 < err[1] / err[0] < 5.0, err
    assert 1.6 < err_frozen[1] / err_frozen[0] < 2.4 and err[0] < 0.1 * err_frozen[0]
    from casflutter.uq.perturbation import context

    with pytest.raises(RouteNotAvailableError, match="damping samples"):
        context(model, uncertain_set(model.case), route="3", quantity="flutter",
                resolvent="series")
    with pytest.raises(ValueError, match="cannot share"):
        context(model, uncertain_set(model.case), route="2").sharing_mean(route="3")


def test_first_order_route3_for_named_parameters_only(model, mean3):
    """names=: the equilibrium's share only where asked (two linearisations each), the
    same numbers there, NaN elsewhere; an unknown name is refused."""
    r3 = ROUTES["3"]
    full, info_full = r3.sensitivity(mean3)
    part, info = r3.sensitivity(mean3, names=["r2"])
    k = model.structure.index("r2")
    assert part.d_real[k] == full.d_real[k] and part.d_imag[k] == full.d_imag[k]
    others = [i for i in range(len(mean3.theta)) if i != k]
    assert np.all(np.isnan(part.d_real[others]))
    assert info["linearisations"] == 2 < info_full["linearisations"]
    with pytest.raises(ValueError, match="unknown structure parameter"):
        r3.sensitivity(mean3, names=["nope"])


def test_route3_mean_differs_from_route2_at_incidence(model, mean3):
    mean2 = get_route("2", model).mean_state(model, model.flight, mode=1)
    l2, l3 = mean2.eigenvalue_physical, mean3.eigenvalue_physical
    assert abs(l3.real - l2.real) > 1e-2 * abs(l2.real)
    # the exact route at the mean theta reproduces the mean solution
    sol = ROUTES["3"].eigen(mean3)
    assert abs(sol.eigenvalue_physical - l3) < 1e-9 * abs(l3)


def test_route3_equals_route2_at_zero_incidence():
    m0 = tiny(0.0)
    e0 = solve_equilibrium(m0)
    assert e0.converged and np.max(np.abs(e0.u)) < 1e-12      # symmetric: trivial equilibrium
    mean2 = get_route("2", m0).mean_state(m0, m0.flight, mode=1)
    mean3 = get_route("3", m0).mean_state(m0, m0.flight, mode=1)
    assert abs(mean3.eigenvalue_physical - mean2.eigenvalue_physical) < 1e-9 * abs(
        mean2.eigenvalue_physical)
    from casflutter.stability.flutter import eigen_sensitivity

    s2 = eigen_sensitivity(get_route("2").residual(mean2), m0.flight, mean2.solution,
                           theta=mean2.theta)
    s3, info = ROUTES["3"].sensitivity(mean3)
    scale = np.max(np.abs(s2.d_real))
    np.testing.assert_allclose(s3.d_real, s2.d_real, rtol=0, atol=1e-8 * scale)
    assert np.max(np.abs(info["static_real"])) < 1e-8 * scale


def test_perturbation_route3_damping(model):
    uset = uncertain_set(model.case)
    p3 = perturbation(model, uset, quantity="damping", route="3", mode=1)
    p2 = perturbation(model, uset, quantity="damping", route="2", mode=1)
    assert p3.route == "3" and p3.success
    assert abs(p3.value - p2.value) > 1e-2 * abs(p2.value)


def test_route3_flutter_speed_first_order_against_exact(model):
    # tiny grid near its flutter speed; the equilibrium is re-solved at every speed
    flight = model.flight.with_parameter("speed", 560.0)
    mean = ROUTES["3"].mean_state(model, flight, mode=0)
    f3 = ROUTES["3"].flutter(mean)
    assert f3.success and f3.history[-1] < 1e-11
    assert f3.equilibrium.converged and f3.equilibrium.dynamic_pressure == pytest.approx(
        0.5 * flight.density * f3.value**2, rel=1e-12)
    # the equilibrium moves the flutter speed measurably (route 1+2 on tiny: ~526 m/s)
    mean2 = ROUTES["2"].mean_state(model, flight, mode=0)
    from casflutter.stability.flutter import solve_flutter

    f2 = solve_flutter(ROUTES["2"].residual(mean2), flight, "speed", 560.0,
                       mean2.solution.eigenvalue, mean2.solution.eigenvector,
                       theta=mean2.theta, mode=0)
    assert f2.success and abs(f3.value - f2.value) > 0.02 * f2.value
    k = model.structure.index("r2")
    h = 2e-5 * mean.theta[k]

    def speed(step):
        t = mean.theta.copy()
        t[k] += step
        r = ROUTES["3"].flutter(mean, t, start=f3, sensitivities=False)
        assert r.success
        return r.value

    fd = (speed(h) - speed(-h)) / (2 * h)
    assert abs(f3.gradient[k] - fd) <= 1e-6 * abs(fd)


def test_route3_flutter_secant_in_dynamic_pressure_equals_the_speed_newton(model):
    """Any flight parameter other than the speed goes by the secant: at fixed density the
    dynamic pressure is the speed's twin, so q_F = rho U_F^2 / 2 and dq_F/dtheta =
    rho U_F dU_F/dtheta (the secant's last slope: first order)."""
    flight = model.flight.with_parameter("speed", 560.0)
    mean = ROUTES["3"].mean_state(model, flight, mode=0)
    f3 = ROUTES["3"].flutter(mean)
    q0 = 0.5 * flight.density * flight.speed**2
    fq = ROUTES["3"].flutter(mean, parameter="dynamic_pressure", value=q0)
    assert fq.success and fq.parameter == "dynamic_pressure", fq.message
    rho = flight.density
    assert fq.value == pytest.approx(0.5 * rho * f3.value**2, rel=1e-9)
    k = model.structure.index("r2")
    assert fq.gradient[k] == pytest.approx(rho * f3.value * f3.gradient[k], rel=1e-3)
    assert "dynamic_pressure = " in fq.summary()
    with pytest.raises(AttributeError, match="not the speed"):
        fq.speed


def test_route3_refuses_the_farfield_vortex():
    case = load_case(CASE)
    m = build_model(dataclasses.replace(case, aero=dataclasses.replace(
        case.aero, level="tiny", farfield_vortex=True)))
    with pytest.raises(RouteNotAvailableError, match="far-field vortex"):
        get_route("3", m)


def test_monte_carlo_runs_route3_and_interval_refuses_it(model):
    from casflutter.uq.interval import interval
    from casflutter.uq.montecarlo import monte_carlo

    uset = uncertain_set(model.case)
    r3 = monte_carlo(model, uset, 2, route="3", mode=1, seed=3)
    r2 = monte_carlo(model, uset, 2, route="2", mode=1, seed=3)
    assert r3.n_failed == 0 and r3.route == "3"
    assert abs(r3.mean - r2.mean) > 1e-2 * abs(r2.mean)
    with pytest.raises(RouteNotAvailableError, match="no CasADi residual"):
        interval(model, uset, quantity="damping", route="3", mode=1, k_sigma=3.0)
