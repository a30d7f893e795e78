"""ONERA M6 wing, M 0.8395, alpha 3.06 deg (run 2308): steady Euler against the experiment.

The experiment: V. Schmitt and F. Charpin, "Pressure Distributions on the ONERA-M6-Wing at
Transonic Mach Numbers", AGARD AR-138 (1979), test 2308, as tabulated in the NASA
Turbulence Modeling Resource repository (cases/data/onera_m6/README.md). The wing is built
from the ONERA D section given there normal to the 40.18 % chord line, cut streamwise here
(:func:`streamwise_section`). Steady states on the "tiny" and "coarse" wing levels, Cp at
the seven stations, CL and CD, and the upper-surface shock positions; writes
``studies/out/onera_m6_cp.png`` and ``studies/out/onera_m6.md``.

    python studies/onera_m6.py [--levels tiny coarse]
    python studies/onera_m6.py --prepare-data <TMR repo git dir>   # rebuild the data files
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter.aero.euler.surface import pressure_coefficient, station_cuts  # noqa: E402
from casflutter.aero.euler.wing import EulerWing  # noqa: E402
from casflutter.aero.euler.wing_grid import read_section  # noqa: E402

DATA = ROOT / "cases" / "data" / "onera_m6"
OUT = ROOT / "studies" / "out"
SECTION_FILE = DATA / "onera_d_streamwise.dat"
EXPERIMENT_FILE = DATA / "case_2308_cp.dat"

# Planform (m, deg): Schmitt & Charpin (AGARD AR-138), as quoted by the NASA TMR ONERA M6
# page and NASA's NPARC validation archive (second-hand).
SEMISPAN, ROOT_CHORD, TAPER, SWEEP_LE = 1.1963, 0.8059, 0.562, 30.0
MACH, ALPHA = 0.8395, 3.06
# Span stations y/b of the seven tap rows (zone titles "eta=..." of the TMR file
# Onerawingnumerics_val/SA/CFL3D_OM6_A3p06_CP.dat; the experiment file numbers them 1-7).
ETAS = (0.20, 0.44, 0.65, 0.80, 0.90, 0.96, 0.99)
# Chord fraction of the line the ONERA D section is defined normal to (profile file header).
GENERATOR_FRACTION = 0.4018


# --------------------------------------------------------------------------- geometry
def streamwise_section(xi, zeta, *, semispan=SEMISPAN, root_chord=ROOT_CHORD, taper=TAPER,
                       sweep_le_deg=SWEEP_LE, generator=GENERATOR_FRACTION):
    """Streamwise section (x/c, z/c) of a straight-tapered wing built from one profile
    ``(xi, zeta)`` (unit normal chord) placed in the planes normal to its ``generator``
    chord line, scaled by the local normal chord.

    Each normal plane's chord runs between the straight leading and trailing edges; the
    locus of the ``generator`` fraction on those chords is a straight line whose sweep
    fixes the planes' direction (a fixed point, solved by iteration). A profile point at
    ``xi`` of the plane whose leading edge is at span ``y_A`` lies at
    ``y = y_A - xi c_n sin L``; solving that for the plane through a given streamwise cut
    gives the streamwise point. The wing is conical (straight edges), so every streamwise
    cut is the same section in its own chord; it is evaluated at mid span.
    Returns ``(x, z)`` arrays and the generator sweep (deg).
    """
    xi, zeta = np.asarray(xi, float), np.asarray(zeta, float)
    t_le = np.tan(np.radians(sweep_le_deg))
    t_te = (semispan * t_le + (taper - 1.0) * root_chord) / semispan
    lam = np.arctan(t_le)
    for _ in range(100):
        c, s = np.cos(lam), np.sin(lam)
        dcn = (t_te - t_le) / (c + s * t_te)           # d(normal chord)/d(y_A)
        new = np.arctan((t_le + generator * dcn * c) / (1.0 - generator * dcn * s))
        if abs(new - lam) < 1e-15:
            break
        lam = new
    c, s = np.cos(lam), np.sin(lam)
    cn0 = root_chord / (c + s * t_te)
    dcn = (t_te - t_le) / (c + s * t_te)
    y0 = 0.5 * semispan
    y_a = (y0 + xi * cn0 * s) / (1.0 - xi * dcn * s)
    cn = cn0 + dcn * y_a
    x = y_a * t_le + xi * cn * c
    z = zeta * cn
    chord = root_chord * (1.0 - (1.0 - taper) * y0 / semispan)
    return (x - y0 * t_le) / chord, z / chord, float(np.degrees(lam))


# --------------------------------------------------------------------------- data
def _tmr_file(repo, name):
    return subprocess.run(["git", "-C", str(repo), "show", f"HEAD:Onerawingnumerics_val/{name}"],
                          check=True, capture_output=True, text=True).stdout


def prepare_data(repo) -> None:
    """Rewrite the TMR files as plain number tables in ``cases/data/onera_m6``."""
    prof = np.array([[float(v) for v in ln.split()] for ln in
                     _tmr_file(repo, "profile_ONERA-D.dat").splitlines()[3:] if ln.strip()])
    head = ("ONERA D section, normal to the 40.18 % chord line, unit normal chord:\n"
            "Onerawingnumerics_val/profile_ONERA-D.dat of the NASA TMR repository (CC0),\n"
            "numbers unchanged. Columns: x z (points from the trailing edge over the lower\n"
            "surface to the leading edge and back over the upper).")
    np.savetxt(DATA / "onera_d_normal.dat", prof, fmt="%.7f", header=head, comments="# ")
    x, z, lam = streamwise_section(prof[:, 0], prof[:, 1])
    head = (f"ONERA D streamwise section of the ONERA M6 wing (unit streamwise chord), cut from\n"
            f"onera_d_normal.dat by studies/onera_m6.py:streamwise_section (planes normal to\n"
            f"the 40.18 % chord line, sweep {lam:.4f} deg; b = {SEMISPAN} m, c_root = "
            f"{ROOT_CHORD} m,\ntaper {TAPER}, LE sweep {SWEEP_LE} deg). Max t/c "
            f"{z.max() - z.min():.5f}. Columns: x/c z/c")
    np.savetxt(SECTION_FILE, np.c_[x, z], fmt="%.7f", header=head, comments="# ")
    rows = []
    for ln in _tmr_file(repo, "case_2308.dat").splitlines():
        parts = ln.split()
        if parts and parts[0][0] in "0123456789-.":
            rows.append([float(v) for v in parts])
    rows = np.array(rows)
    head = ("ONERA M6 run 2308 (M 0.8395, alpha 3.06 deg, Re 11.72e6): measured surface\n"
            "pressure coefficients, Schmitt & Charpin, AGARD AR-138 (1979), from\n"
            "Onerawingnumerics_val/case_2308.dat of the NASA TMR repository (CC0), numbers\n"
            "unchanged. Sections 1-7 are y/b = " + ", ".join(f"{e:.2f}" for e in ETAS) +
            ".\nColumns: section tap x/c z/c cp")
    np.savetxt(EXPERIMENT_FILE, rows, fmt=["%d", "%d", "%.5f", "%.5f", "%.5f"], header=head,
               comments="# ")


def read_experiment(path=EXPERIMENT_FILE) -> dict:
    """``{eta: (x_upper, cp_upper, x_lower, cp_lower)}`` from the experiment table, each
    surface sorted in x/c (upper: z/c > 0 or the leading-edge tap at z/c >= 0)."""
    d = np.loadtxt(path, comments="#")
    out = {}
    for k, eta in enumerate(ETAS, start=1):
        s = d[d[:, 0] == k]
        up, lo = s[s[:, 3] >= 0], s[s[:, 3] < 0]
        up, lo = up[np.argsort(up[:, 2])], lo[np.argsort(lo[:, 2])]
        out[eta] = (up[:, 2], up[:, 4], lo[:, 2], lo[:, 4])
    return out


# --------------------------------------------------------------------------- analysis
PLANFORM_AREA = SEMISPAN * ROOT_CHORD * (1.0 + TAPER) / 2.0      # m^2, half wing
# A shock: a local maximum of the upper-surface dCp/d(x/c) above SHOCK_SLOPE, searched
# between SHOCK_FROM (ahead of it the leading-edge expansion dominates) and SHOCK_TO (aft
# of it the recompression onto the closed trailing edge), two shocks at least SHOCK_GAP
# apart (the experiment's taps are 4-5 % chord apart there). The weak recompressions of
# slope 2-3 just behind the suction peak (experiment at y/b 0.80, 0.90) are below the
# threshold.
SHOCK_SLOPE, SHOCK_GAP, SHOCK_FROM, SHOCK_TO = 3.0, 0.1, 0.05, 0.95


def shocks(x, cp):
    """Upper-surface shock positions (x/c of the steepest Cp rises, strongest first) by the
    rule above; ``x`` sorted from the leading edge. Returns a list of (x/c, dCp/dx)."""
    x, cp = np.asarray(x, float), np.asarray(cp, float)
    xm, g = 0.5 * (x[1:] + x[:-1]), np.diff(cp) / np.diff(x)
    keep = (xm > SHOCK_FROM) & (xm < SHOCK_TO)
    xm, g = xm[keep], g[keep]
    peak = np.r_[g[0] > g[1], (g[1:-1] >= g[:-2]) & (g[1:-1] >= g[2:]), g[-1] > g[-2]]
    cand = sorted(((float(a), float(b)) for a, b, p in zip(xm, g, peak) if p and b > SHOCK_SLOPE),
                  key=lambda t: -t[1])
    out = []
    for a, b in cand:
        if all(abs(a - o[0]) >= SHOCK_GAP for o in out):
            out.append((a, b))
    return out


def cp_difference(cut, exp_station):
    """RMS and max |Cp_ours - Cp_exp| at the taps (ours interpolated linearly in x/c to the
    tap positions inside our first and last face centres), both surfaces together."""
    xu, cu, xl, cl = exp_station
    d = []
    for x, c, xo, co in ((xu, cu, cut.x_upper, cut.cp_upper), (xl, cl, cut.x_lower,
                                                                cut.cp_lower)):
        inside = (x >= xo[0]) & (x <= xo[-1])
        d.append(np.interp(x[inside], xo, co) - c[inside])
    d = np.concatenate(d)
    return float(np.sqrt(np.mean(d**2))), float(np.abs(d).max())


def solve_level(level, cache):
    """Steady state on ``level``: ``(wing, SteadyState, seconds)``."""
    t0 = time.perf_counter()
    wing = EulerWing(SEMISPAN, ROOT_CHORD, 0.25, section=read_section(SECTION_FILE),
                     taper=TAPER, sweep_le_deg=SWEEP_LE, alpha_deg=ALPHA, level=level,
                     backend="krylov", cache_dir=cache)
    st = wing.steady(MACH)
    return wing, st, time.perf_counter() - t0


def level_record(wing, st, seconds, exp):
    """CL, CD (on the planform area), cuts, shocks, Cp differences of one level."""
    fv = wing.fv
    # the solver's reference area is half the projected wall including the tip cap
    scale = fv.reference_area * ROOT_CHORD**2 / PLANFORM_AREA
    cuts = station_cuts(fv, st.w0, MACH, ALPHA, ETAS)
    hist = np.asarray(st.residual_history)
    return {"level": wing.grid.name, "cells": int(fv.n_cells), "converged": bool(st.converged),
            "residual_drop": float(hist[-1] / hist[0]), "steps": st.info["n_steps"],
            "seconds": seconds, "solver_seconds": st.info.get("wall_time"),
            "timings": st.info.get("timings"),
            "cl": st.info["cl"] * scale, "cd": st.info["cd"] * scale, "cuts": cuts,
            "shocks": {c.eta: shocks(c.x_upper, c.cp_upper) for c in cuts},
            "cp_rms_max": {c.eta: cp_difference(c, exp[c.eta]) for c in cuts}}


def upper_surface(wing, st):
    """Face-centre x, y (m) of the upper wing wall and face Cp (nic/2, k_tip), for a
    planform map."""
    fv = wing.fv
    nic, k_tip = fv.cell_shape[0], wing.grid.k_tip
    cp = pressure_coefficient(fv, st.w0, MACH, ALPHA)
    i, _, k = np.unravel_index(fv.body_faces - fv._face_offset[1], fv._face_shape(1), order="F")
    table = np.full((nic, k_tip), np.nan)
    wing_faces = k < k_tip
    table[i[wing_faces], k[wing_faces]] = cp[wing_faces]
    X = wing.grid.nodes[: nic // 2 + 1, 0, : k_tip + 1] * ROOT_CHORD
    Xc = 0.25 * (X[1:, 1:] + X[:-1, 1:] + X[1:, :-1] + X[:-1, :-1])
    return Xc[..., 0], Xc[..., 1], table[: nic // 2]


def plot(records, exp, surf, path):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5))
    styles = {0: ("tab:blue", ":"), 1: ("tab:red", "-")}
    for ax, eta in zip(axes.flat, ETAS):
        xu, cu, xl, cl = exp[eta]
        ax.plot(xu, -cu, "ko", ms=3.5, mfc="none", label="experiment (upper)")
        ax.plot(xl, -cl, "ks", ms=3, mfc="none", label="experiment (lower)")
        for n, rec in enumerate(records):
            c = next(c for c in rec["cuts"] if c.eta == eta)
            col, ls = styles[min(n, 1) if len(records) > 1 else 1]
            lab = f"Euler {rec['cells']} cells"
            ax.plot(c.x_upper, -c.cp_upper, color=col, ls=ls, lw=1.3, label=lab)
            ax.plot(c.x_lower, -c.cp_lower, color=col, ls=ls, lw=0.9)
        ax.set_title(f"y/b = {eta:.2f}")
        ax.set_xlim(0, 1)
        ax.set_ylim(-1.0, 1.6)
        ax.grid(alpha=0.3)
        ax.set_xlabel("x/c")
        ax.set_ylabel("-Cp")
    axes.flat[0].legend(fontsize=7, loc="lower right")
    ax = axes.flat[7]
    Xn, Yn, C = surf
    m = ax.contourf(Yn, Xn, C, levels=np.linspace(-1.4, 0.4, 19), cmap="turbo_r",
                    extend="both")
    ax.contour(Yn, Xn, C, levels=np.linspace(-1.4, 0.4, 19), colors="k", linewidths=0.3)
    for eta in ETAS:
        ax.axvline(eta * SEMISPAN, color="w", lw=0.6, ls="--")
    ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("x (m)")
    ax.set_title("upper-surface Cp (finest level)")
    fig.colorbar(m, ax=ax, shrink=0.8, label="Cp")
    fig.suptitle(f"ONERA M6, M {MACH}, alpha {ALPHA} deg: inviscid Euler vs experiment "
                 f"(run 2308, AGARD AR-138)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt_shocks(sh):
    if not sh:
        return "none"
    top = sh[0][0]
    return ", ".join(f"**{x:.3f}**" if x == top else f"{x:.3f}" for x, _ in sorted(sh))


def summary_markdown(records, exp_shocks) -> str:
    lines = [f"# ONERA M6, M {MACH}, alpha {ALPHA} deg (run 2308): steady Euler vs experiment",
             "",
             "Experiment: Schmitt & Charpin, AGARD AR-138 (1979), test 2308, via the NASA TMR",
             "repository (cases/data/onera_m6/README.md). Inviscid Euler (Roe/MUSCL, van",
             "Albada) on the O-H wing grids; CL and CD on the planform area "
             f"{PLANFORM_AREA:.4f} m^2 (half wing).", "",
             "| grid | cells | converged (|R|/|R0|) | PTC steps per level "
             "| steady solve, this level (s) | CL | CD |",
             "|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(f"| {r['level']} | {r['cells']} | {r['converged']} "
                     f"({r['residual_drop']:.1e}) | {r['steps']} | {r['solver_seconds']:.0f} "
                     f"| {r['cl']:.4f} | {r['cd']:.4f} |")
    lines += ["", "Upper-surface shocks (x/c of the steepest Cp rises with dCp/d(x/c) > "
              f"{SHOCK_SLOPE:g}, between {SHOCK_FROM:g} c and {SHOCK_TO:g} c, >= {SHOCK_GAP:g} c "
              "apart; the steepest in bold):", "",
              "| y/b | experiment | " + " | ".join(r["level"] for r in records) + " |",
              "|---|---|" + "---|" * len(records)]
    for eta in ETAS:
        lines.append(f"| {eta:.2f} | {_fmt_shocks(exp_shocks[eta])} | "
                     + " | ".join(_fmt_shocks(r["shocks"][eta]) for r in records) + " |")
    lines += ["", "Cp difference ours - experiment at the taps (RMS / max over both surfaces):",
              "", "| y/b | " + " | ".join(r["level"] for r in records) + " |",
              "|---|" + "---|" * len(records)]
    for eta in ETAS:
        lines.append(f"| {eta:.2f} | " + " | ".join(
            "{:.3f} / {:.3f}".format(*r["cp_rms_max"][eta]) for r in records) + " |")
    lines += ["", "Figure: onera_m6_cp.png (-Cp up; the eighth panel is the upper-surface Cp of",
              "the finest level over the planform, stations dashed).", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["tiny", "coarse"])
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--prepare-data", metavar="TMR_GIT_DIR")
    args = ap.parse_args(argv)
    if args.prepare_data:
        prepare_data(args.prepare_data)
        return None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    exp = read_experiment()
    exp_shocks = {eta: shocks(v[0], v[1]) for eta, v in exp.items()}
    records, last = [], None
    for level in args.levels:
        wing, st, sec = solve_level(level, out / "cache_onera_m6")
        records.append(level_record(wing, st, sec, exp))
        last = (wing, st)
    plot(records, exp, upper_surface(*last), out / "onera_m6_cp.png")
    (out / "onera_m6.md").write_text(summary_markdown(records, exp_shocks))
    js = [{k: v for k, v in r.items() if k != "cuts"} for r in records]
    (out / "onera_m6.json").write_text(json.dumps({"records": js, "experiment_shocks": exp_shocks},
                                                  indent=1, default=str))
    return records


if __name__ == "__main__":
    main()
