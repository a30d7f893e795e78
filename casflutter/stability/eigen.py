"""Newton on the Schur residual E(p, lam) = S(lam) p - lam p, s^H p = 1 (docs/theory.md).

Methods, chosen by name:

``"exact"``   exact residual, exact Jacobian [[S - lam I, (S' - I) p], [s^H, 0]]
              (quadratic convergence; one LU per iterate lam);
``"chord"``   exact residual, Jacobian from the shifted series (no LU per iterate beyond
              the residual's; a chord method);
``"series"``  series residual and Jacobian (no LU at all once the series exists). The
              shift is refreshed (one LU) when |lam - lam0|/d exceeds ``refresh_ratio``.
``"modal"``   the same on the modal series G_k (m solves a term instead of 2 n_if, for
              fixed mode shapes), extended from its measured tail until the truncation is
              below ``series_tol``; ``EigenSolution._series`` carries it to the next solve.
``"lagged"``  exact residual without a factorisation per iterate: S(lam) p by one FGMRES
              solve preconditioned by the LU at the start lam0; Jacobian from the exact
              S(lam0), S'(lam0) carried to lam to first order (one LU, 3m solves, then a
              few solves an iterate; the anchor moves to the iterate, one LU, if the
              residual stops falling by half).
"""

from __future__ import annotations

import numpy as np

from casflutter.errors import handle_failure
from casflutter.results import EigenSolution
from casflutter.stability.schur import ProjectedSeries

__all__ = ["solve_eigen", "initial_guess", "METHODS"]


def initial_guess(blocks, mode: int):
    """In-vacuo guess for structural mode ``mode`` (0-based): (lam0, p0)."""
    m = blocks.phi_if.shape[1]
    if not 0 <= mode < m:
        raise ValueError(f"mode: {mode + 1} is not one of the model's modes 1..{m}")
    k_diag = -np.diag(blocks.A_ss[m:, :m])
    lam0 = 1j * np.sqrt(max(k_diag[mode], 1e-30))
    p0 = np.zeros(2 * m, complex)
    p0[mode], p0[m + mode] = 1.0, lam0
    return lam0, p0


def _exact(system, blocks, lam, p, state):
    S, dS = system.schur(lam, blocks, derivative=True)
    return S @ p, S, dS


def _series_matrices(system, blocks, lam, state):
    series = state["series"]
    if series is None or series.ratio(lam) > state["refresh_ratio"]:
        series = system.resolvent.series(lam, state["terms"])
        state["series"] = series
        state["refreshes"] += 1
    m = blocks.phi_if.shape[1]
    S = system.schur_from_G(blocks, system.project(blocks, series.evaluate(lam)))
    dS = np.zeros_like(S)
    dS[m:, :] = -blocks.coupling @ system.project(blocks, series.derivative(lam))
    return S, dS


def _series(system, blocks, lam, p, state):
    S, dS = _series_matrices(system, blocks, lam, state)
    return S @ p, S, dS


def _modal_series(system, blocks, lam, p, state):
    """S and dS/dlam from the modal series G(lam) ~ sum (lam - lam0)^k G_k (fixed shapes):
    no LU until the iterate leaves the refresh ratio (then one, at or ahead of the iterate)."""
    series = state["series"]
    stale = (not isinstance(series, ProjectedSeries)
             or series.phi_if.shape != blocks.phi_if.shape
             or not np.array_equal(series.phi_if, blocks.phi_if)
             or series.decay(lam) > state["refresh_ratio"])
    if stale:
        series = _new_modal_series(system, blocks, lam, state)
    S, dS = _modal_matrices(system, blocks, lam, series)
    return S @ p, S, dS


def _modal_matrices(system, blocks, lam, series):
    """S(lam) and dS/dlam (2m, 2m) from a modal series."""
    m = blocks.phi_if.shape[1]
    S = system.schur_from_G(blocks, series.evaluate(lam))
    dS = np.zeros_like(S)
    dS[m:, :] = -blocks.coupling @ series.derivative(lam)
    return S, dS


