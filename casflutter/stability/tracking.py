"""Continuation of aeroelastic eigenvalues in a flight parameter.

Each tracked structural mode's eigenpair is continued with a secant predictor (on the physical
eigenvalue, 1/s) and Newton
(:func:`casflutter.stability.eigen.solve_eigen`), normalised on the previous eigenvector so
the phase stays continuous. Identity is checked at every step by Hungarian assignment on a
cost that combines the MAC of the eigenvectors with the distance to the predicted
eigenvalue; a step that swaps modes or fails to converge is halved.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from casflutter.flight import (ALTITUDE_RANGE_KM, FLIGHT_PARAMETER_UNITS,
                               parameter_at_dynamic_pressure)
from casflutter.results import Crossing, Track
from casflutter.stability.divergence import dominant_mode, static_divergence
from casflutter.stability.eigen import initial_guess, solve_eigen
from casflutter.stability.schur import ProjectedSeries

__all__ = ["track", "eigenvector_mac", "find_crossings", "divergence_crossings",
           "lead_in_value"]


def eigenvector_mac(p, q) -> np.ndarray:
    """MAC matrix between columns of complex eigenvector sets p (n, a) and q (n, b)."""
    cross = np.abs(p.conj().T @ q) ** 2
    return cross / np.outer(np.sum(np.abs(p) ** 2, 0), np.sum(np.abs(q) ** 2, 0))


def _failure(solutions, guesses, max_jump: float | None = None) -> str | None:
    """None when every mode converged to a distinct eigenvalue, else why not."""
    failed = [s for s in solutions if not s.success]
    if failed:
        worst = max(failed, key=lambda s: s.residual_history[-1])
        return (f"Newton residual {worst.residual_history[-1]:.1e} after {worst.iterations} "
                f"iterations")
    if not _identity_kept(guesses, solutions, max_jump):
        return ("modes not distinct: two tracked modes converged to one eigenvalue, or one "
                "jumped to another branch")
    return None


def _identity_kept(predicted, solutions, max_jump: float | None = None) -> bool:
    """Each solution is its own prediction's mode: the Hungarian assignment on eigenvalue
    distance + (1 - MAC) is the identity, no two modes share an eigenvalue (a complex
    conjugate is the same oscillation), and with ``max_jump`` no eigenvalue moved by more
    than that fraction of its predicted modulus (a continuation step that lands on
    another branch is halved, not accepted)."""
    lam_pred = np.array([g[0] for g in predicted])
    lam_new = np.array([s.eigenvalue for s in solutions])
    scale = max(np.max(np.abs(lam_pred)), 1e-12)
    if max_jump is not None and np.any(np.abs(lam_new - lam_pred)
                                       > max_jump * np.maximum(np.abs(lam_pred), 1e-3 * scale)):
        return False
    if len(solutions) < 2:
        return True
    p_pred = np.column_stack([g[1] for g in predicted])
    p_new = np.column_stack([s.eigenvector for s in solutions])
    cost = (np.abs(lam_pred[:, None] - lam_new[None, :]) / scale
            + (1.0 - eigenvector_mac(p_pred, p_new)))
    rows, cols = linear_sum_assignment(cost)
    gap = np.minimum(np.abs(lam_new[:, None] - lam_new[None, :]),
                     np.abs(lam_new[:, None] - lam_new[None, :].conj()))
    np.fill_diagonal(gap, np.inf)
    distinct = bool(np.all(gap > 1e-8 * scale))
    return bool(np.all(cols[np.argsort(rows)] == np.arange(len(solutions)))) and distinct


#: largest relative move of an eigenvalue in one accepted continuation step
MAX_JUMP = 0.3


def _dynamic_pressures(flight, parameter, values) -> np.ndarray:
    return np.array([flight.with_parameter(parameter, v).dynamic_pressure for v in values])


def lead_in_value(flight, parameter: str, value: float) -> float:
    """A flight-parameter value of much lower dynamic pressure than at ``value`` (about
    1 %): where the in-vacuo modes are a good start when they are not at ``value``."""
    if parameter == "altitude":
        return ALTITUDE_RANGE_KM[1] if value < ALTITUDE_RANGE_KM[1] - 1e-9 else value
    if parameter == "speed":
        return 0.1 * value
    return 0.01 * value


def track(system, basis, flight, parameter: str, values, *, modes=None,
          method: str = "exact", tol: float = 1e-10, maxiter: int = 30,
          max_halvings: int = 6, max_step: float | None = None, terms: int = 2,
          refresh_ratio: float = 0.3, series_tol: float | None = None,
          divergence: bool = True) -> Track:
    """Track eigenvalues of ``modes`` (0-based; default all) over ``values`` of ``parameter``.

    ``parameter`` is a flight parameter name understood by
    ``FlightCondition.with_parameter`` ("speed", "altitude", "density", "dynamic_pressure");
    ``values`` (k,) is monotonic, ascending or descending. Continuation always starts at
    the end with the lower dynamic pressure (the stable side, where the in-vacuo modes are
    a good guess; for an altitude sweep at fixed Mach that is the top) and, if the modes
    do not converge there, from a lead-in at about 1 % of that dynamic pressure. The
    result is in the order of ``values``. ``max_step`` caps a continuation step (units of
    the parameter); ``terms`` and ``refresh_ratio`` set the series of methods "chord" and
    "series". Method "series" tracks each mode on its own modal series (no LU between
    shift refreshes) and checks the exact residual at both ends and next to every
    crossing (re-solving where it fails by the "lagged" Newton: exact residuals on the LU
    of the check, no further factorisation); ``Track.series_only`` marks the points that
    rest on the series alone. ``series_tol`` (default ``tol``) is the truncation error
    the series is grown to: a looser value makes the series-only points approximate (their
    residual is the series model's) and saves series terms; the checked points are exact
    either way. With ``divergence`` the static divergence values inside the sweep are found
    from S(0) (one solve at lam = 0). Returns eigenvalues in physical units (1/s).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2:
        raise ValueError("values must be a 1-D sweep of at least two points")
    steps = np.diff(values)
    if not (np.all(steps > 0) or np.all(steps < 0)):
        raise ValueError(f"the {parameter} sweep must be strictly monotonic")
    modes = list(range(basis.n_modes)) if modes is None else list(modes)
    counter = system.resolvent.counter
    lu0, solves0 = counter.snapshot()
    n = len(modes)
    pressures = _dynamic_pressures(flight, parameter, values)
    # sweep order of the continuation: from the lower dynamic pressure upwards
    order = np.arange(values.size) if pressures[0] <= pressures[-1] else np.arange(values.size)[::-1]
    eigenvalues = np.full((values.size, n), np.nan + 1j * np.nan)
    residuals = np.full((values.size, n), np.nan)
    vectors = [None] * values.size
    series_at = [None] * values.size     # the modal series each point was solved on
    converged = np.zeros((values.size, n), bool)
    counts = {"iterations": 0}

    def blocks_at(v):
        return system.blocks(basis.omega, basis.phi, basis.damping,
                             flight.with_parameter(parameter, v))

    # "series" tracks on one modal series per mode, carried from point to point
    eigen_method = "modal" if method == "series" else method

    def solve_all(blocks, guesses, normalisers, carried=None, leads=None):
        carried = carried or [None] * len(guesses)
        leads = leads or [None] * len(guesses)
        out = [solve_eigen(system, blocks, lam, p, s=s, method=eigen_method, tol=tol,
                           maxiter=maxiter, terms=terms, refresh_ratio=refresh_ratio,
                           series=series, series_tol=series_tol, lead=lead)
               for (lam, p), s, series, lead in zip(guesses, normalisers, carried, leads)]
        counts["iterations"] += sum(s.iterations for s in out)
        return out

    def start_at(v):
        """In-vacuo start at v: (solutions, None) or (solutions, why it failed)."""
        b = blocks_at(v)
        guesses = [initial_guess(b, j) for j in modes]
        sols = solve_all(b, guesses, [g[1] for g in guesses])
        return sols, _failure(sols, guesses)

    def advance(history, target):
        """Continue the last point of ``history`` to ``target``; None or a failure text."""
        v_prev, prev = history[-1]
        step = target - v_prev
        halvings = 0
        while True:
            if max_step is not None and abs(step) > max_step:
                step = np.copysign(max_step, step)
            v_try = v_prev + step
            blocks = blocks_at(v_try)
            # predicted in physical units (1/s), which move far less than the convective
            # eigenvalues when the speed (hence L/U) changes; the eta' half of p scales
            # with the convective eigenvalue
            scale = blocks.time_scale / prev[0].time_scale
            m = prev[0].eigenvector.size // 2
            if len(history) >= 2:
                v_pp, pp = history[-2]
                t = (v_try - v_prev) / (v_prev - v_pp)
                guesses = [((a.eigenvalue_physical + t * (a.eigenvalue_physical
                                                          - b.eigenvalue_physical))
                            * blocks.time_scale,
                            a.eigenvector + t * (a.eigenvector - b.eigenvector))
                           for a, b in zip(prev, pp)]
            else:
                guesses = [(a.eigenvalue_physical * blocks.time_scale, a.eigenvector)
                           for a in prev]
            guesses = [(lam, np.concatenate([p[:m], scale * p[m:]])) for lam, p in guesses]
            # a new series is centred ahead, along the predicted motion of each eigenvalue
            trial = solve_all(blocks, guesses, [a.eigenvector for a in prev],
                              [a._series for a in prev],
                              [g[0] - a.eigenvalue for g, a in zip(guesses, prev)])
            why = _failure(trial, guesses, MAX_JUMP)
            if why is None:
                history.append((v_try, trial))
                v_prev, prev = v_try, trial
                if np.isclose(v_try, target, rtol=1e-12, atol=0.0):
                    return None
                step = target - v_prev
                halvings = 0
                continue
            if halvings >= max_halvings:
                return f"continuation failed near {parameter} = {v_try:.6g} ({why})"
            step *= 0.5
            halvings += 1

    first = values[order[0]]
    sols, why = start_at(first)
    history = [(first, sols)]
    start_text = f"started at {parameter} = {first:g} from the in-vacuo modes"
    messages = []
    if why is not None:
        lead = lead_in_value(flight, parameter, first)
        lead_sols, lead_why = start_at(lead) if lead != first else (sols, why)
        lead_ok = lead_why is None
        failure = None
        if lead_ok:
            history = [(lead, lead_sols)]
            for v in np.geomspace(lead, first, 9)[1:] if parameter != "altitude" else \
                    np.linspace(lead, first, 9)[1:]:
                failure = advance(history, float(v))
                if failure:
                    break
        if lead_ok and not failure:
            history = history[-2:]
            start_text = (f"started at {parameter} = {lead:g} (lower dynamic pressure) and "
                          f"continued to {first:g}: the in-vacuo modes did not converge there")
        else:
            messages.append(f"cannot start at {parameter} = {first:g} from the in-vacuo "
                            f"modes ({why})" + ("" if lead == first else
                                               f" nor at the lead-in {lead:g} "
                                               f"({lead_why if not lead_ok else failure})"))
            history, start_text = [], ""
    for rank, k in enumerate(order):
        if not history:
            break
        if rank > 0:
            failure = advance(history, values[k])
            if failure:
                messages.append(failure)
                break
        final = history[-1][1]
        eigenvalues[k] = [s.eigenvalue_physical for s in final]
        residuals[k] = [s.residual_history[-1] for s in final]
        converged[k] = [s.success for s in final]
        vectors[k] = np.column_stack([s.eigenvector for s in final])
        series_at[k] = [s._series for s in final]
    mode_numbers = [j + 1 for j in modes]
    crossings = find_crossings(parameter, values, eigenvalues, mode_numbers,
                               pressures=pressures)
    series_only = None
    if method == "series":
        series_only = converged.copy()
        for k in _checkpoints(values, converged, crossings):
            blocks = blocks_at(values[k])
            for j in range(n):
                lam = eigenvalues[k, j] * blocks.time_scale
                p = vectors[k][:, j]
                series = series_at[k][j]
                anchor = (series.check_anchor(lam) if isinstance(series, ProjectedSeries)
                          else None)
                # the check is the first residual of a Newton solve on exact residuals (s
                # keeps p's scale): converged at once, or refined from the series solution
                sol = solve_eigen(system, blocks, lam, p, s=p / np.vdot(p, p),
                                  method="lagged", tol=tol, maxiter=maxiter, series=series,
                                  anchor=anchor)
                counts["iterations"] += sol.iterations
                converged[k, j] = sol.success
                r = sol.residual_history[-1]
                if sol.iterations:
                    eigenvalues[k, j] = sol.eigenvalue_physical
                    vectors[k][:, j] = sol.eigenvector
                residuals[k, j] = r
                series_only[k, j] = False
        crossings = find_crossings(parameter, values, eigenvalues, mode_numbers,
                                   pressures=pressures)
    found, shapes = (), ()
    notes = [f"mode {mode} is unstable over the whole sweep (its crossing lies outside it)"
             for j, mode in enumerate(mode_numbers)
             if np.all(converged[:, j]) and np.all(eigenvalues[:, j].real > 0)]
    if divergence:
        found, shapes, note = divergence_crossings(system, basis, flight, parameter, values)
        notes += [note] if note else []
    lu1, solves1 = counter.snapshot()
    success = bool(np.all(converged)) and not messages
    message = "; ".join(messages) if messages else "all points converged"
    return Track(success=success, message=message, parameter=parameter, values=values,
                 eigenvalues=eigenvalues, converged=converged,
                 modes=tuple(mode_numbers), crossings=tuple(crossings),
                 iterations=counts["iterations"], factorizations=lu1 - lu0,
                 solves=solves1 - solves0, divergence=tuple(found), residuals=residuals,
                 start=start_text, notes=tuple(notes), series_only=series_only,
                 _eigenvectors=tuple(vectors), _divergence_shapes=tuple(shapes))


def _checkpoints(values, converged, crossings) -> list[int]:
    """Sweep indices where a series track is checked by the exact residual: the two
    converged ends and the points bracketing every crossing."""
    done = np.nonzero(np.all(converged, axis=1))[0]
    if not done.size:
        return []
    points = {int(done[0]), int(done[-1])}
    for c in crossings:
        i = int(np.nonzero((values[:-1] - c.value) * (values[1:] - c.value) <= 0)[0][0])
        points |= {i, i + 1}
    return sorted(p for p in points if p in set(done.tolist()))


def divergence_crossings(system, basis, flight, parameter: str, values):
    """Static divergence values of ``parameter`` inside the sweep, as Crossings.

    ``(crossings, shapes, note)``: the modal static shape of each crossing (the start of
    its direct solve); the note says where divergence lies when it is outside the sweep,
    and whether the whole sweep is then beyond it (statically divergent)."""
    found = static_divergence(system, basis, flight)
    lo, hi = float(np.min(values)), float(np.max(values))
    side = "below" if parameter == "altitude" else "above"
    out, out_shapes, outside = [], [], []
    for q, shape in zip(found.dynamic_pressures, found.shapes):
        value = parameter_at_dynamic_pressure(flight, parameter, q)
        if value is None:
            continue
        if lo <= value <= hi:
            out.append(Crossing(mode=dominant_mode(shape, basis.omega), parameter=parameter,
                                value=float(value), frequency=0.0, kind="divergence",
                                unstable_side=side))
            out_shapes.append(shape)
        else:
            outside.append((q, value))
    note = ""
    if not out and outside:
        q_first, value = outside[0]   # the lowest divergence pressure decides
        q_sweep = float(np.min(_dynamic_pressures(flight, parameter, [lo, hi])))
        unit = FLIGHT_PARAMETER_UNITS[parameter]
        note = f"static divergence outside the sweep, at {parameter} = {value:.6g} {unit}"
        if q_first < q_sweep:
            note = (f"statically divergent over the whole sweep: divergence at {parameter} = "
                    f"{value:.6g} {unit} (unstable {side})")
    return out, out_shapes, note


def find_crossings(parameter, values, eigenvalues, mode_numbers, *,
                   pressures=None) -> list[Crossing]:
    """Every change of sign of Re(lam) along the sweep, located by linear interpolation.

    ``pressures`` (k,) the dynamic pressure at each value (default: rising with the
    index): a crossing is an "onset" when the mode is unstable on its higher-q side.
    """
    out = []
    re = eigenvalues.real
    rising = True if pressures is None else bool(pressures[-1] >= pressures[0])
    for j, mode in enumerate(mode_numbers):
        # consecutive finite samples with a non-zero real part: a sample exactly on the
        # axis belongs to the crossing of its neighbours (once), a touch is no crossing
        keep = np.nonzero(np.isfinite(re[:, j]) & (re[:, j] != 0))[0]
        for k, i in zip(keep[:-1], keep[1:]):
            a, b = re[k, j], re[i, j]
            if np.sign(a) == np.sign(b):
                continue
            if i == k + 1:
                t = a / (a - b)
                value = values[k] + t * (values[i] - values[k])
                lam = eigenvalues[k, j] + t * (eigenvalues[i, j] - eigenvalues[k, j])
            else:
                zeros = k + 1 + np.nonzero(re[k + 1:i, j] == 0)[0]
                if not zeros.size:
                    continue  # a gap of unconverged points: no crossing is claimed across it
                value, lam = values[zeros[0]], eigenvalues[zeros[0], j]
            unstable_high_index = b > a
            side = "above" if unstable_high_index == (values[i] > values[k]) else "below"
            kind = "onset" if unstable_high_index == rising else "offset"
            out.append(Crossing(mode=mode, parameter=parameter, value=float(value),
                                frequency=float(abs(lam.imag)), kind=kind,
                                unstable_side=side))
    return sorted(out, key=lambda c: c.value)
