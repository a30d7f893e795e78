"""Cost of the Schur eigen / Hopf solves on a large sparse fluid block vs ARPACK shift-invert.

Problem: the Goland wing (``cases/goland.yaml``: 6 beam modes, 20 strips, 40 lag states)
with a synthetic stable sparse fluid block of ``n_f`` unknowns appended to the strip
aerodynamics by block-diagonal stacking (:func:`synthetic_operators`).

The synthetic block is a 5-point convection-diffusion operator on a channel of
``lines`` x ``n_f / lines`` cells, periodic in the convection direction x (central
differences, so the operator is normal and its spectrum is known in closed form)::

    lam(k, l) = -sigma - 4 d_x sin^2(theta_k / 2) - 4 d_y sin^2(phi_l / 2) + i c sin(theta_k)

with theta_k = 2 pi k / n_x, phi_l = pi l / (lines + 1): Re lam <= -sigma < 0 and
|Im lam| <= c, i.e. a dense band of fluid eigenvalues over the structural reduced
frequencies (kappa = omega L / U = 0.3 .. 4 for Goland near flutter). Each strip owns a
segment of the channel; its heave/pitch columns of B0/B1 inject into a small random cluster
of cells of its segment and its lift/moment rows of C read a random cluster next to it.
One global factor scales C so that ||C_syn (A_syn - lam I)^-1 [B0_syn, B1_syn]||_F is
``strength`` (default 5 %) of the strip model's interface resolvent at the flutter
eigenvalue: the block perturbs the flutter point (by ~1 %) but does not dominate it.

Measured per size, every method started from the same guess (the strip-only flutter-mode
eigenpair at ``--speed``, just below the flutter speed):

(a) Schur Newton ``solve_eigen`` with methods "exact" and "chord" (and "series",
    approximate, for information): wall time, LU factorisations, solves (counted right-hand
    sides) from the resolvent's :class:`casflutter.linalg.SolveCounter`;
(b) the Hopf point ``solve_flutter`` (route 2, speed, no sensitivities) from the exact
    eigen-solution: wall, LU, solves;
(c) the baseline: ``scipy.sparse.linalg.eigs`` shift-invert (sigma = the guess, ``k``
    eigenvalues) on the full coupled sparse matrix [[A_ff, A_fs], [A_sf, A_ss]], factored
    with the same SuperLU options as the project backend (one LU, ARPACK counts the solves);
    and, as the baseline for (b), a secant search on Re lam(U) = 0 with one such eigs call
    per speed;
(d) agreement: relative differences of the eigenvalues (Schur vs eigs), and of the Hopf
    point vs the eigs secant (speed) and vs eigs at the Hopf speed (i kappa).

Run ``python benchmarks/stability.py`` (sizes 1e4 and 1e5), ``--sizes 20000 50000``,
``--quick`` (n_f = 2000, for the smoke test). Writes ``benchmarks/out/stability.json``
(``--out`` to change).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

# single-threaded BLAS (as in the tests): comparable timings on shared machines
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter.aero.base import AeroOperators  # noqa: E402
from casflutter.api import build_model  # noqa: E402
from casflutter.linalg import BACKENDS, factorize  # noqa: E402
from casflutter.stability.eigen import initial_guess, solve_eigen  # noqa: E402
from casflutter.stability.flutter import solve_flutter  # noqa: E402
from casflutter.stability.residual import SchurResidual  # noqa: E402
from casflutter.stability.system import CoupledSystem, assemble_sparse  # noqa: E402

DEFAULT_SIZES = (10_000, 100_000)
QUICK_SIZE = 2_000
DEFAULT_OUT = ROOT / "benchmarks" / "out" / "stability.json"
DEFAULT_BACKEND = "superlu"
#: relative offset of the issue's "2 % guess" (a direction off both axes)
GUESS_OFFSET = 0.02 * np.exp(0.7j)
#: the 40-point tracks timed: (record name, method, series truncation target)
TRACKS = (("series", "series", None), ("series_1e-6", "series", 1e-6),
          ("series_1e-4", "series", 1e-4), ("exact", "exact", None))
#: points of the V-g sweep of the eigs baseline of the Hopf solve
VG_POINTS = 20


# --------------------------------------------------------------------------- problem


def convection_diffusion(n_f: int, *, lines: int = 8, sigma: float = 0.2,
                         convection: float = 2.5, diffusion: float = 0.05):
    """The synthetic fluid operator (n_f, n_f), cells ordered line-fastest: i = ix*lines+iy.

    Returns (A (csc), n_x). Spectrum: see the module docstring.
    """
    n_x = max(n_f // lines, 8)
    Sx = sp.diags([np.ones(n_x - 1)], [1], shape=(n_x, n_x), format="lil")
    Sx[n_x - 1, 0] = 1.0                                # periodic in x
    Sx = Sx.tocsr()
    Sy = sp.diags([np.ones(lines - 1)], [1], shape=(lines, lines))
    Ix, Iy = sp.identity(n_x), sp.identity(lines)
    Lx = 2 * Ix - Sx - Sx.T
    Ly = 2 * Iy - Sy - Sy.T
    Kx = 0.5 * (Sx - Sx.T)
    A = (sp.kron(-diffusion * Lx + convection * Kx, Iy) + sp.kron(Ix, -diffusion * Ly)
         - sigma * sp.identity(n_x * lines))
    return sp.csc_matrix(A), n_x


def spectrum_bounds(n_x: int, lines: int, sigma: float, convection: float,
                    diffusion: float) -> dict:
    """Closed-form extremes of the synthetic spectrum."""
    theta = 2 * np.pi * np.arange(n_x) / n_x
    phi = np.pi * np.arange(1, lines + 1) / (lines + 1)
    re_x = -4 * diffusion * np.sin(theta / 2) ** 2
    re_y = -4 * diffusion * np.sin(phi / 2) ** 2
    return {"re_max": float(-sigma + re_x.max() + re_y.max()),
            "re_min": float(-sigma + re_x.min() + re_y.min()),
            "im_max": float(convection * np.abs(np.sin(theta)).max())}


def synthetic_eigenvalues(n_x: int, lines: int, sigma: float, convection: float,
                          diffusion: float) -> np.ndarray:
    """All n_x * lines eigenvalues of :func:`convection_diffusion` (closed form)."""
    theta = 2 * np.pi * np.arange(n_x) / n_x
    phi = np.pi * np.arange(1, lines + 1) / (lines + 1)
    lam_x = -4 * diffusion * np.sin(theta / 2) ** 2 + 1j * convection * np.sin(theta)
    lam_y = -4 * diffusion * np.sin(phi / 2) ** 2
    return (-sigma + lam_x[:, None] + lam_y[None, :]).ravel()


def _local_coupling(n_x: int, lines: int, n_if: int, rng, cluster: int):
    """Raw B0, B1 (n_f, n_if) and C (n_if, n_f): interface pair j//2 owns a channel segment."""
    n_f = n_x * lines
    pairs = max(n_if // 2, 1)
    seg = max(n_x // pairs, 1)
    b_rows, b_cols, c_rows, c_cols = [], [], [], []
    for j in range(n_if):
        s = min(j // 2, pairs - 1)
        ix = s * seg + int(rng.integers(0, seg))
        # inject on `cluster` random cells of columns ix, ix+1; read on cells ix-2 .. ix+3
        for dst_rows, dst_cols, offsets in ((b_rows, b_cols, (0, 1)),
                                            (c_cols, c_rows, (-2, -1, 0, 1, 2, 3))):
            cells = [((ix + o) % n_x) * lines + iy for o in offsets for iy in range(lines)]
            pick = rng.choice(len(cells), size=min(cluster, len(cells)), replace=False)
            dst_rows.extend(np.asarray(cells)[pick])
            dst_cols.extend([j] * len(pick))
    nb, nc = len(b_rows), len(c_rows)
    B0 = sp.csr_matrix((rng.standard_normal(nb), (b_rows, b_cols)), shape=(n_f, n_if))
    B1 = sp.csr_matrix((rng.standard_normal(nb), (b_rows, b_cols)), shape=(n_f, n_if))
    C = sp.csr_matrix((rng.standard_normal(nc), (c_rows, c_cols)), shape=(n_if, n_f))
    return B0, B1, C


def synthetic_operators(base: AeroOperators, n_f: int, lam_ref: complex, *,
                        strength: float = 0.05, lines: int = 8, sigma: float = 0.2,
                        convection: float = 2.5, diffusion: float = 0.05, cluster: int = 6,
                        seed: int = 0):
    """Strip operators + the synthetic block, stacked block-diagonally.

    Returns (ops, info, eigenvalues) with ``eigenvalues`` the whole spectrum of the stacked
    A_ff (strip lag states: diagonal; synthetic block: closed form).

    C of the synthetic block is scaled so that its interface resolvent at ``lam_ref`` has
    ``strength`` times the Frobenius norm of the strip one.
    """
    rng = np.random.default_rng(seed)
    A_syn, n_x = convection_diffusion(n_f, lines=lines, sigma=sigma, convection=convection,
                                      diffusion=diffusion)
    n_syn = A_syn.shape[0]
    B0, B1, C = _local_coupling(n_x, lines, base.n_interface, rng, cluster)
    # calibration: H_syn = C (A - lam I)^-1 [B0, B1] by n_if transposed solves (setup, uncounted)
    lu = factorize((A_syn.astype(complex) - lam_ref * sp.identity(n_syn)).tocsc(), "superlu")
    H_syn = lu.solve(C.T.toarray().astype(complex), "T").T @ sp.hstack([B0, B1]).toarray()
    base_res = CoupledSystem(base, sp.identity(base.n_interface)).resolvent
    H_strip = base_res.interface(lam_ref)
    scale = strength * np.linalg.norm(H_strip) / np.linalg.norm(H_syn)
    C = C * scale
    ops = AeroOperators(
        A_ff=sp.block_diag([base.A_ff, A_syn], format="csc"),
        B0=sp.vstack([base.B0, B0], format="csr"),
        B1=sp.vstack([base.B1, B1], format="csr"),
        C=sp.hstack([base.C, C], format="csr"),
        D0=base.D0, D1=base.D1, D2=base.D2,
        ref_length=base.ref_length, mach=base.mach, interface=base.interface)
    info = {"n_synthetic": int(n_syn), "n_strip_lag": int(base.n_fluid), "grid": [n_x, lines],
            "sigma": sigma, "convection": convection, "diffusion": diffusion,
            "strength": strength, "C_scale": float(scale), "seed": seed,
            "nnz_A_ff": int(ops.A_ff.nnz),
            "spectrum": spectrum_bounds(n_x, lines, sigma, convection, diffusion)}
    lag = base.A_ff.tocoo()
    if np.any(lag.row != lag.col):
        raise ValueError("the base aerodynamic A_ff is expected diagonal (strip theory)")
    eigenvalues = np.concatenate([base.A_ff.diagonal().astype(complex),
                                  synthetic_eigenvalues(n_x, lines, sigma, convection,
                                                        diffusion)])
    return ops, info, eigenvalues


def coupled_system(ops, transfer, backend: str, eigenvalues=None) -> CoupledSystem:
    """A fresh system (no cached LU); the series radius d from the known A_ff spectrum.

    Resolvent.radius estimates d by ARPACK on (A_ff - shift)^-1 for n_f > 600; on this
    clustered spectrum it ran > 9 min at n_f = 1e5 without converging, so the exact
    closed-form distance replaces it (only the chord and series methods use d).
    """
    system = CoupledSystem(ops, transfer, backend=backend)
    if eigenvalues is not None:
        system.resolvent.radius = lambda shift: float(np.min(np.abs(eigenvalues - shift)))
    return system


# --------------------------------------------------------------------------- measurements


def _rel(a: complex, b: complex) -> float:
    return float(abs(a - b) / abs(b))


def eigs_baseline(ops: AeroOperators, blocks, sigma: complex, *, k: int = 1,
                  backend: str = DEFAULT_BACKEND) -> dict:
    """ARPACK shift-invert on the full coupled matrix: the eigenvalue nearest ``sigma``.

    The shifted matrix is factored once with the project's SuperLU options (same backend as
    the Schur path); every ARPACK application of (A - sigma I)^-1 is counted as one solve.
    """
    t0 = time.perf_counter()
    A = assemble_sparse(ops, blocks)
    n = A.shape[0]
    shifted = (A.astype(complex) - complex(sigma) * sp.identity(n, format="csc")).tocsc()
    lu = factorize(shifted, backend)
    count = {"solves": 0}

    def apply(v):
        count["solves"] += 1
        return lu.solve(np.asarray(v, complex), "N")

    op = spla.LinearOperator((n, n), matvec=apply, dtype=complex)
    v0 = np.ones(n, complex) / np.sqrt(n)
    vals = spla.eigs(A.astype(complex), k=k, sigma=complex(sigma), OPinv=op, v0=v0,
                     return_eigenvectors=False, tol=0)
    wall = time.perf_counter() - t0
    lam = complex(vals[np.argmin(np.abs(vals - sigma))])
    return {"eigenvalue": lam, "wall": wall, "lu": 1, "solves": count["solves"], "k": k,
            "n": int(n), "nnz": int(A.nnz)}


def schur_eigen(ops, transfer, blocks, lam0, p0, method: str, *, tol: float,
                backend: str = DEFAULT_BACKEND, eigenvalues=None) -> dict:
    """One Schur Newton solve on a fresh system (no cached LU), timed and counted."""
    system = coupled_system(ops, transfer, backend, eigenvalues)
    t0 = time.perf_counter()
    sol = solve_eigen(system, blocks, lam0, p0, method=method, tol=tol,
                      terms=4 if method == "series" else 2)
    wall = time.perf_counter() - t0
    lu, solves = system.resolvent.counter.snapshot()
    return {"method": method, "eigenvalue": sol.eigenvalue, "eigenvector": sol.eigenvector,
            "success": bool(sol.success), "iterations": int(sol.iterations), "wall": wall,
            "lu": int(lu), "solves": int(solves)}


def hopf(ops, transfer, model, speed0, lam0, p0, mode, *, backend: str = DEFAULT_BACKEND,
         method: str = "auto") -> dict:
    """Direct Hopf solve (speed at the case density) on a fresh system, timed and counted."""
    system = CoupledSystem(ops, transfer, backend=backend)
    t0 = time.perf_counter()
    residual = SchurResidual(system, model.structure, model.basis, route="2")
    fp = solve_flutter(residual, model.flight, "speed", speed0, lam0, p0,
                       sensitivities=False, mode=mode, method=method)
    wall = time.perf_counter() - t0
    lu, solves = system.resolvent.counter.snapshot()
    return {"success": bool(fp.success), "method": fp.method, "speed": float(fp.value),
            "frequency": float(fp.frequency), "kappa": float(fp.frequency * ops.ref_length
                                                             / fp.value),
            "iterations": int(fp.iterations), "wall": wall, "lu": int(lu),
            "solves": int(solves)}


def track_sweep(ops, transfer, model, mode, method: str, *, points: int = 40,
                series_tol: float | None = None, backend: str = DEFAULT_BACKEND) -> dict:
    """A ``points``-point speed track (120..150 m/s) of the flutter mode on a fresh system;
    ``series_tol`` the series truncation target of method "series" (default: the 1e-10
    tracking tolerance)."""
    from casflutter.stability.tracking import track

    system = CoupledSystem(ops, transfer, backend=backend)
    t0 = time.perf_counter()
    tr = track(system, model.basis, model.flight, "speed", np.linspace(120.0, 150.0, points),
               modes=[mode], method=method, tol=1e-10, divergence=False,
               series_tol=series_tol)
    wall = time.perf_counter() - t0
    lu, solves = system.resolvent.counter.snapshot()
    onset = [c.value for c in tr.crossings if c.kind == "onset"]
    checked = None if tr.series_only is None else ~tr.series_only[:, 0]
    return {"success": bool(tr.success), "points": points, "series_tol": series_tol,
            "wall": wall, "lu": int(lu), "solves": int(solves),
            "onset": onset[0] if onset else None,
            "series_only": None if tr.series_only is None else int(tr.series_only.sum()),
            "checked_residual_max": (None if checked is None
                                     else float(tr.residuals[checked, 0].max())),
            "checked": None if checked is None else np.nonzero(checked)[0].tolist(),
            "eigenvalues": tr.eigenvalues[:, 0]}


def eigs_secant_flutter(ops, transfer, model, speed0, lam0, *, k: int = 1,
                        rtol: float = 1e-11, maxiter: int = 15,
                        backend: str = DEFAULT_BACKEND) -> dict:
    """Baseline flutter search: secant on Re lam(U) / Im lam(U) = 0, one eigs per speed."""
    system = CoupledSystem(ops, transfer)
    b = model.basis
    L = ops.ref_length
    t0 = time.perf_counter()
    lu = solves = 0
    guess = complex(lam0)
    history = []

    def evaluate(U, guess):
        nonlocal lu, solves
        blocks = system.blocks(b.omega, b.phi, b.damping, model.flight.with_parameter("speed", U))
        r = eigs_baseline(ops, blocks, guess, k=k, backend=backend)
        lu += r["lu"]
        solves += r["solves"]
        return r["eigenvalue"]

    U_prev, lam_prev = speed0, evaluate(speed0, guess)
    U = speed0 * 1.01
    lam = evaluate(U, lam_prev * speed0 / U)
    history += [(U_prev, lam_prev), (U, lam)]
    f = lambda z: z.real / abs(z.imag)
    success = False
    for _ in range(maxiter):
        if abs(f(lam)) < rtol:
            success = True
            break
        U_new = U - f(lam) * (U - U_prev) / (f(lam) - f(lam_prev))
        # eigenvalues scale roughly like 1/U in convective time: better eigs shift
        guess = lam * U / U_new
        U_prev, lam_prev = U, lam
        U, lam = U_new, evaluate(U_new, guess)
        history.append((U, lam))
    wall = time.perf_counter() - t0
    return {"success": success, "speed": float(U), "kappa": float(lam.imag),
            "frequency": float(lam.imag * U / L), "eigs_calls": len(history), "wall": wall,
            "lu": lu, "solves": solves}


def eigs_vg_bisection(ops, transfer, model, lam0, *, speeds, rtol: float = 1e-10,
                      k: int = 1, backend: str = DEFAULT_BACKEND) -> dict:
    """Baseline flutter search of the classical kind: a V-g sweep with one eigs call per
    speed of ``speeds`` (each shifted at the previous eigenvalue), then bisection on the
    sign of Re lam(U) in the first bracket until it is narrower than 2 rtol U (the
    midpoint within rtol U: the Hopf solve's tolerance)."""
    system = CoupledSystem(ops, transfer)
    b = model.basis
    t0 = time.perf_counter()
    count = {"lu": 0, "solves": 0, "calls": 0}

    def evaluate(U, guess):
        blocks = system.blocks(b.omega, b.phi, b.damping, model.flight.with_parameter("speed", U))
        r = eigs_baseline(ops, blocks, guess, k=k, backend=backend)
        count["lu"] += r["lu"]
        count["solves"] += r["solves"]
        count["calls"] += 1
        return r["eigenvalue"]

    speeds = np.asarray(speeds, float)
    # convective eigenvalues scale roughly like 1/U: the previous one, rescaled, is the shift
    lam_ref, U_ref = complex(lam0), float(speeds[0])
    sweep = []
    for U in speeds:
        lam = evaluate(U, lam_ref * U_ref / U)
        sweep.append(lam)
        lam_ref, U_ref = lam, U
    re = np.array([z.real for z in sweep])
    brackets = np.nonzero(np.sign(re[:-1]) != np.sign(re[1:]))[0]
    if not brackets.size:
        return {"success": False, "speed": float("nan"), "eigs_calls": count["calls"],
                "wall": time.perf_counter() - t0, "lu": count["lu"], "solves": count["solves"]}
    i = int(brackets[0])
    lo, hi, lam_lo = speeds[i], speeds[i + 1], sweep[i]
    sign_lo = np.sign(re[i])
    while hi - lo > 2 * rtol * lo:
        mid = 0.5 * (lo + hi)
        lam = evaluate(mid, lam_lo * lo / mid)
        if np.sign(lam.real) == sign_lo:
            lo, lam_lo = mid, lam
        else:
            hi = mid
    U = 0.5 * (lo + hi)
    return {"success": True, "speed": float(U), "sweep_points": int(speeds.size),
            "bisections": count["calls"] - int(speeds.size), "eigs_calls": count["calls"],
            "wall": time.perf_counter() - t0, "lu": count["lu"], "solves": count["solves"]}


def unit_costs(ops, sigma: complex, *, repeats: int = 10, backend: str = DEFAULT_BACKEND) -> dict:
    """Wall time of one LU of A_ff - sigma I and of one solve (plain and transposed) with
    it: the units of the floor arithmetic in benchmarks/README.md."""
    n = ops.A_ff.shape[0]
    shifted = (ops.A_ff.astype(complex) - complex(sigma) * sp.identity(n, format="csc")).tocsc()
    t0 = time.perf_counter()
    lu = factorize(shifted, backend)
    t_lu = time.perf_counter() - t0
    v = np.random.default_rng(1).standard_normal(n) + 0j
    out = {"lu_s": t_lu}
    for trans in ("N", "T"):
        t0 = time.perf_counter()
        for _ in range(repeats):
            lu.solve(v, trans)
        out[f"solve_{trans}_s"] = (time.perf_counter() - t0) / repeats
    out["lu_in_solves"] = t_lu / out["solve_N_s"]
    return out


def load_average() -> list:
    """The 1-, 5- and 15-minute load averages (the machine is shared)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def flutter_mode_start(model, speed: float):
    """Strip-only eigenpair of the least damped mode at ``speed``: (mode, lam, p)."""
    b = model.basis
    blocks = model.system.blocks(b.omega, b.phi, b.damping,
                                 model.flight.with_parameter("speed", speed))
    best = None
    for j in range(b.n_modes):
        lam0, p0 = initial_guess(blocks, j)
        sol = solve_eigen(model.system, blocks, lam0, p0, tol=1e-12)
        if sol.success and sol.eigenvalue.imag > 0 and (best is None
                                                         or sol.eigenvalue.real > best[1].real):
            best = (j, sol.eigenvalue, sol.eigenvector)
    return best


def run_size(model, n_f: int, *, speed: float, start, strength: float, lines: int,
             eigs_k: int, tol: float, seed: int, series: bool = True,
             backend: str = DEFAULT_BACKEND) -> dict:
    """All measurements for one synthetic fluid size."""
    mode, lam_g, p_g = start
    b = model.basis
    transfer = model.system.transfer
    t0 = time.perf_counter()
    ops, info, spectrum = synthetic_operators(model.system.operators, n_f, lam_g,
                                              strength=strength, lines=lines, seed=seed)
    info["radius_at_guess"] = float(np.min(np.abs(spectrum - lam_g)))
    flight = model.flight.with_parameter("speed", speed)
    blocks = CoupledSystem(ops, transfer).blocks(b.omega, b.phi, b.damping, flight)
    setup = time.perf_counter() - t0

    load_start = load_average()
    baseline = eigs_baseline(ops, blocks, lam_g, k=eigs_k, backend=backend)
    units = unit_costs(ops, lam_g, backend=backend)
    methods = ["exact", "chord", "lagged"] + (["series"] if series else [])
    newton = {m: schur_eigen(ops, transfer, blocks, lam_g, p_g, m, tol=tol, backend=backend,
                             eigenvalues=spectrum) for m in methods}
    # the issue's target case: a guess 2 % off the eigenvalue, eigs from the same guess
    guess_2 = baseline["eigenvalue"] * (1.0 + GUESS_OFFSET)
    baseline_2 = eigs_baseline(ops, blocks, guess_2, k=eigs_k, backend=backend)
    newton_2 = {m: schur_eigen(ops, transfer, blocks, guess_2, p_g, m, tol=tol,
                               backend=backend, eigenvalues=spectrum)
                for m in ("exact", "lagged")}
    exact = newton["exact"]
    fp = hopf(ops, transfer, model, speed, exact["eigenvalue"], exact["eigenvector"], mode,
              backend=backend)
    tracks = {name: track_sweep(ops, transfer, model, mode, m, series_tol=stol, backend=backend)
              for name, m, stol in TRACKS}
    exact_track = tracks["exact"]["eigenvalues"]
    for name, r in tracks.items():
        r["wall_ratio_vs_eigs"] = r["wall"] / baseline["wall"]
        r["lu_ratio_vs_eigs"] = r["lu"] / baseline["lu"]
        r["solve_ratio_vs_eigs"] = r["solves"] / baseline["solves"]
    for name, r in tracks.items():
        err = np.abs(r.pop("eigenvalues") - exact_track) / np.abs(exact_track)
        if r["checked"] is not None:
            mask = np.zeros(err.size, bool)
            mask[r["checked"]] = True
            r["rel_diff_vs_exact_checked"] = float(err[mask].max())
            r["rel_diff_vs_exact_series_only"] = float(err[~mask].max()) if (~mask).any() else 0.0
            r["onset_rel_diff_vs_exact"] = abs(r["onset"] - tracks["exact"]["onset"]) / \
                tracks["exact"]["onset"]
    # the previous default, CasADi's exact Newton (one LU per iterate), in the same run
    fp_newton = hopf(ops, transfer, model, speed, exact["eigenvalue"], exact["eigenvector"],
                     mode, backend=backend, method="newton")
    secant = eigs_secant_flutter(ops, transfer, model, speed, exact["eigenvalue"], k=eigs_k,
                                 backend=backend)
    vg = eigs_vg_bisection(ops, transfer, model, exact["eigenvalue"] * speed / 120.0,
                           speeds=np.linspace(120.0, 150.0, VG_POINTS), k=eigs_k,
                           backend=backend)
    # the Hopf eigenvalue on the imaginary axis of the full matrix (eigs at the Hopf speed)
    at_hopf = eigs_baseline(ops, CoupledSystem(ops, transfer).blocks(
        b.omega, b.phi, b.damping, model.flight.with_parameter("speed", fp["speed"])),
        1j * fp["kappa"], k=eigs_k, backend=backend)

    lam_ref = baseline["eigenvalue"]
    eigen = {}
    for m, r in newton.items():
        eigen[m] = {key: r[key] for key in ("success", "iterations", "wall", "lu", "solves")}
        eigen[m].update(eigenvalue=[r["eigenvalue"].real, r["eigenvalue"].imag],
                        rel_diff_vs_eigs=_rel(r["eigenvalue"], lam_ref),
                        wall_ratio=r["wall"] / baseline["wall"],
                        lu_ratio=r["lu"] / baseline["lu"],
                        solve_ratio=r["solves"] / baseline["solves"],
                        approximate=(m == "series"))
    eigen_2 = {"guess": [guess_2.real, guess_2.imag], "offset": abs(GUESS_OFFSET),
               "eigs": {key: baseline_2[key] for key in ("wall", "lu", "solves")}}
    eigen_2["eigs"]["rel_diff_vs_eigs"] = _rel(baseline_2["eigenvalue"], lam_ref)
    for m, r in newton_2.items():
        eigen_2[m] = {key: r[key] for key in ("success", "iterations", "wall", "lu", "solves")}
        eigen_2[m].update(rel_diff_vs_eigs=_rel(r["eigenvalue"], baseline_2["eigenvalue"]),
                          wall_ratio=r["wall"] / baseline_2["wall"],
                          lu_ratio=r["lu"] / baseline_2["lu"],
                          solve_ratio=r["solves"] / baseline_2["solves"])
    hopf_rec = dict(fp)
    hopf_rec.update(
        wall_ratio_vs_eigs=fp["wall"] / baseline["wall"],
        lu_ratio_vs_eigs=fp["lu"] / baseline["lu"],
        solve_ratio_vs_eigs=fp["solves"] / baseline["solves"],
        wall_ratio_vs_secant=fp["wall"] / secant["wall"],
        lu_ratio_vs_secant=fp["lu"] / secant["lu"],
        solve_ratio_vs_secant=fp["solves"] / secant["solves"],
        rel_diff_speed_vs_secant=abs(fp["speed"] - secant["speed"]) / secant["speed"],
        eigs_at_hopf=[at_hopf["eigenvalue"].real, at_hopf["eigenvalue"].imag],
        rel_diff_vs_eigs_at_hopf=_rel(1j * fp["kappa"], at_hopf["eigenvalue"]),
        real_part_rel=abs(at_hopf["eigenvalue"].real) / abs(at_hopf["eigenvalue"]),
        wall_ratio_vs_vg=fp["wall"] / vg["wall"],
        rel_diff_speed_vs_vg=abs(fp["speed"] - vg["speed"]) / vg["speed"])
    newton_rec = dict(fp_newton)
    newton_rec.update(wall_ratio_vs_secant=fp_newton["wall"] / secant["wall"],
                      rel_diff_speed_vs_hopf=abs(fp_newton["speed"] - fp["speed"]) / fp["speed"])
    base_rec = {key: baseline[key] for key in ("wall", "lu", "solves", "k", "n", "nnz")}
    base_rec["eigenvalue"] = [lam_ref.real, lam_ref.imag]
    agreement = {"exact_vs_eigs": eigen["exact"]["rel_diff_vs_eigs"],
                 "chord_vs_eigs": eigen["chord"]["rel_diff_vs_eigs"],
                 "exact_vs_chord": _rel(newton["chord"]["eigenvalue"], exact["eigenvalue"]),
                 "hopf_vs_eigs_at_hopf": hopf_rec["rel_diff_vs_eigs_at_hopf"],
                 "hopf_speed_vs_secant": hopf_rec["rel_diff_speed_vs_secant"]}
    return {"n_f": int(n_f), "n_fluid_total": int(ops.n_fluid), "n_interface": ops.n_interface,
            "n_modes": b.n_modes, "n_full": baseline["n"], "speed": speed, "mode": mode + 1,
            "guess": [lam_g.real, lam_g.imag], "setup_wall": setup, "problem": info,
            "load_average": {"start": load_start, "end": load_average()},
            "unit_costs": units, "eigs": base_rec, "eigen": eigen, "eigen_2pct": eigen_2,
            "hopf": hopf_rec, "hopf_newton": newton_rec, "track": tracks, "eigs_vg": vg,
            "eigs_secant": {k: v for k, v in secant.items()}, "agreement": agreement}


# --------------------------------------------------------------------------- report


def table(record: dict) -> str:
    """Plain-text table of one run."""
    lines = []
    for r in record["sizes"]:
        lines.append(f"n_f = {r['n_f']}  (full matrix n = {r['n_full']}, n_if = "
                     f"{r['n_interface']}, m = {r['n_modes']}, U = {r['speed']} m/s, "
                     f"mode {r['mode']})")
        lines.append(f"  {'solver':<30}{'wall s':>9}{'LU':>5}{'solves':>8}{'it':>4}"
                     f"{'wall/eigs':>11}{'LU/eigs':>9}{'slv/eigs':>10}{'rel diff':>11}")
        e = r["eigs"]
        lines.append(f"  {'eigs shift-invert':<30}{e['wall']:9.3f}{e['lu']:5d}{e['solves']:8d}"
                     f"{'':>4}{1.0:11.2f}{1.0:9.2f}{1.0:10.2f}{0.0:11.1e}")
        for m, q in r["eigen"].items():
            name = f"Schur Newton {m}" + (" (approx)" if q["approximate"] else "")
            lines.append(f"  {name:<30}{q['wall']:9.3f}{q['lu']:5d}{q['solves']:8d}"
                         f"{q['iterations']:4d}{q['wall_ratio']:11.2f}{q['lu_ratio']:9.2f}"
                         f"{q['solve_ratio']:10.2f}{q['rel_diff_vs_eigs']:11.1e}")
        s, h = r["eigs_secant"], r["hopf"]
        lines.append(f"  {'eigs secant flutter':<30}{s['wall']:9.3f}{s['lu']:5d}"
                     f"{s['solves']:8d}{s['eigs_calls']:4d}{s['wall'] / e['wall']:11.2f}"
                     f"{s['lu'] / e['lu']:9.2f}{s['solves'] / e['solves']:10.2f}")
        lines.append(f"  {'Hopf ' + h['method']:<30}{h['wall']:9.3f}{h['lu']:5d}"
                     f"{h['solves']:8d}{h['iterations']:4d}{h['wall_ratio_vs_eigs']:11.2f}"
                     f"{h['lu_ratio_vs_eigs']:9.2f}{h['solve_ratio_vs_eigs']:10.2f}"
                     f"{h['rel_diff_speed_vs_secant']:11.1e}")
        q = r["hopf_newton"]
        lines.append(f"  {'Hopf ' + q['method']:<30}{q['wall']:9.3f}{q['lu']:5d}"
                     f"{q['solves']:8d}{q['iterations']:4d}{q['wall'] / e['wall']:11.2f}"
                     f"{q['lu'] / e['lu']:9.2f}{q['solves'] / e['solves']:10.2f}"
                     f"{q['rel_diff_speed_vs_hopf']:11.1e}")
        for name, t in r["track"].items():
            label = f"{t['points']}-point track {name}"
            diff = t.get("rel_diff_vs_exact_checked")
            lines.append(f"  {label:<30}"
                         f"{t['wall']:9.3f}{t['lu']:5d}{t['solves']:8d}{'':>4}"
                         f"{t['wall_ratio_vs_eigs']:11.2f}{t['lu'] / e['lu']:9.2f}"
                         f"{t['solves'] / e['solves']:10.2f}"
                         + ("" if diff is None else f"{diff:11.1e}  (series-only "
                            f"{t['rel_diff_vs_exact_series_only']:.1e})"))
        g = r["eigen_2pct"]
        ge = g["eigs"]
        lines.append(f"  from a {100 * g['offset']:.0f} % guess:")
        lines.append(f"  {'  eigs shift-invert':<30}{ge['wall']:9.3f}{ge['lu']:5d}"
                     f"{ge['solves']:8d}{'':>4}{1.0:11.2f}{1.0:9.2f}{1.0:10.2f}"
                     f"{ge['rel_diff_vs_eigs']:11.1e}")
        for m in ("exact", "lagged"):
            q = g[m]
            lines.append(f"  {'  Schur Newton ' + m:<30}{q['wall']:9.3f}{q['lu']:5d}"
                         f"{q['solves']:8d}{q['iterations']:4d}{q['wall_ratio']:11.2f}"
                         f"{q['lu_ratio']:9.2f}{q['solve_ratio']:10.2f}"
                         f"{q['rel_diff_vs_eigs']:11.1e}")
        v = r["eigs_vg"]
        lines.append(f"  {'eigs V-g + bisection':<30}{v['wall']:9.3f}{v['lu']:5d}"
                     f"{v['solves']:8d}{v['eigs_calls']:4d}{v['wall'] / e['wall']:11.2f}"
                     f"{v['lu'] / e['lu']:9.2f}{v['solves'] / e['solves']:10.2f}")
        u = r["unit_costs"]
        lines.append(f"  unit costs: LU {u['lu_s']:.3f} s, solve {u['solve_N_s'] * 1e3:.1f} ms "
                     f"(transposed {u['solve_T_s'] * 1e3:.1f} ms), LU = {u['lu_in_solves']:.0f} "
                     f"solves; load average {r['load_average']['start']} -> "
                     f"{r['load_average']['end']}")
        lines.append(f"  Hopf / eigs V-g sweep + bisection: wall {h['wall_ratio_vs_vg']:.3f} "
                     f"(speeds differ by {h['rel_diff_speed_vs_vg']:.1e})")
        lines.append(f"  Hopf / eigs-secant: wall {h['wall_ratio_vs_secant']:.2f}, LU "
                     f"{h['lu_ratio_vs_secant']:.2f}, solves {h['solve_ratio_vs_secant']:.2f}; "
                     f"flutter {h['speed']:.4f} m/s, {h['frequency']:.4f} rad/s (strip only "
                     f"{record['strip_only']['speed']:.4f} m/s); eigs at Hopf: "
                     f"|Re|/|lam| = {h['real_part_rel']:.1e}, rel diff "
                     f"{h['rel_diff_vs_eigs_at_hopf']:.1e}")
    return "\n".join(lines)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=list(DEFAULT_SIZES),
                        help="synthetic fluid sizes n_f (default 1e4 1e5)")
    parser.add_argument("--quick", action="store_true",
                        help=f"one tiny size (n_f = {QUICK_SIZE}) for the smoke test")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output file")
    parser.add_argument("--case", default=str(ROOT / "cases" / "goland.yaml"))
    parser.add_argument("--speed", type=float, default=135.0,
                        help="speed (m/s) of the eigen solves and the Hopf start")
    parser.add_argument("--strength", type=float, default=0.05,
                        help="|H_synthetic| / |H_strip| at the flutter eigenvalue")
    parser.add_argument("--lines", type=int, default=8, help="cells across the channel")
    parser.add_argument("--eigs-k", type=int, default=1, help="eigenvalues asked from eigs")
    parser.add_argument("--tol", type=float, default=1e-11, help="Schur Newton tolerance")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backend", default=DEFAULT_BACKEND, choices=sorted(BACKENDS),
                        help="linear-solver backend of every method (default: project SuperLU"
                             " factors, column-by-column solves)")
    parser.add_argument("--no-series", action="store_true",
                        help="skip the (approximate) series Newton")
    args = parser.parse_args(argv)
    sizes = [QUICK_SIZE] if args.quick else [int(round(s)) for s in args.sizes]

    t_start = time.perf_counter()
    model = build_model(args.case)
    start = flutter_mode_start(model, args.speed)
    if start is None:
        raise RuntimeError(f"no converged flutter-mode eigenvalue at {args.speed} m/s")
    strip = hopf(model.system.operators, model.system.transfer, model, args.speed, start[1],
                 start[2], start[0], backend="auto")
    results = []
    for n_f in sizes:
        r = run_size(model, n_f, speed=args.speed, start=start, strength=args.strength,
                     lines=args.lines, eigs_k=args.eigs_k, tol=args.tol, seed=args.seed,
                     series=not args.no_series, backend=args.backend)
        r["flutter_shift_vs_strip_only"] = (r["hopf"]["speed"] - strip["speed"]) / strip["speed"]
        results.append(r)
        print(f"n_f = {n_f}: done ({time.perf_counter() - t_start:.1f} s)", flush=True)
    record = {"benchmark": "stability", "case": Path(args.case).name,
              "options": {k: (str(v) if isinstance(v, Path) else v)
                          for k, v in vars(args).items()},
              "strip_only": {"speed": strip["speed"], "frequency": strip["frequency"]},
              "environment": {"python": platform.python_version(), "numpy": np.__version__,
                              "scipy": scipy.__version__, "machine": platform.machine()},
              "total_wall": time.perf_counter() - t_start, "sizes": results}
    print(table(record))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1))
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
