"""Smoke tests of the benchmarks: the --quick runs write complete, consistent JSON records."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "stability.py"


@pytest.fixture(scope="module")
def bench():
    from casflutter.linalg import BACKENDS

    before = dict(BACKENDS)
    spec = importlib.util.spec_from_file_location("bench_stability", BENCH)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
        yield module
    finally:   # the benchmark registers its own solver backend: leave the registry as found
        BACKENDS.clear()
        BACKENDS.update(before)


@pytest.fixture(scope="module")
def record(bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "stability.json"
    bench.main(["--quick", "--out", str(out)])
    return json.loads(out.read_text())


def test_quick_benchmark_writes_the_fields(record):
    assert record["benchmark"] == "stability"
    (size,) = record["sizes"]
    assert 1500 <= size["n_f"] <= 2500
    assert size["n_full"] == size["n_fluid_total"] + 2 * size["n_modes"]
    for key in ("wall", "lu", "solves", "eigenvalue"):
        assert key in size["eigs"]
    assert size["eigs"]["lu"] == 1 and size["eigs"]["solves"] > 0
    for method in ("exact", "chord"):
        q = size["eigen"][method]
        assert q["success"]
        for key in ("wall", "lu", "solves", "iterations", "wall_ratio", "lu_ratio",
                    "solve_ratio", "rel_diff_vs_eigs"):
            assert key in q
        assert q["lu"] >= 1 and q["solves"] > 0
    h = size["hopf"]
    assert h["success"]
    for key in ("wall", "lu", "solves", "speed", "frequency", "wall_ratio_vs_eigs",
                "wall_ratio_vs_secant", "lu_ratio_vs_secant", "solve_ratio_vs_secant"):
        assert key in h
    assert size["eigs_secant"]["success"]


def test_quick_benchmark_methods_agree(record):
    (size,) = record["sizes"]
    agree = size["agreement"]
    assert agree["exact_vs_eigs"] <= 1e-8
    assert agree["chord_vs_eigs"] <= 1e-8
    assert agree["exact_vs_chord"] <= 1e-8
    assert agree["hopf_vs_eigs_at_hopf"] <= 1e-8
    assert agree["hopf_speed_vs_secant"] <= 1e-8
    assert size["eigen"]["lagged"]["rel_diff_vs_eigs"] <= 1e-8
    assert size["eigen"]["lagged"]["lu"] == 1
    two = size["eigen_2pct"]
    for method in ("exact", "lagged"):
        assert two[method]["success"] and two[method]["rel_diff_vs_eigs"] <= 1e-8
    assert two["lagged"]["lu"] == 1 < two["exact"]["lu"]
    # the V-g sweep + bisection baseline finds the Hopf speed to its bisection tolerance
    vg = size["eigs_vg"]
    assert vg["success"] and vg["sweep_points"] == 20 and vg["bisections"] > 0
    assert size["hopf"]["rel_diff_speed_vs_vg"] <= 1e-8
    # series tracks: checked points exact, series-only points within their looser target
    for name, t in size["track"].items():
        assert t["success"]
        if name == "exact":
            continue
        assert t["rel_diff_vs_exact_checked"] <= 1e-8 and t["checked_residual_max"] <= 1e-10
        assert t["onset_rel_diff_vs_exact"] <= 1e-8
        # measured: eigenvalue error ~0.1 x the series' truncation target
        bound = 1e-8 if t["series_tol"] is None else t["series_tol"]
        assert t["rel_diff_vs_exact_series_only"] <= bound
        assert t["lu"] < size["track"]["exact"]["lu"]
    assert set(size["unit_costs"]) >= {"lu_s", "solve_N_s", "solve_T_s"}
    # the synthetic block perturbs the Goland flutter point but keeps it physical
    assert abs(size["flutter_shift_vs_strip_only"]) < 0.05
    assert size["problem"]["spectrum"]["re_max"] < 0


def test_synthetic_spectrum_closed_form(bench):
    import numpy as np

    A, n_x = bench.convection_diffusion(240, lines=8)
    exact = np.linalg.eigvals(A.toarray())
    closed = bench.synthetic_eigenvalues(n_x, 8, 0.2, 2.5, 0.05)
    # every computed eigenvalue is in the closed-form set and vice versa
    assert max(np.min(np.abs(closed - z)) for z in exact) < 1e-10
    assert max(np.min(np.abs(exact - z)) for z in closed) < 1e-10
    assert exact.real.max() < 0


def test_quick_dlm_benchmark_writes_a_consistent_record(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "bench_dlm", Path(__file__).resolve().parents[1] / "benchmarks" / "dlm.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "dlm.json"
    module.main(["--quick", "--out", str(out)])
    record = json.loads(out.read_text())
    assert record["benchmark"] == "dlm" and record["quick"]
    assert {r["symmetry"] for r in record["aic_cost"]} == {"symmetric", "none"}
    flutter = record["flutter"]
    assert flutter["success"] and abs(flutter["speed_rel_diff"]) < 5e-3
    for key in ("hopf_wall", "pk_wall", "track_wall", "hopf_speed", "pk_speed"):
        assert key in flutter
    assert [row["lags"] for row in record["lag_convergence"]] == [2, 4]
    assert record["panel_convergence"][0]["grid"] == [4, 12]


def _scaling_module():
    spec = importlib.util.spec_from_file_location(
        "bench_scaling", Path(__file__).resolve().parents[1] / "benchmarks" / "scaling.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_scaling_benchmark_sizes_and_samples(tmp_path):
    # every (n_f, method) in its own subprocess with its memory; the Monte Carlo counts
    out = tmp_path / "scaling.json"
    _scaling_module().main(["--quick", "--parts", "sizes", "samples", "--out", str(out)])
    record = json.loads(out.read_text())
    assert record["benchmark"] == "scaling" and record["quick"]
    (size,) = record["sizes"]
    methods = size["methods"]
    assert set(methods) == {"eigs", "exact", "series", "hopf"}
    for name, r in methods.items():
        assert r["success"], (name, r)
        assert r["wall"] > 0 and r["lu"] >= 1 and r["solves"] > 0
        assert r["peak_rss_MB"] >= r["rss_before_MB"] > 0
        assert r["method_MB"] is None or r["method_MB"] >= 0
        if name != "eigs":
            assert r["wall_ratio_vs_eigs"] > 0
    assert methods["eigs"]["lu"] == 1
    # the exact Schur eigenvalue is the full matrix's; the series one is approximate
    assert methods["exact"]["rel_diff_vs_eigs"] <= 1e-8
    assert methods["series"]["rel_diff_vs_eigs"] <= 1e-3
    # the Hopf point of the perturbed wing stays near the strip-only 137.4 m/s
    assert abs(methods["hopf"]["speed"] / 137.4 - 1) < 0.05
    runs = record["samples"]["runs"]
    assert [(r["quantity"], r["n"]) for r in runs] == [
        ("damping", 4), ("damping", 8), ("flutter", 4), ("flutter", 8)]
    assert all(not r["skipped"] and r["n_converged"] == r["n"] and r["per_sample"] > 0
               for r in runs)


@pytest.mark.slow
def test_quick_scaling_benchmark_workers(tmp_path):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "scaling.json"
    _scaling_module().main(["--quick", "--parts", "parallel", "--out", str(out)])
    (p,) = json.loads(out.read_text())["parallel"]
    assert set(p["runs"]) == {"serial", "processes", "dask", "dask_warm"}
    assert all(p["identical_to_serial"].values()) and len(p["identical_to_serial"]) == 3
    for name, r in p["runs"].items():
        assert r["n_converged"] == p["n"]
        if name != "serial":
            assert r["efficiency"] == pytest.approx(
                p["runs"]["serial"]["wall"] / (2 * r["wall"]))
            assert r["cpu_workers"] > 0 and 0 < r["cpu_ratio"] == pytest.approx(
                p["runs"]["serial"]["cpu"] / r["cpu"])
            assert r["work_ratio"] == pytest.approx(
                p["runs"]["serial"]["cpu_in_probe_loops"] / r["cpu_in_probe_loops"])
        assert r["probe_t_1"] > 0
        assert r["steal_fraction"] is None or 0 <= r["steal_fraction"] < 1


@pytest.mark.slow
def test_route3_benchmark_record(tmp_path):
    """One sample on the micro transport wing: the first-order route 3 needs no LU, its
    share equals the re-linearised baseline, and the counting patch is undone."""
    from casflutter import linalg

    factorize = linalg.factorize
    spec = importlib.util.spec_from_file_location(
        "bench_route3", Path(__file__).resolve().parents[1] / "benchmarks" / "route3.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "route3.json"
    module.main(["--samples", "1", "--out", str(out)])
    record = json.loads(out.read_text())
    assert linalg.factorize is factorize
    per = record["per_sample"]
    assert per["route 1+2+3 first order"]["lu"] == 0 < per["route 1+2+3 exact"]["lu"]
    assert record["setup"]["share adjoint"]["lu"] == 0
    assert record["setup"]["share max relative difference"] < 1e-6
