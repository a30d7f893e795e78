"""Polynomial chaos against the interface-basis Monte Carlo (route 2), Goland wing + store.

Problem: ``cases/goland_store.yaml`` (strip theory, 6 modes), the flutter speed by route 2
(mode shapes vary; the interface-basis evaluation of `casflutter.uq.perturbation`, the
per-sample evaluation of `casflutter uq --method montecarlo --route 2 --quantity flutter`),
started from the mean Hopf point. Two uncertainty sets: ``case`` = the case file's (store.x,
normal, CoV 2.8 %: one parameter) and ``four`` = store.x (2.8 %), store.mass, EI, GJ (5 %
each), all normal and independent.

Baseline: the interface-basis Monte Carlo on ``--validation`` (1000) seeded random samples:
its mean, std and the standard errors of both (sigma/sqrt(n), sigma/sqrt(2(n-1))), the
accuracy a Monte Carlo of that size has. The same evaluations are the truth at the
validation points.

Surrogate: a polynomial chaos expansion, total degree d, in probabilists' Hermite
polynomials He_k(z)/sqrt(k!) (orthonormal under the standard normal) of the standardised
parameters z = (theta - mean)/std, fitted by least squares on 2P scrambled Sobol' points
rounded up to a power of two (scipy.stats.qmc, mapped through the normal inverse CDF;
P = C(p + d, d) terms). Its mean
and std are the coefficients' (c_0 and the norm of the rest). Reported per degree: model
evaluations, wall time (training evaluations + fit + 1000 predictions), max and RMS error
at the validation points, and the mean/std errors against the Monte Carlo's, in units of
the Monte Carlo's standard errors. numpy/scipy only: chaospy and scikit-learn (for a
Gaussian process) are not installed here and a comparison that needs them would not run
on CI's environment.

"Same accuracy" (criterion): the surrogate replaces the 1000-sample Monte Carlo when, at
the validation points, its RMS error is below 1/10 of the Monte Carlo's standard error of
the mean and the mean and std of its predictions there differ from the model's by less
than 1/10 of the Monte Carlo's standard errors (the same points on both sides, so the
difference is the surrogate's error alone; the expansion's own mean and std, c_0 and the
norm of the rest, are reported against the Monte Carlo's too, but that difference also
holds the Monte Carlo's sampling error, which for a skewed quantity exceeds the Gaussian
standard error of the std). The benchmark reports the cheapest degree that meets it and
the evaluation ratio.

Run ``python benchmarks/surrogate.py`` (both sets, ~1.5 min on 2 shared cores),
``--quick`` (the case set, 100 validation samples, degrees 1-3, seconds). Writes
``benchmarks/out/surrogate.json`` (``--out`` to change).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from math import comb, sqrt
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter.api import build_model, track_case
from casflutter.uq.adapt import uncertain_set
from casflutter.uq.parameters import Normal, UncertainSet
from casflutter.uq.pce import PolynomialChaos, sobol_normal_design, training_size
from casflutter.uq.perturbation import context
from casflutter.uq.sampling import sample

CASE = ROOT / "cases" / "goland_store.yaml"
DEFAULT_OUT = ROOT / "benchmarks" / "out" / "surrogate.json"


# -- the benchmark ------------------------------------------------------------------------

def uncertainty_sets(model):
    base = uncertain_set(model.case)
    nominal = model.structure.parameters
    four = UncertainSet((base.parameters[0],
                         Normal.from_cov("store.mass", nominal["store.mass"], 0.05),
                         Normal.from_cov("EI", nominal["EI"], 0.05),
                         Normal.from_cov("GJ", nominal["GJ"], 0.05)))
    return {"case": base, "four": four}


def evaluate(ctx, theta):
    """Flutter speeds (n,) and wall time; raises if a sample does not converge."""
    t0 = time.perf_counter()
    values = np.empty(len(theta))
    for i, th in enumerate(theta):
        value, ok, _, msg, _ = ctx.evaluate(th)
        if not ok:
            raise RuntimeError(f"sample {i} did not converge: {msg}")
        values[i] = value
    return values, time.perf_counter() - t0


def run_set(model, flight, mode, name, uset, n_validation, degrees, seed):
    ctx = context(model, uset, route="2", quantity="flutter", flight=flight, mode=mode)
    theta_v = sample(uset, n_validation, method="random", seed=seed)
    truth, mc_wall = evaluate(ctx, theta_v)
    n = truth.size
    mc = {"evaluations": n, "wall_s": mc_wall, "mean": float(truth.mean()),
          "std": float(truth.std(ddof=1))}
    mc["min"], mc["max"] = float(truth.min()), float(truth.max())
    mc["skewness"] = float(np.mean((truth - truth.mean()) ** 3) / truth.std() ** 3)
    mc["se_mean"] = mc["std"] / sqrt(n)
    mc["se_std"] = mc["std"] / sqrt(2 * (n - 1))
    rows = []
    for degree in degrees:
        terms = comb(uset.size + degree, degree)
        n_train = training_size(terms)
        theta_t = sobol_normal_design(uset, n_train, seed + 1)
        values_t, train_wall = evaluate(ctx, theta_t)
        t0 = time.perf_counter()
        pce = PolynomialChaos(uset.mean, uset.std, degree).fit(theta_t, values_t)
        predicted = pce(theta_v)
        fit_wall = time.perf_counter() - t0
        err = predicted - truth
        row = {"degree": degree, "terms": terms, "evaluations": n_train,
               "wall_s": train_wall + fit_wall, "fit_predict_s": fit_wall,
               "max_error": float(np.abs(err).max()), "rms_error": float(np.sqrt(np.mean(err**2))),
               "mean": pce.mean, "std": pce.std,
               "mean_error": pce.mean - mc["mean"], "std_error": pce.std - mc["std"],
               # the surrogate's statistics on the validation points themselves: no
               # sampling noise between the two, only the surrogate's error
               "sample_mean_error": float(predicted.mean() - truth.mean()),
               "sample_std_error": float(predicted.std(ddof=1) - truth.std(ddof=1))}
        row["rms_over_se_mean"] = row["rms_error"] / mc["se_mean"]
        row["mean_error_over_se"] = row["mean_error"] / mc["se_mean"]
        row["std_error_over_se"] = row["std_error"] / mc["se_std"]
        row["matches_mc"] = bool(row["rms_over_se_mean"] <= 0.1
                                 and abs(row["sample_mean_error"]) <= 0.1 * mc["se_mean"]
                                 and abs(row["sample_std_error"]) <= 0.1 * mc["se_std"])
        rows.append(row)
    cheapest = next((r for r in rows if r["matches_mc"]), None)
    verdict = ({"degree": cheapest["degree"], "evaluations": cheapest["evaluations"],
                "evaluation_ratio": cheapest["evaluations"] / n,
                "wall_ratio": cheapest["wall_s"] / mc_wall} if cheapest else None)
    return {"set": name, "parameters": [p.to_dict() for p in uset.parameters],
            "monte_carlo": mc, "pce": rows, "cheapest_matching": verdict,
            "per_sample_ms": 1e3 * mc_wall / n}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="the case set, 100 validation samples, degrees 1-3")
    parser.add_argument("--validation", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", default=str(DEFAULT_OUT))
    args = parser.parse_args(argv)
    if args.validation < 10:
        parser.error("--validation must be >= 10")
    model = build_model(CASE)
    tracked = track_case(model)
    onset = next(c for c in tracked.crossings if c.kind == "onset")
    flight = model.flight.with_parameter(tracked.parameter, onset.on_unstable_side(0.02))
    sets = uncertainty_sets(model)
    plan = ({"case": (1, 2, 3)} if args.quick else
            {"case": (1, 2, 3, 4, 5, 6), "four": (1, 2, 3, 4, 5, 6)})
    n_validation = 100 if args.quick else args.validation
    results = []
    for name, degrees in plan.items():
        res = run_set(model, flight, onset.mode, name, sets[name], n_validation, degrees,
                      args.seed)
        results.append(res)
        mc = res["monte_carlo"]
        print(f"[{name}] Monte Carlo (interface basis, route 2): {mc['evaluations']} "
              f"evaluations, {mc['wall_s']:.1f} s, flutter speed {mc['mean']:.4f} +- "
              f"{mc['std']:.4f} m/s (SE mean {mc['se_mean']:.2e}, SE std {mc['se_std']:.2e})")
        print(f"  range [{mc['min']:.2f}, {mc['max']:.2f}] m/s, skewness {mc['skewness']:+.2f}")
        print(f"{'deg':>4} {'evals':>6} {'wall s':>7} {'max err':>9} {'rms err':>9} "
              f"{'rms/SE':>7} {'dmean/SE':>9} {'dstd/SE':>8} {'same-pts dstd':>13} match")
        for r in res["pce"]:
            print(f"{r['degree']:4d} {r['evaluations']:6d} {r['wall_s']:7.2f} "
                  f"{r['max_error']:9.2e} {r['rms_error']:9.2e} {r['rms_over_se_mean']:7.3f} "
                  f"{r['mean_error_over_se']:+9.3f} {r['std_error_over_se']:+8.3f} "
                  f"{r['sample_std_error']:+13.2e} "
                  f"{'yes' if r['matches_mc'] else 'no'}")
        v = res["cheapest_matching"]
        print("  cheapest PCE at Monte Carlo accuracy: " + (
            f"degree {v['degree']}, {v['evaluations']} evaluations "
            f"({v['evaluation_ratio']:.3f} of the Monte Carlo's), wall ratio "
            f"{v['wall_ratio']:.3f}" if v else "none of the degrees tried"))
    record = {"benchmark": "surrogate", "case": str(CASE.relative_to(ROOT)),
              "quantity": "flutter speed (m/s), route 2 (interface basis)",
              "flight": {"parameter": tracked.parameter,
                         "value": float(onset.on_unstable_side(0.02)), "mode": onset.mode},
              "validation_samples": n_validation, "seed": args.seed, "sets": results,
              "meta": {"python": platform.python_version(), "numpy": np.__version__,
                       "cpu_count": os.cpu_count(), "load_avg": list(os.getloadavg()),
                       "date": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())}}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    return record


if __name__ == "__main__":
    main()
