"""Static aeroelastic equilibrium and route 1+2+3 (docs/theory.md, route 3).

The coupled steady problem of a CFD section or 3D wing on its structure, unknowns the fluid
state w and the structural displacement u (jig shape u = 0: the case's incidence)::

    r(w, T u) = 0                           steady fluid residual (aero.static_residual)
    K(theta) u - c T^T g(w, T u) - f_w = 0  the structure against the steady interface
                                            force f_if = q L^2 g (c = q L^2) and its
                                            weight f_w = -n g W(theta)

(W the consistent load of a unit upward rigid acceleration of every point, clamped ones
included; n the model's ``load_factor``, 0 by default: weightless) solved by Newton on the
coupled system from the jig-shape steady flow. The
Jacobian is assembled from the model's own linearisation at the current iterate
(``aero.operators``: dr/dw = A_ff, dr/dx = B0, dg/dw = C, dg/dx = D0), so nothing is
re-derived here::

    [ A_ff        B0 T            ] [dw]     [r]
    [ -c T^T C    K - c T^T D0 T  ] [du] = - [K u - c T^T g - f_w]

It is solved by one factorisation of A_ff (or FGMRES, for a 3D operator too large to
factor: the coupled system's backend) with 1 + n_if right-hand sides and the small Schur
complement, the static aeroelastic stiffness ``K_ae = K - c T^T (D0 - C A_ff^-1 B0) T``
(singular at divergence).

Implicit-function derivatives at the solution (no further solve): ``du/dtheta_k =
-K_ae^-1 (dK/dtheta_k u - df_w/dtheta_k)``, ``du/dq = K_ae^-1 L^2 T^T g``, and in both
``dw = -A_ff^-1 B0 T du`` (the fluid equation does not depend on q or theta).

Route 1+2+3: the eigenvalue about the equilibrium at theta. Exact: re-solve the
equilibrium at theta and re-linearise (:func:`route3_eigen`). First order
(:func:`route3_sensitivity`): the route-2 derivative at the frozen equilibrium plus the
derivative along the equilibrium tangent (dw, dx)/dtheta_k, ``-y^H dS p / (y^H (S' - I) p)``
with y, p the left and right eigenvectors of S(lam) - lam I. ``dS`` is the derivative of
S(lam) along a *directional central finite difference* of the operators (re-linearised at
z +- eps t, no re-solve), applied with one forward and one adjoint solve at lam on the
mean factorisation (no LU per parameter); its error is measured against finite
differences of the exact route in tests/test_route3.py and docs/validation.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from casflutter.errors import CaseError, handle_failure
from casflutter.linalg import ShiftedSolver
from casflutter.stability.eigen import solve_eigen
from casflutter.stability.flutter import EigenSensitivity, eigen_sensitivity
from casflutter.stability.system import CoupledSystem

__all__ = ["StaticEquilibrium", "EquilibriumModel", "Route3Flutter", "solve_equilibrium",
           "equilibrium_model", "route3_eigen", "route3_static_share", "route3_sensitivity",
           "route3_flutter"]


@dataclass(frozen=True)
class StaticEquilibrium:
    """The static aeroelastic equilibrium at one flight condition and theta.

    ``u`` (ndof,) structural displacement from the jig shape (typical section: heave m up,
    pitch rad nose up), ``x_if`` = T u; ``spring_force`` K u, ``aero_force`` T^T f_if and
    ``weight_force`` -n g W(theta) (ndof; zero at load factor 0), K u = aero + weight at the
    solution; ``lift``/``moment`` the sums of f_if over the heave and
    the pitch interface DOFs (a section: N/m and N m/m about its interface point; a 3D half
    wing: N and N m, the moments about each station's elastic axis), ``cl`` and ``cm``
    (about the elastic axis; NaN where the model does not report it); ``tip_deflection``
    (m, up) and ``tip_twist`` (rad, nose up) the heave and pitch of the last interface
    station (a section: its own); ``fluid_history``
    |r|/|r_ref| (r_ref: the free-stream residual at the jig) and ``structural_history``
    |K u - T^T f|/max(|T^T f_start|, |K u_start|, q L^2) per Newton iterate; ``stiffness`` K_ae; ``d_u_dtheta``
    (ndof, n_theta) and ``d_u_dq`` (ndof,) by the implicit function theorem;
    ``steady``/``operators`` the flow and linearisation at the solution.
    """

    converged: bool
    message: str
    mach: float
    dynamic_pressure: float
    theta: np.ndarray
    names: tuple
    u: np.ndarray
    x_if: np.ndarray
    spring_force: np.ndarray
    aero_force: np.ndarray
    lift: float
    moment: float
    cl: float
    cm: float
    fluid_history: tuple
    structural_history: tuple
    n_iterations: int
    stiffness: np.ndarray
    d_u_dtheta: np.ndarray
    d_u_dq: np.ndarray
    wall_time: float
    steady: object = dataclasses.field(repr=False, default=None)
    operators: object = dataclasses.field(repr=False, default=None)
    d_w_dtheta: np.ndarray = dataclasses.field(repr=False, default=None)
    d_w_dq: np.ndarray = dataclasses.field(repr=False, default=None)
    tip_deflection: float = np.nan
    tip_twist: float = np.nan
    weight_force: np.ndarray = dataclasses.field(repr=False, default=None)

    @property
    def success(self) -> bool:
        return self.converged

    def summary(self) -> str:
        state = self.message if self.converged else f"NOT converged ({self.message})"
        return (f"static aeroelastic equilibrium M={self.mach:.3f} q={self.dynamic_pressure:.6g}"
                f" Pa: {state} in {self.n_iterations} Newton steps, "
                f"{self.wall_time:.1f} s; |r|/|r_ref| = {self.fluid_history[-1]:.2e}, "
                f"|K u - f|/|f| = {self.structural_history[-1]:.2e}; (tip) heave "
                f"{self.tip_deflection:+.6e} m, pitch {np.degrees(self.tip_twist):+.6e} deg; "
                f"lift {self.lift:.6g}, moment {self.moment:.6g} (CL {self.cl:.5f}, "
                f"CM_ea {self.cm:.5f})")


class _Solve:
    """``solve(rhs)`` with A_ff: the project's shifted solver at sigma = 0, so the backend
    is the coupled system's (a direct factorisation -- PARDISO, or SuperLU with the ordering
    and pivot threshold measured on Euler Jacobians -- or, for a 3D operator too large to
    factor, FGMRES preconditioned as the resolvent is), with its residual check."""

    def __init__(self, operators, backend: str, krylov: dict | None = None):
        approx = getattr(operators, "A_ff_approx", None) if backend == "krylov" else None
        self._solver = ShiftedSolver(sp.csc_matrix(operators.A_ff), backend=backend,
                                     preconditioner=approx,
                                     krylov=krylov if backend == "krylov" else None)

    def solve(self, rhs):
        return self._solver.solve(0.0, rhs)


def _dK_dtheta(structure, theta) -> np.ndarray:
    """dK/dtheta (n_theta, ndof, ndof) by CasADi AD of the structure's K(theta)."""
    n = structure.ndof
    th = ca.SX.sym("theta", len(structure.parameters))
    K, _ = structure.matrices_function()(th)
    J = np.asarray(ca.Function("dK", [th], [ca.jacobian(ca.vec(K), th)])(theta))
    return np.stack([J[:, k].reshape(n, n, order="F") for k in range(J.shape[1])])


