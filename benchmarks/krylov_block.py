"""Preconditioners and block FGMRES on the 3D Euler resolvent's right-hand sides.

The projected resolvent of the stability analysis needs ``(A_ff - sigma I)^-1 [B0 Phi, B1
Phi]``: 2m right-hand sides at one shift (m = 4 modes: 8), then m transposed ones for the
derivative, and for the modal series the same block again, ``R^2 [B0 Phi, B1 Phi]``
("series term 2", whose columns are smoother and took the ILU(0) iteration up to ~600 on
coarse). Each is solved by block FGMRES(60) (:func:`casflutter.krylov.fgmres_block`) to a
true relative residual of 1e-10 with each preconditioner, in the same run:

``ilu0``
    block ILU(0) of the shifted exact operator (the 5x5 cell blocks; numba);
``lu1``, ``lu1s``
    PARDISO (else SuperLU) complex LU of the shifted first-order operator ``A1 - sigma I``,
    in double or single precision. Its size is predicted first by PARDISO's symbolic
    phase, and a configuration whose predicted peak (the process, the factor, the FGMRES
    bases) is above ``--max-gb`` is not built (the run records why).

Reuse: the ``lu1`` built at the first shift then preconditions the exact operator at the
``--reuse-shifts`` (|sigma - sigma_p| <= 0.1, the ``reuse`` rule of
:class:`casflutter.linalg.ShiftedSolver`), forward block only. ``--baseline`` adds the
one-right-hand-side-at-a-time solves of the first measurement (block against one at a time).
Peak memory per configuration: the process high-water mark, reset before each
(``/proc/self/clear_refs``), so it includes the operator and the model already held.

Case: the clean Goland wing on 3D Euler at M 0.5 (cases/goland_euler.yaml; the steady
state is cached in its output folder), shift sigma = i k at the flutter frequency's
reduced frequency of the doublet lattice (k = omega b / U = 0.30).

Usage: python benchmarks/krylov_block.py [--levels tiny coarse] [--preconditioners ilu0 lu1s lu1]
       [--max-gb 10] [--baseline] [--out PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scipy.sparse as sp

from casflutter import api
from casflutter.case import load_case
from casflutter.krylov import DEFAULT_RTOL, KrylovCounter, KrylovSolver, build_preconditioner
from casflutter.linalg import has_pardiso, pardiso_analysis
from procmem import meminfo_gb, reset_peak, status_gb  # benchmarks/procmem.py

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "goland_euler.yaml"
SHIFTS = (0.30j,)
REUSE_SHIFTS = (-0.01 + 0.30j, 0.40j)


def _residual(a, X, B):
    return float(np.max(np.linalg.norm(B - a @ X, axis=0) / np.linalg.norm(B, axis=0)))


def _solve(a, prec, rhs, block, trans="N"):
    cnt = KrylovCounter()
    solver = KrylovSolver(a, prec, counter=cnt, block=block)
    t0 = time.perf_counter()
    X = solver.solve(rhs, trans=trans)
    wall = time.perf_counter() - t0
    op = a if trans == "N" else a.T
    return X, {"wall_s": wall, "iterations": cnt.iterations,
               "iterations_per_rhs": cnt.iterations / rhs.shape[1],
               "wall_per_iteration_ms": 1e3 * wall / max(cnt.iterations, 1),
               "true_residual": _residual(op, X, rhs)}


def _one_preconditioner(name, a, a1, rhs, left, block, max_gb, series_term, baseline):
    """Set-up, forward, transposed and series-term solves with one preconditioner."""
    out = {"preconditioner": name}
    if name in ("lu1", "lu1s") and has_pardiso():
        t0 = time.perf_counter()
        out["analysis"] = pardiso_analysis(a1, single=name == "lu1s")
        out["analysis"]["wall_s"] = time.perf_counter() - t0
        # what the process would hold: now + the factor + the FGMRES bases (V and Z of
        # restart + 1 complex vectors per column of the block)
        bases = 2 * 61 * a.shape[0] * block * 16 / 1e9
        total = status_gb("VmRSS") + out["analysis"]["memory_gb"] + bases
        out["predicted_peak_gb"] = total
        available = meminfo_gb("MemAvailable")
        out["available_gb"] = available
        if total > max_gb or total - status_gb("VmRSS") > available:
            out["skipped"] = (f"predicted peak {total:.1f} GB (factor "
                              f"{out['analysis']['memory_gb']:.1f} GB by PARDISO's analysis, "
                              f"bases {bases:.1f} GB) > --max-gb {max_gb} or more than the "
                              f"{available:.1f} GB available")
            return out, None, None
    reset_peak()
    rss0 = status_gb("VmRSS")
    t0 = time.perf_counter()
    prec = build_preconditioner(name, a1 if name.startswith("lu1") else a)
    out["setup_s"] = time.perf_counter() - t0
    out["nnz_factor"] = int(prec.nnz_factor)
    out["factor_gb"] = getattr(prec, "nbytes", 0) / 1e9
    mem = getattr(getattr(prec, "_f", None), "memory_bytes", None)
    if mem is not None:
        out["pardiso_memory_gb"] = mem / 1e9
    X, out["forward"] = _solve(a, prec, rhs, block)
    Y, out["transposed"] = _solve(a, prec, left, block, "T")
    if series_term:
        _, out["series_term_2"] = _solve(a, prec, X, block)
    if baseline:
        X1, out["forward_one_at_a_time"] = _solve(a, prec, rhs, 1)
        out["forward_one_at_a_time"]["solution_difference"] = float(
            np.linalg.norm(X1 - X) / np.linalg.norm(X))
    out["peak_memory_gb"] = status_gb("VmHWM")
    out["peak_increase_gb"] = out["peak_memory_gb"] - rss0
    return out, prec, (X, Y)


def _level(level: str, args) -> dict:
    case = load_case(CASE)
    c = dataclasses.replace(case, aero=dataclasses.replace(case.aero, level=level))
    t0 = time.perf_counter()
    model = api.build_model(c)
    t_build = time.perf_counter() - t0
    system, basis = model.system, model.basis
    ops = system.operators
    phi_if = np.asarray(system.transfer @ basis.phi)
    rhs = np.hstack([ops.B0 @ phi_if, ops.B1 @ phi_if]).astype(complex)
    left = np.asarray(ops.C.T @ phi_if).astype(complex)
    n = ops.A_ff.shape[0]
    eye = sp.identity(n, format="csr")
    A, A1 = sp.csr_matrix(ops.A_ff), sp.csr_matrix(ops.A_ff_approx)
    row = {"level": level, "cells": int(model.aero.fv.n_cells), "unknowns": int(n),
           "nnz_A": int(A.nnz), "nnz_A1": int(A1.nnz), "build_model_s": t_build,
           "right_hand_sides": int(rhs.shape[1]), "transposed": int(left.shape[1]),
           "block": args.block, "rtol": DEFAULT_RTOL, "shifts": [], "reuse": []}
    kept = None
    for si, sigma in enumerate(args.shifts):
        a = (A.astype(complex) - sigma * eye).tocsr()
        a1 = (A1.astype(complex) - sigma * eye).tocsr()
        entry = {"sigma": [sigma.real, sigma.imag], "by_preconditioner": []}
        solutions = {}
        for name in args.preconditioners:
            out, prec, sol = _one_preconditioner(name, a, a1, rhs, left, args.block,
                                                 args.max_gb, args.series_term, args.baseline)
            entry["by_preconditioner"].append(out)
            print(json.dumps({"level": level, "sigma": str(sigma), **out}, default=float),
                  flush=True)
            if sol is not None:
                solutions[name] = sol
            if name.startswith("lu1") and si == 0 and prec is not None:
                kept = prec
            del prec
        if len(solutions) >= 2:
            (Xa, Ya), *rest = solutions.values()
            entry["solution_difference"] = float(max(max(
                np.linalg.norm(Xa - Xb) / np.linalg.norm(Xa),
                np.linalg.norm(Ya - Yb) / np.linalg.norm(Ya)) for Xb, Yb in rest))
        row["shifts"].append(entry)
    if kept is not None:
        sigma_p = args.shifts[0]
        for sigma in args.reuse_shifts:
            a = (A.astype(complex) - sigma * eye).tocsr()
            _, out = _solve(a, kept, rhs, args.block)
            out.update(sigma=[sigma.real, sigma.imag], built_at=[sigma_p.real, sigma_p.imag],
                       distance=abs(sigma - sigma_p))
            row["reuse"].append(out)
            print(json.dumps({"level": level, "reuse": out}, default=float), flush=True)
    return row


def _complex(text: str) -> complex:
    return complex(text.replace(" ", ""))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["tiny"], choices=("tiny", "coarse"))
    ap.add_argument("--preconditioners", nargs="+", default=["ilu0", "lu1s", "lu1"],
                    choices=("ilu0", "lu1", "lu1s"))
    ap.add_argument("--shifts", nargs="+", type=_complex, default=list(SHIFTS))
    ap.add_argument("--reuse-shifts", nargs="*", type=_complex, default=list(REUSE_SHIFTS))
    ap.add_argument("--block", type=int, default=8)
    ap.add_argument("--max-gb", type=float, default=10.0,
                    help="skip an lu1/lu1s configuration whose predicted peak (process, "
                         "factor by PARDISO's analysis, FGMRES bases) is above this (GB)")
    ap.add_argument("--no-series-term", dest="series_term", action="store_false",
                    help="skip the R^2 B block")
    ap.add_argument("--baseline", action="store_true",
                    help="also the forward block one right-hand side at a time")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "krylov_block.json"))
    args = ap.parse_args(argv)
    if args.block < 2:
        ap.error("--block: must be >= 2")
    rows = [_level(lv, args) for lv in args.levels]
    record = {"benchmark": "krylov_block", "case": str(CASE.relative_to(ROOT)),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "load_average": os.getloadavg()},
              "levels": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1, default=float))
    print(f"{'level':7s} {'shift':>8s} {'prec':5s} {'setup s':>8s} {'fwd its/rhs':>11s} "
          f"{'fwd s':>7s} {'T its/rhs':>9s} {'T s':>6s} {'R2 its/rhs':>10s} {'R2 s':>7s} "
          f"{'peak GB':>7s}")
    for r in rows:
        for s in r["shifts"]:
            for p in s["by_preconditioner"]:
                if "skipped" in p:
                    print(f"{r['level']:7s} {complex(*s['sigma'])!s:>8s} {p['preconditioner']:5s}"
                          f" skipped: {p['skipped']}")
                    continue
                r2 = p.get("series_term_2", {})
                print(f"{r['level']:7s} {complex(*s['sigma'])!s:>8s} {p['preconditioner']:5s} "
                      f"{p['setup_s']:8.1f} {p['forward']['iterations_per_rhs']:11.1f} "
                      f"{p['forward']['wall_s']:7.1f} "
                      f"{p['transposed']['iterations_per_rhs']:9.1f} "
                      f"{p['transposed']['wall_s']:6.1f} "
                      f"{r2.get('iterations_per_rhs', float('nan')):10.1f} "
                      f"{r2.get('wall_s', float('nan')):7.1f} {p['peak_memory_gb']:7.2f}")
        for u in r["reuse"]:
            print(f"{r['level']:7s} lu1 built at {complex(*u['built_at'])} used at "
                  f"{complex(*u['sigma'])}: {u['iterations_per_rhs']:.1f} its/rhs, "
                  f"{u['wall_s']:.1f} s")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
