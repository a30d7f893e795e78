"""Scaling record: fluid size, Monte Carlo sample count and workers, measured in one run.

(a) Fluid size. The Goland wing + synthetic convection-diffusion block of
    ``benchmarks/stability.py`` (`synthetic_operators`) at n_f = 1e4, 1e5 (and 1e6 with
    ``--large``). Methods, each from the strip-only flutter-mode eigenpair at ``--speed``:
    ``eigs`` (ARPACK shift-invert on the assembled full matrix, one LU: the baseline),
    ``exact`` (Schur Newton, one LU per iterate), ``series`` (Schur Newton on the modal
    series, K = 4, approximate) and ``hopf`` (the direct Hopf point by its default "series"
    method, started from the exact eigen-solution as in stability.py). Every (n_f, method)
    runs in a fresh subprocess, so the peak memory of one method is not hidden by another's
    freed pages: after the setup (model, operators, start) the kernel's peak-RSS mark is
    reset (``/proc/self/clear_refs`` = 5, Linux) and the method's memory is
    ``getrusage(RUSAGE_SELF).ru_maxrss`` at its end minus the resident set before it. That
    counts everything the process touches (SuperLU's factors, ARPACK's work arrays, CasADi),
    unlike tracemalloc, which sees only allocations made through Python's allocators.
(b) Monte Carlo samples. Route 1 on ``cases/goland_store.yaml`` (strip theory, store
    position uncertain), mode 2 just above the mean flutter speed (1.02 x 215.21 m/s), in
    process: 10, 100, 1000 samples of the damping and of the flutter speed (a Hopf solve per
    sample); a count is skipped when the previous count's time per sample projects it past
    ``--mc-budget`` seconds.
(c) Workers. The same Monte Carlo run serial (in process), on 2 spawned worker processes
    and on a Dask LocalCluster of 2 single-threaded worker processes, for each workload
    (``--parallel``: route 1 flutter speed on the store case; route 1+2 damping on Isogai
    case A, coarse grid, whose workers each redo the steady Euler solve). Wall time of the
    whole ``monte_carlo`` call (the mean solve in the caller, worker start-up, the model
    rebuilt in each worker, the samples); the Dask cluster's start is timed apart and the
    Dask run is repeated on the warm cluster. Parallel efficiency = T_serial / (2 T). The
    three runs must return bit-identical samples. Because the machine is shared, two
    load-independent companions are recorded: ``cpu_ratio`` = CPU seconds of the serial
    run / CPU seconds of the parallel one (caller + workers; 1 = going parallel added no
    work), and the free cores found by a probe (`capacity`: a CPU-bound loop alone and as
    2 concurrent processes, before and after the workload), with
    ``efficiency_vs_free_cores`` = T_serial / (min(free cores, 2) T). CPU seconds
    themselves drift with the host (hyperthread siblings and other guests), so each run
    also records the probe loop's single-core time just before it (``probe_t_1``), its
    CPU seconds in probe loops (``work_ratio`` compares those) and the share of CPU time
    the hypervisor stole during it (``steal_fraction``, /proc/stat).

The machine is shared: only ratios measured in the same run mean anything; the load
average is recorded per part. Run ``python benchmarks/scaling.py`` (~15 min, loaded),
``--large`` (adds n_f = 1e6), ``--quick`` (tiny sizes, the smoke test). Writes
``benchmarks/out/scaling.json`` (``--out`` to change).
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from casflutter.api import build_model  # noqa: E402
from casflutter.uq.adapt import uncertain_set  # noqa: E402
from casflutter.uq.montecarlo import monte_carlo  # noqa: E402
from casflutter.uq.parallel import SINGLE_THREAD_ENV, local_cluster  # noqa: E402
from casflutter.uq.perturbation import context  # noqa: E402

DEFAULT_OUT = ROOT / "benchmarks" / "out" / "scaling.json"
SIZES = (10_000, 100_000)
LARGE = 1_000_000
QUICK_SIZE = 2_000
METHODS = ("eigs", "exact", "series", "hopf")
MC_COUNTS = (10, 100, 1000)
STORE_CASE = ROOT / "cases" / "goland_store.yaml"
STORE_SPEED = 1.02 * 215.21      # just above the mean flutter speed (tests/test_uq.py)
ISOGAI_CASE = ROOT / "cases" / "isogai_a.yaml"
# V_f = U / (b omega_alpha sqrt(mu)) = U / 774.6 m/s; 0.56 lies just above the coarse-grid
# flutter point at M 0.85
ISOGAI_SPEED = 0.56 * 100.0 * np.sqrt(60.0)
_RESULT = "SCALING-RESULT "


def _stability_module():
    """benchmarks/stability.py (a sibling script, not a package): problem and methods."""
    spec = importlib.util.spec_from_file_location("bench_stability",
                                                  Path(__file__).with_name("stability.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _load() -> list:
    return [round(x, 2) for x in os.getloadavg()]


# --------------------------------------------------------------------------- (a) sizes


def _rss_kb() -> int:
    """Current resident set (kB) from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def _reset_peak() -> bool:
    """Reset the kernel's peak-RSS mark to the current RSS (Linux >= 4.0)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def measure(n_f: int, method: str, *, case: str, speed: float, strength: float,
            lines: int, tol: float, seed: int) -> dict:
    """One method at one size in this process: wall time and memory (run it fresh)."""
    from casflutter.stability.system import CoupledSystem

    st = _stability_module()
    t0 = time.perf_counter()
    model = build_model(case)
    mode, lam_g, p_g = st.flutter_mode_start(model, speed)
    ops, info, spectrum = st.synthetic_operators(model.system.operators, n_f, lam_g,
                                                 strength=strength, lines=lines, seed=seed)
    b, transfer = model.basis, model.system.transfer
    blocks = CoupledSystem(ops, transfer).blocks(b.omega, b.phi, b.damping,
                                                 model.flight.with_parameter("speed", speed))
    if method == "hopf":    # started from the exact eigen-solution, as in stability.py
        ex = st.schur_eigen(ops, transfer, blocks, lam_g, p_g, "exact", tol=tol,
                            eigenvalues=spectrum)
        lam0, p0 = ex["eigenvalue"], ex["eigenvector"]
        del ex
    setup = time.perf_counter() - t0
    gc.collect()
    reset = _reset_peak()
    rss0 = _rss_kb()
    if method == "eigs":
        r = st.eigs_baseline(ops, blocks, lam_g, k=1)
    elif method in ("exact", "series"):
        r = st.schur_eigen(ops, transfer, blocks, lam_g, p_g, method, tol=tol,
                           eigenvalues=spectrum)
    elif method == "hopf":
        r = st.hopf(ops, transfer, model, speed, lam0, p0, mode)
    else:
        raise ValueError(f"unknown method {method!r}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss      # kB on Linux
    out = {"n_f": int(n_f), "method": method, "n_full": int(ops.n_fluid + 2 * b.n_modes),
           "nnz_A_ff": int(ops.A_ff.nnz), "success": bool(r.get("success", True)),
           "wall": float(r["wall"]), "lu": int(r["lu"]), "solves": int(r["solves"]),
           "setup_wall": setup, "rss_before_MB": rss0 / 1024, "peak_rss_MB": peak / 1024,
           "method_MB": (peak - rss0) / 1024 if reset else None, "peak_reset": reset}
    if method == "hopf":
        out.update(speed=r["speed"], frequency=r["frequency"], hopf_method=r["method"])
    else:
        lam = complex(r["eigenvalue"])
        out["eigenvalue"] = [lam.real, lam.imag]
        if method != "eigs":
            out["iterations"] = int(r["iterations"])
    return out


def run_child(spec: dict, timeout: float) -> dict:
    """`measure` in a fresh Python process (single-threaded BLAS)."""
    env = dict(os.environ, **SINGLE_THREAD_ENV)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in
                                        env.get("PYTHONPATH", "").split(os.pathsep) if p])
    proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)],
                          capture_output=True, text=True, timeout=timeout, env=env)
    for line in proc.stdout.splitlines()[::-1]:
        if line.startswith(_RESULT):
            return json.loads(line[len(_RESULT):])
    tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
    return {"n_f": spec["n_f"], "method": spec["method"], "success": False,
            "error": f"exit {proc.returncode}: {tail}"}


def _rel(a, b) -> float:
    return float(abs(complex(*a) - complex(*b)) / abs(complex(*b)))


def sizes_part(sizes, args) -> list:
    """(a): every method at every size, one subprocess each, ratios to eigs per size."""
    rows = []
    for n_f in sizes:
        load0 = _load()
        spec = {"case": str(args.case), "speed": args.speed, "strength": args.strength,
                "lines": args.lines, "tol": args.tol, "seed": args.seed, "n_f": int(n_f)}
        res = {m: run_child(dict(spec, method=m), args.child_timeout) for m in METHODS}
        base = res["eigs"]
        for m, r in res.items():
            if r.get("success") and base.get("success"):
                r["wall_ratio_vs_eigs"] = r["wall"] / base["wall"]
                if r.get("method_MB") is not None and base.get("method_MB"):
                    r["memory_ratio_vs_eigs"] = r["method_MB"] / base["method_MB"]
                if "eigenvalue" in r and m != "eigs":
                    r["rel_diff_vs_eigs"] = _rel(r["eigenvalue"], base["eigenvalue"])
        rows.append({"n_f": int(n_f), "load_average": [load0, _load()], "methods": res})
        print(f"n_f = {n_f}: " + ", ".join(
            f"{m} {r['wall']:.2f} s" if "wall" in r else f"{m} failed"
            for m, r in res.items()), flush=True)
    return rows


# --------------------------------------------------------------------------- (b) samples


def samples_part(counts, budget: float, seed: int) -> dict:
    """(b): route-1 Monte Carlo of damping and flutter speed, in process, growing n."""
    model = build_model(STORE_CASE)
    us = uncertain_set(model.case)
    flight = model.flight.with_parameter("speed", STORE_SPEED)
    out = {"case": STORE_CASE.name, "route": "1", "mode": 2, "speed": STORE_SPEED,
           "parameters": list(us.names), "load_average": [_load()], "runs": []}
    for quantity in ("damping", "flutter"):
        t0 = time.perf_counter()
        ctx = context(model, us, route="1", quantity=quantity, flight=flight, mode=2)
        setup = time.perf_counter() - t0
        per_sample = None
        for n in counts:
            row = {"quantity": quantity, "n": int(n), "setup_wall": setup}
            if per_sample is not None and per_sample * n > budget:
                row.update(skipped=True, projected_wall=per_sample * n)
                out["runs"].append(row)
                continue
            r = monte_carlo(model, us, n, route="1", quantity=quantity, seed=seed,
                            flight=flight, mode=2, ctx=ctx)
            per_sample = r.per_sample_s
            row.update(skipped=False, wall=r.elapsed_s, per_sample=r.per_sample_s,
                       n_converged=r.n_converged, mean=r.mean, std=r.std,
                       std_error=r.std_error)
            out["runs"].append(row)
            print(f"route 1 {quantity}: {n} samples, {1e3 * r.per_sample_s:.2f} ms/sample",
                  flush=True)
    out["load_average"].append(_load())
    return out


# --------------------------------------------------------------------------- (c) workers


def _isogai_case(level: str, folder: Path) -> Path:
    """cases/isogai_a.yaml on another grid level (a file: the workers rebuild from it)."""
    if level == "coarse":
        return ISOGAI_CASE
    text = ISOGAI_CASE.read_text()
    if "  level: coarse\n" not in text:
        raise RuntimeError("cases/isogai_a.yaml: aero.level coarse not found")
    path = folder / f"isogai_a_{level}.yaml"
    path.write_text(text.replace("  level: coarse\n", f"  level: {level}\n"))
    return path


def workloads(names, n_store: int, n_isogai: int, isogai_level: str, folder: Path) -> list:
    table = {"store": {"name": "store", "case": STORE_CASE, "route": "1",
                       "quantity": "flutter", "mode": 2, "speed": STORE_SPEED,
                       "n": n_store},
             "isogai": {"name": f"isogai-{isogai_level}", "case": None, "route": "2",
                        "quantity": "damping", "mode": 1, "speed": ISOGAI_SPEED,
                        "n": n_isogai}}
    out = []
    for name in names:
        w = dict(table[name])
        if name == "isogai":
            w["case"] = _isogai_case(isogai_level, folder)
        out.append(w)
    return out


_SPIN = "s = 0\nfor i in range(15_000_000):\n    s += i\n"


def _spin(k: int) -> float:
    """Wall time of ``k`` concurrent processes each running the CPU-bound loop (~1.5 s)."""
    t = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", _SPIN]) for _ in range(k)]
    for proc in procs:
        proc.wait()
    return time.perf_counter() - t


def capacity(workers: int) -> dict:
    """Cores this machine gives us now: the loop run alone and as ``workers`` concurrent
    processes; ``cores`` = workers T_1 / T_workers (1 .. workers)."""
    t1 = _spin(1)
    tk = _spin(workers)
    return {"t_1": t1, "t_workers": tk, "cores": workers * t1 / tk}


def _cpu(who) -> float:
    u = resource.getrusage(who)
    return u.ru_utime + u.ru_stime


def _host_ticks():
    """(steal, total) clock ticks of all CPUs so far (/proc/stat; None elsewhere). Steal is
    the time the hypervisor ran someone else on our virtual CPUs."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields)


