"""Isogai case A flutter boundary: flutter speed index and frequency ratio versus Mach.

For each Mach number: the steady Euler state about the NACA 64A010, its linearised
operators, a coarse tracking of the two modes in speed (to find the damped start next to
the change of sign), then the direct Hopf solve. Strip theory with Prandtl–Glauert is
computed beside it (the low-Mach bridge). Writes a table (markdown + CSV + JSON), the
boundary figure and the tracking figures at one Mach to ``studies/out/isogai/``.

    python studies/isogai_flutter_boundary.py [--level coarse] [--machs 0.6 0.7 ...]
        [--track-method series|exact] [--series-tol 1e-6] [--track-level coarse]
        [--no-axis-check]

Each row also records where its time went: the model (steady Euler solve and operators),
the track and the Hopf solve (wall s and LU counts), the eigs axis check and the strip
model, with the load average of the shared machine.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter import plotting  # noqa: E402
from casflutter.api import build_model  # noqa: E402
from casflutter.case import load_case  # noqa: E402
from casflutter.errors import ConvergenceError  # noqa: E402
from casflutter.results import format_number  # noqa: E402
from casflutter.stability.eigen import solve_eigen  # noqa: E402
from casflutter.stability.flutter import solve_flutter, start_from_track  # noqa: E402
from casflutter.stability.tracking import track  # noqa: E402

MACHS = (0.6, 0.7, 0.75, 0.8, 0.825, 0.85, 0.875, 0.9)
#: per-Mach timings written to the table (s, LU counts)
TIMING_KEYS = ("model_s", "track_s", "track_lu", "hopf_s", "hopf_lu", "axis_check_s",
               "strip_s")


def flutter_at(model, index_values, method="series", timings=None, track_model=None,
               series_tol=None):
    """Track (``method``), then Hopf; returns (V_f, omega_f/omega_alpha, FlutterPoint,
    Track). ``timings`` (a dict) receives the wall time and LU count of both phases.

    With ``track_model`` (the same case on a coarser grid) the track runs there, and its
    damped eigenpair next to the onset is re-solved on ``model`` (Newton on exact
    residuals from that start, one LU) to start the Hopf solve: the modal eigenvector does
    not depend on the grid and the eigenvalue moves by ~1 % between levels."""
    structural = model.structural
    scale = structural.semichord * structural.omega_alpha * np.sqrt(structural.mu)
    tracker = model if track_model is None else track_model
    counters = {id(m.system.resolvent.counter): m.system.resolvent.counter
                for m in (model, tracker)}.values()
    lus = lambda: sum(c.snapshot()[0] for c in counters)
    timings = {} if timings is None else timings
    t0, lu0 = time.perf_counter(), lus()
    tracked = track(tracker.system, tracker.basis, tracker.flight, "speed",
                    scale * index_values, method=method, series_tol=series_tol)
    t1, lu1 = time.perf_counter(), lus()
    timings.update(track_s=t1 - t0, track_lu=lu1 - lu0)
    onsets = [c for c in tracked.crossings if c.kind == "onset"]
    if not onsets:
        return np.nan, np.nan, None, tracked
    crossing = onsets[0]
    mu0, p0, j, k = start_from_track(tracked, crossing)
    lam0 = tracked.eigenvalues[k, j] * model.system.ref_length / mu0
    if track_model is not None:
        b = model.basis
        blocks = model.system.blocks(b.omega, b.phi, b.damping,
                                     model.flight.with_parameter("speed", mu0))
        start = solve_eigen(model.system, blocks, lam0, p0, method="lagged")
        if start.success:
            lam0, p0 = start.eigenvalue, start.eigenvector
    point = solve_flutter(model.residual("2"), model.flight, "speed", mu0, lam0, p0,
                          mode=crossing.mode - 1)
    timings.update(hopf_s=time.perf_counter() - t1, hopf_lu=lus() - lu1)
    if not point.success:
        return np.nan, np.nan, point, tracked
    return point.value / scale, point.frequency / structural.omega_alpha, point, tracked


def axis_check(model, point):
    """|Re| of the assembled Jacobian's eigenvalue nearest i kappa (sparse shift-invert).

    The shifted matrix is factored by the project's default backend (PARDISO when
    installed) and handed to ARPACK as OPinv: eigs' own SuperLU took ~10x longer on the
    medium grid (docs/validation.md), and the check does not depend on who factors."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from casflutter.linalg import factorize

    flight = model.flight.with_parameter("speed", point.value)
    b, system = model.basis, model.system
    full = system.full_sparse(system.blocks(b.omega, b.phi, b.damping, flight)).astype(complex)
    kappa = point.frequency * system.ref_length / point.value
    shifted = (full - 1j * kappa * sp.identity(full.shape[0], format="csc")).tocsc()
    lu = factorize(shifted, "auto")
    op = spla.LinearOperator(full.shape, matvec=lambda v: lu.solve(np.asarray(v, complex), "N"),
                             dtype=complex)
    lam = spla.eigs(full, k=1, sigma=1j * kappa, OPinv=op, return_eigenvectors=False)[0]
    return abs(lam.real), abs(lam.imag - kappa)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "cases" / "isogai_a.yaml"))
    parser.add_argument("--level", default=None, help="grid level (default: the case's)")
    parser.add_argument("--machs", type=float, nargs="+", default=list(MACHS))
    parser.add_argument("--track-mach", type=float, default=0.85)
    parser.add_argument("--track-method", default="series", choices=("series", "exact"),
                        help="speed track before each Hopf solve: the modal series (exact "
                             "residual at the ends and the crossing) or exact Newton (one "
                             "LU per iterate)")
    parser.add_argument("--series-tol", type=float, default=None,
                        help="series truncation target of a series track between its exact "
                             "checkpoints (default: the tracking tolerance)")
    parser.add_argument("--track-level", default=None,
                        help="grid level of the track (default: the analysis level); the "
                             "Hopf solve on the analysis level starts from its onset")
    parser.add_argument("--no-axis-check", action="store_true",
                        help="skip the eigs check of the Hopf eigenvalue on the full matrix")
    parser.add_argument("--out", default=str(ROOT / "studies" / "out" / "isogai"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    case = load_case(args.case)
    if args.level:
        case = dataclasses.replace(case, aero=dataclasses.replace(case.aero, level=args.level))
    strip_case = dataclasses.replace(case, aero=_strip_spec(case))
    index_values = np.linspace(0.2, 3.0, 15)
    rows = []
    t_all = time.perf_counter()
    for mach in args.machs:
        t0 = time.perf_counter()
        at_mach = dataclasses.replace(case, flight=dataclasses.replace(case.flight, mach=mach))
        row = {"mach": mach, "V_f": np.nan, "omega_ratio": np.nan, "V_f_strip_PG": np.nan,
               "omega_ratio_strip_PG": np.nan, "axis_re": np.nan, "axis_im": np.nan,
               "converged": False, "message": "", "n_fluid": 0, "wall_s": 0.0}
        timings = {}
        try:
            model = build_model(at_mach)
        except ConvergenceError as exc:      # e.g. the steady state: record it, go on
            model, row["message"] = None, str(exc)
        track_model = None
        if model is not None and args.track_level and args.track_level != case.aero.level:
            track_model = build_model(dataclasses.replace(at_mach, aero=dataclasses.replace(
                at_mach.aero, level=args.track_level)))
        timings["model_s"] = time.perf_counter() - t0   # steady Euler solve(s) + operators
        if model is not None:
            vf, wf, point, tracked = flutter_at(model, index_values, args.track_method,
                                                timings, track_model, args.series_tol)
            row.update(V_f=vf, omega_ratio=wf, converged=bool(point and point.success),
                       n_fluid=model.system.operators.n_fluid,
                       message="" if point is None else point.message)
            if point is None:
                row["message"] = "no onset in the speed sweep"
            if point is not None and point.success and not args.no_axis_check:
                t_axis = time.perf_counter()
                row["axis_re"], row["axis_im"] = axis_check(model, point)
                timings["axis_check_s"] = time.perf_counter() - t_axis
            if abs(mach - args.track_mach) < 1e-9:
                for name, fig in (("damping_frequency", plotting.damping_frequency(tracked)),
                                  ("root_locus", plotting.root_locus(tracked))):
                    fig.savefig(out / f"isogai_track_M{mach:g}_{name}.png", dpi=120)
        t_strip = time.perf_counter()
        strip_model = build_model(dataclasses.replace(
            strip_case, flight=dataclasses.replace(strip_case.flight, mach=mach)))
        row["V_f_strip_PG"], row["omega_ratio_strip_PG"], _, _ = flutter_at(strip_model,
                                                                            index_values)
        timings["strip_s"] = time.perf_counter() - t_strip
        row["wall_s"] = time.perf_counter() - t0
        row.update({key: timings.get(key, np.nan) for key in TIMING_KEYS})
        row["load_average"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
        rows.append(row)
        # written after every point, so a long fine-grid run leaves its results behind
        _write(out, rows, case, time.perf_counter() - t_all)
        status = "" if row["converged"] else f" FAILED: {row['message']}"
        print(f"M = {mach:.3f}: V_f = {format_number(row['V_f'], '.4f')}, omega/omega_alpha = "
              f"{format_number(row['omega_ratio'], '.4f')} (strip+PG "
              f"{format_number(row['V_f_strip_PG'], '.4f')}); "
              f"{row['wall_s']:.1f} s{status}", file=sys.stderr)
    _write(out, rows, case, time.perf_counter() - t_all)
    return rows


def _strip_spec(case):
    from casflutter.case import StripSpec

    return StripSpec(strips=1, compressibility="prandtl_glauert")


def _write(out, rows, case, wall):
    import matplotlib.pyplot as plt

    with (out / "isogai_boundary.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "isogai_boundary.json").write_text(json.dumps(rows, indent=1))
    machs = np.array([r["mach"] for r in rows])
    fig, (ax_v, ax_w) = plt.subplots(1, 2, figsize=(10, 4))
    ax_v.plot(machs, [r["V_f"] for r in rows], "o-", label=f"Euler ({case.aero.level})")
    ax_v.plot(machs, [r["V_f_strip_PG"] for r in rows], "s--", label="strip + Prandtl-Glauert")
    ax_w.plot(machs, [r["omega_ratio"] for r in rows], "o-")
    ax_w.plot(machs, [r["omega_ratio_strip_PG"] for r in rows], "s--")
    ax_v.set(xlabel="Mach", ylabel="flutter speed index V_f = U/(b w_a sqrt(mu))")
    ax_w.set(xlabel="Mach", ylabel="flutter frequency / omega_alpha")
    for ax in (ax_v, ax_w):
        ax.grid(alpha=0.3)
    ax_v.legend()
    fig.tight_layout()
    fig.savefig(out / "isogai_boundary.png", dpi=120)
    plt.close(fig)
    lines = [f"# Isogai case A flutter boundary ({case.aero.airfoil}, grid {case.aero.level})",
             "", "| Mach | V_f (Euler) | omega_f/omega_alpha | V_f (strip + PG) | "
             "|Re lam| full Jacobian | wall s | steady + operators s | track s (LU) | "
             "Hopf s (LU) | load | note |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mach']:.3f} | {format_number(r['V_f'], '.4f')} | "
                     f"{format_number(r['omega_ratio'], '.4f')} | "
                     f"{format_number(r['V_f_strip_PG'], '.4f')} | "
                     f"{format_number(r['axis_re'], '.1e')} | {r['wall_s']:.1f} | "
                     f"{r['model_s']:.1f} | {r['track_s']:.1f} ({r['track_lu']}) | "
                     f"{r['hopf_s']:.1f} ({r['hopf_lu']}) | {r['load_average']} | "
                     f"{'' if r['converged'] else r['message']} |")
    best = min(rows, key=lambda r: r["V_f"] if np.isfinite(r["V_f"]) else np.inf)
    lines += ["", f"Minimum of V_f (transonic dip): {format_number(best['V_f'], '.4f')} at "
                  f"M = {best['mach']:.3f}.",
              f"Total wall time {wall:.0f} s."]
    (out / "isogai_boundary.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
