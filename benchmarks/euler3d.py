"""Benchmark of the 3D Euler wing (Goland with tip store, M 0.91, alpha 0): per grid level,
residual, exact Jacobian, block ILU(0) set-up, real and complex shifted FGMRES solves,
steady solve, one Schur eigenvalue and one track + Hopf flutter altitude, peak memory.

Baselines measured in the same run, on the same preconditioned solves:
- ARPACK (scipy eigs) shift-invert on the assembled coupled matrix, its (F - sigma I)^-1
  applied by FGMRES with block ILU(0) of F - sigma I, for the eigenvalue nearest the
  Schur one;
- a linearised time-domain simulation of the coupled system (Crank-Nicolson, 40 steps per
  period of the flutter mode) over ``--periods`` periods, the cost per period reported.

Usage: python benchmarks/euler3d.py [--levels tiny coarse] [--out PATH]
Writes benchmarks/out/euler3d.json and prints a table. Peak memory is the process's
ru_maxrss after each level (monotone: levels run from small to large).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from casflutter import api
from casflutter.case import load_case
from casflutter.krylov import build_preconditioner, fgmres
from casflutter.stability.eigen import solve_eigen

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "goland_store_euler.yaml"


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def _operator_rows(aero, steady):
    """Residual, Jacobian, ILU(0) and FGMRES costs on the level's fluid operator."""
    fv, w = aero.fv, steady.w0.reshape(aero.fv.n_cells, 5)
    mach = steady.mach
    row = {}
    row["residual_s"], _ = _timed(lambda: fv.residual(w, mach, aero.alpha_deg))
    row["jacobian_s"], J = _timed(lambda: fv.jacobian(w, mach, aero.alpha_deg))
    V = fv.volumes()
    A = sp.csr_matrix(-(0.5 / mach) * sp.diags(1.0 / np.repeat(V, 5)) @ J)
    rng = np.random.default_rng(0)
    b = rng.standard_normal(fv.n)
    kappa = 0.3                       # a flutter-like reduced frequency (omega b / U)
    for name, sigma in (("real", 0.0), ("complex", 1j * kappa)):
        M = (A - sigma * sp.identity(fv.n, format="csr")).tocsr()
        t_pre, P = _timed(lambda: build_preconditioner("ilu0", M))
        t_sol, (x, its, rel) = _timed(lambda: fgmres(lambda v: M @ v, b, P.solve,
                                                     rtol=1e-10, dtype=M.dtype))
        row[f"{name}_preconditioner_s"] = t_pre
        row[f"{name}_solve_s"] = t_sol
        row[f"{name}_iterations"] = int(its)
        row[f"{name}_residual"] = float(rel)
    return row


