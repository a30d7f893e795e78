"""Monte Carlo propagation by route: seeded designs, resumable result files, processes.

Per sample: modes at theta (eigh, MAC-matched to the mean modes), then the quantity by
the route (`casflutter.uq.perturbation.UQContext.evaluate`): Re lam at the flight
condition ("damping", warm-started from the mean eigen-solution) or the flutter point
("flutter", warm-started from the mean Hopf point). Non-converged samples are kept,
flagged and counted; the statistics use the converged ones and say how many failed.

With ``path`` every finished sample is appended to a `SampleStore` (JSON Lines, fsynced)
whose header pins the run (case, route, quantity, flight, design hash); ``resume=True``
continues a killed run without repeating or losing samples. ``workers > 1`` evaluates in
spawned processes, ``scheduler`` on Dask distributed (a local cluster of processes, a
scheduler address or a Client); either way each worker process rebuilds the model from the
case file once (Callbacks do not unpickle) and the results come back to this process, which
alone writes the store.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from casflutter.results import format_number
from casflutter.uq.parallel import run_samples
from casflutter.uq.parameters import UncertainSet
from casflutter.uq.perturbation import context
from casflutter.uq.sampling import design_hash, sample
from casflutter.uq.store import SampleStore

__all__ = ["MonteCarloResult", "monte_carlo", "SampleTask"]


@dataclass(frozen=True)
class MonteCarloResult:
    """Samples of one quantity by one route.

    ``theta`` (n, p) the design in ``names`` order; ``values``/``frequency`` (n,) (NaN
    where a sample failed); ``converged`` (n,) bool. ``mean``/``std`` (ddof 1) and
    ``std_error`` (of the mean) over the converged samples.
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    method: str
    seed: int
    theta: np.ndarray
    values: np.ndarray
    frequency: np.ndarray
    converged: np.ndarray
    n_converged: int
    n_failed: int
    mean: float
    std: float
    std_error: float
    speed: float
    density: float
    elapsed_s: float
    per_sample_s: float
    path: str | None = None

    @property
    def n(self) -> int:
        return int(self.values.size)

    def write_hdf5(self, path):
        """The samples as HDF5 (h5py, extra ``casflutter[hdf5]``). Returns the path."""
        from casflutter.io.hdf5 import write_result

        return write_result(path, self)

    def summary(self) -> str:
        return (f"Monte Carlo, route {self.route}, {self.quantity} of mode {self.mode}: "
                f"{self.n} samples ({self.method}, seed {self.seed}), {self.n_converged} "
                f"converged, {self.n_failed} failed; mean {format_number(self.mean, '.8g')} "
                f"(+- {format_number(self.std_error, '.2g')}), std "
                f"{format_number(self.std, '.4g')}; "
                f"{1e3 * self.per_sample_s:.3g} ms/sample")

    def to_dict(self) -> dict:
        d = dict(vars(self))
        d["names"] = list(self.names)
        for k in ("theta", "values", "frequency", "converged"):
            d[k] = np.asarray(d[k]).tolist()
        return d


class SampleTask:
    """Picklable task factory: rebuilds the model from the case file in each worker.

    ``builder(case_path) -> model`` must be picklable (a module-level function such as
    ``casflutter.api.build_model``); it is passed in because the API sits above ``uq``.
    """

    def __init__(self, builder, case_path, uset: UncertainSet, route, quantity, flight,
                 mode, terms, resolvent=None, start=None):
        self.builder = builder
        self.case_path = str(case_path)
        self.uset = uset.to_dict()
        self.route, self.quantity, self.flight = str(route), quantity, flight
        self.mode, self.terms, self.resolvent = mode, terms, resolvent
        self.start = start

    def __call__(self):
        model = self.builder(self.case_path)
        ctx = context(model, UncertainSet.from_dict(self.uset), route=self.route,
                      quantity=self.quantity, flight=self.flight, mode=self.mode,
                      terms=self.terms, resolvent=self.resolvent, start=self.start)
        return _task(ctx)


def _task(ctx):
    def task(theta):
        value, ok, res, msg, freq = ctx.evaluate(theta)
        return {"values": {"value": value, "frequency": freq}, "converged": ok,
                "residual": res, "message": msg}
    return task