#: standard gravity (m/s^2)
GRAVITY = 9.80665


def _weight(model, structure, theta, n_theta):
    """The structure's weight at the model's load factor n, ``f = -n g W(theta)`` (ndof,)
    with W the consistent load of a unit upward rigid acceleration (every distributed and
    lumped mass and its offsets; :meth:`ParametricStructure.weight_function`), and
    df/dtheta (ndof, n_theta). Zero when n = 0 (the default: weightless)."""
    n = float(getattr(model, "load_factor", 0.0) or 0.0)
    if n == 0.0:
        return np.zeros(structure.ndof), np.zeros((structure.ndof, n_theta))
    if not getattr(structure, "has_weight", False):
        raise CaseError("flight.load_factor: this structure model does not give its weight "
                        "load (available for the wingbox; use load_factor 0)")
    W = structure.weight_function()
    th = ca.SX.sym("theta", n_theta)
    dW = ca.Function("dW", [th], [ca.jacobian(W(th), th)])
    scale = -n * GRAVITY
    return (scale * np.asarray(W(theta)).ravel(), scale * np.asarray(dW(theta)))


#: Newton gives up when its residual has not halved over this many steps
STALL_STEPS = 3


class _Newton:
    """Newton iterations on (w, u) at one c = q L^2, backtracking on |(r, s)| scaled."""

    def __init__(self, aero, mach, K, T, r_ref, s_ref, rtol, maxiter, backend, weight,
                 krylov=None):
        self.aero, self.mach, self.K, self.T, self.weight = aero, mach, K, T, weight
        self.r_ref, self.s_ref, self.rtol, self.maxiter = r_ref, s_ref, rtol, maxiter
        self.backend, self.krylov = backend, krylov
        # the magnitudes of the structural residual's terms (structural_floor)
        self._abs_K, self._abs_TT, self._abs_weight = np.abs(K), np.abs(T.T), np.abs(weight)

    def residuals(self, w, u, c):
        with np.errstate(all="ignore"):
            r, g = self.aero.static_residual(w, self.T @ u, self.mach)
        s = self.K @ u - c * (self.T.T @ g) - self.weight
        return (r, g, s, float(np.linalg.norm(r)) / self.r_ref,
                float(np.linalg.norm(s)) / self.s_ref)

    def structural_floor(self, u, g, c) -> float:
        """The round-off level of the scaled structural residual at (u, g): eps times the
        sum of the magnitudes of its terms, |K||u| + c|T^T||g| + |f_w| (K u cancels across
        stiff, mixed-unit DOFs: on a stiff box this is ~1e-11 of the force, above a 1e-12
        rtol, and Newton would wander there until it fails)."""
        mag = self._abs_K @ np.abs(u) + c * (self._abs_TT @ np.abs(g)) + self._abs_weight
        return float(np.finfo(float).eps * np.linalg.norm(mag)) / self.s_ref

    def solve(self, w, u, c, max_halvings: int = 10):
        aero, K, T = self.aero, self.K, self.T
        r, g, s, rn, sn = self.residuals(w, u, c)
        fluid, struct = [rn], [sn]
        it, message, ok = 0, "maximum number of Newton steps reached", False
        while True:
            ops = aero.operators(aero.state_at(self.mach, w, T @ u))
            lu = _Solve(ops, self.backend, self.krylov)
            if rn <= self.rtol and sn <= max(self.rtol, self.structural_floor(u, g, c)):
                ok, message = True, "converged"
                break
            if it >= self.maxiter:
                break
            Y = lu.solve(np.column_stack([r, np.asarray(ops.B0 @ T)]))
            C, D0 = ops.C.toarray(), ops.D0.toarray()
            Kae = K - c * (T.T @ (D0 @ T - C @ Y[:, 1:]))
            du = -np.linalg.solve(Kae, s + c * (T.T @ (C @ Y[:, 0])))
            dw = -Y[:, 0] - Y[:, 1:] @ du
            merit, t = np.hypot(rn, sn), 1.0
            for _ in range(max_halvings + 1):
                trial = self.residuals(w + t * dw, u + t * du, c)
                if np.isfinite(trial[3]) and np.isfinite(trial[4]) and \
                        np.hypot(trial[3], trial[4]) < merit:
                    break
                t *= 0.5
            else:
                message = "line search failed (no decrease of the residual)"
                break
            w, u = w + t * dw, u + t * du
            r, g, s, rn, sn = trial
            fluid.append(rn)
            struct.append(sn)
            it += 1
            # Newton near a solution gains orders of magnitude per step; one that has not
            # halved its residual in 3 steps is not converging (past a branch end each
            # further step would be another factorisation: minutes on a 3D grid), and the
            # continuation in q is the remedy
            if it >= STALL_STEPS + 1 and np.hypot(rn, sn) > 0.5 * np.hypot(
                    fluid[-1 - STALL_STEPS], struct[-1 - STALL_STEPS]):
                message = (f"stagnated (the residual not halved in {STALL_STEPS} Newton "
                           f"steps)")
                break
        return {"w": w, "u": u, "g": g, "operators": ops, "lu": lu, "converged": ok,
                "message": message, "iterations": it, "fluid": fluid, "structural": struct}


