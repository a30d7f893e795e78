"""Cost of a route-1+2+3 sample: first order in the equilibrium against the exact route.

Problem: the transport wing (``cases/transport_wing.yaml``: wing box, SC(2)-0714, M 0.85,
alpha 1 deg, its weight at 1 g) on 3D Euler at ``--altitude`` (6 km), mode 1; grid
``--cells`` (default the micro grid of the tests, 16 x 6 around and out, 4 + 1 + 2
spanwise) or ``--level tiny``. Uncertain: rho, E, G (the case's, normal, CoV 2.5 %).

Setup (once, reported): the jig-shape mean (routes 1, 1+2) and the route-1+2+3 mean (static
equilibrium + exact eigen-solution about it), and the equilibrium's first-order share of
d lam/d theta for the three parameters two ways in the same run -- ``adjoint`` (one
forward and one adjoint solve on the mean factorisation; the project's) and the baseline
``relinearised`` (the Schur matrices of the re-linearised operators, one complex LU each).

Per sample (seeded design of the three parameters), wall time, LUs and solves:

``route 1+2 interface``      modes at theta, the mean's interface series (no LU)
``route 1+2+3 first order``  route 1+2 about the mean equilibrium on its interface basis +
                             the equilibrium's share (resolvent "series" of route 3)
``route 1+2 exact``          exact resolvent, an LU per Newton step
``route 1+2+3 exact``        equilibrium re-solved (warm) and re-linearised, exact eigen

The first-order route's target (issue 11): a sample costs no more than 2x a route-1+2
sample. Its difference from the exact route 3 is reported per sample.

Run ``python benchmarks/route3.py`` (micro, 4 samples, ~2 min), ``--level tiny`` (hours:
the exact samples), ``--samples N``. Writes ``benchmarks/out/route3.json`` (``--out``).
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

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter import linalg  # noqa: E402
from casflutter.api import build_model, euler_wing  # noqa: E402
from casflutter.case import load_case  # noqa: E402
from casflutter.errors import CaseError  # noqa: E402
from casflutter.flight import ALTITUDE_RANGE_KM  # noqa: E402
from casflutter.stability import equilibrium as E  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.perturbation import context  # noqa: E402
from casflutter.uq.sampling import sample  # noqa: E402

MICRO = (16, 6, 4, 1, 2)
DEFAULT_OUT = ROOT / "benchmarks" / "out" / "route3.json"
METHODS = (("route 1+2 interface", "2", "series"), ("route 1+2+3 first order", "3", "series"),
           ("route 1+2 exact", "2", None), ("route 1+2+3 exact", "3", None))


class Counts:
    """Factorisations and right-hand sides of every ShiftedSolver, the short-lived ones of
    re-linearised operators included (their own counters die with them)."""

    def __init__(self):
        self.lu = self.solves = 0
        factorize, solve = linalg.factorize, linalg.ShiftedSolver.solve

        def counted_factorize(*a, **k):
            self.lu += 1
            return factorize(*a, **k)

        def counted_solve(solver, sigma, rhs, trans="N"):
            self.solves += 1 if np.ndim(rhs) == 1 else np.shape(rhs)[1]
            return solve(solver, sigma, rhs, trans)

        self._saved = factorize, solve
        linalg.factorize = counted_factorize
        linalg.ShiftedSolver.solve = counted_solve

    def close(self):
        linalg.factorize, linalg.ShiftedSolver.solve = self._saved

    def timed(self, fn, *args, **kwargs):
        lu, solves, t0 = self.lu, self.solves, time.perf_counter()
        out = fn(*args, **kwargs)
        return out, {"wall_s": time.perf_counter() - t0, "lu": self.lu - lu,
                     "solves": self.solves - solves}


def relinearised_share(mean3):
    """The baseline share: central difference of the Schur matrices of the operators
    re-linearised along each tangent (an LU per Schur matrix)."""
    eqm, sol = mean3.model, mean3.solution
    eq, system, basis, flight = eqm.equilibrium, eqm.system, mean3.basis, mean3.flight
    blocks = system.blocks(basis.omega, basis.phi, basis.damping, flight)
    y, denom = E._left_right(system, blocks, sol.eigenvalue, sol.eigenvector)
    share = np.zeros(len(eq.names), complex)
    for k in range(len(eq.names)):
        du = eq.d_u_dtheta[:, k]
        if not np.any(du):
            continue
        plus, minus, h = E._operators_along(eqm.aero, eq, eq.d_w_dtheta[:, k], np.asarray(
            system.transfer @ du).ravel(), 1e-5)
        S = []
        for ops in (plus, minus):
            sys_ = E.CoupledSystem(ops, system.transfer, backend=system.backend,
                                   krylov=system.krylov)
            S.append(sys_.schur(sol.eigenvalue, sys_.blocks(basis.omega, basis.phi,
                                                            basis.damping, flight)))
        share[k] = -np.vdot(y, (S[0] - S[1]) @ sol.eigenvector) * h / denom
    return share


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", default=str(ROOT / "cases" / "transport_wing.yaml"))
    parser.add_argument("--cells", type=int, nargs=5, default=list(MICRO))
    parser.add_argument("--level", choices=("tiny", "coarse"), default=None,
                        help="a named grid level instead of --cells")
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--mode", type=int, default=1)
    parser.add_argument("--altitude", type=float, default=6.0, help="km (ISA)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples: must be >= 1, got {args.samples}")
    if args.mode < 1:
        parser.error(f"--mode: must be >= 1 (1-based structural mode), got {args.mode}")
    low, high = ALTITUDE_RANGE_KM
    if not low <= args.altitude <= high:
        parser.error(f"--altitude: must be within {low:g}..{high:g} km (ISA), "
                     f"got {args.altitude:g}")
    if min(args.cells) < 1:
        parser.error(f"--cells: cell counts must be >= 1, got {args.cells}")
    try:
        case = load_case(args.case)
    except CaseError as exc:
        parser.error(f"--case: {exc}")
    modes = getattr(case.structure, "modes", None)
    if modes is not None and args.mode > modes:
        parser.error(f"--mode: {args.mode} is beyond the case's {modes} modes")
    level = args.level or tuple(args.cells)
    counts = Counts()
    try:
        return _run(args, case, level, counts)
    finally:
        counts.close()


def _run(args, case, level, counts) -> dict:
    t_start = time.perf_counter()
    case = dataclasses.replace(case, aero=dataclasses.replace(case.aero, cache_dir=None),
                               flight=dataclasses.replace(case.flight,
                                                          altitude_km=args.altitude))
    model = build_model(case, aero=lambda s: euler_wing(case.aero, s, level=level))
    uset = uncertain_set(case)
    setup = {}
    ctx2, setup["mean jig (routes 1, 1+2)"] = counts.timed(
        context, model, uset, route="2", mode=args.mode)
    ctx3, setup["mean equilibrium (route 1+2+3)"] = counts.timed(
        context, model, uset, route="3", mode=args.mode)
    mean3 = ctx3.mean
    # the mean's LU at lam (dropped by the cache or not) is no part of either share
    mean3.model.system.resolvent.solver.solve(mean3.solution.eigenvalue,
                                              np.ones(mean3.model.system.operators.n_fluid))
    (share, _), setup["share adjoint"] = counts.timed(E.route3_static_share, mean3)
    base, setup["share relinearised (baseline)"] = counts.timed(relinearised_share, mean3)
    setup["share ratio baseline/adjoint"] = (setup["share relinearised (baseline)"]["wall_s"]
                                             / setup["share adjoint"]["wall_s"])
    setup["share max relative difference"] = float(np.max(np.abs(share - base))
                                                   / np.max(np.abs(base)))
    contexts = {label: (ctx2 if r == "2" else ctx3).sharing_mean(resolvent=res)
                for label, r, res in METHODS}
    design = sample(uset, args.samples, method="random", seed=args.seed)
    per = {label: [] for label, _, _ in METHODS}
    values = {label: [] for label, _, _ in METHODS}
    for theta in design:
        for label, _, _ in METHODS:
            out, cost = counts.timed(contexts[label].evaluate, theta)
            per[label].append(cost)
            values[label].append(out[0])
    samples = {}
    for label, _, _ in METHODS:
        c = per[label]
        samples[label] = {"wall_s": float(np.mean([x["wall_s"] for x in c])),
                          "lu": float(np.mean([x["lu"] for x in c])),
                          "solves": float(np.mean([x["solves"] for x in c])),
                          "damping": values[label]}
    wall = {k: v["wall_s"] for k, v in samples.items()}
    exact3 = np.asarray(values["route 1+2+3 exact"])
    record = {
        "benchmark": "route3", "case": Path(args.case).name,
        "grid": list(np.atleast_1d(level).tolist()), "cells": int(model.aero.fv.n_cells),
        "fluid_unknowns": int(model.system.operators.n_fluid), "samples": args.samples,
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "environment": {"python": platform.python_version(), "numpy": np.__version__,
                        "scipy": scipy.__version__, "casadi": ca.__version__,
                        "machine": platform.machine()},
        "setup": setup, "per_sample": samples,
        "ratio first order / route 1+2 interface": wall["route 1+2+3 first order"]
        / wall["route 1+2 interface"],
        "ratio first order / route 1+2 exact": wall["route 1+2+3 first order"]
        / wall["route 1+2 exact"],
        "ratio exact route 3 / route 1+2 exact": wall["route 1+2+3 exact"]
        / wall["route 1+2 exact"],
        "first order minus exact route 3 (max |Re lam|, 1/s)": float(np.max(np.abs(
            np.asarray(values["route 1+2+3 first order"]) - exact3))),
        "route 1+2 minus exact route 3 (max |Re lam|, 1/s)": float(np.max(np.abs(
            np.asarray(values["route 1+2 exact"]) - exact3))),
        "total_wall": time.perf_counter() - t_start}
    print(f"transport wing, {record['cells']} cells ({record['fluid_unknowns']} fluid "
          f"unknowns), {args.samples} samples")
    for k, v in setup.items():
        print(f"  setup {k}: " + (f"{v:.3g}" if isinstance(v, float) else
                                  f"{v['wall_s']:.2f} s, {v['lu']} LU, {v['solves']} solves"))
    for k, v in samples.items():
        print(f"  per sample {k}: {v['wall_s']:.3f} s, {v['lu']:.1f} LU, "
              f"{v['solves']:.0f} solves")
    for k, v in record.items():
        if k.startswith(("ratio", "first order", "route 1+2 minus")):
            print(f"  {k}: {v:.3g}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1))
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
