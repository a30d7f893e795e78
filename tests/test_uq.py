"""Routes, perturbation, Monte Carlo and interval analyses on the Goland wing with a store.

Flight condition just above the mean flutter point (1.02 x 215.21 m/s, sea level), mode 2
(the flutter mode). Every check compares two independent computations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from casflutter.api import build_model
from casflutter.stability.routes import RouteNotAvailableError, get_route, interface_basis_check
from casflutter.uq.adapt import uncertain_set
from casflutter.uq.interval import interval
from casflutter.uq.montecarlo import monte_carlo
from casflutter.uq.parallel import local_cluster
from casflutter.uq.parameters import Normal, UncertainSet
from casflutter.uq.perturbation import context, perturbation
from casflutter.uq.sampling import sample
from casflutter.uq.store import read_store

CASE = Path(__file__).resolve().parents[1] / "cases" / "goland_store.yaml"
SPEED = 1.02 * 215.21


@pytest.fixture(scope="module")
def model():
    return build_model(CASE)


@pytest.fixture(scope="module")
def flight(model):
    return model.flight.with_parameter("speed", SPEED)


@pytest.fixture(scope="module")
def two_params(model):
    # store position and torsional stiffness: a 2-parameter set for the gradient checks
    s = model.structure.pack()
    gj = s[model.structure.index("GJ")]
    return UncertainSet((Normal("store.x", 0.075, 0.0021), Normal("GJ", gj, 0.02 * gj)))


def test_uncertain_set_from_case(model):
    us = uncertain_set(model.case)
    assert us.names == ("store.x",)
    assert us["store.x"].mean == pytest.approx(0.075)
    assert us["store.x"].std == pytest.approx(0.028 * 0.075)


def test_route3_unavailable_for_strip(model, flight):
    with pytest.raises(RouteNotAvailableError, match="strip theory has no static "
                                                     "aeroelastic equilibrium"):
        get_route("3", model)
    with pytest.raises(RouteNotAvailableError):
        monte_carlo(model, uncertain_set(model.case), 2, route="3", flight=flight)


def test_routes_agree_at_mean_and_differ_off_mean(model, flight, two_params):
    c1 = context(model, two_params, route="1", flight=flight)
    c2 = context(model, two_params, route="2", flight=flight)
    th = two_params.mean
    v1, v2 = c1.evaluate(th)[0], c2.evaluate(th)[0]
    # the route-1 series is exact at its shift: same eigenvalue at the mean parameters
    assert v1 == pytest.approx(v2, rel=1e-10)
    off = th + np.array([3 * 0.0021, 0.0])
    assert abs(c1.evaluate(off)[0] - c2.evaluate(off)[0]) > 0.05


def test_interface_basis_route2_equals_assembled_G(model, flight):
    ctx = context(model, uncertain_set(model.case), route="2", flight=flight)
    thetas = np.array([ctx.smap.full(t) for t in sample(ctx.uset, 20, seed=3)])
    check = interface_basis_check(ctx.mean, thetas)
    assert check.n_samples == 20
    assert check.eigenvalue_difference <= 1e-8
    assert check.G_difference <= 1e-8
    # the series H agrees within (a safety factor on) the truncation it reports
    assert check.series_difference <= 10 * check.series_estimate + 1e-12


def test_route2_monte_carlo_on_the_interface_basis(model, flight, tmp_path):
    """resolvent="series": route 1+2 samples by the mean's series (no LU per sample) agree
    with the exact route 1+2 within the series error; the store header records it."""
    uset = uncertain_set(model.case)
    exact = monte_carlo(model, uset, 12, route="2", flight=flight, seed=5)
    basis = monte_carlo(model, uset, 12, route="2", flight=flight, seed=5, resolvent="series",
                        path=tmp_path / "mc.jsonl")
    assert basis.converged.all() and exact.converged.all()
    ctx = context(model, uset, route="2", flight=flight)
    thetas = np.array([ctx.smap.full(t) for t in exact.theta])
    estimate = interface_basis_check(ctx.mean, thetas).series_estimate
    scale = np.abs(exact.values).max()
    assert np.abs(basis.values - exact.values).max() <= 10 * estimate * scale + 1e-12
    # not the route-1 numbers: the shapes vary
    route1 = monte_carlo(model, uset, 12, route="1", flight=flight, seed=5)
    assert np.abs(route1.values - exact.values).max() > 1e3 * np.abs(
        basis.values - exact.values).max()
    header, _ = read_store(tmp_path / "mc.jsonl")
    assert header["resolvent"] == "series"
    with pytest.raises(ValueError, match="resolvent"):
        context(model, uset, route="2", flight=flight, resolvent="taylor")


def test_context_sharing_the_mean(model, flight, two_params):
    """sharing_mean: another route (1 <-> 1+2), resolvent and uncertain subset on the same
    mean solution give the numbers of a context built afresh."""
    ctx2 = context(model, two_params, route="2", flight=flight)
    one = UncertainSet((two_params["GJ"],))
    theta = one.mean * 1.03
    shared = ctx2.sharing_mean(uset=one, route="1")
    assert shared.mean is ctx2.mean
    fresh = context(model, one, route="1", flight=flight)
    assert shared.evaluate(theta)[0] == pytest.approx(fresh.evaluate(theta)[0], rel=1e-10)
    series = ctx2.sharing_mean(uset=one, resolvent="series").evaluate(theta)[0]
    assert series == pytest.approx(context(model, one, route="2", flight=flight,
                                           resolvent="series").evaluate(theta)[0], rel=1e-10)
    with pytest.raises(ValueError, match="mean parameters differ"):
        ctx2.sharing_mean(uset=UncertainSet((Normal("GJ", 1.1 * two_params["GJ"].mean,
                                                    1.0),)))
    with pytest.raises(RouteNotAvailableError):
        ctx2.sharing_mean(route="3")     # strip theory: no route 1+2+3 at all
    # context(mean=): a flutter context on the damping context's mean (what the CLI does)
    fl = context(model, two_params, route="1", quantity="flutter", flight=flight,
                 mean=ctx2.mean)
    assert fl.mean is ctx2.mean
    assert fl.flutter.value == pytest.approx(context(
        model, two_params, route="1", quantity="flutter", flight=flight).flutter.value,
        rel=1e-10)
    with pytest.raises(ValueError, match="not route 1's for mode 3"):
        context(model, two_params, route="1", flight=flight, mode=3, mean=ctx2.mean)
    with pytest.raises(ValueError, match="flight condition"):
        context(model, two_params, route="1", flight=model.flight, mean=ctx2.mean)


def _fd(ctx, theta, i, h):
    tp, tm = theta.copy(), theta.copy()
    tp[i] += h
    tm[i] -= h
    vp, okp, *_ = ctx.evaluate(tp, tol=1e-14) if ctx.quantity == "damping" else \
        ctx.evaluate(tp)
    vm, okm, *_ = ctx.evaluate(tm, tol=1e-14) if ctx.quantity == "damping" else \
        ctx.evaluate(tm)
    assert okp and okm
    return (vp - vm) / (2 * h)


@pytest.mark.parametrize("route", ["1", "2"])
@pytest.mark.parametrize("quantity", ["damping", "flutter"])
def test_perturbation_gradient_equals_central_fd(model, flight, two_params, route, quantity):
    ctx = context(model, two_params, route=route, quantity=quantity, flight=flight)
    pr = perturbation(model, two_params, quantity=quantity, route=route, ctx=ctx)
    theta = two_params.mean
    for i in range(two_params.size):
        h = 1e-3 * two_params.std[i]
        fd = _fd(ctx, theta, i, h)
        scale = max(abs(pr.gradient[i]), abs(fd))
        assert abs(pr.gradient[i] - fd) <= 1e-6 * scale, (route, quantity, i, pr.gradient[i],
                                                           fd)
    # normalised sensitivities and first-order std follow from the gradient
    assert np.allclose(pr.normalised, theta * pr.gradient / pr.value, rtol=1e-14)
    assert pr.std == pytest.approx(math.sqrt(np.sum((pr.gradient * two_params.std) ** 2)),
                                   rel=1e-12)


def test_route1_and_route2_store_x_flutter_sensitivities_have_opposite_signs(model, flight):
    # the founding study's point: route 1 alone gets the sign wrong for this wing
    us = uncertain_set(model.case)
    g1 = perturbation(model, us, quantity="flutter", route="1", flight=flight).gradient[0]
    g2 = perturbation(model, us, quantity="flutter", route="2", flight=flight).gradient[0]
    assert g1 * g2 < 0


@pytest.mark.parametrize("route", ["1", "2"])
def test_monte_carlo_agrees_with_perturbation(model, flight, route):
    n = 200
    us = UncertainSet((Normal.from_cov("store.x", 0.075, 0.01),))
    ctx = context(model, us, route=route, flight=flight)
    pr = perturbation(model, us, route=route, ctx=ctx)
    mc = monte_carlo(model, us, n, route=route, seed=7, ctx=ctx)
    assert mc.n_converged == n and mc.n_failed == 0
    se_mean = pr.std / math.sqrt(n)
    se_std = pr.std / math.sqrt(2 * (n - 1))
    assert abs(mc.mean - pr.mean) <= 4 * se_mean
    assert abs(mc.std - pr.std) <= 4 * se_std


def test_monte_carlo_resume_equals_uninterrupted(model, flight, tmp_path):
    us = uncertain_set(model.case)
    ctx = context(model, us, route="2", flight=flight)
    n, k = 12, 5

    class Stop(Exception):
        pass

    def stop_after_k(done, total):
        if done == k:
            raise Stop

    cut = tmp_path / "cut.jsonl"
    with pytest.raises(Stop):
        monte_carlo(model, us, n, seed=2, path=cut, progress=stop_after_k, ctx=ctx)
    assert len(read_store(cut)[1]) == k
    seen = []
    resumed = monte_carlo(model, us, n, seed=2, path=cut, resume=True, ctx=ctx,
                          progress=lambda d, t: seen.append(t))
    assert seen and seen[-1] == n - k          # only the missing samples were run
    full = monte_carlo(model, us, n, seed=2, path=tmp_path / "full.jsonl", ctx=ctx)
    a = [r.to_dict() for r in read_store(cut)[1]]
    b = [r.to_dict() for r in read_store(tmp_path / "full.jsonl")[1]]
    assert a == b
    assert np.array_equal(resumed.values, full.values)
    with pytest.raises(FileExistsError):
        monte_carlo(model, us, n, seed=2, path=cut, ctx=ctx)


def test_monte_carlo_worker_processes_match_in_process(model, flight):
    us = uncertain_set(model.case)
    ctx = context(model, us, route="2", flight=flight)
    one = monte_carlo(model, us, 4, seed=5, ctx=ctx)
    two = monte_carlo(model, us, 4, seed=5, flight=flight, workers=2, builder=build_model)
    assert two.n_converged == 4
    assert np.allclose(one.values, two.values, rtol=1e-12, atol=0)


def test_interval_ipopt_vs_vertices_and_random_points(model, flight):
    us = uncertain_set(model.case)              # store.x alone: Re lam monotone in it
    iv = interval(model, us, route="2", flight=flight, k_sigma=3, n_random=200)
    assert iv.success
    tol = 1e-9 * abs(iv.upper - iv.lower)
    assert iv.lower <= min(iv.vertex_lower, iv.random_lower) + tol
    assert iv.upper >= max(iv.vertex_upper, iv.random_upper) - tol
    # monotone response: the optimum is the vertex optimum, at a bound
    assert iv.lower == pytest.approx(iv.vertex_lower, rel=1e-8)
    assert iv.upper == pytest.approx(iv.vertex_upper, rel=1e-8)
    assert iv.active_lower == ("store.x:lower",) and iv.active_upper == ("store.x:upper",)
    # the linearised estimate sits close (the response is nearly linear over +-3 sigma)
    assert abs(iv.linearised.minimum - iv.lower) < 0.05 * (iv.upper - iv.lower)


def test_interface_basis_residual_serves_interval_and_flutter(model, flight):
    """A series context's CasADi residual is route 1+2 on the interface basis: the IPOPT
    interval, the Hopf point and their sensitivities on it agree with the exact route 1+2
    within the series error, not route 1's difference."""
    us = uncertain_set(model.case)
    exact = context(model, us, route="2", flight=flight)
    basis = context(model, us, route="2", flight=flight, resolvent="series")
    assert basis.residual() is not exact.residual()
    assert basis.residual() is basis.route.residual(basis.mean, "series")      # cached
    iv_exact = interval(model, us, route="2", k_sigma=3, ctx=exact)
    iv_basis = interval(model, us, route="2", k_sigma=3, ctx=basis)
    iv_route1 = interval(model, us, route="1", flight=flight, k_sigma=3)
    assert iv_basis.success
    width = iv_exact.upper - iv_exact.lower
    error = max(abs(iv_basis.lower - iv_exact.lower), abs(iv_basis.upper - iv_exact.upper))
    assert error <= 1e-8 * width
    assert max(abs(iv_route1.lower - iv_exact.lower),
               abs(iv_route1.upper - iv_exact.upper)) > 100 * error
    f_exact = perturbation(model, us, quantity="flutter", route="2",
                           ctx=context(model, us, route="2", quantity="flutter", flight=flight))
    f_basis = perturbation(model, us, quantity="flutter", route="2", ctx=context(
        model, us, route="2", quantity="flutter", flight=flight, resolvent="series"))
    assert f_basis.value == pytest.approx(f_exact.value, rel=1e-7)
    assert f_basis.gradient == pytest.approx(f_exact.gradient, rel=1e-5)
    assert "interface-basis" in f_basis.message
    with pytest.raises(ValueError, match="resolvent"):
        exact.route.residual(exact.mean, "taylor")