def _predicted(nt, start, w, u, theta, q, c):
    """The first-order prediction of the equilibrium at (theta, q) from the equilibrium
    ``start`` (its implicit-function derivatives along theta - theta_start and
    q - q_start), if its residual is below that of (w, u), else (w, u). A warm start across
    a parameter sample or an altitude step then begins where Newton's second step would."""
    d_theta = theta - np.asarray(start.theta, float)
    d_q = q - float(start.dynamic_pressure)
    if start.d_w_dtheta is None or start.d_u_dtheta.shape[1] != d_theta.size or (
            not np.any(d_theta) and d_q == 0.0):
        return w, u
    u_p = u + start.d_u_dtheta @ d_theta + start.d_u_dq * d_q
    w_p = w + start.d_w_dtheta @ d_theta + start.d_w_dq * d_q
    plain = nt.residuals(w, u, c)
    pred = nt.residuals(w_p, u_p, c)
    if np.isfinite(pred[3]) and np.isfinite(pred[4]) and \
            np.hypot(pred[3], pred[4]) < np.hypot(plain[3], plain[4]):
        return w_p, u_p
    return w, u


#: the continuation in q gives up below a step of q / CONTINUATION_STEPS
CONTINUATION_STEPS = 256


def _dynamic_pressure(flight, dynamic_pressure):
    if dynamic_pressure is not None:
        return float(dynamic_pressure)
    return 0.5 * float(flight.density) * float(flight.speed) ** 2