def _coupled_rows(model, altitude_km, periods):
    system, b = model.system, model.basis
    flight = model.flight.with_parameter("altitude", altitude_km)
    blocks = system.blocks(b.omega, b.phi, b.damping, flight)
    L_over_U = system.ref_length / flight.speed
    mode = 1                                  # the store case's flutter mode (2nd)
    lam0 = 1j * b.omega[mode] * L_over_U
    p0 = np.zeros(2 * b.n_modes, complex)
    p0[mode], p0[b.n_modes + mode] = 1.0, lam0
    counter = system.resolvent.counter
    lu0, solves0 = counter.snapshot()
    t_eig, sol = _timed(lambda: solve_eigen(system, blocks, lam0, p0))
    lu1, solves1 = counter.snapshot()
    out = {"altitude_km": altitude_km, "schur": {
        "wall": t_eig, "eigenvalue": [sol.eigenvalue.real, sol.eigenvalue.imag],
        "iterations": len(sol.residual_history), "solves": solves1 - solves0,
        "preconditioners": lu1 - lu0, "converged": bool(sol.success)}}
    # ARPACK shift-invert on the assembled coupled matrix, same preconditioned solves
    F = system.full_sparse(blocks).tocsr().astype(complex)
    sigma = sol.eigenvalue
    Fs = (F - sigma * sp.identity(F.shape[0], format="csr")).tocsr()
    n_apply = [0]

    def t_arpack():
        P = build_preconditioner("ilu0", Fs)

        def op(v):
            n_apply[0] += 1
            return fgmres(lambda u: Fs @ u, v, P.solve, rtol=1e-10, dtype=complex)[0]

        Op = spla.LinearOperator(F.shape, matvec=op, dtype=complex)
        return spla.eigs(F, k=1, sigma=sigma, OPinv=Op, return_eigenvectors=False,
                         tol=1e-10)[0]

    t_arp, lam_arp = _timed(t_arpack)
    out["arpack"] = {"wall": t_arp, "eigenvalue": [lam_arp.real, lam_arp.imag],
                     "solves": n_apply[0], "difference": abs(lam_arp - sigma)}
    # linearised time-domain simulation: Crank-Nicolson, 40 steps per period
    omega = abs(sigma.imag) or abs(lam0.imag)
    h = 2 * np.pi / omega / 40
    n_steps = int(40 * periods)
    I = sp.identity(F.shape[0], format="csr")
    Lhs = (I - 0.5 * h * F).tocsr()
    Rhs = (I + 0.5 * h * F).tocsr()

    def t_march():
        P = build_preconditioner("ilu0", Lhs)
        x = np.concatenate([np.zeros(F.shape[0] - p0.size), sol.eigenvector]).astype(complex)
        its = 0
        for _ in range(n_steps):
            x, k, _ = fgmres(lambda u: Lhs @ u, Rhs @ x, P.solve, rtol=1e-10, x0=x,
                             dtype=complex)
            its += k
        return its

    t_td, its = _timed(t_march)
    out["time_domain"] = {"wall": t_td, "steps": n_steps, "periods": periods,
                          "iterations": int(its), "wall_per_period": t_td / periods,
                          "note": "damping needs several periods of the coupled response; "
                                  "the Schur solve gives it directly"}
    out["ratios"] = {"schur_over_arpack": t_eig / t_arp,
                     "schur_over_time_domain_period": t_eig / (t_td / periods)}
    return out


def run(levels, periods, altitude_km):
    case = load_case(CASE)
    rows = []
    for lv in levels:
        aero_spec = dataclasses.replace(case.aero, level=lv, cache_dir=None)
        c = dataclasses.replace(case, aero=aero_spec, flight=dataclasses.replace(
            case.flight, altitude_km=altitude_km))
        t_build, model = _timed(lambda: api.build_model(c))
        aero = model.aero
        steady = aero.steady(model.flight)
        row = {"level": lv, "cells": int(aero.fv.n_cells), "unknowns": int(aero.fv.n),
               "interface": aero.interface.size, "build_model_s": t_build,
               "steady": {"wall": steady.info["wall_time"], "steps": steady.info["n_steps"],
                          "relative_residual": steady.residual_history[-1]
                          / steady.residual_history[0],
                          "krylov_iterations": steady.info["timings"].get(
                              "krylov_iterations")}}
        row.update(_operator_rows(aero, steady))
        row["coupled"] = _coupled_rows(model, altitude_km, periods)
        row["peak_memory_gb"] = _peak_gb()
        rows.append(row)
        print(json.dumps(row, indent=1, default=float), flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["tiny"], choices=("tiny", "coarse", "medium"))
    ap.add_argument("--periods", type=float, default=2.0)
    ap.add_argument("--altitude", type=float, default=6.0, help="km")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "euler3d.json"))
    args = ap.parse_args(argv)
    rows = run(args.levels, args.periods, args.altitude)
    meta = {"benchmark": "euler3d", "python": platform.python_version(),
            "machine": platform.machine(), "cpu_count": os.cpu_count(),
            "date": time.strftime("%Y-%m-%d %H:%M")}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
    print(f"{'level':>6} {'cells':>7} {'steady s':>9} {'jac s':>6} {'cplx its':>8} "
          f"{'schur s':>8} {'arpack s':>8} {'TD s/period':>11}")
    for r in rows:
        c = r["coupled"]
        print(f"{r['level']:>6} {r['cells']:>7} {r['steady']['wall']:9.1f} "
              f"{r['jacobian_s']:6.2f} {r['complex_iterations']:8d} {c['schur']['wall']:8.1f} "
              f"{c['arpack']['wall']:8.1f} {c['time_domain']['wall_per_period']:11.1f}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
