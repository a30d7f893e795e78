"""PTC steady solves with strong shocks: the CFL law and positivity cap of ``solve_steady``
against the previous ones, from the same start, in one run.

Cases: NACA 0012, M 0.8, alpha 1.25 deg (the AGARD case of docs/validation.md) and NACA
64A010, M 0.9, alpha 0 (the Isogai section at the end of its Mach sweep). Each row solves
one level from the converged solution of the next coarser level (injected, as
``solve_steady_sequenced`` does; the coarser chain is solved once, with the default law,
and not timed), to |R|/|R0| <= 1e-10 with R0 the level's free-stream residual, twice:

- ``baseline``: ``cfl_law="ser", cap="relative", max_change=0.3`` (the law before this
  benchmark: per-step residual ratio, |dP|/P <= 0.3);
- ``default``: the current defaults (``cfl_law="best", cap="log", max_change=0.5``).

Recorded per run: steps, exact-Jacobian steps, rejected steps, steps scaled by the
positivity cap, wall time, CL, CD, the CFL and relative residual histories.

Usage: python benchmarks/ptc.py [--rows naca0012:fine naca0012:xfine naca64a010:fine]
       python benchmarks/ptc.py --quick          # coarse levels, seconds
Writes benchmarks/out/ptc.json (after every run, so a stopped run keeps its rows).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from casflutter.aero.euler import EulerFV, make_ogrid, solve_steady
from casflutter.aero.euler.grid import LEVELS
from casflutter.aero.euler.steady import prolong_nested

CASES = {"naca0012": (0.8, 1.25), "naca64a010": (0.9, 0.0)}
LAWS = {"baseline": dict(cfl_law="ser", cap="relative", max_change=0.3), "default": {}}
DEFAULT_ROWS = ["naca0012:medium", "naca0012:fine", "naca64a010:medium", "naca0012:xfine",
                "naca64a010:fine"]


def _start(airfoil, level, cache):
    """(fv, w0, r0): the level and the injected converged state of the level below."""
    mach, alpha = CASES[airfoil]
    names = list(LEVELS)
    lo = names.index("coarse")
    chain = names[lo:names.index(level)] if names.index(level) > lo else []
    prev = None
    for lv in chain:
        key = (airfoil, lv)
        if key not in cache:
            fv = EulerFV(make_ogrid(airfoil, lv))
            w0 = r0 = None
            if prev is not None:
                w0 = prolong_nested(prev[1], prev[0], fv)
                r0 = float(np.linalg.norm(fv.residual(fv.uniform_state(mach, alpha), mach,
                                                      alpha)))
            r = solve_steady(fv, mach, alpha, w0=w0, r0=r0, maxiter=400, on_failure="raise")
            cache[key] = (fv, r.w)
        prev = cache[key]
    fv = EulerFV(make_ogrid(airfoil, level))
    r0 = float(np.linalg.norm(fv.residual(fv.uniform_state(mach, alpha), mach, alpha)))
    w0 = None if prev is None else prolong_nested(prev[1], prev[0], fv)
    return fv, w0, r0


def run(rows, out_path, maxiter=300):
    record = {"meta": {"laws": LAWS, "cases": CASES, "rtol": 1e-10, "maxiter": maxiter,
                       "python": platform.python_version(), "machine": platform.machine(),
                       "cpu_count": os.cpu_count()}, "rows": []}
    cache = {}
    for spec in rows:
        airfoil, level = spec.split(":")
        mach, alpha = CASES[airfoil]
        fv, w0, r0 = _start(airfoil, level, cache)
        row = {"airfoil": airfoil, "mach": mach, "alpha_deg": alpha, "level": level,
               "cells": fv.n_cells, "unknowns": fv.n, "from": "free stream" if w0 is None
               else "next coarser level", "runs": {}}
        for name, kw in LAWS.items():
            load = os.getloadavg()[0]
            r = solve_steady(fv, mach, alpha, w0=w0, r0=r0, maxiter=maxiter, **kw)
            row["runs"][name] = {
                "converged": r.success, "steps": r.n_steps, "exact": r.n_exact,
                "rejected": r.n_rejected, "capped": int(sum(c < 1 for c in r.cap_history)),
                "wall_s": r.wall_time, "load_average_1min": load, "cl": r.cl, "cd": r.cd,
                "relative_residual": r.relative_residual, "timings": r.timings,
                "cfl_history": list(r.cfl_history),
                "residual_history_rel": [h / r0 for h in r.residual_history]}
            print(f"{airfoil} {level} {name}: {r.summary()}", flush=True)
        b, d = row["runs"]["baseline"], row["runs"]["default"]
        row["step_ratio"] = d["steps"] / b["steps"]
        row["wall_ratio"] = d["wall_s"] / b["wall_s"]
        row["dcl"] = abs(d["cl"] - b["cl"])
        row["dcd"] = abs(d["cd"] - b["cd"])
        record["rows"].append(row)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text(json.dumps(record, indent=1))
    return record


def table(record) -> str:
    lines = ["| case | level | cells | baseline steps (rej, capped) | s | default steps (rej, "
             "capped) | s | step ratio | wall ratio | abs dCL / dCD |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in record["rows"]:
        b, d = row["runs"]["baseline"], row["runs"]["default"]
        lines.append(
            f"| {row['airfoil']} M {row['mach']} | {row['level']} | {row['cells']} | "
            f"{b['steps']} ({b['rejected']}, {b['capped']}) | {b['wall_s']:.0f} | "
            f"{d['steps']} ({d['rejected']}, {d['capped']}) | {d['wall_s']:.0f} | "
            f"{row['step_ratio']:.2f} | {row['wall_ratio']:.2f} | "
            f"{row['dcl']:.1e} / {row['dcd']:.1e} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", nargs="+", default=None, help="airfoil:level (default: all)")
    ap.add_argument("--quick", action="store_true", help="coarse levels only")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parent / "out" / "ptc.json")
    args = ap.parse_args(argv)
    rows = args.rows or (["naca0012:coarse", "naca64a010:coarse"] if args.quick
                         else DEFAULT_ROWS)
    t0 = time.perf_counter()
    record = run(rows, args.out)
    record["meta"]["total_wall_s"] = time.perf_counter() - t0
    args.out.write_text(json.dumps(record, indent=1))
    print(table(record))


if __name__ == "__main__":
    main()
