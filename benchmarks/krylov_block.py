"""Block FGMRES against one-at-a-time FGMRES on the 3D Euler resolvent's right-hand sides.

The projected resolvent of the stability analysis needs ``(A_ff - sigma I)^-1 [B0 Phi, B1
Phi]``: 2m right-hand sides at one shift (m = 4 modes: 8), then m transposed ones for the
derivative. The baseline solves them one after the other (FGMRES, block ILU(0) of the
shifted exact operator, rtol 1e-10: what the Krylov resolvent did before); the block
solver iterates them together (:func:`casflutter.krylov.fgmres_block`), so each step reads
the operator and the ILU factor once for all columns. Same preconditioner, same
tolerance, same answers (checked); wall time, iterations and the per-column cost.

Case: the clean Goland wing on 3D Euler at M 0.5 (cases/goland_euler.yaml; the steady
state is cached in its output folder), shift sigma = i k at the flutter frequency's
reduced frequency of the doublet lattice (k = omega b / U = 0.30), and a second shift
with damping.

Usage: python benchmarks/krylov_block.py [--levels tiny coarse] [--out PATH]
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

from casflutter import api
from casflutter.case import load_case
from casflutter.krylov import DEFAULT_RTOL, KrylovCounter, KrylovSolver, build_preconditioner

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "goland_euler.yaml"
SHIFTS = (0.30j, -0.01 + 0.30j)


def _level(level: str, block: int) -> dict:
    case = load_case(CASE)
    c = dataclasses.replace(case, aero=dataclasses.replace(case.aero, level=level))
    model = api.build_model(c)
    aero, system, basis = model.aero, model.system, model.basis
    steady = aero.steady(model.flight)
    ops = aero.operators(steady)
    phi_if = np.asarray(system.transfer @ basis.phi)
    rhs = np.hstack([ops.B0 @ phi_if, ops.B1 @ phi_if]).astype(complex)
    left = np.asarray(ops.C.T @ phi_if).astype(complex)
    n = ops.A_ff.shape[0]
    row = {"level": level, "cells": int(aero.fv.n_cells), "unknowns": int(n),
           "right_hand_sides": int(rhs.shape[1]), "transposed": int(left.shape[1]),
           "block": block, "rtol": DEFAULT_RTOL, "shifts": []}
    for sigma in SHIFTS:
        a = (ops.A_ff.astype(complex) - sigma * sp.identity(n, format="csc")).tocsc()
        t0 = time.perf_counter()
        prec = build_preconditioner("ilu0", a)
        t_prec = time.perf_counter() - t0
        out = {"sigma": [sigma.real, sigma.imag], "ilu0_s": t_prec}
        results = {}
        for name, width in (("one_at_a_time", 1), ("block", block)):
            cnt = KrylovCounter()
            solver = KrylovSolver(a, prec, counter=cnt, block=width)
            t0 = time.perf_counter()
            X = solver.solve(rhs)
            t_n = time.perf_counter() - t0
            t0 = time.perf_counter()
            Y = solver.solve(left, trans="T")
            t_t = time.perf_counter() - t0
            results[name] = (X, Y)
            out[name] = {"wall_s": t_n + t_t, "wall_forward_s": t_n, "wall_transposed_s": t_t,
                         "iterations": cnt.iterations, "matvecs": cnt.matvecs,
                         "wall_per_iteration_ms": 1e3 * (t_n + t_t) / max(cnt.iterations, 1)}
        (X1, Y1), (Xb, Yb) = results["one_at_a_time"], results["block"]
        out["solution_difference"] = float(max(
            np.linalg.norm(Xb - X1) / np.linalg.norm(X1),
            np.linalg.norm(Yb - Y1) / np.linalg.norm(Y1)))
        out["ratio_block_over_baseline"] = out["block"]["wall_s"] / out["one_at_a_time"]["wall_s"]
        row["shifts"].append(out)
        print(json.dumps(out, default=float), flush=True)
    row["peak_memory_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["tiny"], choices=("tiny", "coarse"))
    ap.add_argument("--block", type=int, default=8)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "krylov_block.json"))
    args = ap.parse_args(argv)
    if args.block < 2:
        ap.error("--block: must be >= 2")
    rows = [_level(lv, args.block) for lv in args.levels]
    record = {"benchmark": "krylov_block", "case": str(CASE.relative_to(ROOT)),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "load_average": os.getloadavg()},
              "levels": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1, default=float))
    print(f"{'level':8s} {'shift':>16s} {'baseline s':>11s} {'block s':>9s} {'ratio':>6s} "
          f"{'its (base/block)':>17s}")
    for r in rows:
        for s in r["shifts"]:
            print(f"{r['level']:8s} {complex(*s['sigma'])!s:>16s} "
                  f"{s['one_at_a_time']['wall_s']:11.1f} {s['block']['wall_s']:9.1f} "
                  f"{s['ratio_block_over_baseline']:6.2f} "
                  f"{s['one_at_a_time']['iterations']:8d}/{s['block']['iterations']:<8d}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