def monte_carlo(model, uset: UncertainSet, n: int, *, route="2", quantity: str = "damping",
                seed: int = 0, method: str = "random", flight=None, mode: int = 2,
                path=None, resume: bool = False, workers: int = 1, scheduler=None,
                progress=None, builder=None, terms: int = 4, ctx=None,
                design=None, resolvent: str | None = None, start=None) -> MonteCarloResult:
    """Monte Carlo of ``quantity`` by ``route`` over ``n`` seeded samples of ``uset``.

    Parameters
    ----------
    model : casflutter.api.Model
    uset : UncertainSet (normal/uniform parameters)
    n : number of samples of the design (a pure function of uset, n, method, seed)
    route : "1", "2" or "3";  quantity : "damping" or "flutter"
    flight : FlightCondition (default the case's);  mode : 1-based structural mode
    path : JSON Lines result file; ``resume`` continues an existing one (same header)
    workers : >1 evaluates in that many spawned processes (model rebuilt from the case
        file by ``builder``, e.g. ``casflutter.api.build_model``; required then)
    scheduler : evaluate on Dask distributed: "local" (a LocalCluster of ``workers``
        single-threaded processes), a scheduler address ("tcp://host:port") or a
        ``dask.distributed.Client``; needs ``builder`` as for ``workers > 1``
    progress : ``progress(done, total)`` callback (e.g. a ProgressReporter)
    ctx : a prebuilt UQContext for in-process runs (skips the mean solve)
    design : (n, p) parameter rows to evaluate instead of the seeded sample (e.g. Saltelli's
        design of :mod:`casflutter.uq.sobol`); ``method`` then names it in the store header
    resolvent : "series" evaluates route 1+2 damping on the interface basis (no
        factorisation per sample; :meth:`casflutter.stability.routes.Route.eigen`)
    start : (lam convective, p) of the mean solve (:func:`casflutter.uq.perturbation.context`)
    """
    ctx = context(model, uset, route=route, quantity=quantity, flight=flight, mode=mode,
                  terms=terms, resolvent=resolvent, start=start) if ctx is None else ctx
    theta = (sample(uset, n, method=method, seed=seed) if design is None
             else np.asarray(design, float).reshape(n, uset.size))
    fl = ctx.mean.flight
    header = {"case": model.case.name, "method": method, "seed": int(seed), "n": int(n),
              "parameters": [p.to_dict() for p in uset.parameters],
              "route": ctx.route.name, "design_hash": design_hash(theta),
              "quantity": quantity, "mode": int(mode), "speed": float(fl.speed),
              "density": float(fl.density), "series_terms": int(terms),
              "resolvent": ctx.resolvent or ctx.route.resolvent}
    memory = {}
    store = None
    if path is not None:
        store = (SampleStore.open(path, header, resume=True) if resume
                 else SampleStore(path, header))
        todo = store.pending()
        on_result = store.add
    else:
        todo = list(range(n))

        def on_result(index, th, result):
            memory[index] = result

    if workers > 1 or scheduler is not None:
        source = getattr(model.case, "source_path", None)
        if source is None or builder is None:
            what = "workers > 1" if scheduler is None else "a Dask scheduler"
            raise ValueError(f"{what} needs a model built from a case file "
                             "(model.case.source_path) and a picklable builder "
                             "(casflutter.api.build_model) to rebuild it in each worker")
        factory = SampleTask(builder, source, uset, ctx.route.name, quantity, fl, mode, terms,
                             ctx.resolvent, ctx.start)
    else:
        task = _task(ctx)

        def factory():
            return task

    t0 = time.perf_counter()
    try:
        summary = run_samples(factory, todo, theta[todo].reshape(len(todo), uset.size),
                              workers=workers, scheduler=scheduler, on_result=on_result,
                              progress=progress)
    finally:
        if store is not None:
            records = {r.index: {"values": r.values, "converged": r.converged}
                       for r in store.records()}
            store.close()
    elapsed = time.perf_counter() - t0
    if store is not None:
        memory = records
    values = np.full(n, math.nan)
    freq = np.full(n, math.nan)
    conv = np.zeros(n, bool)
    for i, r in memory.items():
        conv[i] = bool(r["converged"])
        values[i] = r["values"].get("value", math.nan) if r["values"] else math.nan
        freq[i] = r["values"].get("frequency", math.nan) if r["values"] else math.nan
    conv &= np.isfinite(values)
    good = values[conv]
    nc = int(conv.sum())
    mean = float(good.mean()) if nc else math.nan
    std = float(good.std(ddof=1)) if nc > 1 else math.nan
    done = len(memory)
    n_failed = done - nc
    message = (f"{nc} of {n} samples converged" + (f", {n_failed} failed" if n_failed else "")
               + (f", {n - done} missing" if done < n else ""))
    return MonteCarloResult(
        success=done == n and nc > 0, message=message, quantity=quantity,
        route=ctx.route.name, mode=int(mode), names=uset.names, method=method, seed=int(seed),
        theta=theta, values=values, frequency=freq, converged=conv, n_converged=nc,
        n_failed=n_failed, mean=mean, std=std,
        std_error=std / math.sqrt(nc) if nc > 1 else math.nan, speed=float(fl.speed),
        density=float(fl.density), elapsed_s=elapsed,
        per_sample_s=summary.elapsed_s / max(summary.n_done, 1),
        path=None if path is None else str(path))