def _new_modal_series(system, blocks, lam, state):
    """A modal series about lam (one LU), or ahead of it along ``state["lead"]`` (a unit
    complex direction: where a continuation goes next) by half the refresh radius of the
    old series, so that one shift serves more of the path."""
    old, shift = state["series"], complex(lam)
    lead = state.get("lead")
    if (lead is not None and isinstance(old, ProjectedSeries) and old.terms >= 2
            and np.array_equal(old.phi_if, blocks.phi_if)):
        last, before = (np.linalg.norm(G) for G in old.coefficients[-1:-3:-1])
        if last > 0:   # ||G_K-2|| / ||G_K-1||: the measured convergence radius d
            shift = shift + lead * 0.5 * state["refresh_ratio"] * before / last
    state["series"] = system.resolvent.projected_series(shift, blocks.phi_if, state["terms"])
    state["refreshes"] += 1
    return state["series"]


def _modal_tail_ok(system, blocks, lam, p, state, tol) -> bool:
    """After convergence on the modal series: is its measured tail below tol? If not, it
    is extended (solves only) or its shift moved to lam (one LU) for more iterations."""
    scale = np.linalg.norm(blocks.coupling, 2) * np.linalg.norm(p)
    done = state["series"].refine(lam, 0.1 * tol / scale)
    if done is None:
        _new_modal_series(system, blocks, lam, state)
    return bool(done)


def _chord(system, blocks, lam, p, state):
    """Exact residual; Jacobian from the series (its S and dS/dlam)."""
    S_series, dS = _series_matrices(system, blocks, lam, state)
    return system.schur(lam, blocks) @ p, S_series, dS


def _lagged(system, blocks, lam, p, state):
    """Exact S(lam) p by one LU-free solve near the anchor (the LU at the start or at the
    last re-anchored iterate). Jacobian: S(lam0) + (lam - lam0) S'(lam0), exact at the
    anchor (2m + m solves), or, given a modal series of these shapes, the series' S(lam)
    (accurate to its truncation, which only slows the chord; no solves)."""
    ops, res = system.operators, system.resolvent
    m = blocks.phi_if.shape[1]
    series = state["series"]
    if isinstance(series, ProjectedSeries) and np.array_equal(series.phi_if, blocks.phi_if):
        if state.get("anchor") is None:
            state["anchor"] = (complex(lam if state["near"] is None else state["near"]),
                               None, None)
        lam0 = state["anchor"][0]
        S_jac, dS = _modal_matrices(system, blocks, lam, series)
        x0 = state.get("w")   # the previous iterate's solution: p and lam moved little
    else:
        if state.get("anchor") is None:
            # the projected block (2m + m solves) also caches X0 = R0 A_fs for the starts
            G0, dG0 = res.projected(lam, blocks.phi_if, derivative=True)
            dS0 = np.zeros((2 * m, 2 * m), complex)
            dS0[m:, :] = -blocks.coupling @ dG0
            state["anchor"] = (complex(lam), system.schur_from_G(blocks, G0), dS0)
            state["refreshes"] += 1
        lam0, S0, dS = state["anchor"]
        if lam == lam0:   # S0 is exact here
            return S0 @ p, S0, dS
        S_jac = S0 + (lam - lam0) * dS
        # the previous iterate's solution, or the zeroth-order R0 A_fs p from the anchor's
        # block X0 = R0 A_fs
        x0 = state.get("w")
        if x0 is None:
            x0 = res.modal_solution(lam0, blocks.phi_if) @ p
    a_fs_p = ops.B0 @ (blocks.phi_if @ p[:m]) + ops.B1 @ (blocks.phi_if @ p[m:])
    w = res.solve_near(lam, a_fs_p, lam0, x0=x0)
    state["w"] = w
    Sp = blocks.A_ss @ p
    Sp[m:] -= blocks.coupling @ (blocks.phi_if.T @ (ops.C @ w))
    return Sp, S_jac, dS


METHODS = {"exact": _exact, "chord": _chord, "series": _series, "modal": _modal_series,
           "lagged": _lagged}


