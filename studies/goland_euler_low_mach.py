"""Clean Goland wing at M 0.5: flutter altitude on 3D Euler against the doublet lattice and
strip theory on the same structure (issue 9, low-Mach 3D check).

At M 0.5 the flow is subsonic and shock-free, so the Euler flutter point should agree with
potential-flow lifting-surface theory (our doublet lattice, Mach-matched) to the Euler
grid's discretisation error, and both should lie on the safe side of strip theory
(Prandtl-Glauert strips ignore the tip loss, so they overstate the aerodynamic coupling).

Steps: (1) the doublet lattice (aero.model dlm) tracks the altitude sweep of
cases/goland_euler.yaml and solves the Hopf point; (2) strip theory the same; (3) the Euler
Hopf point is solved directly from the doublet-lattice point (same structure and modes, so
its eigenvector and frequency are the start) -- no Euler track, which would cost one set
of shifted solves per altitude. ``--symmetry antisymmetric`` runs the antisymmetric
(anti-mirrored) flow of the same clamped wing pair on both the Euler model and the
doublet lattice.

Run ``python studies/goland_euler_low_mach.py [--level tiny|coarse] [--symmetry ...]``;
writes ``studies/out/goland_euler_low_mach_<level>_<symmetry>.json`` and prints a table.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # threaded BLAS: docs/architecture.md §7
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from casflutter.api import build_model, flutter_case, track_case  # noqa: E402
from casflutter.case import parse_case, read_case_mapping  # noqa: E402
from casflutter.stability.flutter import solve_flutter  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "goland_euler.yaml"
DLM = {"model": "dlm", "chordwise": 10, "spanwise": 40, "lags": 4, "k_max": 1.3,
       "frequencies": 10}


def _case(aero: dict):
    mapping = read_case_mapping(CASE)
    mapping["aero"] = aero
    return parse_case(mapping, str(CASE), base_dir=CASE.parent)


def _onset(model):
    tracked = track_case(model)
    points = [p for p in flutter_case(model, tracked, route="2", kinds=("onset",))
              if p.success]
    if not points:
        raise SystemExit(f"{model.case.aero.model}: no flutter onset in the sweep")
    return max(points, key=lambda p: p.value)      # the highest onset altitude


def _row(name, point, wall):
    return {"model": name, "altitude_km": point.value, "speed": point.speed,
            "frequency_rad_s": point.frequency, "density": point.density,
            "converged": point.success, "iterations": point.iterations,
            "residual_history": list(point.residual_history), "wall_s": wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", default="coarse", choices=("tiny", "coarse", "medium"))
    ap.add_argument("--symmetry", default="symmetric", choices=("symmetric", "antisymmetric"))
    ap.add_argument("--out", default=str(ROOT / "studies" / "out"))
    args = ap.parse_args(argv)
    rows = []
    dlm_aero = dict(DLM)
    if args.symmetry == "antisymmetric":
        dlm_aero["symmetry"] = "antisymmetric"
    t0 = time.perf_counter()
    dlm = _onset(build_model(_case(dlm_aero)))
    rows.append(_row(f"doublet lattice ({args.symmetry})", dlm, time.perf_counter() - t0))
    if args.symmetry == "symmetric":
        t0 = time.perf_counter()
        strip = _onset(build_model(_case({"model": "strip", "strips": 20, "compressibility": "prandtl_glauert"})))
        rows.append(_row("strip theory (Prandtl-Glauert)", strip, time.perf_counter() - t0))
    aero = dict(read_case_mapping(CASE)["aero"], level=args.level, symmetry=args.symmetry)
    t0 = time.perf_counter()
    model = build_model(_case(aero))
    t_build = time.perf_counter() - t0
    lam0 = 1j * dlm.frequency * model.system.ref_length / dlm.speed
    t0 = time.perf_counter()
    point = solve_flutter(model.residual("2"), model.flight, "altitude", dlm.value, lam0,
                          dlm.eigenvector, mode=dlm.mode - 1, sensitivities=False)
    row = _row(f"Euler 3D {args.level} ({args.symmetry})", point, time.perf_counter() - t0)
    counter = model.system.resolvent.counter
    row.update(build_s=t_build, cells=int(model.aero.fv.n_cells), method=point.method,
               solves=counter.solves, factorizations=counter.factorizations,
               krylov_iterations=counter.iterations, message=point.message)
    rows.append(row)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"goland_euler_low_mach_{args.level}_{args.symmetry}.json"
    path.write_text(json.dumps({"case": str(CASE.relative_to(ROOT)), "mach": model.flight.mach,
                                "rows": rows}, indent=1, default=float))
    print(f"{'model':40s} {'altitude km':>11s} {'speed m/s':>9s} {'omega rad/s':>11s} "
          f"{'wall s':>8s}")
    for r in rows:
        print(f"{r['model']:40s} {r['altitude_km']:11.3f} {r['speed']:9.2f} "
              f"{r['frequency_rad_s']:11.2f} {r['wall_s']:8.1f}"
              + ("" if r["converged"] else "  NOT converged"))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