def solve_equilibrium(model, flight=None, theta=None, *, dynamic_pressure=None, start=None,
                      rtol: float = 1e-12, maxiter: int = 20, restart: bool = True,
                      predict: bool = True, on_failure: str = "return") -> StaticEquilibrium:
    """Newton solve of the static aeroelastic equilibrium (module docstring).

    ``model`` duck-typed (``aero`` with ``static_residual``/``state_at``/``operators``/
    ``steady``, ``structure``, ``system.transfer``); ``flight`` (default the model's) gives
    the Mach number of the aerodynamics and q = rho U^2 / 2 unless ``dynamic_pressure``
    (Pa) is given; ``theta`` packed structural parameters (default nominal); ``start`` a
    previous StaticEquilibrium (warm start, same Mach; if Newton fails from it, the solve
    restarts from the jig shape unless ``restart`` is False; with ``predict`` it starts
    from the first-order prediction at (theta, q) by the start's implicit-function
    derivatives where that lowers the residual), else the jig-shape steady flow.
    Converged when both scaled residuals (see StaticEquilibrium) are below ``rtol``
    (the structural one: or below its round-off level, ``_Newton.structural_floor``).
    """
    t0 = time.perf_counter()
    aero, structure = model.aero, model.structure
    flight = model.flight if flight is None else flight
    mach = float(getattr(flight, "mach", flight))
    theta = structure.pack() if theta is None else np.asarray(theta, float)
    q = _dynamic_pressure(flight, dynamic_pressure)
    L = float(aero.semichord)
    c = q * L**2
    T = np.asarray(sp.csr_matrix(model.system.transfer).toarray())
    K = np.asarray(structure.matrices(theta)[0], float)
    ndof = K.shape[0]
    dK = _dK_dtheta(structure, theta)
    weight, d_weight = _weight(model, structure, theta, len(theta))
    if start is None:
        st = aero.steady(flight, np.zeros(T.shape[0]))
        w, u = np.asarray(st.w0, float).copy(), np.zeros(ndof)
    else:
        w, u = np.asarray(start.steady.w0, float).copy(), np.asarray(start.u, float).copy()
    fv = aero.fv
    r_ref = float(np.linalg.norm(aero.static_residual(
        fv.uniform_state(mach, aero.alpha_deg), np.zeros(T.shape[0]), mach)[0]))
    s_ref = max(float(np.linalg.norm(c * (T.T @ aero.static_residual(w, T @ u, mach)[1]))),
                float(np.linalg.norm(K @ u)), float(np.linalg.norm(weight)), c,
                np.finfo(float).tiny)
    nt = _Newton(aero, mach, K, T, r_ref, s_ref, rtol, maxiter,
                 getattr(model.system, "backend", "auto"), weight,
                 getattr(model.system, "krylov", None))
    if start is not None and predict:
        w, u = _predicted(nt, start, w, u, theta, q, c)
    # Newton with backtracking; if it fails from the start, continuation in q (the
    # equilibrium at a fraction of q is the start of the next), halving the q step on
    # each failure. The continuation stops where its step falls below q / 256: past a
    # branch end (a fold, or a residual Newton cannot drive down) the halvings would
    # creep towards it with ever smaller steps, each a full failed Newton solve.
    q_done, state = (0.0 if start is None else None), (w, u)
    targets = [q]
    fluid_hist, struct_hist, it, n_solves = [], [], 0, 0
    converged, message = False, ""
    while targets:
        qt = targets[-1]
        out = nt.solve(*state, qt * L**2)
        n_solves += 1
        fluid_hist += out["fluid"]
        struct_hist += out["structural"]
        it += out["iterations"]
        if out["converged"]:
            state, q_done = (out["w"], out["u"]), qt
            targets.pop()
            continue
        message = out["message"]
        if q_done is None:
            break
        if 0.5 * (qt - q_done) < q / CONTINUATION_STEPS:
            if q_done > 0.0:
                message = (f"continuation in q stalled at {q_done:.6g} Pa of {q:.6g} Pa "
                           f"(no equilibrium within {qt - q_done:.3g} Pa past it: the "
                           f"branch ends there or Newton cannot converge; {message})")
            break
        targets.append(0.5 * (q_done + qt))
    else:
        converged, message = True, "converged" + (
            f" (continuation in q: {n_solves} Newton solves)" if n_solves > 1 else "")
    if not converged and start is not None and restart:
        # a warm start that fails (e.g. far from the new theta or q): from the jig shape,
        # with continuation in q
        return solve_equilibrium(model, flight, theta, dynamic_pressure=q, rtol=rtol,
                                 maxiter=maxiter, on_failure=on_failure)
    w, u = out["w"], out["u"]
    ops, lu, g = out["operators"], out["lu"], out["g"]
    # implicit-function derivatives at the last iterate (exact at the solution)
    B0T = np.asarray(ops.B0 @ T)
    YB = lu.solve(B0T)
    C, D0 = ops.C.toarray(), ops.D0.toarray()
    Kae = K - c * (T.T @ (D0 @ T - C @ YB))
    du_dth = -np.linalg.solve(Kae, np.stack([dk @ u for dk in dK], 1) - d_weight)
    du_dq = np.linalg.solve(Kae, L**2 * (T.T @ g))
    x = T @ u
    f_if = c * g
    heave = np.array([d.kind == "heave" for d in aero.interface.dofs])
    steady = aero.state_at(mach, w, x, converged=converged, residual_history=fluid_hist,
                           info={"message": message, "static_equilibrium": True})
    res = StaticEquilibrium(
        converged=converged, message=message, mach=mach, dynamic_pressure=q, theta=theta,
        names=tuple(structure.names), u=u, x_if=x, spring_force=K @ u,
        aero_force=T.T @ f_if, lift=float(f_if[heave].sum()),
        moment=float(f_if[~heave].sum()), cl=float(steady.info.get("cl", np.nan)),
        cm=float(steady.info.get("cm_ea", np.nan)),
        tip_deflection=float(x[heave][-1]), tip_twist=float(x[~heave][-1]),
        fluid_history=tuple(fluid_hist), structural_history=tuple(struct_hist),
        n_iterations=it, stiffness=Kae, d_u_dtheta=du_dth, d_u_dq=du_dq,
        wall_time=time.perf_counter() - t0, steady=steady, operators=ops,
        d_w_dtheta=-YB @ du_dth, d_w_dq=-YB @ du_dq, weight_force=weight)
    return handle_failure(res, on_failure)