def _steal_fraction(t0, t1) -> float | None:
    """Share of the CPUs' time stolen by the host between two :func:`_host_ticks`."""
    if t0 is None or t1 is None or t1[1] == t0[1]:
        return None
    return (t1[0] - t0[0]) / (t1[1] - t0[1])


def _worker_cpu(client) -> float:
    """CPU seconds used so far by every worker process of a Dask client (0 without)."""
    if client is None:
        return 0.0
    usage = client.run(resource.getrusage, resource.RUSAGE_SELF)
    return float(sum(u.ru_utime + u.ru_stime for u in usage.values()))


def parallel_part(work: dict, workers: int, seed: int, dask: bool = True,
                  runs=("processes", "dask", "dask_warm")) -> dict:
    """(c): one workload serial (the baseline, always), and of ``runs`` on ``workers``
    processes and on a Dask LocalCluster (cold, then warm)."""
    t0 = time.perf_counter()
    model = build_model(work["case"])
    build = time.perf_counter() - t0
    us = uncertain_set(model.case)
    flight = model.flight.with_parameter("speed", work["speed"])
    kw = {"route": work["route"], "quantity": work["quantity"], "mode": work["mode"],
          "seed": seed, "flight": flight}
    n = work["n"]
    load0 = _load()
    probe = [capacity(workers)]
    results = {}

    def timed(label, client=None, **extra):
        """One run: wall time and CPU seconds of this process, its reaped children
        (the process pool) and, with a Dask client, of every worker process."""
        # the single-core speed just before the run: CPU seconds are not a measure of
        # work on a shared host (the same serial workload took 312 CPU s one day and 491
        # another), CPU s / t_1 is (in probe loops)
        t1 = _spin(1)
        c0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
        w0 = _worker_cpu(client)
        h0 = _host_ticks()
        t = time.perf_counter()
        if client is not None:
            extra["scheduler"] = client
        r = monte_carlo(model, us, n, **kw, **extra)
        wall = time.perf_counter() - t
        cpu = (_cpu(resource.RUSAGE_SELF) - c0[0], _cpu(resource.RUSAGE_CHILDREN) - c0[1],
               _worker_cpu(client) - w0)
        steal = _steal_fraction(h0, _host_ticks())
        results[label] = {"wall": wall, "n_converged": r.n_converged,
                       "workers": 1 if label == "serial" else workers,
                       "cpu": sum(cpu), "cpu_caller": cpu[0], "cpu_workers": cpu[1] + cpu[2],
                       "probe_t_1": t1, "cpu_in_probe_loops": sum(cpu) / t1,
                       "steal_fraction": steal}
        print(f"{work['name']} {label}: {wall:.2f} s, {sum(cpu):.2f} CPU s "
              f"({sum(cpu) / t1:.1f} probe loops), steal "
              f"{'-' if steal is None else f'{100 * steal:.0f} %'}", flush=True)
        return r

    serial = timed("serial")
    same = {}
    if "processes" in runs:
        procs = timed("processes", workers=workers, builder=build_model)
        same["processes"] = bool(np.array_equal(serial.values, procs.values, equal_nan=True))
    if dask and {"dask", "dask_warm"} & set(runs):
        from dask.distributed import Client

        t = time.perf_counter()
        cluster = local_cluster(workers)        # casflutter's, as --scheduler local
        client = Client(cluster)
        start = time.perf_counter() - t
        try:
            cold = timed("dask", client=client, builder=build_model)
            warm = (timed("dask_warm", client=client, builder=build_model)
                    if "dask_warm" in runs else None)
        finally:
            client.close()
            cluster.close()
        results["dask"]["cluster_start"] = start
        results["dask"]["wall_with_cluster_start"] = results["dask"]["wall"] + start
        same["dask"] = bool(np.array_equal(serial.values, cold.values, equal_nan=True))
        if warm is not None:
            same["dask_warm"] = bool(np.array_equal(serial.values, warm.values,
                                                    equal_nan=True))
    probe.append(capacity(workers))
    cores = float(np.mean([c["cores"] for c in probe]))
    t_serial = results["serial"]["wall"]
    for label, r in results.items():
        if label != "serial":
            r["speedup"] = t_serial / r["wall"]
            r["efficiency"] = t_serial / (workers * r["wall"])
            # against the cores the probe found free (the machine is shared)
            r["efficiency_vs_free_cores"] = t_serial / (min(cores, workers) * r["wall"])
            # CPU seconds of the serial run over those of this one: 1 = no work added
            # by going parallel; bounds the efficiency reachable on idle cores
            r["cpu_ratio"] = results["serial"]["cpu"] / r["cpu"]
            # the same in probe loops: the work added, with the host's speed changes
            # between the runs taken out
            r["work_ratio"] = (results["serial"]["cpu_in_probe_loops"]
                               / r["cpu_in_probe_loops"])
    if "dask" in results:
        results["dask"]["efficiency_with_cluster_start"] = (
            t_serial / (workers * results["dask"]["wall_with_cluster_start"]))
    return {"workload": work["name"], "case": Path(work["case"]).name,
            "route": work["route"], "quantity": work["quantity"], "mode": work["mode"],
            "speed": work["speed"], "n": n, "workers": workers, "model_build": build,
            "serial_per_sample": t_serial / n, "identical_to_serial": same,
            "load_average": [load0, _load()], "capacity": probe, "free_cores": cores,
            "runs": results}


