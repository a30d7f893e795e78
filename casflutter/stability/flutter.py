"""Direct flutter-point (Hopf) solve and eigenvalue sensitivities by the implicit function theorem.

Hopf unknowns ``[Re p_s, Im p_s, kappa, mu_s]`` (4m + 2 reals) with lam = i kappa in
convective time (kappa is the reduced frequency omega L / U) and the flight parameter
``mu = mu_ref * mu_s`` (altitude in km, so mu_ref = 1 km; others scaled by their start
value). Equations: Re E = 0, Im E = 0, s^H p_s = 1. Start from a *damped* tracked
eigen-solution next to a sign change of Re lam, never from in-vacuo modes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from casflutter.errors import ConvergenceError, handle_failure
from casflutter.flight import flight_parameter_expressions
from casflutter.results import EigenSolution, FlutterPoint
from casflutter.stability.residual import SchurResidual

__all__ = ["HopfProblem", "hopf_problem", "solve_flutter", "FLUTTER_METHODS", "EigenSensitivity",
           "eigen_sensitivity", "start_from_track"]


def start_from_track(track, crossing):
    """Damped start next to a crossing: ``(mu0, p0, j, k)`` with mu0 the flight-parameter
    value and p0 the eigenvector of tracked column j at sweep index k, the bracketing point
    with the smaller |Re lam|. lam0 is ``track.eigenvalues[k, j]`` (physical units)."""
    j = list(track.modes).index(crossing.mode)
    values, re = track.values, track.eigenvalues[:, j].real
    brackets = np.nonzero((values[:-1] - crossing.value) * (values[1:] - crossing.value) <= 0)[0]
    i = int(brackets[0])
    k = i if abs(re[i]) <= abs(re[i + 1]) else i + 1
    return track.values[k], track._eigenvectors[k][:, j], j, k


@dataclass
class HopfProblem:
    """The augmented Hopf system for one residual, flight condition and flight parameter.

    Built once and reused for every start, parameter vector and normaliser: the rootfinder
    takes ``[theta; Re s; Im s; mu_ref]`` as its parameters, so a Monte Carlo run or an
    optimiser pays for the CasADi construction only once.
    """

    residual: SchurResidual
    flight: object
    parameter: str
    _built: dict = field(default_factory=dict, repr=False)

    @property
    def n_theta(self) -> int:
        return len(self.residual.structure.parameters)

    def build(self):
        if self._built:
            return self._built
        m = self.residual.n_modes
        n_theta = self.n_theta
        x = ca.MX.sym("x", 4 * m + 2)
        par = ca.MX.sym("par", n_theta + 4 * m + 1)
        theta, s_re, s_im = par[:n_theta], par[n_theta:n_theta + 2 * m], par[n_theta + 2 * m:-1]
        mu_ref = par[-1]
        p_re, p_im = x[: 2 * m], x[2 * m: 4 * m]
        kappa, mu = x[4 * m], mu_ref * x[4 * m + 1]
        speed, density = flight_parameter_expressions(self.parameter, mu, self.flight)
        E_re, E_im = self.residual.expression(p_re, p_im, 0, kappa, theta, speed, density)
        n_re = ca.dot(s_re, p_re) + ca.dot(s_im, p_im) - 1.0
        n_im = ca.dot(s_re, p_im) - ca.dot(s_im, p_re)
        g = ca.Function("hopf_residual", [x, par], [ca.vertcat(E_re, E_im, n_re, n_im)])
        solver = ca.rootfinder("hopf", "newton", g, {"abstol": 1e-11, "max_iter": 40,
                                                      "error_on_fail": False})
        L = self.residual.system.ref_length
        physical = ca.Function("hopf_physical", [x, par],
                               [mu, kappa * speed / L, speed, density])
        # exact d(mu*, omega*)/d theta by the implicit function theorem at a solution:
        # dx/dtheta = -(dg/dx)^-1 dg/dtheta, the same for every Newton variant
        g_expr = g(x, par)
        mu_om = ca.vertcat(mu, kappa * speed / L)
        jac = ca.Function("hopf_jac", [x, par], [ca.jacobian(g_expr, x),
                                                 ca.jacobian(g_expr, par)[:, :n_theta],
                                                 ca.jacobian(mu_om, x)])
        self._built = {"g": g, "solver": solver, "physical": physical, "jac": jac}
        return self._built

    @staticmethod
    def mu_ref_for(parameter: str, mu0: float) -> float:
        """Scale of the flight parameter: altitude in km as is, others by their start."""
        return 1.0 if parameter == "altitude" else abs(mu0)

    def parameters(self, theta, normaliser, mu_ref):
        s = np.asarray(normaliser, complex)
        return np.concatenate([theta, s.real, s.imag, [mu_ref]])


def hopf_problem(residual: SchurResidual, flight, parameter: str) -> HopfProblem:
    """The (cached) Hopf problem of a residual for a flight condition and parameter."""
    key = ("hopf", parameter, flight)
    cache = residual._keep
    if key not in cache:
        cache[key] = HopfProblem(residual, flight, parameter)
    return cache[key]


def _newton_rootfinder(problem, x0, par, *, tol, **_):
    """CasADi Newton on the Hopf system with the exact Jacobian (one LU per iterate)."""
    built = problem.build()
    # the start's exact residual: its LU at i kappa0 is the rootfinder's first one
    r0 = float(np.linalg.norm(np.array(built["g"](x0, par))))
    x = np.array(built["solver"](x0, par)).ravel()
    stats = built["solver"].stats()
    r = float(np.linalg.norm(np.array(built["g"](x, par))))
    ok = bool(stats.get("success", False)) and r <= tol * 10 and bool(np.all(np.isfinite(x)))
    why = "" if ok else f"Newton: {stats.get('return_status')}"
    return x, ok, [r0, r], int(stats.get("iter_count", -1)), why


def _newton_series(problem, x0, par, *, tol, shift: complex, terms: int = 4,
                   maxiter: int = 20, max_shifts: int = 3, **_):
    """Hopf Newton on the modal series of the resolvent, verified by the exact residual.

    Newton runs on the series G(lam) ~ sum (lam - lam0)^k G_k about the damped start lam0
    (one LU, 2m solves and m a term) until its residual is below tol/10; the series is extended
    (solves, no LU) while its measured tail is above that, and the exact residual is then
    evaluated once (one solve: FGMRES on the series' LU when i kappa is near its shift,
    else an LU at i kappa). If it fails, the series moves to i kappa and Newton
    continues: typically 1 or 2 LUs in all.
    """
    residual, system = problem.residual, problem.residual.system
    n_theta = problem.n_theta
    theta, s = par[:n_theta], par[n_theta:-1]
    m = residual.n_modes
    n = 2 * m
    s = s[:n] + 1j * s[n:]
    mu_ref = par[-1]
    basis = residual.mode_map.numeric(theta)
    phi = basis.phi if residual.shapes == "varying" else residual.reference.phi
    omega, damping = basis.omega, residual.reference.damping
    phi_if = np.asarray(system.transfer @ phi)

    def blocks(mu):
        return system.blocks(omega, phi, damping, problem.flight.with_parameter(
            problem.parameter, mu))

    def evaluate(x, G, dG=None):
        """F (2n + 2,) and, with dG, its Jacobian."""
        p, kappa, mu = x[:n] + 1j * x[n:2 * n], x[2 * n], mu_ref * x[2 * n + 1]
        b = blocks(mu)
        S = system.schur_from_G(b, G)
        E = S @ p - 1j * kappa * p
        nrm = np.vdot(s, p) - 1.0
        F = np.concatenate([E.real, E.imag, [nrm.real, nrm.imag]])
        if dG is None:
            return F, b
        A = S - 1j * kappa * np.eye(n)
        dS = np.zeros_like(S)
        dS[m:, :] = -b.coupling @ dG
        dE_dkappa = 1j * (dS @ p - p)
        h = 1e-6 * max(abs(mu), mu_ref)
        S_hi = system.schur_from_G(blocks(mu + h), G)
        S_lo = system.schur_from_G(blocks(mu - h), G)
        dE_dmu = mu_ref * ((S_hi - S_lo) @ p) / (2 * h)
        J = np.zeros((n + n + 2, n + n + 2))
        J[:n, :n], J[:n, n:2 * n] = A.real, -A.imag
        J[n:2 * n, :n], J[n:2 * n, n:2 * n] = A.imag, A.real
        J[:n, 2 * n], J[n:2 * n, 2 * n] = dE_dkappa.real, dE_dkappa.imag
        J[:n, 2 * n + 1], J[n:2 * n, 2 * n + 1] = dE_dmu.real, dE_dmu.imag
        J[2 * n, :n], J[2 * n, n:2 * n] = s.real, s.imag
        J[2 * n + 1, :n], J[2 * n + 1, n:2 * n] = -s.imag, s.real
        return F, J, b

    def model_norm(series, x):
        """||F|| on the series model, inf where the flight parameter leaves its range."""
        try:
            return float(np.linalg.norm(evaluate(x, series.evaluate(1j * x[2 * n]))[0]))
        except ValueError:
            return float("inf")

    def newton(series, x):
        """Newton on the series model with backtracking on ||F|| (no LU: every trial step
        is evaluated on the series)."""
        for it in range(maxiter):
            lam = 1j * x[2 * n]
            F, J, _ = evaluate(x, series.evaluate(lam), series.derivative(lam))
            norm = float(np.linalg.norm(F))
            if norm <= 0.1 * tol:
                return x, it
            step = np.linalg.solve(J, F)
            for _ in range(8):
                trial = x - step
                if np.all(np.isfinite(trial)) and model_norm(series, trial) < norm:
                    break
                step = 0.5 * step
            else:
                return x, maxiter  # no descent on the model: leave it to the caller
            x = trial
        return x, maxiter

    x = np.asarray(x0, float).copy()
    p0 = x[:n] + 1j * x[n:2 * n]
    series = system.resolvent.projected_series(complex(shift), phi_if, terms)
    # the start's residual on the series model (an exact one would cost an LU at i kappa0)
    history = [float(np.linalg.norm(evaluate(x, series.evaluate(1j * x[2 * n]))[0]))]
    iterations = 0
    try:
        for _ in range(max_shifts):
            while True:
                x, its = newton(series, x)
                iterations += its
                lam = 1j * x[2 * n]
                _, b = evaluate(x, series.evaluate(lam))
                scale = np.linalg.norm(b.coupling, 2) * np.linalg.norm(p0)
                if series.refine(lam, 0.1 * tol / scale) is not False:
                    break
            if not np.all(np.isfinite(x)):
                return x, False, history or [float("inf")], iterations, "Newton diverged"
            # the exact residual needs one solve, on the series' LU when i kappa is near
            # its shift (FGMRES), else on an LU at i kappa
            p = x[:n] + 1j * x[n:2 * n]
            E = system.eigen_residual(lam, b, p, anchor=series.check_anchor(lam))
            nrm = np.vdot(s, p) - 1.0
            history.append(float(np.linalg.norm(np.concatenate(
                [E.real, E.imag, [nrm.real, nrm.imag]]))))
            if history[-1] <= tol:
                return x, True, history, iterations, ""
            series = system.resolvent.projected_series(lam, phi_if, terms)
    except ValueError as exc:  # the flight parameter left its range (e.g. altitude)
        return x, False, history or [float("inf")], iterations, str(exc)
    except ConvergenceError as exc:  # a linear solve of the series or the check failed
        return x, False, history or [float("inf")], iterations, f"linear solve: {exc}"
    return x, False, history, iterations, f"exact residual after {max_shifts} series shifts"


_OUTSIDE = "no flutter point near the start: the Hopf solve"

#: a Hopf point below this fraction of the start's dynamic pressure is the in-vacuo one
TRIVIAL_DYNAMIC_PRESSURE = 1e-6


def _envelope_problem(flight, parameter, mu, dynamic_pressure) -> str:
    """Why ``parameter`` = mu with dynamic pressure ``dynamic_pressure`` (Pa) is no flight
    condition of a flutter point, or "". The expressions of the flight parameter (ISA
    included) extend past the physical range, and with no structural damping every mode
    is neutral at zero dynamic pressure: from a start far from any onset Newton can reach
    that trivial root (an altitude of 143 km, found on the transport wing at 7 km)."""
    try:
        flight.with_parameter(parameter, mu)
    except ValueError as exc:
        return f"outside the flight envelope ({exc})"
    if not np.isfinite(dynamic_pressure) or \
            dynamic_pressure < TRIVIAL_DYNAMIC_PRESSURE * flight.dynamic_pressure:
        return (f"at zero dynamic pressure ({parameter} = {mu:.6g}: the in-vacuo mode, "
                f"neutral without structural damping)")
    return ""


def _outside_envelope(flight, parameter, mu, speed, density) -> str:
    """Why a converged Hopf point is no flutter point (:func:`_envelope_problem`), or ""."""
    why = _envelope_problem(flight, parameter, mu, 0.5 * density * speed**2)
    return f"{_OUTSIDE} converged {why}" if why else ""


def _heading_out(flight, parameter, mu, mu0) -> str:
    """Why a failed Hopf iterate at ``mu``, travelled to from ``mu0``, is leaving the
    flight envelope (5 % further along it is no flight condition), or "" if it is not."""
    probe = mu + 0.05 * (mu - mu0)
    try:
        q = flight.with_parameter(parameter, probe).dynamic_pressure
    except ValueError:
        q = np.nan                       # _envelope_problem says why
    why = _envelope_problem(flight, parameter, probe, q)
    return (f"{_OUTSIDE} was leaving the flight envelope at {parameter} = {mu:.6g} (5 % "
            f"further it is {why})") if why else ""


#: Hopf Newton variants by name (see :func:`solve_flutter`)
FLUTTER_METHODS = {"newton": _newton_rootfinder, "series": _newton_series}


def solve_flutter(residual: SchurResidual, flight, parameter: str, mu0: float, lam0: complex,
                  p0, *, theta=None, sensitivities: bool = True, tol: float = 1e-10,
                  mode: int = 0, method: str = "auto", terms: int = 4,
                  on_failure: str = "return") -> FlutterPoint:
    """Hopf point from a damped start (mu0, lam0 convective, p0 (2m,)).

    ``method`` is a key of :data:`FLUTTER_METHODS`: "newton" (CasADi rootfinder, exact
    Jacobian, one LU per iterate) or "series" (Newton on the modal series about lam0 with
    ``terms`` terms to start, verified by the exact residual; 2-3 LUs); "auto" takes
    "series" for residuals with the exact resolvent and "newton" for series residuals
    (route 1, which has no LU to save), and falls back to "newton" from the same start
    when the series method fails (``method`` of the result is then "hopf-series>newton").
    Both accept a point when the exact residual 2-norm
    is below ``tol`` (x10 for the rootfinder). ``residual_history`` holds the start's
    residual (exact for "newton", of the series model for "series", which saves the LU an
    exact one costs) and the exact residual at each accepted or checked point. Returns the
    flutter value of ``parameter``
    and the frequency, with exact d mu*/d theta and d omega*/d theta for every named
    structural parameter (implicit function theorem at the solution).
    """
    auto = method == "auto"
    if auto:
        method = "series" if residual.resolvent_kind == "exact" else "newton"
    try:
        run = FLUTTER_METHODS[method]
    except KeyError:
        raise ValueError(f"unknown flutter method {method!r}; choose from "
                         f"{sorted(FLUTTER_METHODS)} or 'auto'") from None
    structure = residual.structure
    theta = structure.pack() if theta is None else np.asarray(theta, float)
    p0 = np.asarray(p0, complex)
    problem = hopf_problem(residual, flight, parameter)
    built = problem.build()
    mu_ref = problem.mu_ref_for(parameter, mu0)
    s = p0 / np.vdot(p0, p0)
    par = problem.parameters(theta, s, mu_ref)
    p_start = p0 / np.vdot(s, p0)
    x0 = np.concatenate([p_start.real, p_start.imag, [float(lam0.imag), mu0 / mu_ref]])
    # the series is centred on the damped start lam0 (its LU serves the first iterations)
    x, success, history, iterations, why = run(problem, x0, par, tol=tol, terms=terms,
                                               shift=complex(lam0))
    heading = "" if success else _heading_out(flight, parameter, float(x[-1]) * mu_ref, mu0)
    if heading:
        why = heading
    elif not success and method == "series" and auto:
        # the exact Newton from the same start: slower, but its region of convergence
        # does not depend on a series (a fallback, marked in the method name; not where
        # the series Newton was leaving the envelope: it would follow, an LU a step)
        x, success, more, its, why = _newton_rootfinder(problem, x0, par, tol=tol)
        history, iterations, method = history + more, iterations + its, "series>newton"
    mu, omega, speed, density = (float(v) for v in built["physical"](x, par))
    if success:
        outside = _outside_envelope(flight, parameter, mu, speed, density)
        if outside:
            success, why = False, outside
    sens = {}
    if sensitivities and success:
        Jx, Jt, dphys = (np.array(v) for v in built["jac"](x, par))
        d = -dphys @ np.linalg.solve(Jx, Jt)
        sens = {name: (float(d[0, i]), float(d[1, i])) for i, name in enumerate(structure.names)}
    m = residual.n_modes
    p = x[: 2 * m] + 1j * x[2 * m: 4 * m]
    message = ("converged" if success else
               f"Hopf {method} did not converge (residual {history[-1]:.2e}; {why})"
               if not why.startswith(_OUTSIDE) else why)
    result = FlutterPoint(success=success, message=message, parameter=parameter, value=mu,
                          frequency=omega, mode=mode + 1, eigenvector=p,
                          iterations=iterations, residual_history=tuple(history),
                          sensitivities=sens, speed=speed, density=density,
                          method=f"hopf-{method}")
    return handle_failure(result, on_failure)


@dataclass(frozen=True)
class EigenSensitivity:
    """d lam / d theta (physical, 1/s) of one eigenvalue at a fixed flight condition."""

    eigenvalue: complex
    names: tuple
    d_real: np.ndarray
    d_imag: np.ndarray

    def summary(self) -> str:
        lines = [f"eigenvalue {self.eigenvalue:.6g} 1/s"]
        lines += [f"  d Re/d {n}: {a:+.6e}   d Im/d {n}: {b:+.6e}"
                  for n, a, b in zip(self.names, self.d_real, self.d_imag)]
        return "\n".join(lines)


def _eigen_problem(residual: SchurResidual, flight):
    """Cached rootfinder on (p, lam) at a fixed flight condition; params [theta; s]."""
    key = ("eigen", flight)
    if key in residual._keep:
        return residual._keep[key]
    m = residual.n_modes
    n_theta = len(residual.structure.parameters)
    x = ca.MX.sym("x", 4 * m + 2)
    par = ca.MX.sym("par", n_theta + 4 * m)
    theta, s_re, s_im = par[:n_theta], par[n_theta:n_theta + 2 * m], par[n_theta + 2 * m:]
    p_re, p_im = x[: 2 * m], x[2 * m: 4 * m]
    E_re, E_im = residual.expression(p_re, p_im, x[4 * m], x[4 * m + 1], theta,
                                     flight.speed, flight.density)
    n_re = ca.dot(s_re, p_re) + ca.dot(s_im, p_im) - 1.0
    n_im = ca.dot(s_re, p_im) - ca.dot(s_im, p_re)
    g = ca.Function("eig_residual", [x, par], [ca.vertcat(E_re, E_im, n_re, n_im)])
    solver = ca.rootfinder("eig", "newton", g, {"abstol": 1e-11, "error_on_fail": True})
    xs = solver(x, par)
    jac = ca.Function("eig_sens", [x, par], [xs[4 * m:], ca.jacobian(xs[4 * m:], par)[:, :n_theta]])
    residual._keep[key] = jac
    return jac


def eigen_sensitivity(residual: SchurResidual, flight, solution: EigenSolution, *,
                      theta=None) -> EigenSensitivity:
    """Exact d lam/d theta of a converged eigen-solution (IFT through a CasADi rootfinder)."""
    structure = residual.structure
    theta = structure.pack() if theta is None else np.asarray(theta, float)
    m = residual.n_modes
    s = solution.eigenvector
    p = solution.eigenvector / np.vdot(s, solution.eigenvector)
    lam = solution.eigenvalue
    x0 = np.concatenate([p.real, p.imag, [lam.real, lam.imag]])
    par = np.concatenate([theta, s.real, s.imag])
    lam_out, d = (np.array(v) for v in _eigen_problem(residual, flight)(x0, par))
    scale = flight.speed / residual.system.ref_length
    lam_phys = complex(*lam_out.ravel()) * scale
    d = d * scale
    return EigenSensitivity(eigenvalue=lam_phys, names=structure.names,
                            d_real=d[0], d_imag=d[1])
