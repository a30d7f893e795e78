"""Goland wing with a tip store on the 3D Euler model at M 0.91: the founding study's first
case, with altitude as the bifurcation parameter.

Run ``python studies/goland_store_euler.py [--level coarse] [--machs 0.80 0.85 0.88 0.91
0.94] [--samples 250] [--out DIR]``.

1. Mean-parameter modes vs altitude at the case Mach (damping and frequency of 4 modes;
   which pair interacts), the flutter altitude by the Hopf solve.
2. Flutter altitude vs Mach (``--machs``; each Mach a steady solve, a track and a Hopf).
3. Real parts of the 4 eigenvalues vs store position at an altitude just above the flutter
   altitude (the stable side: flutter is below).
4. Route 1 vs 1+2 at the mean flutter condition: sensitivities of the damping and of the
   flutter altitude (implicit function theorem), an N-sample Monte Carlo of the damping
   on one design, the IPOPT interval of the damping over +-3 sigma, the route
   correlation. Route 1+2 runs on the interface basis (the mean's resolvent series, no
   factorisation per sample or IPOPT iterate; parts 3 and 4 alike).

Writes JSON, a markdown summary and PNG figures to ``studies/out/`` (file names carry the
grid level). Every part is checkpointed in the JSON (a re-run continues after the last
finished part, each Mach point a part of its own); the steady states are cached
(``aero.cache_dir``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # threaded BLAS: docs/architecture.md §7
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from casflutter.api import (build_model, flutter_case, track_case,  # noqa: E402
                            tracked_start)
from casflutter.case import load_case  # noqa: E402
from casflutter.io.checkpoint import Checkpoint  # noqa: E402
from casflutter.results import from_jsonable, to_jsonable  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.interval import interval  # noqa: E402
from casflutter.uq.montecarlo import monte_carlo  # noqa: E402
from casflutter.uq.perturbation import context, perturbation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABEL = {"1": "route 1", "2": "route 1+2"}
#: route 1+2 on the interface basis (route 1 has its own series)
RESOLVENT = {"1": None, "2": "series"}


def case_at(case, *, level, mach=None):
    aero = dataclasses.replace(case.aero, level=level)     # the case's steady-state cache
    flight = case.flight if mach is None else dataclasses.replace(case.flight, mach=mach)
    return dataclasses.replace(case, aero=aero, flight=flight)


def flutter_altitude(model):
    """(track, onset FlutterPoints) over the case's altitude sweep."""
    tracked = track_case(model, method="series")   # O(1) factorisations per shift
    points = [p for p in flutter_case(model, tracked, route="2", kinds=("onset",))
              if p.success]
    return tracked, points


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "cases" / "goland_store_euler.yaml"))
    ap.add_argument("--level", default="coarse", choices=("tiny", "coarse", "medium"))
    ap.add_argument("--machs", type=float, nargs="*", default=[0.80, 0.85, 0.88, 0.94])
    ap.add_argument("--samples", type=int, default=250)
    ap.add_argument("--above", type=float, default=0.5,
                    help="km above the flutter altitude for the damping analyses")
    ap.add_argument("--out", default=str(ROOT / "studies" / "out"))
    args = ap.parse_args(argv)
    if args.samples < 10:
        ap.error("--samples: must be >= 10")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"goland_store_euler_{args.level}"
    base = load_case(args.case)
    ck = Checkpoint(out / f"{tag}.json", {"case": base.name, "level": args.level,
                                          "samples": args.samples, "above": args.above})
    model = build_model(case_at(base, level=args.level))

    import matplotlib.pyplot as plt

    from casflutter import plotting

    files = []

    def save(fig, name):
        files.append(out / f"{tag}_{name}.png")
        fig.savefig(files[-1], dpi=120)
        plt.close(fig)

    # 1. modes vs altitude, flutter altitude ---------------------------------------------
    def mean_part():
        steady = model.aero.steady(model.flight)
        tracked, onsets = flutter_altitude(model)
        save(plotting.damping_frequency(tracked), "track")     # the Track object: now
        record = {"grid": {"cells": int(model.aero.fv.n_cells), "steady": steady.info},
                  "track": tracked.to_dict(), "track_summary": tracked.summary(),
                  "flutter": [p.to_dict() for p in onsets]}
        if onsets:
            # every mode's tracked eigenpair next to the analysis altitude: parts 3 and 4
            # start there (a mode's in-vacuo guess may reach another branch past a veering)
            top = max(p.value for p in onsets)
            at = model.flight.with_parameter("altitude", top + args.above)
            record["starts"] = {str(m): to_jsonable(tracked_start(model, tracked, m, at))
                                for m in tracked.modes}
        return record

    mean = ck.part("mean", mean_part)
    files[:] = [out / f"{tag}_track.png"]
    # the track's factorisations are not needed by the parts about one flight condition
    model.system.resolvent.solver.clear()
    # 2. flutter altitude vs Mach (also when the case Mach has no onset: where it flutters
    # is the question then) ---------------------------------------------------------------
    def least_damped(tracked_dict):
        """(max Re lam 1/s over the sweep and the modes, its altitude km, its mode)."""
        lam = from_jsonable(tracked_dict["eigenvalues"]).real
        k, j = np.unravel_index(np.nanargmax(lam), lam.shape)
        return float(lam[k, j]), float(tracked_dict["values"][k]), int(
            tracked_dict["modes"][j])

    def mach_part(mach):
        def compute():
            try:
                m = build_model(case_at(base, level=args.level, mach=mach))
                tracked, pts = flutter_altitude(m)
                m.system.resolvent.solver.clear()
            except Exception as exc:  # a failed Mach point is recorded, the study goes on
                return {"mach": mach, "failure": str(exc)}
            top = least_damped(tracked.to_dict())
            row = {"mach": mach, "max_damping": top[0], "max_damping_km": top[1],
                   "max_damping_mode": top[2], "track_summary": tracked.summary()}
            if not pts:
                return {**row, "altitude_km": float("nan"), "frequency": float("nan")}
            q = max(pts, key=lambda q: q.value)
            return {**row, "altitude_km": q.value, "frequency": q.frequency, "mode": q.mode}
        return compute

    top = least_damped(mean["track"])
    fp = max(mean["flutter"], key=lambda p: p["value"]) if mean["flutter"] else None
    by_mach = [{"mach": model.flight.mach, "max_damping": top[0], "max_damping_km": top[1],
                "max_damping_mode": top[2],
                "altitude_km": fp["value"] if fp else float("nan"),
                "frequency": fp["frequency"] if fp else float("nan")}]
    by_mach += [ck.part(f"mach_{mach:g}", mach_part(mach)) for mach in args.machs]
    by_mach.sort(key=lambda r: r["mach"])

    def mach_table():
        lines = ["| Mach | flutter altitude [km] | omega [rad/s] | least-damped Re lam [1/s] "
                 "(altitude km, mode) |", "|---|---|---|---|"]
        for r in by_mach:
            if "failure" in r:
                lines.append(f"| {r['mach']:g} | failed: {r['failure']} | | |")
            else:
                lines.append(f"| {r['mach']:g} | {r['altitude_km']:.4f} | "
                             f"{r['frequency']:.3f} | {r['max_damping']:+.3f} "
                             f"({r['max_damping_km']:g}, {r['max_damping_mode']}) |")
        return lines

    # the flutter altitude, and the least-damped eigenvalue over the sweep: the margin
    # where there is no onset (a loss of stability with Mach shows in either)
    rows = sorted((r for r in by_mach if "failure" not in r), key=lambda r: r["mach"])
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    machs = [r["mach"] for r in rows]
    altitudes = [r.get("altitude_km", np.nan) for r in rows]
    axes[0].plot(machs, altitudes, "o-")
    if not np.any(np.isfinite(altitudes)):
        axes[0].text(0.5, 0.5, "no onset in the sweep at any Mach", ha="center",
                     transform=axes[0].transAxes)
    axes[0].set_ylabel("flutter altitude [km]")
    axes[1].plot(machs, [r["max_damping"] for r in rows], "o-")
    axes[1].axhline(0.0, color="grey", lw=0.8)
    axes[1].set_ylabel("least-damped Re lambda [1/s]")
    axes[1].set_title("over the altitude sweep", fontsize=9)
    for ax in axes:
        ax.set_xlabel("Mach number")
        ax.set_xlim(min(machs) - 0.01, max(machs) + 0.01)
        ax.grid(True)
    fig.tight_layout()
    save(fig, "mach")
    if fp is None:
        # a result too: the damping analyses need a flutter point
        text = "\n".join([f"# Goland wing with tip store, 3D Euler ({args.level} grid)", "",
                          f"No flutter onset in the sweep at Mach {model.flight.mach}: "
                          f"{mean['track_summary']}", "", "## Flutter altitude vs Mach", ""]
                         + mach_table() + ["", f"![track]({tag}_track.png)",
                                           f"![mach]({tag}_mach.png)"]) + "\n"
        (out / f"{tag}.md").write_text(text)
        print(text)
        return
    mode = int(fp["mode"])                                  # 1-based

    # 3. and 4. damping analyses just above the flutter altitude ---------------------------
    uset = uncertain_set(model.case)
    flight = model.flight.with_parameter("altitude", fp["value"] + args.above)
    lo, hi = uset.bounds(3.0)
    store_x = np.linspace(lo[0], hi[0], 7)

    def start(m):
        return tuple(from_jsonable(mean["starts"][str(m)]))

    def store_part():
        real_parts = np.full((model.basis.n_modes, store_x.size), np.nan)
        for j in range(model.basis.n_modes):
            ctx = context(model, uset, route="2", quantity="damping", flight=flight,
                          mode=j + 1, resolvent=RESOLVENT["2"], start=start(j + 1))
            for i, x in enumerate(store_x):
                value, ok, *_ = ctx.evaluate(np.array([x]))
                real_parts[j, i] = value if ok else np.nan
        return {"altitude_km": flight.parameter("altitude"), "store_x": store_x.tolist(),
                "real_parts": real_parts.tolist()}

    store = ck.part("store_position", store_part)
    real_parts = np.asarray(store["real_parts"], float)

    def route_part(r):
        def compute():
            ctx = context(model, uset, route=r, quantity="damping", flight=flight, mode=mode,
                          resolvent=RESOLVENT[r], start=start(mode))
            damping = perturbation(model, uset, quantity="damping", route=r, ctx=ctx)
            mc = monte_carlo(model, uset, args.samples, route=r, quantity="damping",
                             seed=model.case.analyses.uq.seed, ctx=ctx)
            iv = interval(model, uset, route=r, k_sigma=3, ctx=ctx)
            ctxf = context(model, uset, route=r, quantity="flutter", flight=flight,
                           mode=mode, resolvent=RESOLVENT[r], start=start(mode))
            flutter = perturbation(model, uset, quantity="flutter", route=r, ctx=ctxf)
            return {"resolvent": RESOLVENT[r] or "route's own", "damping": damping.to_dict(),
                    "flutter": flutter.to_dict(), "interval": iv.to_dict(),
                    "mc": {"values": mc.values.tolist(), "converged": mc.converged.tolist(),
                           "mean": mc.mean, "std": mc.std, "failed": mc.n_failed,
                           "per_sample_s": mc.per_sample_s}}
        return compute

    routes = {r: ck.part(f"route_{r}", route_part(r)) for r in ("1", "2")}
    a, b = (np.asarray(routes[r]["mc"]["values"], float) for r in ("1", "2"))
    ok = np.asarray(routes["1"]["mc"]["converged"]) & np.asarray(routes["2"]["mc"]["converged"])
    corr = float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else float("nan")
    ck.data["route_correlation"] = corr
    ck.save()

    # -- figures --------------------------------------------------------------------------
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for j in range(real_parts.shape[0]):
        ax.plot(store_x, real_parts[j], "o-", label=f"mode {j + 1}")
    ax.set_xlabel("store x [m aft of the leading edge]")
    ax.set_ylabel("Re lambda [1/s]")
    ax.legend()
    ax.grid(True)
    fig.tight_layout()
    save(fig, "store")
    save(plotting.route_correlation(a[ok], b[ok], "Re lambda [1/s]"), "routes")

    # -- summary --------------------------------------------------------------------------
    n = uset.names
    lines = [f"# Goland wing with tip store, 3D Euler ({args.level} grid, "
             f"{mean['grid']['cells']} cells)", "",
             f"Mach {model.flight.mach}, alpha {model.aero.alpha_deg} deg. Uncertain: "
             f"{', '.join(p.summary() for p in uset.parameters)}.", "",
             "## Flutter altitude (Hopf, mean parameters)", ""]
    for p in mean["flutter"]:
        lines.append(f"- onset of mode {p['mode']}: altitude {p['value']:.4f} km, "
                     f"{p['frequency']:.3f} rad/s ({p['frequency'] / 2 / np.pi:.3f} Hz), "
                     f"U = {p['speed']:.1f} m/s, unstable {p['unstable_side']}")
    lines += ["", "## Flutter altitude vs Mach", ""] + mach_table()
    lines += ["", f"## Store position at {store['altitude_km']:.3f} km "
              f"({args.above} km above the flutter altitude; route 1+2, interface basis)", "",
              "| store x [m] | " + " | ".join(f"Re lam{j + 1}" for j in
                                               range(real_parts.shape[0])) + " |",
              "|---|" + "---|" * real_parts.shape[0]]
    for i, x in enumerate(store_x):
        lines.append(f"| {x:.4f} | " + " | ".join(f"{v:+.4f}" for v in real_parts[:, i]) + " |")
    lines += ["", f"## Routes (mode {mode}, {args.samples} Monte Carlo samples; route 1+2 on "
              f"the interface basis)", "",
              "| route | Re lam [1/s] | dRe lam/d" + n[0] + " (normalised) | flutter altitude "
              "[km] | d altitude/d" + n[0] + " (normalised) | MC mean | MC std | interval |",
              "|---|---|---|---|---|---|---|---|"]
    for r, v in routes.items():
        d, f, mc, iv = v["damping"], v["flutter"], v["mc"], v["interval"]
        lines.append(f"| {LABEL[r]} | {d['value']:.5g} | {d['normalised'][0]:+.4f} | "
                     f"{f['value']:.5g} | {f['normalised'][0]:+.5f} | {mc['mean']:.5g} | "
                     f"{mc['std']:.4g} | [{iv['lower']:.5g}, {iv['upper']:.5g}] |")
    timing = ck.data.get("timing_s", {})
    lines += ["", f"Route 1 vs 1+2 correlation of Re lam over the samples: {corr:+.4f}.", "",
              "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in files]
    lines += ["", "Run time per part (s): " + ", ".join(f"{k} {v:.0f}"
                                                       for k, v in timing.items()) + "."]
    (out / f"{tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
