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
   on one design (route 1+2 on the interface basis), the IPOPT interval of the damping
   over +-3 sigma, the route correlation.

Writes JSON, a markdown summary and PNG figures to ``studies/out/`` (file names carry the
grid level). The steady states are cached (``aero.cache_dir``), so a re-run skips them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # threaded BLAS: docs/architecture.md §7
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from casflutter.api import build_model, flutter_case, track_case  # noqa: E402
from casflutter.case import load_case  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.interval import interval  # noqa: E402
from casflutter.uq.montecarlo import monte_carlo  # noqa: E402
from casflutter.uq.perturbation import context, perturbation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABEL = {"1": "route 1", "2": "route 1+2"}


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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"goland_store_euler_{args.level}"
    t_start = time.perf_counter()
    base = load_case(args.case)
    record = {"case": base.name, "level": args.level}

    # 1. modes vs altitude, flutter altitude ---------------------------------------------
    model = build_model(case_at(base, level=args.level))
    steady = model.aero.steady(model.flight)
    record["grid"] = {"cells": int(model.aero.fv.n_cells), "steady": steady.info}
    tracked, onsets = flutter_altitude(model)
    record["track"] = tracked.to_dict()
    record["flutter"] = [p.to_dict() for p in onsets]
    if not onsets:
        # a result too: write the track and say so, the later parts need a flutter point
        import matplotlib.pyplot as plt

        from casflutter import plotting

        fig = plotting.damping_frequency(tracked)
        fig.savefig(out / f"{tag}_track.png", dpi=120)
        plt.close(fig)
        (out / f"{tag}.json").write_text(json.dumps(record, indent=1, default=float))
        text = (f"# Goland wing with tip store, 3D Euler ({args.level} grid)\n\nNo flutter "
                f"onset in the sweep at Mach {model.flight.mach}: {tracked.summary()}\n\n"
                f"![track]({tag}_track.png)\n")
        (out / f"{tag}.md").write_text(text)
        print(text)
        return
    fp = max(onsets, key=lambda p: p.value)      # the highest onset: flutter below it
    mode = int(fp.mode)                          # 1-based
    timing = {"mean": time.perf_counter() - t_start}

    # 2. flutter altitude vs Mach ----------------------------------------------------------
    by_mach = [(model.flight.mach, fp.value, fp.frequency)]
    for mach in args.machs:
        try:
            m = build_model(case_at(base, level=args.level, mach=mach))
            _, pts = flutter_altitude(m)
        except Exception as exc:  # a failed Mach point is recorded, the study goes on
            record.setdefault("mach_failures", {})[str(mach)] = str(exc)
            continue
        if pts:
            p = max(pts, key=lambda q: q.value)
            by_mach.append((mach, p.value, p.frequency))
        else:
            by_mach.append((mach, float("nan"), float("nan")))
    by_mach.sort()
    record["flutter_vs_mach"] = by_mach
    timing["mach"] = time.perf_counter() - t_start - timing["mean"]

    # 3. and 4. damping analyses just above the flutter altitude ---------------------------
    uset = uncertain_set(model.case)
    flight = model.flight.with_parameter("altitude", fp.value + args.above)
    lo, hi = uset.bounds(3.0)
    store_x = np.linspace(lo[0], hi[0], 7)
    real_parts = np.full((model.basis.n_modes, store_x.size), np.nan)
    for j in range(model.basis.n_modes):
        ctx = context(model, uset, route="2", quantity="damping", flight=flight, mode=j + 1)
        for i, x in enumerate(store_x):
            value, ok, *_ = ctx.evaluate(np.array([x]))
            real_parts[j, i] = value if ok else np.nan
    record["store_position"] = {"altitude_km": flight.parameter("altitude"),
                                "store_x": store_x.tolist(), "real_parts": real_parts.tolist()}
    routes = {}
    for r in ("1", "2"):
        res = {}
        ctx = context(model, uset, route=r, quantity="damping", flight=flight, mode=mode)
        res["damping"] = perturbation(model, uset, quantity="damping", route=r, ctx=ctx)
        res["mc"] = monte_carlo(model, uset, args.samples, route=r, quantity="damping",
                                seed=model.case.analyses.uq.seed, ctx=ctx)
        res["interval"] = interval(model, uset, route=r, k_sigma=3, ctx=ctx)
        ctxf = context(model, uset, route=r, quantity="flutter", flight=flight, mode=mode)
        res["flutter"] = perturbation(model, uset, quantity="flutter", route=r, ctx=ctxf)
        routes[r] = res
    a, b = routes["1"]["mc"], routes["2"]["mc"]
    ok = a.converged & b.converged
    corr = float(np.corrcoef(a.values[ok], b.values[ok])[0, 1]) if ok.sum() > 2 else np.nan
    record["routes"] = {r: {"damping": v["damping"].to_dict(), "flutter": v["flutter"].to_dict(),
                            "interval": v["interval"].to_dict(),
                            "mc": {"mean": v["mc"].mean, "std": v["mc"].std,
                                   "failed": v["mc"].n_failed,
                                   "per_sample_s": v["mc"].per_sample_s}}
                        for r, v in routes.items()}
    record["route_correlation"] = corr
    timing["total"] = time.perf_counter() - t_start
    record["timing_s"] = timing
    (out / f"{tag}.json").write_text(json.dumps(record, indent=1, default=float))

    # -- figures --------------------------------------------------------------------------
    import matplotlib.pyplot as plt

    from casflutter import plotting

    files = []
    fig = plotting.damping_frequency(tracked)
    files.append(out / f"{tag}_track.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    mach_arr = np.array(by_mach)
    ax.plot(mach_arr[:, 0], mach_arr[:, 1], "o-")
    ax.set_xlabel("Mach number")
    ax.set_ylabel("flutter altitude [km]")
    ax.grid(True)
    files.append(out / f"{tag}_mach.png")
    fig.tight_layout()
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for j in range(real_parts.shape[0]):
        ax.plot(store_x, real_parts[j], "o-", label=f"mode {j + 1}")
    ax.set_xlabel("store x [m aft of the leading edge]")
    ax.set_ylabel("Re lambda [1/s]")
    ax.legend()
    ax.grid(True)
    files.append(out / f"{tag}_store.png")
    fig.tight_layout()
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    fig = plotting.route_correlation(a.values[ok], b.values[ok], "Re lambda [1/s]")
    files.append(out / f"{tag}_routes.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    # -- summary --------------------------------------------------------------------------
    n = uset.names
    lines = [f"# Goland wing with tip store, 3D Euler ({args.level} grid, "
             f"{model.aero.fv.n_cells} cells)", "",
             f"Mach {model.flight.mach}, alpha {model.aero.alpha_deg} deg. Uncertain: "
             f"{', '.join(p.summary() for p in uset.parameters)}.", "",
             "## Flutter altitude (Hopf, mean parameters)", ""]
    for p in onsets:
        lines.append(f"- onset of mode {p.mode}: altitude {p.value:.4f} km, "
                     f"{p.frequency:.3f} rad/s ({p.frequency / 2 / np.pi:.3f} Hz), "
                     f"U = {p.speed:.1f} m/s, unstable {p.unstable_side}")
    lines += ["", "## Flutter altitude vs Mach", "", "| Mach | altitude [km] | omega [rad/s] |",
              "|---|---|---|"]
    lines += [f"| {m:g} | {h:.4f} | {w:.3f} |" for m, h, w in by_mach]
    for m, msg in record.get("mach_failures", {}).items():
        lines.append(f"- Mach {m}: failed -- {msg}")
    lines += ["", f"## Store position at {flight.parameter('altitude'):.3f} km "
              f"({args.above} km above the flutter altitude)", "",
              "| store x [m] | " + " | ".join(f"Re lam{j + 1}" for j in
                                               range(real_parts.shape[0])) + " |",
              "|---|" + "---|" * real_parts.shape[0]]
    for i, x in enumerate(store_x):
        lines.append(f"| {x:.4f} | " + " | ".join(f"{v:+.4f}" for v in real_parts[:, i]) + " |")
    lines += ["", f"## Routes (mode {mode}, {args.samples} Monte Carlo samples)", "",
              "| route | Re lam [1/s] | dRe lam/d" + n[0] + " (normalised) | flutter altitude "
              "[km] | d altitude/d" + n[0] + " (normalised) | MC mean | MC std | interval |",
              "|---|---|---|---|---|---|---|---|"]
    for r, v in routes.items():
        d, f, mc, iv = v["damping"], v["flutter"], v["mc"], v["interval"]
        lines.append(f"| {LABEL[r]} | {d.value:.5g} | {d.normalised[0]:+.4f} | {f.value:.5g} | "
                     f"{f.normalised[0]:+.5f} | {mc.mean:.5g} | {mc.std:.4g} | "
                     f"[{iv.lower:.5g}, {iv.upper:.5g}] |")
    lines += ["", f"Route 1 vs 1+2 correlation of Re lam over the samples: {corr:+.4f}.", "",
              "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in files]
    lines += ["", f"Run time {timing['total']:.0f} s (mean track + Hopf {timing['mean']:.0f} s, "
              f"Mach sweep {timing['mach']:.0f} s)."]
    (out / f"{tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