# -- route 1+2+3 ----------------------------------------------------------------------------
@dataclass
class EquilibriumModel:
    """A model whose coupled system is linearised about a static equilibrium.

    Duck-types the attributes the routes use (``system``, ``structure``, ``basis``,
    ``aero``, ``flight``); ``base`` is the model it was built from (jig-shape system) and
    ``equilibrium`` the StaticEquilibrium.
    """

    base: object
    equilibrium: StaticEquilibrium
    system: CoupledSystem

    @property
    def structure(self):
        return self.base.structure

    @property
    def basis(self):
        return self.base.basis

    @property
    def aero(self):
        return self.base.aero

    @property
    def flight(self):
        return self.base.flight


def equilibrium_model(model, equilibrium: StaticEquilibrium) -> EquilibriumModel:
    """The model re-linearised about ``equilibrium`` (same structure, transfer, backend)."""
    system = CoupledSystem(equilibrium.operators, model.system.transfer,
                           backend=model.system.backend,
                           krylov=getattr(model.system, "krylov", None))
    return EquilibriumModel(base=model, equilibrium=equilibrium, system=system)


def route3_eigen(mean, theta=None, *, tol: float = 1e-12, maxiter: int = 30,
                 on_failure: str = "return"):
    """Exact route 1+2+3 eigen-solution at theta: the equilibrium re-solved at theta (warm
    from the mean one), re-linearised, and the exact (route 2) eigenproblem with the modes
    at theta, warm-started from the mean solution. ``mean.model`` is an EquilibriumModel.
    """
    eqm = mean.model
    theta = mean.theta if theta is None else np.asarray(theta, float)
    sol = mean.solution
    eq = solve_equilibrium(eqm.base, mean.flight, theta, start=eqm.equilibrium)
    if not eq.converged:
        failed = dataclasses.replace(sol, success=False, eigenvalue=complex(np.nan, np.nan),
                                     message=f"static equilibrium: {eq.message}",
                                     residual_history=(np.inf,))
        return handle_failure(failed, on_failure)
    system = CoupledSystem(eq.operators, eqm.system.transfer, backend=eqm.system.backend,
                           krylov=eqm.system.krylov)
    basis = mean.mode_map.numeric(theta)
    blocks = system.blocks(basis.omega, basis.phi, mean.basis.damping, mean.flight)
    try:
        return solve_eigen(system, blocks, sol.eigenvalue, sol.eigenvector,
                           s=sol.eigenvector, method="exact", tol=tol, maxiter=maxiter,
                           on_failure=on_failure)
    finally:
        # a sample's factorisations serve no other sample (see route3_flutter)
        system.resolvent.solver.clear()


def _tangent_step(aero, eq, dw, dx, size: float):
    """eps with max(|eps dx| in chords / rad, |eps dw|_inf) = size (heave in reference
    chords 2 L, pitch in rad, over every interface station)."""
    heave = np.array([d.kind == "heave" for d in aero.interface.dofs])
    scale = max(float(np.max(np.abs(dx[heave]))) / (2.0 * aero.semichord),
                float(np.max(np.abs(dx[~heave]))),
                float(np.max(np.abs(dw))) if dw.size else 0.0)
    return size / scale


def _operators_along(aero, eq, dw, dx, step):
    """Central differences of the aero operators along the equilibrium tangent (dw, dx):
    the operators re-linearised at z +- eps t (no re-solve), max|eps t| = ``step``.
    Returns (plus, minus, 1 / (2 eps))."""
    eps = _tangent_step(aero, eq, dw, dx, step)
    plus, minus = (aero.operators(aero.state_at(eq.mach, eq.steady.w0 + sgn * eps * dw,
                                                eq.x_if + sgn * eps * dx))
                   for sgn in (1.0, -1.0))
    return plus, minus, 0.5 / eps