def solve_eigen(system, blocks, lam0: complex, p0, *, method: str = "exact", s=None,
                series=None, terms: int = 2, refresh_ratio: float = 0.3, tol: float = 1e-10,
                series_tol: float | None = None, lead: complex | None = None,
                anchor: complex | None = None,
                maxiter: int = 30, fluid: bool = False,
                on_failure: str = "return") -> EigenSolution:
    """Newton for one eigenpair of S(lam) p = lam p.

    Parameters
    ----------
    system : CoupledSystem
    blocks : ModalBlocks at the flight condition
    lam0, p0 : starting eigenvalue (convective time) and eigenvector (2m,)
    method : key of :data:`METHODS`
    s : normalisation vector (default p0); the solution satisfies s^H p = 1
    series : SeriesCoefficients to start from (methods "chord" and "series"), a
        ProjectedSeries (methods "modal" and "lagged": its Jacobian)
    tol : on the 2-norm of the residual [E; s^H p - 1]
    series_tol : method "modal": the modal series is extended until its estimated
        truncation is below this (default ``tol``); a looser value is an approximate
        solution (the residual is then that of the series model)
    lead : method "modal": the direction (complex, any modulus) in which lam will move
        next (a continuation's predictor); a new series is centred ahead of lam along it
    anchor : method "lagged" with a modal ``series``: the shift whose LU preconditions
        the residual solves (default lam0; e.g. the series' own shift, already factored)
    fluid : also return the fluid part w_f = (lam I - A_ff)^-1 A_fs p_s (one more solve)
    """
    try:
        step_matrices = METHODS[method]
    except KeyError:
        raise ValueError(f"unknown eigen method {method!r}; choose from {sorted(METHODS)}") from None
    counter = system.resolvent.counter
    lu0, solves0 = counter.snapshot()
    p = np.asarray(p0, complex).copy()
    s = p.copy() if s is None else np.asarray(s, complex)
    p = p / np.vdot(s, p)
    lam = complex(lam0)
    n = p.size
    state = {"series": series, "terms": terms, "refresh_ratio": refresh_ratio, "refreshes": 0,
             "lead": None if lead is None or lead == 0 else complex(lead) / abs(lead),
             "near": anchor}
    history = []
    success = False
    iteration = 0
    series_tol = tol if series_tol is None else series_tol
    previous = np.inf
    for iteration in range(maxiter + 1):
        Sp, S_jac, dS = step_matrices(system, blocks, lam, p, state)
        residual = np.concatenate([Sp - lam * p, [np.vdot(s, p) - 1.0]])
        norm = float(np.linalg.norm(residual))
        history.append(norm)
        if not np.isfinite(norm):
            break
        if norm <= tol:
            if method != "modal" or _modal_tail_ok(system, blocks, lam, p, state, series_tol):
                success = True
                break
            continue
        if iteration == maxiter:
            break
        if method == "lagged" and norm > 0.5 * previous:
            # the chord stalls: re-anchor at this iterate (one LU), its exact Jacobian
            state.update(anchor=None, series=None, near=None, w=None)
            Sp, S_jac, dS = step_matrices(system, blocks, lam, p, state)
        previous = norm
        J = np.zeros((n + 1, n + 1), complex)
        J[:n, :n] = S_jac - lam * np.eye(n)
        J[:n, n] = dS @ p - p
        J[n, :n] = s.conj()
        delta = np.linalg.solve(J, -residual)
        p = p + delta[:n]
        lam = lam + delta[n]
    fluid_vector = None
    if fluid:
        m = blocks.phi_if.shape[1]
        ops = system.operators
        a_fs_p = ops.B0 @ (blocks.phi_if @ p[:m]) + ops.B1 @ (blocks.phi_if @ p[m:])
        fluid_vector = -system.resolvent.solver.solve(lam, a_fs_p)
    lu1, solves1 = counter.snapshot()
    series = state["series"]
    ratio = (float("nan") if series is None else
             series.decay(lam) if isinstance(series, ProjectedSeries) else series.ratio(lam))
    message = (f"converged in {iteration} iterations" if success else
               f"Newton ({method}) did not converge in {maxiter} iterations "
               f"(residual {history[-1]:.2e})")
    result = EigenSolution(success=success, message=message, eigenvalue=lam, eigenvector=p,
                           time_scale=blocks.time_scale, iterations=iteration,
                           residual_history=tuple(history), method=method,
                           factorizations=lu1 - lu0, solves=solves1 - solves0,
                           series_ratio=ratio, fluid_vector=fluid_vector,
                           _series=state["series"] if method == "modal" else None)
    return handle_failure(result, on_failure)
