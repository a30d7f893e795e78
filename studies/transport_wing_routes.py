"""Transport wing on 3D Euler at M 0.85, alpha 1 deg: the three routes, route 3 included.

Run ``python studies/transport_wing_routes.py [--level tiny|coarse] [--samples 250]
[--out DIR]`` (cases/transport_wing.yaml: wing-box beam with fuel, systems and engine,
SC(2)-0714 section, its weight at 1 g in the static equilibrium).

1. Mean flutter onset by altitude (jig-shape flow, series track of the 7 modes, Hopf).
2. Static aeroelastic equilibrium vs altitude (tip deflection, tip twist, lift), and the
   flutter mode's damping about it: the exact eigenvalue about the equilibrium re-solved
   at every altitude (symbols) and series tracks about an equilibrium refreshed every few
   altitudes (lines that jump at each refresh), beside the jig-shape track; the route 1+2+3
   flutter altitude (secant on the altitude from the bracket of those exact eigenvalues,
   equilibrium re-solved at each step; none without a change of sign).
3. At the evaluation altitude (2 % on the unstable side of the onset): the sensitivities
   of the flutter-mode damping to rho, E, G by routes 1, 1+2, 1+2+3 (first order; route 3
   through the equilibrium's implicit-function tangent).
4. For E and for rho, one at a time: N-sample Monte Carlo per route on one shared seeded
   design (route 1 by the mean's series; route 1+2 on the interface basis; route 1+2+3
   first order in the equilibrium about that basis, no LU per sample); histograms and
   route correlations; at the mean -+ 2 sigma, the first-order route 1+2+3 against the
   exact one (equilibrium re-solved and re-linearised).
5. Mode variation (frequency, tip leading-edge bending, tip torsion) vs each parameter
   over +-3 sigma, and the static shape (heave and twist along the span) at the
   evaluation altitude.

Where the equilibrium branch followed down from the top of the sweep ends above the
evaluation altitude, route 1+2+3 does not exist there: parts 3-5 then run a second time,
for all three routes, at the lowest altitude on the branch (where the flutter mode may be
damped; the routes' spreads of its damping are still compared there).

Writes JSON, a markdown summary and PNG figures to ``studies/out/transport_wing_<level>*``.
The parts are checkpointed in the JSON: a re-run skips the parts already there.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # threaded BLAS: docs/architecture.md §7
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402

from casflutter.api import (build_model, euler_wing, flutter_case,  # noqa: E402
                            follow_mode, track_case, tracked_start)
from casflutter.case import load_case  # noqa: E402
from casflutter.io.checkpoint import Checkpoint  # noqa: E402
from casflutter.results import from_jsonable, to_jsonable  # noqa: E402
from casflutter.stability.equilibrium import equilibrium_model, solve_equilibrium  # noqa: E402
from casflutter.stability.eigen import initial_guess, solve_eigen  # noqa: E402
from casflutter.stability.routes import get_route  # noqa: E402
from casflutter.stability.tracking import track  # noqa: E402
from casflutter.structure.modes import mode_variation  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.montecarlo import monte_carlo  # noqa: E402
from casflutter.uq.parameters import UncertainSet  # noqa: E402
from casflutter.uq.perturbation import context, perturbation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABEL = {"1": "route 1", "2": "route 1+2", "3": "route 1+2+3"}
ROUTES = ("1", "2", "3")


def single(uset: UncertainSet, name: str) -> UncertainSet:
    return UncertainSet((uset[name],))


def evaluation(ck, model, uset, samples, seed, mode, at_km, suffix, routes):
    """Parts 3-5 at the altitude ``at_km``: the flutter mode's start there, the
    sensitivities and the one-parameter Monte Carlo of its damping per route, the
    first-order route 1+2+3 against the exact one and the static shape (with route 3).
    Checkpoint parts named with ``suffix``; returns them in a namespace."""
    flight = model.flight.with_parameter("altitude", at_km)

    # the jig-shape flutter mode at the altitude, followed alone from the sweep's start
    # (the in-vacuo guess of mode 1 at 1.61 km reaches the mode-2 branch past the
    # bending-torsion veering near 3 km)
    def start_part():
        followed = follow_mode(model, mode, at_km)
        return to_jsonable(tracked_start(model, followed, mode, flight))

    start = tuple(from_jsonable(ck.part("start" + suffix, start_part)))
    model.system.resolvent.solver.clear()

    # the two mean solutions (jig shape: routes 1 and 1+2; the equilibrium: route 1+2+3),
    # each solved once for every part that needs it
    contexts = {}

    def ctx_for(route, us=None, resolvent=None):
        key = "3" if route == "3" else "2"
        if key not in contexts:
            contexts[key] = context(model, uset, route=key, flight=flight, mode=mode,
                                    start=start)
        return contexts[key].sharing_mean(uset=us, route=route, resolvent=resolvent)

    # 3. sensitivities of the damping per route --------------------------------------------
    def sens_part():
        res = {}
        for r in routes:
            p = perturbation(model, uset, quantity="damping", route=r, flight=flight,
                             mode=mode, ctx=ctx_for(r))
            res[r] = {"value": p.value, "gradient": p.gradient.tolist(),
                      "normalised": p.normalised.tolist(), "std": p.std}
        return res

    sens = ck.part("sensitivities" + suffix, sens_part)

    # 4. Monte Carlo per parameter and route -------------------------------------------------
    def mc_part(name):
        def compute():
            us = single(uset, name)
            res = {}
            for r in routes:
                # on the interface basis: the mean's series, no LU per sample; route 1+2+3
                # first order in the equilibrium about it (its share from one forward and
                # one adjoint solve), checked against the exact route in the next part
                resolvent = None if r == "1" else "series"
                mc = monte_carlo(model, us, samples, route=r, quantity="damping",
                                 seed=seed, flight=flight, mode=mode, resolvent=resolvent,
                                 ctx=ctx_for(r, us, resolvent))
                res[r] = {"values": mc.values.tolist(), "theta": mc.theta[:, 0].tolist(),
                          "per_sample_s": mc.per_sample_s, "failed": mc.n_failed,
                          "elapsed_s": mc.elapsed_s}
            return res
        return compute

    mcs = {name: ck.part(f"montecarlo_{name}{suffix}", mc_part(name))
           for name in ("E", "rho")}

    # the first-order route 1+2+3 samples against the exact route (equilibrium re-solved,
    # re-linearised) at the mean +- 2 sigma of each parameter
    def check_part(name):
        def compute():
            us = single(uset, name)
            theta = us.mean[0] + np.array([-2.0, 2.0]) * us.std[0]
            rows = {}
            for r, resolvent in (("1", None), ("2", "series"), ("3", "series"), ("3", None)):
                ctx = ctx_for(r, us, resolvent)
                key = "3 exact" if (r, resolvent) == ("3", None) else r
                rows[key] = [ctx.evaluate(np.array([t]))[0] for t in theta]
            return {"theta": theta.tolist(), "damping": rows}
        return compute

    with_route3 = "3" in routes
    checks = ({name: ck.part(f"route3_check_{name}{suffix}", check_part(name))
               for name in ("E", "rho")} if with_route3 else {})

    def shape_part():
        # the route-1+2+3 mean's equilibrium is the one at this altitude
        eq_eval = ctx_for("3").mean.equilibrium
        heave = np.array([d.kind == "heave" for d in model.aero.interface.dofs])
        y = np.array([d.y for d in model.aero.interface.dofs])[heave]
        return {"y_m": y.tolist(), "heave_m": eq_eval.x_if[heave].tolist(),
                "twist_deg": np.degrees(eq_eval.x_if[~heave]).tolist()}

    shape = ck.part("static_shape" + suffix, shape_part) if with_route3 else None
    return SimpleNamespace(altitude_km=at_km, suffix=suffix, routes=routes, ctx_for=ctx_for,
                           sens=sens, mcs=mcs, checks=checks, shape=shape)


def corr(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else float("nan")


def section(ev, mode, uset, samples) -> list[str]:
    """The summary's sensitivities, Monte Carlo and route-3 checks at one altitude."""
    routes, last = ev.routes, ev.routes[-1]
    where = (f"{ev.altitude_km:.3f} km" if not ev.suffix else
             f"{ev.altitude_km:.3f} km, the lowest altitude on the equilibrium branch "
             f"(all three routes)")
    lines = ["", f"## Sensitivities of Re lam (mode {mode}) at {where} "
             "(normalised theta/value d value/d theta)", "",
             "| route | Re lam [1/s] | " + " | ".join(uset.names) + " | first-order std |",
             "|---|---|" + "---|" * len(uset.names) + "---|"]
    lines += [f"| {LABEL[r]} | {s['value']:+.5f} | "
              + " | ".join(f"{v:+.4f}" for v in s["normalised"]) + f" | {s['std']:.4g} |"
              for r, s in ev.sens.items()]
    lines += ["", f"## Monte Carlo at {ev.altitude_km:.3f} km ({samples} samples per route, "
              "one parameter at a time)", "",
              f"| parameter | route | mean | std | corr with {LABEL[last]} |",
              "|---|---|---|---|---|"]
    for name, res in ev.mcs.items():
        for r in routes:
            v = np.asarray(res[r]["values"], float)
            lines.append(f"| {name} | {LABEL[r]} | {np.nanmean(v):+.5f} | "
                         f"{np.nanstd(v, ddof=1):.4g} | {corr(v, res[last]['values']):+.4f} |")
    lines += ["", "Per-sample cost (s): " + "; ".join(
        f"{name}: " + ", ".join(f"{LABEL[r]} {res[r]['per_sample_s']:.3g}" for r in routes)
        for name, res in ev.mcs.items())]
    if ev.checks:
        lines += ["", f"## Route 1+2+3 first order in the equilibrium against the exact "
                  f"route at {ev.altitude_km:.3f} km", "",
                  "Re lam [1/s] at the mean -+ 2 sigma of one parameter (the exact route "
                  "re-solves the equilibrium and re-linearises):", "",
                  "| parameter | theta | route 1 | route 1+2 | route 1+2+3 first order | "
                  "route 1+2+3 exact |", "|---|---|---|---|---|---|"]
    for name, c in ev.checks.items():
        for j, t in enumerate(c["theta"]):
            d = c["damping"]
            lines.append(f"| {name} | {t:.6g} | " + " | ".join(
                f"{d[key][j]:+.6f}" for key in ("1", "2", "3", "3 exact")) + " |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "cases" / "transport_wing.yaml"))
    ap.add_argument("--level", default="tiny", choices=("tiny", "coarse", "medium"))
    ap.add_argument("--samples", type=int, default=250)
    ap.add_argument("--refresh", type=int, default=3,
                    help="altitudes per equilibrium refresh of the series tracks")
    ap.add_argument("--cells", type=int, nargs=5, default=None,
                    metavar=("AROUND", "RADIAL", "WING", "CAP", "BEYOND"),
                    help="a grid of these cell counts instead of --level (a quick check)")
    ap.add_argument("--out", default=str(ROOT / "studies" / "out"))
    args = ap.parse_args(argv)
    if args.samples < 10:
        ap.error("--samples: must be >= 10")
    if args.refresh < 1:
        ap.error("--refresh: must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    level = args.level if args.cells is None else tuple(args.cells)
    tag = "transport_wing_" + (args.level if args.cells is None else
                               "x".join(map(str, args.cells)))
    base = load_case(args.case)
    case = dataclasses.replace(base, aero=dataclasses.replace(base.aero, level=args.level))
    # a scheme option away from its default is part of the run (a record of the sharp
    # far-field switch is not continued with the blended one)
    blend = {"farfield_blend": case.aero.farfield_blend} if case.aero.farfield_blend else {}
    ck = Checkpoint(out / f"{tag}.json", {"case": case.name, "level": list(np.atleast_1d(
        level)), "samples": args.samples, "refresh": args.refresh, **blend})
    model = build_model(case, aero=lambda s: euler_wing(case.aero, s, level=level))
    uset = uncertain_set(case)
    seed = case.analyses.uq.seed

    # 1. mean onset on the jig-shape flow -------------------------------------------------
    def onset_part():
        tracked = track_case(model)
        pts = [p for p in flutter_case(model, tracked, route="2", kinds=("onset",))
               if p.success]
        lam = np.asarray(tracked.eigenvalues)
        record = {"track": {"altitude_km": np.asarray(tracked.values).tolist(),
                            "modes": [int(m) for m in tracked.modes],
                            "damping": lam.real.tolist(), "frequency": lam.imag.tolist(),
                            "summary": tracked.summary()}}
        if not pts:
            return {**record, "mode": None}
        p = max(pts, key=lambda q: q.value)
        # the damping analyses 2 % beyond the onset on its unstable side, as the CLI's
        sign = -1.0 if p.unstable_side == "below" else 1.0
        return {**record, "mode": int(p.mode), "altitude_km": p.value,
                "frequency": p.frequency, "speed": p.speed, "unstable": p.unstable_side,
                "evaluate_km": p.value * (1.0 + 0.02 * sign)}

    onset = ck.part("onset", onset_part)
    # the jig-shape track's factorisations (up to the solver's budget, a quarter of the
    # memory) are not needed by the parts about the equilibrium, which hold their own
    model.system.resolvent.solver.clear()
    if onset["mode"] is None:
        text = (f"# Transport wing, 3D Euler ({tag})\n\nNo flutter onset in the sweep at "
                f"Mach {model.flight.mach}: {onset['track']['summary']}\n")
        (out / f"{tag}.md").write_text(text)
        print(text)
        return
    mode = onset["mode"]
    altitudes = np.asarray(case.flight.sweep.values(), float)
    j0 = mode - 1

    # 2. equilibrium vs altitude, route-3 damping, route-3 flutter altitude -------------------
    def static_part():
        # every altitude is saved as it is done (a part takes hours on the tiny grid): a
        # re-run continues after the last one, from the jig shape and its mode
        done = ck.data.setdefault("static_partial", {"rows": [], "series": []})
        rows, series, eq, start = done["rows"], done["series"], None, None
        for i, h in enumerate(altitudes):
            if i < len(rows):
                continue
            if rows and not rows[-1]["converged"]:
                break                   # the branch followed from the top has ended
            fl = model.flight.with_parameter("altitude", float(h))
            if eq is None and rows:
                # a resumed sweep: the last altitude done again (from the jig shape) as the
                # warm start, so that the branch is followed on, not restarted here
                eq = solve_equilibrium(model, model.flight.with_parameter(
                    "altitude", rows[-1]["altitude_km"]))
                eq = eq if eq.converged else None
            # warm from the altitude above, without the jig-shape restart: where Newton
            # stalls, the branch followed down from the top ends (the tiny transport wing's
            # does, docs/validation.md) and the rest of the sweep is not on it
            eq = (solve_equilibrium(model, fl) if eq is None else
                  solve_equilibrium(model, fl, start=eq, restart=False, maxiter=12))
            if not eq.converged:
                rows.append({"altitude_km": float(h), "converged": False,
                             "message": eq.message, "newton_steps": int(eq.n_iterations),
                             "equilibrium_s": float(eq.wall_time),
                             "residuals": [eq.fluid_history[-1], eq.structural_history[-1]],
                             "eigen_converged": False})
                ck.save()
                break
            eqm = equilibrium_model(model, eq)
            blocks = eqm.system.blocks(model.basis.omega, model.basis.phi,
                                       model.basis.damping, fl)
            if start is None:
                # the jig-shape mode at the first altitude, continued about the equilibrium
                # (the in-vacuo guess may find another branch about a twisted shape)
                jig_blocks = model.system.blocks(model.basis.omega, model.basis.phi,
                                                 model.basis.damping, fl)
                jig = solve_eigen(model.system, jig_blocks, *initial_guess(jig_blocks, j0),
                                  method="exact", tol=1e-10)
                start = (jig.eigenvalue, jig.eigenvector)
            lam0, p0 = start
            sol = solve_eigen(eqm.system, blocks, lam0, p0, method="exact", tol=1e-10)
            if sol.success:
                # the next altitude starts from this one (convective lam: rescale by U)
                nxt = model.flight.with_parameter("altitude", float(altitudes[min(
                    i + 1, altitudes.size - 1)]))
                start = (sol.eigenvalue * fl.speed / nxt.speed, sol.eigenvector)
            rows.append({"altitude_km": float(h), "converged": bool(eq.converged),
                         "message": eq.message, "newton_steps": int(eq.n_iterations),
                         "equilibrium_s": float(eq.wall_time),
                         "eigen_converged": bool(sol.success),
                         "tip_deflection_m": eq.tip_deflection,
                         "tip_twist_deg": float(np.degrees(eq.tip_twist)),
                         "lift_N": eq.lift, "cl": eq.cl,
                         "damping": float(sol.eigenvalue_physical.real),
                         "frequency": float(sol.eigenvalue_physical.imag)})
            if i % args.refresh == 0 and i + 1 < altitudes.size:
                seg = altitudes[i:i + args.refresh + 1]
                t = track(eqm.system, model.basis, fl, "altitude", seg, modes=[j0],
                          method="series")
                series.append({"altitude_km": seg.tolist(), "refreshed_at_km": float(h),
                               "damping": np.asarray(t.eigenvalues)[:, 0].real.tolist()})
            eqm.system.resolvent.solver.clear()
            ck.save()
        return ck.data.pop("static_partial")

    static = ck.part("static", static_part)

    ended = [r for r in static["rows"] if not r["converged"]]
    # route 1+2+3 at the evaluation altitude needs the equilibrium there on the branch
    no_route3 = None
    if ended and ended[0]["altitude_km"] >= onset["evaluate_km"]:
        no_route3 = (f"the static equilibrium followed down from {altitudes[0]:g} km does not "
                     f"converge at {ended[0]['altitude_km']:g} km ({ended[0]['message']}), "
                     f"above the evaluation altitude {onset['evaluate_km']:.3f} km")
    routes = ROUTES if no_route3 is None else ("1", "2")

    # route 1 vs 1+2 vs 1+2+3 at the evaluation altitude; where the branch ends above it,
    # also at the lowest altitude on the branch, the only place all three routes exist
    evals = [evaluation(ck, model, uset, args.samples, seed, mode, onset["evaluate_km"],
                        "", routes)]
    if no_route3 is not None and any(r["converged"] for r in static["rows"]):
        lowest = min(r["altitude_km"] for r in static["rows"] if r["converged"])
        evals.append(evaluation(ck, model, uset, args.samples, seed, mode, lowest,
                                "_branch", ROUTES))

    def flutter3_part():
        # part 2's exact eigenvalue about the equilibrium at every altitude is route 3's
        # damping curve: the secant starts inside its bracket, and without one there is no
        # route-1+2+3 onset in the sweep (each secant step is an equilibrium and an exact
        # eigen solve; walking out of the envelope would cost an hour on the tiny grid)
        ok = [r for r in static["rows"] if r["eigen_converged"]]
        pairs = [(a, b) for a, b in zip(ok, ok[1:])
                 if np.sign(a["damping"]) != np.sign(b["damping"])]
        if not pairs:
            damping = [r["damping"] for r in ok]
            end = (f"; below, no equilibrium on the branch ({ended[0]['altitude_km']:g} km: "
                   f"{ended[0]['message']})" if ended else "")
            return {"altitude_km": None, "success": False,
                    "message": f"no change of sign of Re lam about the equilibrium over "
                               f"{ok[0]['altitude_km']:g}..{ok[-1]['altitude_km']:g} km "
                               f"(from {min(damping):+.4f} to {max(damping):+.4f} 1/s)"
                               + end}
        if no_route3:
            return {"altitude_km": None, "success": False,
                    "message": f"Re lam about the equilibrium changes sign between "
                               f"{pairs[0][0]['altitude_km']:g} and "
                               f"{pairs[0][1]['altitude_km']:g} km, but {no_route3}"}
        a, b = max(pairs, key=lambda ab: ab[0]["altitude_km"])
        value = a["altitude_km"] + (b["altitude_km"] - a["altitude_km"]) * a["damping"] / (
            a["damping"] - b["damping"])
        r3 = get_route("3", model)
        mean = evals[0].ctx_for("3").mean
        fp = r3.flutter(mean, parameter="altitude", value=value,
                        sensitivities=True, names=uset.names)
        return {"altitude_km": fp.value, "success": fp.success, "message": fp.message,
                "frequency": fp.frequency, "iterations": fp.iterations,
                "sensitivities_km": {k: v[0] for k, v in fp.sensitivities.items()
                                     if k in uset.names},
                "tip_deflection_m": fp.equilibrium.tip_deflection,
                "tip_twist_deg": float(np.degrees(fp.equilibrium.tip_twist))}

    flutter3 = ck.part("flutter_route3", flutter3_part)

    # 5. mode variation ------------------------------------------------------------------------
    variation = {}
    lo, hi = uset.bounds(3.0)
    for name in uset.names:
        i = uset.index(name)
        variation[name] = mode_variation(model.structural, name, np.linspace(lo[i], hi[i], 13))

    # -- figures ---------------------------------------------------------------------------
    import matplotlib.pyplot as plt

    from casflutter import plotting

    files = []

    def save(fig, name):
        files.append(out / f"{tag}_{name}.png")
        fig.savefig(files[-1], dpi=120)
        plt.close(fig)

    tr = onset["track"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
    for k, m in enumerate(tr["modes"]):
        axes[0].plot(tr["altitude_km"], np.asarray(tr["damping"])[:, k], ".-",
                     label=f"mode {m}")
        axes[1].plot(tr["altitude_km"], np.asarray(tr["frequency"])[:, k] / (2 * np.pi), ".-")
    axes[0].axhline(0.0, color="grey", lw=0.8)
    axes[0].set(xlabel="altitude [km]", ylabel="Re lambda [1/s]")
    axes[1].set(xlabel="altitude [km]", ylabel="frequency [Hz]")
    axes[0].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, "track")
    rows = [r for r in static["rows"] if r["converged"]]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    h = [r["altitude_km"] for r in rows]
    axes[0].plot(h, [r["tip_deflection_m"] for r in rows], "o-")
    axes[0].set(xlabel="altitude [km]", ylabel="tip deflection [m]")
    axes[1].plot(h, [r["tip_twist_deg"] for r in rows], "o-")
    axes[1].set(xlabel="altitude [km]", ylabel="tip twist [deg]")
    jig = np.asarray(tr["damping"])[:, tr["modes"].index(mode)]
    axes[2].plot(tr["altitude_km"], jig, "k--", label="jig shape (routes 1, 1+2)")
    for k, s in enumerate(static["series"]):
        axes[2].plot(s["altitude_km"], s["damping"], "-", color="C0",
                     label="series about a refreshed equilibrium" if k == 0 else None)
    axes[2].plot(h, [r["damping"] for r in rows], "o", color="C1",
                 label="exact about the equilibrium at each altitude")
    axes[2].axhline(0.0, color="grey", lw=0.8)
    axes[2].set(xlabel="altitude [km]", ylabel=f"Re lambda, mode {mode} [1/s]")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, "static")
    for ev in evals:
        last = ev.routes[-1]
        for name, res in ev.mcs.items():
            save(plotting.histograms({LABEL[r]: np.asarray(res[r]["values"])
                                      for r in ev.routes},
                                     f"Re lambda [1/s] ({name} uncertain, "
                                     f"{ev.altitude_km:.3g} km)"), f"hist_{name}{ev.suffix}")
            save(plotting.route_correlation(np.asarray(res["1"]["values"]),
                                            np.asarray(res[last]["values"]),
                                            "Re lambda [1/s]"),
                 f"corr1{last}_{name}{ev.suffix}")
        if ev.shape is not None:
            fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
            axes[0].plot(ev.shape["y_m"], ev.shape["heave_m"], "o-")
            axes[0].set(xlabel="span y [m]", ylabel="heave at the elastic axis [m]")
            axes[1].plot(ev.shape["y_m"], ev.shape["twist_deg"], "o-")
            axes[1].set(xlabel="span y [m]", ylabel="streamwise twist [deg]")
            for ax in axes:
                ax.grid(alpha=0.3)
            fig.suptitle(f"static shape at {ev.altitude_km:.3g} km", fontsize=9)
            fig.tight_layout()
            save(fig, "shape" + ev.suffix)
    for name, v in variation.items():
        save(plotting.mode_variation(v), f"modes_{name}")

    # -- summary ---------------------------------------------------------------------------
    grid = args.level if args.cells is None else "x".join(map(str, args.cells))
    lines = [f"# Transport wing, 3D Euler ({grid} grid, {model.aero.fv.n_cells} cells)",
             "", f"M {model.flight.mach}, alpha {model.aero.alpha_deg} deg, load factor "
             f"{case.flight.load_factor}. Uncertain: "
             f"{', '.join(p.summary() for p in uset.parameters)}.", "",
             "## Flutter onset", "",
             f"- jig-shape flow (routes 1, 1+2): mode {mode} {onset['unstable']}, altitude "
             f"{onset['altitude_km']:.4f} km, {onset['frequency'] / 2 / np.pi:.3f} Hz",
             "- static equilibrium re-solved (route 1+2+3): " + (
                 f"no onset: {flutter3['message']}" if flutter3["altitude_km"] is None else
                 f"altitude {flutter3['altitude_km']:.4f} km ({flutter3['message']}, "
                 f"{flutter3['iterations']} secant steps); tip deflection "
                 f"{flutter3['tip_deflection_m']:.4f} m, tip twist "
                 f"{flutter3['tip_twist_deg']:+.4f} deg"), "",
             "## Static equilibrium vs altitude", "",
             "| altitude [km] | tip deflection [m] | tip twist [deg] | lift [N] | Re lam |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['altitude_km']:.2f} | {r['tip_deflection_m']:.4f} | "
              f"{r['tip_twist_deg']:+.4f} | {r['lift_N']:.4g} | {r['damping']:+.5f} |"
              for r in rows]
    lines += [f"| {r['altitude_km']:.2f} | not converged: {r['message']} ({r['newton_steps']} "
              f"Newton steps from the altitude above; residuals {r['residuals'][0]:.1e}, "
              f"{r['residuals'][1]:.1e}) | | | |" for r in ended]
    if no_route3:
        lines += ["", f"Route 1+2+3 at the evaluation altitude: not available: {no_route3}."]
    for ev in evals:
        lines += section(ev, mode, uset, args.samples)
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in files]
    lines += ["", "Run time per part (s): " + ", ".join(
        f"{k} {v:.0f}" for k, v in ck.data.get("timing_s", {}).items())]
    (out / f"{tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