def _schur_along(system, basis, flight, aero, eq, lam, p, y, tangents, step):
    """``y^H dS p`` (one per tangent (dw, du) in ``tangents``) with dS the derivative of
    S(lam) along the operators' central difference (:func:`_operators_along`).

    With ``R = (A_ff - lam I)^-1``, ``v = R A_fs p`` and the adjoint ``mu = R^H C^T l``,
    ``l = Phi_if c Mt^-1^T y_s`` (y_s the eta'' rows of y), both solved once with the mean
    operators' factorisation at lam::

        y^H dS p = y^H dA_ss p - y_s^H d(c Mt^-1) G p - l^H dC v - mu^H (dA_fs p - dA_ff v)

    so a tangent costs two linearisations and no factorisation (the Schur matrix of the
    re-linearised operators would need one LU each). Returns ((len(tangents),) complex,
    linearisations)."""
    ops, T = system.operators, system.transfer
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    phi = blocks.phi_if
    m = phi.shape[1]
    p = np.asarray(p, complex)
    y_s = np.asarray(y, complex)[m:]
    q1, q2 = phi @ p[:m], phi @ p[m:]
    solver = system.resolvent.solver
    v = solver.solve(lam, ops.B0 @ q1 + ops.B1 @ q2)
    ell = phi @ (blocks.coupling.T @ y_s)
    mu = solver.solve(lam, ops.C.T @ ell, trans="H")
    g_p = phi.T @ (ops.C @ v)
    out = np.zeros(len(tangents), complex)
    for k, (dw, du) in enumerate(tangents):
        plus, minus, h = _operators_along(aero, eq, dw, np.asarray(T @ du).ravel(), step)
        bp, bm = (CoupledSystem(o, T).blocks(basis.omega, basis.phi, basis.damping, flight)
                  for o in (plus, minus))
        # products first: no difference of the two (large, sparse) operators is formed
        d = lambda name, x: (getattr(plus, name) @ x - getattr(minus, name) @ x) * h  # noqa: E731
        d_fs_p = d("B0", q1) + d("B1", q2)
        out[k] = (np.vdot(y, (bp.A_ss - bm.A_ss) @ p) * h
                  - np.vdot(y_s, ((bp.coupling - bm.coupling) * h) @ g_p)
                  - np.vdot(ell, d("C", v)) - np.vdot(mu, d_fs_p - d("A_ff", v)))
    return out, 2 * len(tangents)


def _left_right(system, blocks, lam, p):
    """Left null vector y of S(lam) - lam I and y^H (S'(lam) - I) p."""
    S, dS_lam = system.schur(lam, blocks, derivative=True)
    n = S.shape[0]
    U_, _, _ = np.linalg.svd(S - lam * np.eye(n))
    y = U_[:, -1]
    return y, np.vdot(y, (dS_lam - np.eye(n)) @ p)


def _static_part(system, basis, flight, aero, eq, lam, p, y, denom, step, names):
    """The equilibrium's share of the convective d lam/d theta_k, ``-y^H dS_k p / (y^H (S' -
    I) p)``, for the structure parameters in ``names`` (None: all) that move it; NaN for
    the others asked not to be computed. Returns (share (n_theta,), linearisations)."""
    all_names = list(eq.names)
    wanted = set(all_names if names is None else names)
    unknown = wanted - set(all_names)
    if unknown:
        raise ValueError(f"unknown structure parameter(s) {sorted(unknown)}; "
                         f"known: {all_names}")
    share = np.zeros(len(all_names), complex)
    moving = []
    for k, name in enumerate(all_names):
        if name not in wanted:
            share[k] = np.nan       # two re-linearisations per parameter: skipped
        elif np.any(eq.d_u_dtheta[:, k]):
            moving.append(k)
    if not moving:
        return share, 0
    products, n_lin = _schur_along(system, basis, flight, aero, eq, lam, p, y,
                                   [(eq.d_w_dtheta[:, k], eq.d_u_dtheta[:, k])
                                    for k in moving], step)
    share[moving] = -products / denom
    return share, n_lin


def route3_static_share(mean, names=None, *, step: float = 1e-5):
    """The equilibrium's share of the convective d lam/d theta at the mean (``mean`` a
    route-3 MeanState): ``-y^H dS_k p / (y^H (S' - I) p)`` along the IFT tangent of each
    structure parameter in ``names`` (None: all) that moves the equilibrium; 0 for those
    that do not, NaN for those not asked. Returns ((n_theta,) complex, linearisations)."""
    eqm = mean.model
    system, flight, sol = eqm.system, mean.flight, mean.solution
    blocks = system.blocks(mean.basis.omega, mean.basis.phi, mean.basis.damping, flight)
    y, denom = _left_right(system, blocks, sol.eigenvalue, sol.eigenvector)
    return _static_part(system, mean.basis, flight, eqm.aero, eqm.equilibrium,
                        sol.eigenvalue, sol.eigenvector, y, denom, step, names)


def route3_sensitivity(mean, *, step: float = 1e-5, names=None):
    """First-order route 1+2+3: d lam/d theta (physical, 1/s) at the mean.

    The route-2 IFT derivative at the frozen equilibrium plus, for each parameter that
    moves the equilibrium (dK/dtheta u != 0), the equilibrium's share
    (:func:`route3_static_share`: the derivative of S along the operators' central
    difference on the IFT tangent (dw, dx)/dtheta scaled to ``step``, module docstring;
    one forward and one adjoint solve in all, no factorisation). ``names``: only these
    parameters' static parts (each costs two re-linearisations); the others' derivatives
    are NaN. Returns (EigenSensitivity, info) with ``info`` the static part per parameter
    (physical d lam) and the number of linearisations.
    """
    flight = mean.flight
    route2 = eigen_sensitivity(
        _route2_residual(mean), flight, mean.solution, theta=mean.theta)
    static, n_lin = route3_static_share(mean, names, step=step)
    d = static * (flight.speed / mean.model.system.ref_length)
    sens = EigenSensitivity(eigenvalue=route2.eigenvalue, names=route2.names,
                            d_real=route2.d_real + d.real, d_imag=route2.d_imag + d.imag)
    return sens, {"static_real": d.real, "static_imag": d.imag, "route2_real": route2.d_real,
                  "linearisations": n_lin}