def test_tracked_start_and_follow_mode_stay_on_the_tracked_branch(model):
    """The mean solve started from a track (tracked_start) converges to the track's
    eigenvalue there; follow_mode tracks one mode to a value along the sweep's path and
    lands on the same eigenvalue as the whole track. (On the tiny transport wing past its
    bending-torsion veering, the in-vacuo guess of mode 1 at 1.61 km reached the mode-2
    branch, Re lam -4.94 1/s, where the tracked mode 1 is just unstable: why the CLI starts
    from a track.)"""
    from casflutter.api import follow_mode, track_case, tracked_start

    tracked = track_case(model)
    speed = float(tracked.values[len(tracked.values) // 2])
    flight = model.flight.with_parameter("speed", speed)
    j = list(tracked.modes).index(2)
    lam_track = tracked.eigenvalues[int(np.argmin(abs(tracked.values - speed))), j]
    ctx = context(model, uncertain_set(model.case), route="2", flight=flight, mode=2,
                  start=tracked_start(model, tracked, 2, flight))
    assert abs(ctx.mean.solution.eigenvalue_physical - lam_track) <= 1e-7 * abs(lam_track)
    followed = follow_mode(model, 2, speed)
    assert followed.modes == (2,) and followed.values[-1] == speed
    assert abs(followed.eigenvalues[-1, 0] - lam_track) <= 1e-7 * abs(lam_track)
    with pytest.raises(Exception, match="mode 9 was not tracked"):
        tracked_start(model, tracked, 9, flight)


def test_perturbation_of_a_flutter_altitude():
    # an altitude flutter parameter (km) is read from the flight condition, not a field
    # of it; the first-order d h_F / d GJ against finite differences of re-solved points
    from casflutter.api import flutter_case, track_case

    model = build_model("cases/goland_altitude.yaml")
    tracked = track_case(model)
    onset = next(c for c in tracked.crossings if c.kind == "onset")
    flight = model.flight.with_parameter("altitude", onset.on_unstable_side(0.02))
    gj = model.case.parameters()["GJ"]
    us = UncertainSet((Normal("GJ", gj, 0.02 * gj),))
    pr = perturbation(model, us, quantity="flutter", route="2", flight=flight, mode=onset.mode)
    assert pr.value == pytest.approx(onset.value, abs=0.05)

    def altitude(value):
        m = build_model(model.case.with_parameters({"GJ": value}))
        (point,) = [p for p in flutter_case(m) if p.kind == "onset"]
        return point.value

    h = 1e-3 * gj
    fd = (altitude(gj + h) - altitude(gj - h)) / (2 * h)
    assert pr.gradient[0] == pytest.approx(fd, rel=1e-4)


def test_monte_carlo_on_a_dask_local_cluster_equals_the_serial_run(model, flight, tmp_path):
    # workers are separate processes that rebuild the model from the case file: the
    # samples must come back bit for bit as the in-process run computes them, and the
    # store written from the Dask results must resume like any other
    distributed = pytest.importorskip("dask.distributed")
    import os

    us = uncertain_set(model.case)
    ctx = context(model, us, route="1", flight=flight)
    serial = monte_carlo(model, us, 6, seed=3, route="1", ctx=ctx)
    path = tmp_path / "dask.jsonl"

    def stop_after_3(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with local_cluster(2) as cluster, distributed.Client(cluster) as client:
        pids = set(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        # single-threaded BLAS, and not distributed's malloc trim threshold (it slowed
        # numpy-heavy samples 1.5-1.9x, casflutter.uq.parallel)
        env = client.run(lambda: {k: os.environ.get(k) for k in (
            "MALLOC_TRIM_THRESHOLD_", "OPENBLAS_NUM_THREADS")})
        assert all(e == {"MALLOC_TRIM_THRESHOLD_": None, "OPENBLAS_NUM_THREADS": "1"}
                   for e in env.values()), env
        with pytest.raises(KeyboardInterrupt):   # killed after 3 samples
            monte_carlo(model, us, 6, seed=3, route="1", flight=flight, scheduler=client,
                        builder=build_model, path=path, progress=stop_after_3)
        assert len(read_store(path)[1]) == 3
        seen = []
        dask = monte_carlo(model, us, 6, seed=3, route="1", flight=flight,
                           scheduler=client, builder=build_model, path=path, resume=True,
                           progress=lambda d, t: seen.append(t))
    assert seen[-1] == 3 and dask.n_converged == 6
    assert np.array_equal(serial.values, dask.values)
    assert np.array_equal(serial.frequency, dask.frequency)
    assert np.array_equal(serial.theta, dask.theta)
    with pytest.raises(ValueError, match="a Dask scheduler needs .* builder"):
        monte_carlo(model, us, 2, route="1", flight=flight, scheduler="local")


def test_a_mode_beyond_the_model_is_a_clear_error(model, flight, two_params):
    with pytest.raises(ValueError, match="mode: 9 is not one of the model's modes 1..6"):
        context(model, two_params, route="2", flight=flight, mode=9)
