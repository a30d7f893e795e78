"""Steady Euler solve: pseudo-transient continuation (PTC) with an SER CFL law.

Each step solves ``(diag(lam_c / CFL) + dR/dw) dw = -R`` with a direct sparse LU, where
``lam_c`` is the summed face spectral radius of cell c (local time step ``V/dt = lam/CFL``).
The first-order Jacobian is used while the residual is large (robust, cheaper to factor),
the exact second-order one afterwards (Newton: quadratic convergence as CFL -> inf).
Each update is scaled so that no cell's density or pressure falls below ``1 - max_change``
times, or rises above ``1 / (1 - max_change)`` times, its value (positivity cap). The CFL
follows the best residual so far (``cfl_law="best"``), so a residual that rises while a
shock moves does not cut it; a step that raises the residual by more than
``growth_reject`` is rejected and the CFL cut tenfold (in the Newton phase first halved
up to ``max_backtracks`` times).

Why (measured, ``benchmarks/ptc.py``): with the previous law (per-step residual ratio,
cap on |dP|/P <= 0.3) the strong shocks of a 64A010 at M 0.9 and of the NACA 0012 at
M 0.8 on the xfine grid make |R| alternate up and down, the CFL is multiplied by r and
1/r in turn and stays near 1e2, and the cap binds in the shock cells (a shock moving by a
cell changes p there by its jump, 100-200 %). A monotone line search on |R| is worse: the
shock must pass states of higher |R|, and the search stalls (64A010 M 0.9 medium: no
convergence in 300 steps against 33 without it).

With ``vortex=True`` the far-field vortex circulation Gamma is a second unknown with the
equation ``Gamma = L(w) / M`` (Kutta-Joukowski, L the lift force): each step solves the
bordered system by two solves with the same LU, so Newton stays exact (quadratic).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from casflutter.aero.euler._backends import sparse_lu
from casflutter.aero.euler.fv import EulerFV
from casflutter.errors import CaseError, ConvergenceError, handle_failure

__all__ = ["SteadyResult", "prolong_nested", "solve_steady", "solve_steady_sequenced"]


@dataclass(frozen=True)
class SteadyResult:
    """Result of :func:`solve_steady`.

    ``w`` (n_cells, 4) nondimensional conserved state; ``residual_history`` |R|_2 per
    accepted step (first entry: the reference R0, then the initial state's if different);
    ``cl``, ``cd``, ``cm`` (about the pivot given to the solver, nose up positive);
    ``timings``: seconds per phase, the number of linear solves that failed their residual
    check and were redone with SuperLU (``fallbacks``) and of line-search step halvings
    (``backtracks``); ``n_steps`` accepted PTC steps, ``n_exact`` of them with the exact
    Jacobian, ``n_rejected`` rejected steps; ``wall_time`` s; ``cfl_history`` and
    ``step_scale_history`` (positivity cap times line-search factor) per accepted step;
    ``circulation`` the far-field vortex strength Gamma = CL M / 2 (0 without the vortex
    correction).
    """

    success: bool
    status: int
    message: str
    w: np.ndarray
    residual_history: tuple
    cl: float
    cd: float
    cm: float
    n_steps: int
    n_exact: int
    n_rejected: int
    wall_time: float
    mach: float
    alpha_deg: float
    backend: str = ""
    timings: dict = field(default_factory=dict)
    cfl_history: tuple = ()
    step_scale_history: tuple = ()
    circulation: float = 0.0
    cap_history: tuple = ()

    @property
    def relative_residual(self) -> float:
        return self.residual_history[-1] / self.residual_history[0]

    def summary(self) -> str:
        return (f"steady Euler M={self.mach:.3f} alpha={self.alpha_deg:.3f} deg: "
                f"{'converged' if self.success else 'NOT converged'} ({self.message}); "
                f"|R|/|R0| = {self.relative_residual:.2e} in {self.n_steps} steps "
                f"({self.n_exact} exact, {self.n_rejected} rejected), {self.wall_time:.1f} s; "
                f"CL = {self.cl:.5f}, CD = {self.cd:.5f}, CM = {self.cm:.5f}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["w"] = self.w.tolist()
        d["residual_history"] = list(self.residual_history)
        return d


def _density_pressure(w, gamma):
    """(n, 2) density and pressure of conserved states (rho, momentum..., E), any dimension."""
    rho = w[:, 0]
    vel = w[:, 1:-1] / rho[:, None]
    p = (gamma - 1) * (w[:, -1] - 0.5 * rho * (vel * vel).sum(1))
    return np.stack([rho, p], 1)


def _max_change(fv, w, dw, mode="log"):
    """Largest change of density or pressure over the cells caused by the update ``dw``.

    "relative": |P1 - P0| / P0. "log": 1 - min(P1/P0, P0/P1), i.e. the relative decrease,
    and for an increase the decrease of the reverse step (a cap c allows P1/P0 in
    [1 - c, 1 / (1 - c)]). inf if the update makes a density or pressure non-positive.
    """
    P0 = _density_pressure(w, fv.gamma)
    P1 = _density_pressure(w + dw, fv.gamma)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = (np.abs(P1 - P0) / P0 if mode == "relative"
             else 1.0 - np.minimum(P1 / P0, P0 / P1))
    if not np.isfinite(m).all() or (P1 <= 0).any():
        return np.inf
    return float(m.max())


class _NewtonKrylov:
    """Newton steps by FGMRES. ``kind`` "lu1": preconditioned by the LU of the first-order
    Jacobian (with the same pseudo-time diagonal), kept across steps; "ilu0": by the block
    ILU(0) of each step's own matrix, built afresh every step (cheap: no factorisation).

    Reuse rule ("lu1"): the preconditioner of an earlier step is kept while a solve takes at
    most twice (+10) the iterations measured right after it was built; a solve that fails
    with a reused preconditioner is redone with a fresh one. Newton solves go to a relative
    residual of 1e-8 (inexact Newton: the step error is then 1e-8 of the residual, far below
    the 1e-10 the steady solve converges |R| / |R0| to).
    """

    rtol = 1e-8

    def __init__(self, kind: str = "lu1"):
        self.kind = kind
        self.prec, self.base_its, self.last_its = None, None, 0
        self.iterations = self.builds = 0
        self._build = None

    def operator(self, A, first_order):
        from casflutter.krylov import build_preconditioner

        if self.kind == "ilu0":
            self._build = lambda: build_preconditioner("ilu0", A)
            self._fresh()
        else:
            self._build = lambda: build_preconditioner("lu1", first_order())
            if self.prec is None or self.last_its > 2 * self.base_its + 10:
                self._fresh()
        return sparse_lu(A, "krylov", preconditioner=self.prec, rtol=self.rtol)

    def _fresh(self):
        self.prec = self._build()
        self.builds += 1
        self.base_its = None

    def solve(self, lu, rhs):
        if lu.backend != "krylov":
            return lu.solve(rhs)
        before = lu.iterations
        try:
            x = lu.solve(rhs)
        except ConvergenceError:
            if self.base_its is None:
                raise
            self._fresh()
            lu._krylov.preconditioner = self.prec
            before = lu.iterations
            x = lu.solve(rhs)
        its = (lu.iterations - before) / max(1, rhs.shape[1] if rhs.ndim == 2 else 1)
        self.iterations += lu.iterations - before
        self.last_its = its
        if self.base_its is None:
            self.base_its = its
        return x


def solve_steady(fv, mach: float, alpha_deg: float = 0.0, X=None, *, w0=None,
                 rtol: float = 1e-10, maxiter: int = 100, cfl0: float = 50.0,
                 cfl_max: float = 1e12, ser_exponent: float = 1.0, cfl_growth: float = 1.5,
                 exact_switch: float = 0.5,
                 max_change: float = 0.5, growth_reject: float = 10.0, pivot=(0.25, 0.0),
                 backend: str = "auto", callback=None, on_failure: str = "return",
                 r0: float | None = None, vortex: bool = False,
                 max_backtracks: int = 0, cfl_law: str = "best",
                 cap: str = "log", preconditioner: str = "lu1") -> SteadyResult:
    """Converge the steady residual of ``fv`` to ``|R| / |R0| <= rtol``.

    Parameters
    ----------
    fv : EulerFV, or any finite-volume object with its ``residual``, ``jacobian``,
        ``spectral_radius``, ``uniform_state``, ``forces``, ``gamma`` (and ``lift_force``,
        ``circulation_derivative`` for the vortex); states (n_cells, n_eq) conserved
        (rho, momentum..., E)
    mach, alpha_deg : float
        Free stream (alpha: flow angle to the grid x axis).
    X : (ni, nj, 2), optional
        Node coordinates (deformed grid); default the grid's own.
    w0 : (n_cells, 4), optional
        Initial state; free stream by default (R0 is then the free-stream residual).
    cfl_growth : float
        Minimum CFL growth factor after a full (uncapped) step ("best"; "ser": after a full
        step that lowered the residual).
    cfl_law : "best" | "ser"
        "best": CFL *= max(cfl_growth, (best |R| before / best |R| after)^ser_exponent)
        after a full step, unchanged after a capped one, / 10 after a rejection. "ser": the
        previous law, CFL *= (|R| before / |R| after)^ser_exponent every step (at least
        ``cfl_growth`` after a full step that lowered |R|, at most 1 after a capped one).
    max_change, cap : float, "log" | "relative"
        Positivity cap on the density and pressure of every cell: "log" keeps the ratio
        new/old in [1 - max_change, 1 / (1 - max_change)]; "relative" (the previous cap,
        with max_change 0.3) keeps |new - old| / old <= max_change.
    exact_switch : float
        Use the exact Jacobian once ``|R|/|R0| < exact_switch`` (first order before).
    growth_reject : float
        A step raising |R| by more than this factor is rejected and the CFL cut tenfold.
        10 rather than 3: with 3, the strong shocks of a 64A010 at M 0.875-0.9 trigger
        rejections that stall the CFL near 1e2 (measured, M 0.9: coarse 49 -> 34 steps,
        medium from coarse 85 -> 33, fine from medium 177 -> 130; no case got slower).
    callback : callable(step, w, rnorm), optional
    r0 : float, optional
        Reference residual norm for ``rtol`` (default: the residual of the initial state);
        pass the free-stream residual when starting from an interpolated solution.
    max_backtracks : int
        Step halvings tried before an exact-Jacobian step is rejected (line search; off by
        default: on NACA 0012 M 0.8 from free stream it saves rejections but not steps, see
        ``tests/euler/test_steady.py``).
    vortex : bool
        Point-vortex far-field correction, its circulation solved with the flow (the
        residual norm then includes the circulation equation).
    preconditioner : str
        With ``backend="krylov"``: "lu1" (the LU of the first-order Jacobian, kept across
        Newton steps; the first-order phase factors its matrix directly) or "ilu0" (every
        step, both phases, FGMRES preconditioned by the block ILU(0) of the matrix it
        solves: no factorisation at all, the 3D choice -- measured on the tiny wing grid,
        ~60 iterations at any CFL, against a direct LU 6x slower per step).
    """
    if cfl_law not in ("best", "ser"):
        raise CaseError(f"solve_steady: cfl_law must be 'best' or 'ser', not {cfl_law!r}")
    if cap not in ("log", "relative"):
        raise CaseError(f"solve_steady: cap must be 'log' or 'relative', not {cap!r}")
    if preconditioner not in ("lu1", "ilu0"):
        raise ValueError(f"preconditioner must be 'lu1' or 'ilu0', got {preconditioner!r}")
    ilu_steps = backend == "krylov" and preconditioner == "ilu0"
    t_start = time.perf_counter()
    w = fv.uniform_state(mach, alpha_deg) if w0 is None else np.array(w0, dtype=float)
    gam = fv.lift_force(w, mach, alpha_deg, X, gradient=False) / mach if vortex else 0.0

    def residuals(w, gam):
        R = fv.residual(w, mach, alpha_deg, X, circulation=gam)
        if not vortex:
            return R, 0.0, float(np.linalg.norm(R))
        g = gam - fv.lift_force(w, mach, alpha_deg, X, gradient=False) / mach
        return R, g, float(np.hypot(np.linalg.norm(R), g))

    R, g, rn_init = residuals(w, gam)
    r0 = rn_init if r0 is None else float(r0)
    hist = [r0] if rn_init == r0 else [r0, rn_init]
    cfls, scales, caps = [], [], []
    rnorm = r_best = rn_init
    cfl = cfl0
    n_exact = n_rej = n_back = 0
    tim = {"jacobian": 0.0, "factor": 0.0, "solve": 0.0, "residual": 0.0, "fallbacks": 0,
           "backtracks": 0}
    status, message = 1, "maximum number of steps reached"
    used_backend = ""
    newton_krylov = _NewtonKrylov(preconditioner)
    if rnorm <= rtol * r0:
        status, message = 0, "initial state is steady"
    step = 0
    while status == 1 and step < maxiter:
        exact = rnorm / r0 < exact_switch
        t0 = time.perf_counter()
        lam = fv.spectral_radius(w, X)
        order = 2 if exact else 1
        A = fv.jacobian(w, mach, alpha_deg, X, order=order, diag=lam / cfl, circulation=gam)
        if vortex:
            r_gam = fv.circulation_derivative(w, mach, alpha_deg, gam, X, order=order)
            dlift = fv.lift_force(w, mach, alpha_deg, X)[1]
        t1 = time.perf_counter()
        if backend == "krylov" and (exact or ilu_steps):
            lu = newton_krylov.operator(A, lambda: fv.jacobian(
                w, mach, alpha_deg, X, order=1, diag=lam / cfl, circulation=gam))
        else:
            # the first-order phase factors its (first-order) Jacobian directly also under
            # "krylov": that LU is the one assumed to fit in 3D (it is the preconditioner)
            lu = sparse_lu(A, "auto" if backend == "krylov" else backend)
        used_backend = lu.backend
        t2 = time.perf_counter()
        if vortex:
            # bordered Newton: [A, r_gam; -c^T, 1] (dw, dgam) = -(R, g), c = dL/dw / M
            y = newton_krylov.solve(lu, np.stack([-R.ravel(), r_gam], 1))
            c = dlift / mach
            dgam = (c @ y[:, 0] - g) / (1.0 + c @ y[:, 1])
            dw = (y[:, 0] - dgam * y[:, 1]).reshape(w.shape)
        else:
            dgam = 0.0
            dw = newton_krylov.solve(lu, -R.ravel()).reshape(w.shape)
        t3 = time.perf_counter()
        tim["fallbacks"] += lu.fallbacks
        tim["jacobian"] += t1 - t0
        tim["factor"] += t2 - t1
        tim["solve"] += t3 - t2
        # positivity cap: scale the whole update
        chg = _max_change(fv, w, dw, cap)
        scale = 1.0
        while chg > max_change and scale > 1e-4:
            scale *= min(0.5, max_change / chg) if np.isfinite(chg) else 0.25
            chg = _max_change(fv, w, scale * dw, cap)
        cap_scale = scale
        t4 = time.perf_counter()
        w_new = w + scale * dw
        gam_new = gam + scale * dgam
        R_new, g_new, rn = residuals(w_new, gam_new)
        # backtracking line search on |R| in the Newton phase, for a step that would be
        # rejected: halve it until |R| falls below the current value. Not for every step
        # that raises |R|: measured on NACA 0012 M 0.8, that doubles the step count (a
        # PTC path may raise |R| while the shock moves, and halved steps stall the CFL law)
        if exact and not rn <= growth_reject * rnorm:
            t = scale
            for _ in range(max_backtracks):
                t *= 0.5
                n_back += 1
                trial = residuals(w + t * dw, gam + t * dgam)
                if np.isfinite(trial[2]) and not trial[2] >= min(rn, growth_reject * rnorm):
                    w_new, gam_new, scale = w + t * dw, gam + t * dgam, t
                    R_new, g_new, rn = trial
                    if rn < rnorm:
                        break
        tim["residual"] += time.perf_counter() - t4
        if not np.isfinite(rn) or rn > growth_reject * rnorm:
            n_rej += 1
            cfl = max(cfl * 0.1, 1e-2)
            if n_rej > 30:
                status, message = 2, "too many rejected steps"
            continue
        step += 1
        n_exact += int(exact)
        w, R, g, gam = w_new, R_new, g_new, gam_new
        if cfl_law == "ser":
            # the previous law: CFL follows the residual ratio of the step, growing at least
            # by ``cfl_growth`` after a full step that lowered the residual; a capped step
            # or a residual increase does not grow it, an increase cuts it
            ratio = (rnorm / rn) ** ser_exponent if rn > 0 else 1e3
            ratio = min(ratio, 1e3)
            if scale == 1.0 and ratio >= 1.0:
                ratio = max(ratio, cfl_growth)
            cfl = min(cfl * (ratio if scale == 1.0 else min(ratio, 1.0)), cfl_max)
        else:
            # "best": SER on the best residual so far. While a shock settles |R| alternates
            # up and down (a 2-cycle), and the per-step ratio law then multiplies the CFL
            # by r and 1/r in turn and stalls it near 1e2 (measured); here every full step
            # grows it by at least ``cfl_growth``, an accepted increase included, a capped
            # step keeps it, and only a rejection cuts it
            new_best = min(r_best, rn)
            ratio = min((r_best / new_best) ** ser_exponent if new_best > 0 else 1e3, 1e3)
            ratio = max(ratio, cfl_growth) if scale == 1.0 else 1.0
            r_best = new_best
            cfl = min(cfl * ratio, cfl_max)
        caps.append(cap_scale)
        rnorm = rn
        hist.append(rn)
        cfls.append(cfl)
        scales.append(scale)
        if callback is not None:
            callback(step, w, rn)
        if rn <= rtol * r0:
            status, message = 0, "converged"
    tim["backtracks"] = n_back
    if backend == "krylov":
        tim.update(krylov_iterations=newton_krylov.iterations,
                   preconditioner_builds=newton_krylov.builds)
    if status != 0:
        # the error raised by on_failure="raise" carries the residual history
        tail = ", ".join(f"{h / r0:.1e}" for h in hist[-8:])
        message += (f" after {step} steps ({n_rej} rejected); |R|/|R0| of the last "
                    f"steps: {tail}")
    f = fv.forces(w, mach, alpha_deg, X, pivot=pivot)
    res = SteadyResult(success=status == 0, status=status, message=message, w=w,
                       residual_history=tuple(hist), cl=f.cl, cd=f.cd, cm=f.cm,
                       n_steps=step, n_exact=n_exact, n_rejected=n_rej,
                       wall_time=time.perf_counter() - t_start, mach=mach, alpha_deg=alpha_deg,
                       backend=used_backend, timings=tim, cfl_history=tuple(cfls),
                       step_scale_history=tuple(scales), circulation=float(gam),
                       cap_history=tuple(caps))
    return handle_failure(res, on_failure)


def prolong_nested(w_coarse, coarse: EulerFV, fine: EulerFV) -> np.ndarray:
    """Inject a coarse-level state onto the next finer level of a nested grid family.

    Fine cell (i, j) takes coarse cell (i // 2, j // 2) (grids from :func:`make_ogrid` with
    twice the cells in each direction).
    """
    if (fine.ni, fine.ncj) != (2 * coarse.ni, 2 * coarse.ncj):
        raise ValueError("grids are not nested (fine must have 2x the cells each way)")
    wc = np.asarray(w_coarse).reshape(coarse.ncj, coarse.ni, 4)
    return np.repeat(np.repeat(wc, 2, axis=0), 2, axis=1).reshape(fine.n_cells, 4)


def solve_steady_sequenced(levels: list, mach: float, alpha_deg: float = 0.0,
                           X_list=None, *, prolong=prolong_nested,
                           stop_on_failure: bool = False, **kwargs) -> list[SteadyResult]:
    """Grid sequencing: solve on ``levels[0]``, inject into the next level, repeat.

    Transonic flows converge in far fewer steps on fine grids when the shock starts near its
    place (measured: fine NACA 0012 M 0.8 stalls at |R|/|R0| ~ 5e-2 from free stream).
    ``X_list`` optional node coordinates per level (deformed grids); ``prolong(w, coarse,
    fine)`` the injection (default the 2D O-grid's; 3D wing grids pass theirs);
    ``stop_on_failure``: return after the first level that does not converge. Returns the
    result per level; the relative residual of each is measured against its own free-stream
    residual.
    """
    X_list = [None] * len(levels) if X_list is None else list(X_list)
    out = []
    w0 = None
    for k, fv in enumerate(levels):
        if k > 0:
            if stop_on_failure and not out[-1].success:
                break
            w0 = prolong(out[-1].w, levels[k - 1], fv)
        X = X_list[k]
        r0 = float(np.linalg.norm(fv.residual(fv.uniform_state(mach, alpha_deg), mach,
                                              alpha_deg, X)))
        out.append(solve_steady(fv, mach, alpha_deg, X, w0=w0, r0=r0, **kwargs))
    return out