def _route2_residual(mean):
    """Route 1+2's residual of the mean state (cached on it): the frozen-equilibrium part
    of the first-order route 3."""
    from casflutter.stability.routes import ROUTES

    return ROUTES["2"].residual(mean)


@dataclass(frozen=True)
class Route3Flutter:
    """Route 1+2+3 flutter point: Re lam = 0 with the equilibrium re-solved at each step.

    ``parameter`` the flight parameter and ``value`` its flutter value (speed m/s at fixed
    density, altitude km at fixed Mach, ...), ``frequency`` (rad/s), ``eigenvalue``
    convective at the solution, ``history`` |Re lam| (convective) per step,
    ``d_damping_d_parameter`` total dRe lam/dmu (convective, per unit of the parameter;
    through the structural rows and through the equilibrium), ``gradient`` (n_theta,)
    first-order dmu_F/dtheta (None without sensitivities), ``equilibrium`` at the flutter
    point.
    """

    success: bool
    message: str
    value: float
    frequency: float
    eigenvalue: complex
    dynamic_pressure: float
    names: tuple
    history: tuple
    iterations: int
    d_damping_d_parameter: float
    gradient: np.ndarray = None
    eigenvector: np.ndarray = dataclasses.field(repr=False, default=None)
    equilibrium: StaticEquilibrium = dataclasses.field(repr=False, default=None)
    parameter: str = "speed"

    @property
    def speed(self) -> float:
        """The flutter speed (m/s) when the parameter is the speed."""
        if self.parameter != "speed":
            raise AttributeError(f"the flutter parameter is {self.parameter}, not the speed")
        return self.value

    @property
    def sensitivities(self) -> dict:
        """name -> (dmu_F/dtheta,) (the layout of FlutterPoint.sensitivities' first entry)."""
        if self.gradient is None:
            return {}
        return {n: (float(g),) for n, g in zip(self.names, self.gradient)}

    @property
    def residual_history(self) -> tuple:
        return self.history

    def summary(self) -> str:
        unit = {"speed": "m/s", "altitude": "km", "density": "kg/m^3",
                "dynamic_pressure": "Pa"}.get(self.parameter, "")
        state = "converged" if self.success else f"NOT converged ({self.message})"
        twist = np.degrees(self.equilibrium.tip_twist) if self.equilibrium else np.nan
        lines = [f"route 1+2+3 flutter: {self.parameter} = {self.value:.8g} {unit}, omega = "
                 f"{self.frequency:.6g} rad/s, q = {self.dynamic_pressure:.6g} Pa, {state} in "
                 f"{self.iterations} steps; equilibrium pitch {twist:+.5f} deg (tip)"]
        lines += [f"  d{self.parameter}_F/d {n}: {g[0]:+.6e} {unit}"
                  for n, g in self.sensitivities.items()]
        return "\n".join(lines)


def _dlam_dspeed(system, blocks, basis, flight, aero, eq, lam, p, y, denom, step):
    """Total d lam/dU (convective): the structural rows (A_ss through L/U, exact) plus the
    equilibrium's move with q = rho U^2 / 2 (directional difference of S)."""
    m = blocks.phi_if.shape[1]
    U = float(flight.speed)
    dtl = -system.ref_length / U**2
    Mt_inv = blocks.coupling / blocks.c
    om = np.asarray(basis.omega, float)
    zeta = np.broadcast_to(np.asarray(basis.damping, float), om.shape)
    dS = np.zeros((2 * m, 2 * m), complex)
    dS[m:, :m] = Mt_inv @ np.diag(-2.0 * blocks.time_scale * om**2 * dtl)
    dS[m:, m:] = Mt_inv @ np.diag(-2.0 * zeta * om * dtl)
    dq = float(flight.density) * U
    along_q = _schur_along(system, basis, flight, aero, eq, lam, p, y,
                           [(eq.d_w_dq, eq.d_u_dq)], step)[0][0]
    return -(np.vdot(y, dS @ p) + dq * along_q) / denom


def _eigen_about_equilibrium(mean, theta, basis, fl, eq, lam, p):
    """Equilibrium at ``fl`` (warm from ``eq``) and the exact eigen-solution about it, warm
    from (lam, p): (eq, system, blocks, sol, message) -- message None on success."""
    eqm = mean.model
    eq = solve_equilibrium(eqm.base, fl, theta, start=eq)
    if not eq.converged:
        return eq, None, None, None, f"static equilibrium: {eq.message}"
    system = CoupledSystem(eq.operators, eqm.system.transfer, backend=eqm.system.backend,
                           krylov=eqm.system.krylov)
    blocks = system.blocks(basis.omega, basis.phi, mean.basis.damping, fl)
    sol = solve_eigen(system, blocks, lam, p, s=mean.solution.eigenvector, method="exact",
                      tol=1e-12)
    return eq, system, blocks, sol, (None if sol.success else f"eigen solve: {sol.message}")


