"""Generic fighter (antisymmetric half model, DLM, M 0.85): routes 1 and 1+2 of the six
uncertain structural parameters on the flutter mode's damping.

Run ``python studies/fighter_routes.py [--samples N] [--case PATH] [--out DIR] [--quick]``.

At the mean flutter altitude of ``cases/fighter.yaml`` (route 1+2 Hopf point; there the
flutter mode's Re lam = 0), with the case's six parameters (store pitch spring, E of the
root and pylon regions, density of the root, tip and pylon regions; normal, CoV 1.5 %):

- sensitivities of Re lam (1/s) of the flutter mode per route, exact (implicit function
  theorem), normalised as d Re lam / d theta * sigma_theta (1/s per standard deviation:
  the value is ~0 at the flutter point, so theta/value * gradient is not usable);
- Monte Carlo per route on one shared design, all six parameters and the wing-root
  density alone (histograms, route 1 vs route 1+2 correlation);
- IPOPT interval of Re lam per route over the +-3 sigma box and over the 99 % ellipsoid
  (with wall times: the issue's target is the 6-D box worst case <= 30 min);
- fuzzy alpha-cuts (triangular, support +-3 sigma) per route (levels ``--alphas``; the
  alpha = 0 cut is the box interval above);
- mode variation: frequencies of the first modes versus the wing-root density.

Writes JSON, CSV, a markdown summary and PNG figures to ``studies/out/fighter/``. Measured
on the shared 2 cores (load 2-4): 30 min end to end, of which the two fuzzy analyses
(one alpha level each) take 21 min and the four intervals 6 min; ``--no-fuzzy`` skips them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # threaded BLAS: docs/architecture.md §7
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from casflutter.api import build_model, flutter_case, track_case  # noqa: E402
from casflutter.structure.modes import mode_variation  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.fuzzy import fuzzy  # noqa: E402
from casflutter.uq.interval import interval  # noqa: E402
from casflutter.uq.montecarlo import monte_carlo  # noqa: E402
from casflutter.uq.parameters import UncertainSet  # noqa: E402
from casflutter.uq.perturbation import context, perturbation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABEL = {"1": "route 1", "2": "route 1+2"}
ROUTES = ("1", "2")
ROOT_DENSITY = "regions.root.density"


def mean_flutter(model):
    """The critical (highest) flutter onset of the altitude sweep
    (route 1+2 Hopf point), or SystemExit when the sweep has none."""
    points = [p for p in flutter_case(model, track_case(model), route="2") if p.success]
    if not points:
        raise SystemExit("no flutter onset found in the case's altitude sweep")
    return max(points, key=lambda p: p.value)


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t0


def figures(out, res, uset, variation, fuzzy_res):
    import matplotlib.pyplot as plt

    from casflutter import plotting

    def save(fig, name):
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        return out / name

    unit = "Re(lambda) of the flutter mode [1/s]"
    files = []
    for key, tag in (("mc", "six"), ("mc_root", "root_density")):
        samples = {LABEL[r]: res[r][key].values[res[r][key].converged] for r in ROUTES}
        files.append(save(plotting.histograms(samples, unit), f"histogram_{tag}.png"))
        a, b = res["1"][key], res["2"][key]
        ok = a.converged & b.converged
        files.append(save(plotting.route_correlation(a.values[ok], b.values[ok], unit),
                          f"correlation_{tag}.png"))
    bars = {LABEL[r]: res[r]["pert"].gradient * uset.std for r in ROUTES}
    files.append(save(plotting.sensitivity_bars(list(uset.names), bars,
                                                ylabel="dRe(lambda)/dtheta * sigma [1/s]"),
                      "sensitivities.png"))
    labels, lo, hi, nom = [], [], [], []
    for r in ROUTES:
        for kind in ("box", "ellipsoid"):
            iv = res[r][kind]
            labels.append(f"{LABEL[r]} {kind}")
            lo.append(iv.lower)
            hi.append(iv.upper)
            nom.append(iv.nominal)
    files.append(save(plotting.interval_bars(labels, lo, hi, nom, xlabel=unit),
                      "interval.png"))
    fig, ax = plt.subplots(figsize=(6, 4))
    for r in fuzzy_res:
        f = fuzzy_res[r]
        ax.plot(np.r_[f.lower, f.upper[::-1]], np.r_[f.alphas, f.alphas[::-1]], "o-",
                label=LABEL[r])
    ax.set_xlabel(unit)
    ax.set_ylabel("membership alpha")
    ax.legend()
    fig.tight_layout()
    files.append(save(fig, "fuzzy.png"))
    files.append(save(plotting.mode_variation(variation), "mode_variation_root_density.png"))
    return files


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--case", default=str(ROOT / "cases" / "fighter.yaml"))
    ap.add_argument("--out", default=str(ROOT / "studies" / "out" / "fighter"))
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.5],
                    help="fuzzy levels below 1 (the alpha = 0 cut is the box interval, computed anyway)")
    ap.add_argument("--multistart", type=int, default=1,
                    help="IPOPT starts per bound (1: from the linearised worst case)")
    ap.add_argument("--no-fuzzy", action="store_true",
                    help="skip the fuzzy alpha-cuts (about 2/3 of the run time)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 8 samples, 7 mode-variation points")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    n = 8 if args.quick else args.samples
    multistart = args.multistart
    alphas = args.alphas

    model = build_model(args.case)
    uset = uncertain_set(model.case)
    root_only = UncertainSet(tuple(p for p in uset.parameters if p.name == ROOT_DENSITY))
    seed = model.case.analyses.uq.seed if args.seed is None else args.seed
    fp, t_fp = timed(mean_flutter, model)
    mode = int(fp.mode)
    flight = model.flight.with_parameter("altitude", fp.value)

    res, times = {}, {}
    for r in ROUTES:
        ctx, t_ctx = timed(context, model, uset, route=r, flight=flight, mode=mode)
        ctx_root = context(model, root_only, route=r, flight=flight, mode=mode)
        row = {}
        row["pert"], t_p = timed(perturbation, model, uset, route=r, ctx=ctx)
        row["mc"], t_mc = timed(monte_carlo, model, uset, n, route=r, seed=seed, ctx=ctx)
        row["mc_root"], _ = timed(monte_carlo, model, root_only, n, route=r, seed=seed,
                                  ctx=ctx_root)
        row["box"], t_box = timed(interval, model, uset, route=r, k_sigma=3.0,
                                  multistart=multistart, ctx=ctx)
        row["ellipsoid"], t_ell = timed(interval, model, uset, route=r, set_kind="ellipsoid",
                                        confidence=0.99, multistart=multistart,
                                        vertex_check=False, ctx=ctx)
        res[r] = row
        times[r] = {"context": t_ctx, "perturbation": t_p, "monte_carlo": t_mc,
                    "interval_box": t_box, "interval_ellipsoid": t_ell}
    fuzzy_res = {}
    for r in ([] if args.no_fuzzy else ROUTES):
        fuzzy_res[r], times[r]["fuzzy"] = timed(fuzzy, model, uset, alphas=alphas, route=r,
                                                flight=flight, mode=mode,
                                                multistart=multistart)
    lo, hi = uset.bounds(3.0)
    i = uset.index(ROOT_DENSITY)
    variation = mode_variation(model.structural, ROOT_DENSITY,
                               np.linspace(lo[i], hi[i], 7 if args.quick else 25))

    # -- outputs ----------------------------------------------------------------------------
    record = {"case": model.case.name, "aero": type(model.aero).__name__,
              "uncertain": uset.to_dict(), "mean_flutter": fp.to_dict(),
              "flight": {"altitude_km": fp.value, "speed": flight.speed,
                         "density": flight.density, "mach": flight.mach},
              "samples": n, "seed": seed, "times_s": times, "mean_flutter_s": t_fp,
              "mode_variation": variation.to_dict(),
              "routes": {r: {"perturbation": res[r]["pert"].to_dict(),
                             "normalised_per_sigma": (res[r]["pert"].gradient
                                                      * uset.std).tolist(),
                             "interval_box": res[r]["box"].to_dict(),
                             "interval_ellipsoid": res[r]["ellipsoid"].to_dict(),
                             "fuzzy": fuzzy_res[r].to_dict() if r in fuzzy_res else None,
                             **{key: {k: w for k, w in res[r][key].to_dict().items()
                                      if k not in ("theta", "values", "frequency",
                                                   "converged")}
                                for key in ("mc", "mc_root")}}
                         for r in ROUTES}}
    (out / "fighter_routes.json").write_text(json.dumps(record, indent=1, default=float))
    with open(out / "fighter_routes_samples.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", *uset.names, "re_lambda_route1", "re_lambda_route2",
                    f"{ROOT_DENSITY}_alone", "re_lambda_route1_root", "re_lambda_route2_root"])
        for k in range(n):
            w.writerow([k, *res["1"]["mc"].theta[k], res["1"]["mc"].values[k],
                        res["2"]["mc"].values[k], res["1"]["mc_root"].theta[k][0],
                        res["1"]["mc_root"].values[k], res["2"]["mc_root"].values[k]])

    freqs = np.asarray(model.basis.omega) / (2 * np.pi)
    lines = [f"# Routes of influence, generic fighter ({model.case.name}, "
             f"{type(model.aero).__name__}, {model.structural.symmetry} half model)", "",
             f"Uncertain: {', '.join(p.summary() for p in uset.parameters)}.", "",
             f"Mean flutter point (route 1+2 Hopf): altitude {fp.value:.4f} km, mode {mode} "
             f"({model.basis.labels[mode - 1]}, {freqs[mode - 1]:.3f} Hz in vacuo), "
             f"flutter frequency {fp.frequency / (2 * np.pi):.4f} Hz, U = {fp.speed:.2f} m/s, "
             f"rho = {fp.density:.4f} kg/m^3 (M {flight.mach}). In-vacuo modes [Hz]: "
             + ", ".join(f"{k + 1}: {f:.3f} ({model.basis.labels[k]})"
                         for k, f in enumerate(freqs[:5])) + ".",
             f"The damping quantity is Re lam of mode {mode} at that altitude (0 at the "
             f"mean).", "",
             "## Sensitivities (exact, implicit function theorem)", "",
             "Normalised as dRe lam/dtheta * sigma_theta [1/s per standard deviation].", "",
             "| parameter | sigma | route 1 | route 1+2 | ratio 1+2 / 1 |",
             "|---|---|---|---|---|"]
    s1, s2 = (res[r]["pert"].gradient * uset.std for r in ROUTES)
    for k, name in enumerate(uset.names):
        ratio = s2[k] / s1[k] if s1[k] != 0 else float("inf")
        lines.append(f"| {name} | {uset.std[k]:.4g} | {s1[k]:+.4e} | {s2[k]:+.4e} | "
                     f"{ratio:+.3f} |")
    lines += ["", f"## Monte Carlo (N = {n}, seed {seed}) vs first order", "",
              "| parameters | route | MC mean [1/s] | MC std | first-order std | failed | "
              "ms/sample |", "|---|---|---|---|---|---|---|"]
    for key, what in (("mc", "all six"), ("mc_root", "root density alone")):
        for r in ROUTES:
            mc = res[r][key]
            first = (res[r]["pert"].std if key == "mc" else
                     abs(res[r]["pert"].gradient[uset.index(ROOT_DENSITY)])
                     * uset.std[uset.index(ROOT_DENSITY)])
            lines.append(f"| {what} | {LABEL[r]} | {mc.mean:+.4e} | {mc.std:.4e} | "
                         f"{first:.4e} | {mc.n_failed} | {1e3 * mc.per_sample_s:.3g} |")
    lines += ["", "Route 1 vs route 1+2 on the same samples:"]
    spreads = {}
    for key, what in (("mc", "all six"), ("mc_root", "root density alone")):
        a, b = res["1"][key], res["2"][key]
        ok = a.converged & b.converged
        c = float(np.corrcoef(a.values[ok], b.values[ok])[0, 1])
        spreads[key] = (float(np.std(a.values[ok])), float(np.std(b.values[ok])))
        lines.append(f"- {what}: correlation {c:+.4f}, std route 1 {spreads[key][0]:.4e}, "
                     f"route 1+2 {spreads[key][1]:.4e} (ratio "
                     f"{spreads[key][1] / spreads[key][0]:.3f})")
    larger = spreads["mc"][1] > spreads["mc"][0]
    lines += ["", f"Route 1+2 shows the {'larger' if larger else 'smaller'} spread with all "
              f"six parameters ({spreads['mc'][1] / spreads['mc'][0]:.3f} x route 1)"
              + (", as in the founding study." if larger else
                 ", unlike the founding study (where route 2 spreads more)."), "",
              "## Interval of Re lam (IPOPT)", "",
              "| route | set | lower | upper | vertices | linearised | wall [s] |",
              "|---|---|---|---|---|---|---|"]
    for r in ROUTES:
        for kind, t_key in (("box", "interval_box"), ("ellipsoid", "interval_ellipsoid")):
            iv = res[r][kind]
            vert = (f"[{iv.vertex_lower:.4e}, {iv.vertex_upper:.4e}]"
                    if kind == "box" else "-")
            lines.append(f"| {LABEL[r]} | {kind} {'+-3 sigma' if kind == 'box' else '99 %'} "
                         f"| {iv.lower:+.4e} | {iv.upper:+.4e} | {vert} | "
                         f"[{iv.linearised.minimum:+.4e}, {iv.linearised.maximum:+.4e}] | "
                         f"{times[r][t_key]:.1f} |")
    lines += ["", "Issue 12 target: interval worst case over the 6-D box <= 30 min; measured "
              f"{times['1']['interval_box']:.1f} s (route 1) and "
              f"{times['2']['interval_box']:.1f} s (route 1+2), both bounds, "
              f"{multistart} IPOPT starts per bound plus the 64 vertex checks.", "",
              "## Fuzzy alpha-cuts (triangular, support +-3 sigma)", "",
              "The alpha = 0 cut is the +-3 sigma box interval above (same set).", "",
              "| route | alpha | lower | upper | nested |", "|---|---|---|---|---|"]
    for r in fuzzy_res:
        f = fuzzy_res[r]
        for a, lo_, hi_ in zip(f.alphas, f.lower, f.upper):
            lines.append(f"| {LABEL[r]} | {a:.2f} | {lo_:+.4e} | {hi_:+.4e} | {f.nested} |")
    om = variation.omega / (2 * np.pi)
    lines += ["", "## Mode variation vs the wing-root density (+-3 sigma)", "",
              "| mode | f at -3 sigma [Hz] | f at mean | f at +3 sigma | change [%] |",
              "|---|---|---|---|---|"]
    mid = om.shape[0] // 2
    for k in range(min(5, om.shape[1])):
        lines.append(f"| {k + 1} ({variation.labels[k]}) | {om[0, k]:.4f} | {om[mid, k]:.4f} "
                     f"| {om[-1, k]:.4f} | {100 * (om[-1, k] / om[0, k] - 1):+.3f} |")
    files = figures(out, res, uset, variation, fuzzy_res)
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in files]
    lines += ["", f"Total run time {time.perf_counter() - t_start:.1f} s."]
    (out / "fighter_routes.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
