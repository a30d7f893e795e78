"""Where does the NACA 0012 M 0.8 drag excess come from: the entropy fix or the trailing edge?

Our CD at M 0.8, alpha 1.25 deg is 5-7 % above the quoted ~0.022 on every level
(docs/validation.md). Two suspects, varied one at a time on the nested O-grid family:

- the acoustic entropy-fix width ``SchemeOptions.entropy_fix`` (Harten delta / a) in
  {0.1 (default), 0.05, 0.02} on the default closed trailing edge;
- the trailing-edge closure ``make_ogrid(te_closure=...)`` in {"closed" (default),
  "open", "linear"} at the default entropy fix.

Per configuration and level (grid-sequenced from coarse, |R|/|R0| <= 1e-10): CL, CD, CM,
the upper- and lower-surface shock positions (last supersonic wall cell, interpolated to
M = 1), the entropy error s = (p/p_inf) / (rho/rho_inf)^gamma - 1 on the wall ahead of the
shocks (spurious: the flow there is isentropic) and next to the trailing edge, and the
entropy-flux drag through grid circles at ~1.5, 5 and 20 chords (Oswatitsch, first order:
D_s = p_inf / ((gamma-1) U_inf) * closed integral of rho u.n ln(1 + s) dl, which is the
pressure drag when all of it is entropy drag), and, as a third
candidate, the limiter's epsilon^2. The same grids at
M 0.5, alpha 0 give the spurious drag of each configuration, where the acoustic fix is
inactive (no sonic point) and only the trailing edge and the leading edge can act.

Usage: python studies/naca0012_drag_sources.py [--levels coarse medium fine]
Writes studies/out/naca0012_drag_sources.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from casflutter.aero.euler import EulerFV, make_ogrid
from casflutter.aero.euler.flux import SchemeOptions
from casflutter.aero.euler.fv import cons_to_prim
from casflutter.aero.euler.steady import solve_steady_sequenced

OUT = Path(__file__).resolve().parent / "out"
GAMMA = 1.4
ENTROPY_RADII = (1.5, 5.0, 20.0)

# (label, entropy_fix, te_closure, limiter_eps2); the first is the default scheme and grid.
# The last two vary a third candidate, the van Albada epsilon^2 (1e-6 by default): it sets
# how hard the limiter clips smooth extrema such as the leading-edge stagnation point,
# where the spurious entropy of an Euler solution is made
CONFIGS = [("default (fix 0.1, closed TE)", 0.1, "closed", 1e-6),
           ("fix 0.05", 0.05, "closed", 1e-6),
           ("fix 0.02", 0.02, "closed", 1e-6),
           ("open TE", 0.1, "open", 1e-6),
           ("linear TE", 0.1, "linear", 1e-6),
           ("limiter eps2 1e-4", 0.1, "closed", 1e-4),
           ("limiter eps2 1e-3", 0.1, "closed", 1e-3)]


def entropy_error(w):
    P = cons_to_prim(np.asarray(w).reshape(-1, 4), GAMMA)
    return GAMMA * P[:, 3] / P[:, 0] ** GAMMA - 1.0


def diagnostics(fv: EulerFV, w, mach: float) -> dict:
    """Shock positions, wall entropy error and entropy-flux drag of a converged state."""
    ni, ncj = fv.ni, fv.ncj
    w = np.asarray(w).reshape(ncj, ni, 4)
    P = cons_to_prim(w, GAMMA)
    s = GAMMA * P[..., 3] / P[..., 0] ** GAMMA - 1.0
    X = fv.X0
    xc = 0.25 * (X[:, :-1, 0] + np.roll(X[:, :-1, 0], -1, 0) + X[:, 1:, 0]
                 + np.roll(X[:, 1:, 0], -1, 0)).T                      # (ncj, ni)
    mach_loc = np.hypot(P[..., 1], P[..., 2]) / np.sqrt(GAMMA * P[..., 3] / P[..., 0])
    x0, m0, s0 = xc[0], mach_loc[0], s[0]
    lower = np.arange(ni) < ni // 2            # cells i < ni/2 on the lower surface
    out = {}
    for side, m in (("upper", ~lower), ("lower", lower)):
        order = np.argsort(x0[m])
        xs, ms, ss = x0[m][order], m0[m][order], s0[m][order]
        sup = np.nonzero(ms > 1.0)[0]
        if sup.size:
            k = sup[-1]
            xk = xs[k] + (ms[k] - 1.0) / (ms[k] - ms[k + 1]) * (xs[k + 1] - xs[k])
            out[f"shock_x_{side}"] = float(xk)
            ahead = (xs > 0.02) & (xs < min(0.9 * xk, 0.4))
        else:
            out[f"shock_x_{side}"] = None
            ahead = (xs > 0.02) & (xs < 0.4)
        out[f"s_wall_ahead_{side}"] = float(np.abs(ss[ahead]).max())
        out[f"s_wall_te_{side}"] = float(ss[xs > 0.95].mean())
        out[f"max_mach_{side}"] = float(ms.max())
    out["s_wall_nose_max"] = float(np.abs(s0[x0 < 0.02]).max())
    # entropy-flux drag through the j-lines whose mean radius is closest to 1.5, 5, 20 c
    r = np.hypot(X[:, :, 0] - 0.5, X[:, :, 1]).mean(0)
    Sj = fv.face_vectors(X, ncj)[fv.n_ifaces:].reshape(ni, ncj + 1, 2)      # outward
    for rad in ENTROPY_RADII:
        j = min(max(int(np.argmin(np.abs(r - rad))), 1), ncj - 1)
        wa = 0.5 * (w[j - 1] + w[j])
        Pa = cons_to_prim(wa, GAMMA)
        sa = GAMMA * Pa[:, 3] / Pa[:, 0] ** GAMMA - 1.0
        flux = wa[:, 1] * Sj[:, j, 0] + wa[:, 2] * Sj[:, j, 1]
        d_s = (1.0 / GAMMA) / (GAMMA - 1.0) * float(np.sum(flux * np.log1p(sa)))
        # D = (T_inf / U_inf) * integral rho u (s - s_inf); U_inf = M (a_inf = 1)
        out[f"cd_entropy_r{rad:g}"] = d_s / mach / (0.5 * mach**2)
    return out


def run(levels, configs, mach=0.8, alpha=1.25, subsonic=True, solver=None):
    solver = solver or {}
    rows = []
    for label, fix, te, eps2 in configs:
        opts = SchemeOptions(entropy_fix=fix, limiter_eps2=eps2)
        fvs = [EulerFV(make_ogrid("naca0012", lv, te_closure=te), opts) for lv in levels]
        t0 = time.perf_counter()
        res = solve_steady_sequenced(fvs, mach, alpha, maxiter=300, **solver)
        t_tr = time.perf_counter() - t0
        sub = (solve_steady_sequenced(fvs, 0.5, 0.0, maxiter=300, **solver)
               if subsonic else [None] * len(levels))
        for lv, fv, r, rs in zip(levels, fvs, res, sub):
            row = {"config": label, "entropy_fix": fix, "te_closure": te,
                   "limiter_eps2": eps2, "level": lv,
                   "cells": fv.n_cells, "converged": r.success, "steps": r.n_steps,
                   "cl": r.cl, "cd": r.cd, "cm": r.cm,
                   "cd_m05": None if rs is None else rs.cd,
                   "converged_m05": None if rs is None else rs.success}
            row.update(diagnostics(fv, r.w, mach))
            rows.append(row)
        print(f"{label}: {t_tr:.0f} s  "
              + "  ".join(f"{x['level']} CD {x['cd']:.5f}" for x in rows[-len(levels):]),
              flush=True)
    return rows


def table(rows) -> str:
    head = ("| configuration | level | CL | CD | CD M 0.5 (spurious) | shock x upper / lower "
            "| max wall M upper | \\|s\\| wall ahead of shock, upper / lower | s wall nose "
            "| s wall TE upper / lower | CD entropy flux, r ~ 1.5 / 5 / 20 |")
    lines = [head, "|" + "---|" * 11]
    for x in rows:
        sl = x["shock_x_lower"]
        lines.append(
            f"| {x['config']} | {x['level']} | {x['cl']:.5f} | {x['cd']:.5f} | "
            + ("-" if x["cd_m05"] is None else f"{x['cd_m05']:.5f}") + " | "
            f"{x['shock_x_upper']:.4f} / " + ("-" if sl is None else f"{sl:.4f}") + " | "
            f"{x['max_mach_upper']:.3f} | {x['s_wall_ahead_upper']:.1e} / "
            f"{x['s_wall_ahead_lower']:.1e} | {x['s_wall_nose_max']:.1e} | "
            f"{x['s_wall_te_upper']:.1e} / {x['s_wall_te_lower']:.1e} | "
            + " / ".join(f"{x[f'cd_entropy_r{rad:g}']:.5f}" for rad in ENTROPY_RADII) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["coarse", "medium"])
    ap.add_argument("--configs", nargs="+", type=int, default=None,
                    help="indices into CONFIGS (default all)")
    ap.add_argument("--no-subsonic", action="store_true")
    ap.add_argument("--tag", default="", help="suffix of the output file names")
    args = ap.parse_args(argv)
    configs = CONFIGS if args.configs is None else [CONFIGS[k] for k in args.configs]
    t0 = time.perf_counter()
    rows = run(args.levels, configs, subsonic=not args.no_subsonic)
    OUT.mkdir(parents=True, exist_ok=True)
    stem = OUT / f"naca0012_drag_sources{args.tag}"
    meta = {"levels": args.levels, "mach": 0.8, "alpha_deg": 1.25, "rtol": 1e-10,
            "wall_s": time.perf_counter() - t0, "load_average": os.getloadavg()}
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    md = ["# NACA 0012 M 0.8, alpha 1.25 deg: drag vs entropy fix and trailing-edge closure",
          "", f"`python studies/naca0012_drag_sources.py --levels {' '.join(args.levels)}`"
          f" ({meta['wall_s']:.0f} s)", "", table(rows), ""]
    stem.with_suffix(".md").write_text("\n".join(md))
    print(table(rows))


if __name__ == "__main__":
    main()