def route3_flutter(mean, theta=None, *, parameter: str = "speed", value=None, start=None,
                   tol: float = 1e-11, maxiter: int = 20, sensitivities: bool = True,
                   step: float = 1e-5, names=None, on_failure: str = "return") -> Route3Flutter:
    """Route 1+2+3 flutter value of the followed mode at fixed Mach.

    Re lam_conv(mu) = 0, where lam is the exact eigenvalue about the equilibrium at the
    flight condition ``mean.flight.with_parameter(parameter, mu)`` (re-solved, warm, at
    every step). ``parameter`` "speed" (density fixed): Newton with the total first-order
    dRe lam/dU (structural rows exact, the equilibrium's move with q by a directional
    difference). Any other flight parameter (altitude at fixed Mach: q, U and rho all
    move): secant iterations from ``value`` (first step 1 % of it; steps cut to a quarter of
    it); the slope reported and used for the sensitivities is the last secant slope (first
    order). A value outside the flight envelope ends the iteration unconverged. ``start`` a
    previous Route3Flutter (warm start: value, eigenpair, equilibrium), else the mean
    solution and flight. With ``sensitivities``, dmu_F/dtheta_k = -Re(dlam/dtheta_k) /
    (dRe lam/dmu), dlam/dtheta_k by the first-order route 3 at the flutter point, for the
    structure parameters in ``names`` (default all; the others NaN).
    """
    from casflutter.stability.residual import SchurResidual

    eqm = mean.model
    theta = mean.theta if theta is None else np.asarray(theta, float)
    basis = mean.mode_map.numeric(theta)
    if start is not None:
        mu, lam, p, eq = start.value, start.eigenvalue, start.eigenvector, start.equilibrium
    else:
        mu = float(mean.flight.parameter(parameter) if value is None else value)
        lam, p, eq = mean.solution.eigenvalue, mean.solution.eigenvector, eqm.equilibrium
    hist, ok, message, it, dg = [], False, "maximum number of steps reached", 0, np.nan
    L = eqm.system.ref_length
    U = float(mean.flight.with_parameter(parameter, mu).speed)
    previous = None                                  # (mu, Re lam) of the secant
    # a secant step longer than a quarter of the start value is not trusted (the damping
    # curve bends between the start and the crossing): such steps are cut to it
    max_step = 0.25 * abs(mu) + 1e-3
    fl, system = mean.flight, None
    while True:
        try:
            fl = mean.flight.with_parameter(parameter, mu)
        except ValueError as exc:                    # e.g. an altitude outside ISA
            message = f"{parameter} = {mu:.6g} is outside the flight envelope: {exc}"
            break
        # lam_conv = lam_phys L/U: keep the physical eigenvalue for the start
        lam = lam * U / fl.speed
        U = float(fl.speed)
        if system is not None:
            # the last step's factorisations are of other operators: freed now, not left
            # to the cache budget and the garbage collector (on the tiny 3D wing the CLI's
            # route-3 secant reached 14 GB beside another run and was killed)
            system.resolvent.solver.clear()
        eq, system, blocks, sol, failure = _eigen_about_equilibrium(mean, theta, basis, fl,
                                                                    eq, lam, p)
        if failure:
            message = f"{failure} (at {parameter} = {mu:.6g})"
            break
        lam, p = sol.eigenvalue, sol.eigenvector
        hist.append(abs(lam.real))
        y, denom = _left_right(system, blocks, lam, p)
        if parameter == "speed":
            dg = _dlam_dspeed(system, blocks, basis, fl, eqm.aero, eq, lam, p, y, denom,
                              step).real
        elif previous is not None:
            dg = (lam.real - previous[1]) / (mu - previous[0])
        if abs(lam.real) <= tol and np.isfinite(dg):
            ok, message = True, "converged"
            break
        if it >= maxiter:
            break
        previous = (mu, lam.real)
        # (not "step": that is the directional-difference size of the derivatives)
        delta = -lam.real / dg if np.isfinite(dg) else 0.01 * abs(mu) + 0.01
        mu = mu + float(np.clip(delta, -max_step, max_step))
        it += 1
    grad = None
    if ok and sensitivities:
        res = SchurResidual(system, eqm.structure, basis, route="2")
        s2 = eigen_sensitivity(res, fl, sol, theta=theta)
        d = (s2.d_real + 1j * s2.d_imag) * L / U          # convective d lam/d theta
        d += _static_part(system, basis, fl, eqm.aero, eq, lam, p, y, denom, step,
                          names)[0]
        grad = -d.real / dg
    res = Route3Flutter(success=ok, message=message, value=float(mu),
                        frequency=float(lam.imag * U / L), eigenvalue=complex(lam),
                        dynamic_pressure=0.5 * float(fl.density) * U**2,
                        names=tuple(eqm.structure.names), history=tuple(hist),
                        iterations=it, d_damping_d_parameter=float(dg), gradient=grad,
                        eigenvector=p, equilibrium=eq, parameter=parameter)
    return handle_failure(res, on_failure)
