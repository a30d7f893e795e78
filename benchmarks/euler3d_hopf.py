"""One flutter (Hopf) point of a 3D Euler case on one grid level, timed: the issue-9 target
(<= 20 min on the coarse grid, series precompute included).

Steps: (1) the doublet lattice on the same structure tracks the case's sweep and solves its
Hopf point (seconds), the start; (2) the Euler model is built (steady state, cached in the
case's ``aero.cache_dir``; timed apart: it has its own target); (3) the Euler Hopf point by
``solve_flutter`` (route 2, method "auto": Newton on the modal series of the resolvent,
accepted by the exact residual, each of its linear solves a Krylov solve to 1e-10). Recorded:
wall times, linear solves, FGMRES iterations, preconditioner builds, the exact residual
history, peak memory (the process high-water mark, reset after the build).

Where the doublet lattice has no onset (the store wing at M 0.91), ``--start-from`` takes
the start from an Euler onset on a coarser level instead: the record of
studies/goland_store_euler.py (its ``mean.flutter`` points; the modal eigenvector carries
over, the structure is the same).

Usage: python benchmarks/euler3d_hopf.py [--case cases/goland_store_euler.yaml]
       [--level coarse] [--preconditioner auto|lu1|lu1s|ilu0]
       [--start-from studies/out/goland_store_euler_tiny.json] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from casflutter.api import build_model, flutter_case, track_case  # noqa: E402
from casflutter.case import parse_case, read_case_mapping  # noqa: E402
from casflutter.results import from_jsonable  # noqa: E402
from casflutter.stability.flutter import solve_flutter  # noqa: E402
from procmem import reset_peak, status_gb  # noqa: E402  (benchmarks/procmem.py)

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "goland_store_euler.yaml"
#: the doublet lattice of the start (as studies/goland_euler_low_mach.py)
DLM = {"model": "dlm", "chordwise": 10, "spanwise": 40, "lags": 4, "k_max": 1.3,
       "frequencies": 10}


def _case(path: Path, aero: dict):
    mapping = read_case_mapping(path)
    mapping["aero"] = aero
    return parse_case(mapping, str(path), base_dir=path.parent)


def _recorded_onset(path: Path) -> SimpleNamespace:
    """The highest successful mean flutter onset of a study record (value km, frequency
    rad/s, speed m/s, 1-based mode, modal eigenvector)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:          # bad input: one line, exit 2
        print(f"--start-from: {path}: not a readable JSON record "
              f"({' '.join(str(exc).split())})", file=sys.stderr)
        raise SystemExit(2) from None
    points = [p for p in record.get("mean", {}).get("flutter", []) if p.get("success")]
    if not points:
        raise SystemExit(f"{path}: no mean flutter onset in the record")
    p = max(points, key=lambda q: q["value"])
    level = record.get("header", {}).get("level", "?")
    return SimpleNamespace(value=float(p["value"]), frequency=float(p["frequency"]),
                           speed=float(p["speed"]), mode=int(p["mode"]),
                           eigenvector=from_jsonable(p["eigenvector"]),
                           source=f"{level} grid, {path.name}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(CASE))
    ap.add_argument("--level", default="coarse", choices=("tiny", "coarse", "medium"))
    ap.add_argument("--preconditioner", default="auto",
                    choices=("auto", "lu1", "lu1s", "ilu0"))
    ap.add_argument("--start-from", metavar="RECORD",
                    help="JSON record of an Euler study on a coarser level whose highest "
                         "mean flutter onset is the start (default: the doublet lattice)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "euler3d_hopf.json"))
    args = ap.parse_args(argv)
    path = Path(args.case).resolve()
    record = {"benchmark": "euler3d_hopf", "case": str(path.relative_to(ROOT)),
              "level": args.level, "preconditioner": args.preconditioner,
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version()}}

    t0 = time.perf_counter()
    if args.start_from:
        start = _recorded_onset(Path(args.start_from))
        source = f"Euler, {start.source}"
    else:
        dlm_model = build_model(_case(path, DLM))
        tracked = track_case(dlm_model)
        onsets = [p for p in flutter_case(dlm_model, tracked, route="2", kinds=("onset",))
                  if p.success]
        if not onsets:
            raise SystemExit(f"{path.name}: the doublet lattice has no flutter onset in the "
                             f"sweep (use --start-from)")
        start, source = max(onsets, key=lambda p: p.value), "doublet lattice"
    record["start"] = {"model": source, "altitude_km": start.value,
                       "frequency_rad_s": start.frequency, "speed": start.speed,
                       "mode": start.mode, "wall_s": time.perf_counter() - t0}

    aero = dict(read_case_mapping(path)["aero"], level=args.level,
                preconditioner=args.preconditioner)
    t0 = time.perf_counter()
    model = build_model(_case(path, aero))
    record["build"] = {"wall_s": time.perf_counter() - t0,
                       "cells": int(model.aero.fv.n_cells),
                       "unknowns": int(model.system.operators.n_fluid),
                       "backend": model.system.backend, "krylov": model.system.krylov,
                       "steady": model.steady.info, "peak_memory_gb": status_gb("VmHWM")}
    print(json.dumps(record, default=float), flush=True)

    reset_peak()
    lam0 = 1j * start.frequency * model.system.ref_length / start.speed
    t0 = time.perf_counter()
    point = solve_flutter(model.residual("2"), model.flight, "altitude", start.value, lam0,
                          start.eigenvector, mode=start.mode - 1, sensitivities=False)
    wall = time.perf_counter() - t0
    c = model.system.resolvent.counter
    record["hopf"] = {"converged": point.success, "message": point.message,
                      "method": point.method, "altitude_km": point.value,
                      "frequency_rad_s": point.frequency, "speed": point.speed,
                      "density": point.density, "newton_iterations": point.iterations,
                      "residual_history": list(point.residual_history), "wall_s": wall,
                      "solves": c.solves, "krylov_iterations": c.iterations,
                      "iterations_per_solve": c.iterations / max(c.solves, 1),
                      "matvecs": c.matvecs, "preconditioner_builds": c.preconditioner_builds,
                      "preconditioner_applies": c.preconditioner_applies,
                      "factorizations": c.factorizations,
                      "peak_memory_gb": status_gb("VmHWM")}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1, default=float))
    h = record["hopf"]
    print(f"{path.name} {args.level}: start ({source}) {start.value:.3f} km; Euler "
          f"{'converged' if point.success else 'NOT converged'} {point.value:.3f} km, "
          f"omega {point.frequency:.2f} rad/s, exact residual {h['residual_history'][-1]:.1e}; "
          f"{wall:.0f} s, {h['solves']} solves, {h['krylov_iterations']} FGMRES its "
          f"({h['iterations_per_solve']:.0f}/solve), {h['preconditioner_builds']} "
          f"preconditioner builds, peak {h['peak_memory_gb']:.1f} GB")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