# --------------------------------------------------------------------------- report


def table(record: dict) -> str:
    lines = ["(a) size: wall s (LU, solves) / method MB; ratio to eigs"]
    for row in record["sizes"]:
        cells = []
        for m in METHODS:
            r = row["methods"][m]
            if "wall" not in r:
                cells.append(f"{m}: failed ({r.get('error', '')})")
                continue
            mem = "-" if r["method_MB"] is None else f"{r['method_MB']:.0f} MB"
            cells.append(f"{m} {r['wall']:.2f} s ({r['lu']}, {r['solves']}) {mem}"
                         + (f" x{r['wall_ratio_vs_eigs']:.2f}" if m != "eigs"
                            and "wall_ratio_vs_eigs" in r else ""))
        lines.append(f"  n_f = {row['n_f']}: " + "; ".join(cells))
    lines.append("(b) route-1 Monte Carlo, ms per sample")
    for r in (record["samples"] or {}).get("runs", []):
        lines.append(f"  {r['quantity']:<8}{r['n']:>6}: " + (
            f"skipped (projected {r['projected_wall']:.0f} s)" if r["skipped"]
            else f"{1e3 * r['per_sample']:.2f} ms/sample, {r['wall']:.2f} s"))
    lines.append("(c) workers: wall s, efficiency T_serial / (n T)")
    for p in record["parallel"]:
        cells = [f"{k} {v['wall']:.2f} s" + (f" (eff {v['efficiency']:.2f}, cpu ratio "
                                              f"{v['cpu_ratio']:.2f}, work ratio "
                                              f"{v.get('work_ratio', float('nan')):.2f})"
                                              if "efficiency" in v else "")
                 for k, v in p["runs"].items()]
        lines.append(f"  {p['workload']} ({p['n']} samples, {p['free_cores']:.2f} free "
                     f"cores): " + ", ".join(cells)
                     + f"; identical {p['identical_to_serial']}")
    return "\n".join(lines)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=list(SIZES),
                        help="synthetic fluid sizes n_f of part (a) (default 1e4 1e5)")
    parser.add_argument("--large", action="store_true", help="add n_f = 1e6 to part (a)")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes and counts (smoke test)")
    parser.add_argument("--parts", nargs="+", default=["sizes", "samples", "parallel"],
                        choices=["sizes", "samples", "parallel"])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output file")
    parser.add_argument("--case", default=str(ROOT / "cases" / "goland.yaml"),
                        help="structure of part (a)")
    parser.add_argument("--speed", type=float, default=135.0, help="part (a) speed (m/s)")
    parser.add_argument("--strength", type=float, default=0.05)
    parser.add_argument("--lines", type=int, default=8)
    parser.add_argument("--tol", type=float, default=1e-11)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--child-timeout", type=float, default=1800.0,
                        help="seconds allowed to one (n_f, method) subprocess")
    parser.add_argument("--mc-counts", type=int, nargs="+", default=list(MC_COUNTS))
    parser.add_argument("--mc-budget", type=float, default=180.0,
                        help="skip a sample count projected to take longer (s)")
    parser.add_argument("--parallel", nargs="+", default=["store", "isogai"],
                        choices=["store", "isogai"], help="workloads of part (c)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--store-samples", type=int, default=1000)
    parser.add_argument("--isogai-samples", type=int, default=200)
    parser.add_argument("--isogai-level", default="coarse",
                        choices=["tiny", "coarse", "medium", "fine"])
    parser.add_argument("--no-dask", action="store_true", help="part (c) without Dask")
    parser.add_argument("--runs", nargs="+", default=["processes", "dask", "dask_warm"],
                        choices=["processes", "dask", "dask_warm"],
                        help="part (c): the parallel runs besides the serial baseline")
    parser.add_argument("--update", action="store_true",
                        help="replace only the parts run now in an existing --out record "
                             "(each part keeps its own date and load average)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        print(_RESULT + json.dumps(measure(spec.pop("n_f"), spec.pop("method"), **spec)),
              flush=True)
        return {}
    if args.quick:
        sizes, counts = [QUICK_SIZE], [4, 8]
        args.parallel, args.store_samples = ["store"], 6
    else:
        sizes = [int(round(s)) for s in args.sizes] + ([LARGE] if args.large else [])
        counts = args.mc_counts
    use_dask = not args.no_dask
    if use_dask:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            use_dask = False
    t_start = time.perf_counter()
    record = {"benchmark": "scaling", "quick": bool(args.quick),
              "options": {k: (str(v) if isinstance(v, Path) else v)
                          for k, v in vars(args).items() if k != "child"},
              "environment": {"python": platform.python_version(), "numpy": np.__version__,
                              "scipy": scipy.__version__, "machine": platform.machine(),
                              "cpus": os.cpu_count(), "load_average": _load(),
                              "memory": "ru_maxrss per subprocess after resetting the "
                                        "peak-RSS mark at the end of its setup"},
              "sizes": [], "samples": None, "parallel": [], "part_wall": {}}
    if args.update and args.out.exists():
        old = json.loads(args.out.read_text())
        for key in ("sizes", "samples", "parallel", "part_wall", "part_date"):
            record[key] = old.get(key, record.get(key))
        record["part_options"] = old.get("part_options", {
            part: old["options"] for part in ("sizes", "samples", "parallel")})
    record.setdefault("part_date", {})
    record.setdefault("part_options", {})
    for part in args.parts:
        t = time.perf_counter()
        record["part_date"][part] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        record["part_options"][part] = record["options"]
        if part == "sizes":
            record["sizes"] = sizes_part(sizes, args)
        elif part == "samples":
            record["samples"] = samples_part(counts, args.mc_budget, args.seed)
        else:
            # (with --update, the workloads not run now keep their old entries)
            runs = []
            with tempfile.TemporaryDirectory() as folder:
                for w in workloads(args.parallel, args.store_samples, args.isogai_samples,
                                   args.isogai_level, Path(folder)):
                    runs.append(parallel_part(w, args.workers, args.seed, use_dask,
                                              runs=args.runs))
            now = {r["workload"] for r in runs}
            record["parallel"] = [r for r in record.get("parallel") or []
                                  if r["workload"] not in now] + runs
        record["part_wall"][part] = time.perf_counter() - t
    record["dask"] = use_dask
    record["total_wall"] = time.perf_counter() - t_start
    print(table(record))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1))
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
