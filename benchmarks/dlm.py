"""Doublet-lattice aerodynamics on the clean Goland wing: cost, fit accuracy, convergence.

Measured (``cases/goland_dlm.yaml``: 6 beam modes, rho = 1.02 kg/m^3, speed sweep):

(a) cost of the frequency-domain aerodynamics: Q(k) on the interface for the case's 10
    reduced frequencies (k = 0 is the VLM) on the 10 x 40 lattice with its root-plane
    image (planar: two 400 x 400 influence matrices per k) and, for comparison, without
    the image (one); then the Roger fit (4 lags): wall times and the fit error per k;
(b) the DLM flutter point: the tracked sweep, one direct Hopf solve from the tracked
    crossing (the issue's target: <= 2 s), and the p-k cross-check on the tabulated DLM
    Q(k) with its refinement at k_F: speeds, frequencies, their difference;
(c) convergence of the flutter speed with the lattice (chordwise x spanwise) and with the
    number of lags (refits of the 10 x 40 table, no new AICs).

``python benchmarks/dlm.py`` (~3-5 min on 2 cores), ``--quick`` (a 4 x 12 lattice, a few
seconds, for the smoke test). Writes ``benchmarks/out/dlm.json`` (``--out`` to change).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from casflutter.api import build_model, track_case  # noqa: E402
from casflutter.aero.dlm import DoubletLattice  # noqa: E402
from casflutter.aero.rfa import default_lags, fit_roger  # noqa: E402
from casflutter.case import parse_case, read_case_mapping  # noqa: E402
from casflutter.stability.flutter import solve_flutter, start_from_track  # noqa: E402
from casflutter.stability.pk import pk_model  # noqa: E402

CASE = ROOT / "cases" / "goland_dlm.yaml"


def _case(chordwise, spanwise, lags=4):
    data = read_case_mapping(CASE)
    data["aero"].update({"chordwise": chordwise, "spanwise": spanwise, "lags": lags})
    return parse_case(data, str(CASE))


def aic_cost(chordwise, spanwise, symmetry, k):
    d = DoubletLattice(semispan=6.096, root_chord=1.8288, x_ref=0.33, chordwise=chordwise,
                       spanwise=spanwise, symmetry=symmetry, reduced_frequencies=tuple(k))
    t0 = time.perf_counter()
    Q = d.frequency_response(k)
    t_q = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = fit_roger(k, Q, default_lags(max(k), 4))
    t_fit = time.perf_counter() - t0
    n = chordwise * spanwise
    return {"chordwise": chordwise, "spanwise": spanwise, "symmetry": symmetry,
            "panels": n, "kernel_entries": len(d._grids()) * n * n,
            "n_k": len(k), "q_wall": t_q, "fit_wall": t_fit, "total_wall": t_q + t_fit,
            "fit_errors": fit.errors.tolist(), "fit_max_error": fit.max_error}, Q


def flutter_point(model):
    t0 = time.perf_counter()
    tr = track_case(model)
    t_track = time.perf_counter() - t0
    onsets = [c for c in tr.crossings if c.kind == "onset"]
    if not onsets:
        return {"success": False, "message": "no onset in the sweep", "track_wall": t_track}
    crossing = onsets[0]
    v0, p0, j, k = start_from_track(tr, crossing)
    flight_k = model.flight.with_parameter(tr.parameter, v0)
    lam0 = tr.eigenvalues[k, j] * model.system.ref_length / flight_k.speed
    residual = model.residual("2")
    t0 = time.perf_counter()
    fp = solve_flutter(residual, model.flight, "speed", v0, lam0, p0, mode=crossing.mode - 1)
    t_hopf_first = time.perf_counter() - t0     # includes the CasADi construction
    t0 = time.perf_counter()
    fp = solve_flutter(residual, model.flight, "speed", v0, lam0, p0, mode=crossing.mode - 1)
    t_hopf = time.perf_counter() - t0
    t0 = time.perf_counter()
    pk = pk_model(model.aero, model.basis, model.system.transfer, model.flight, tr.values)
    t_pk = time.perf_counter() - t0
    return {"success": bool(fp.success and pk.success), "hopf_speed": fp.value,
            "hopf_frequency": fp.frequency, "hopf_wall_first": t_hopf_first,
            "hopf_wall": t_hopf, "track_wall": t_track, "pk_speed": pk.speed,
            "pk_frequency": pk.frequency, "pk_wall": t_pk, "pk_evaluations": pk.evaluations,
            "speed_rel_diff": fp.value / pk.speed - 1.0,
            "frequency_rel_diff": fp.frequency / pk.frequency - 1.0}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "dlm.json"))
    args = parser.parse_args(argv)
    t_start = time.perf_counter()
    base = (4, 12) if args.quick else (10, 40)
    grids = [(4, 12)] if args.quick else [(4, 12), (6, 20), (8, 30), (10, 40), (12, 50)]
    lag_counts = (2, 4) if args.quick else (2, 3, 4, 6, 8)
    record = {"benchmark": "dlm", "case": str(CASE.relative_to(ROOT)), "quick": args.quick,
              "environment": {"python": platform.python_version(),
                              "machine": platform.machine(), "cpus": os.cpu_count(),
                              "load_average": os.getloadavg()}}
    k = np.asarray(build_k(base))
    rows = []
    for symmetry in ("symmetric", "none"):
        row, _ = aic_cost(*base, symmetry, k)
        rows.append(row)
        print(f"Q(k) {base[0]}x{base[1]} {'no image' if symmetry == 'none' else 'with its image'} "
              f"({row['panels']} panels, {row['kernel_entries']} kernel entries, "
              f"{row['n_k']} k): {row['q_wall']:.2f} s, "
              f"fit {row['fit_wall']:.3f} s, max fit error {row['fit_max_error']:.2e}")
    record["aic_cost"] = rows

    model = build_model(_case(*base))
    point = flutter_point(model)
    record["flutter"] = {"grid": list(base), **point}
    print(f"flutter {base[0]}x{base[1]}: Hopf {point['hopf_speed']:.3f} m/s "
          f"{point['hopf_frequency']:.3f} rad/s ({point['hopf_wall']:.2f} s; first call "
          f"{point['hopf_wall_first']:.2f} s), p-k {point['pk_speed']:.3f} m/s "
          f"({point['pk_wall']:.1f} s), difference {point['speed_rel_diff']:+.3%}")

    lags = []
    for n in lag_counts:
        aero = dataclasses.replace(model.aero, lags=n)
        aero._cache["Q"].update(model.aero._cache["Q"])      # same AICs: refit only
        res = flutter_point(_rebuilt(dataclasses.replace(model, aero=aero)))
        err = aero.fit(0.0).max_error
        lags.append({"lags": n, "fit_max_error": err, **res})
        print(f"  lags {n}: fit error {err:.2e}, Hopf {res.get('hopf_speed', 0):.3f}"
              f" m/s, p-k {res.get('pk_speed', 0):.3f} m/s")
    record["lag_convergence"] = lags

    conv = []
    for grid in grids:
        t0 = time.perf_counter()
        m = build_model(_case(*grid))
        t_build = time.perf_counter() - t0
        res = point if tuple(grid) == tuple(base) else flutter_point(m)
        conv.append({"grid": list(grid), "build_wall": t_build,
                     "fit_max_error": m.aero.fit(0.0).max_error, **res})
        print(f"  grid {grid[0]}x{grid[1]}: build {t_build:.1f} s, Hopf "
              f"{res.get('hopf_speed', 0):.3f} m/s {res.get('hopf_frequency', 0):.3f} rad/s, "
              f"p-k {res.get('pk_speed', 0):.3f} m/s")
    record["panel_convergence"] = conv
    record["total_wall"] = time.perf_counter() - t_start
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    return record


def build_k(grid):
    from casflutter.aero.dlm import reduced_frequency_grid

    spec = _case(*grid).aero
    return reduced_frequency_grid(spec.k_max, spec.frequencies)


def _rebuilt(model):
    """The model with its coupled system rebuilt on the (re)fitted operators."""
    from casflutter.stability.system import CoupledSystem

    ops = model.aero.operators(model.aero.steady(model.flight))
    model.system = CoupledSystem(ops, model.structural.transfer(ops.interface))
    return model


if __name__ == "__main__":
    main()
