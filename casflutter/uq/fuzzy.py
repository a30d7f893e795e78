"""Fuzzy propagation by alpha-cuts: the membership function of a flutter quantity.

For triangular fuzzy parameters the alpha-cut at level alpha is the box
``[lower + alpha (mode - lower), upper - alpha (upper - mode)]``; one interval analysis
(`casflutter.uq.interval.interval`, IPOPT full space) per level gives the output's cut
``[y_lo(alpha), y_hi(alpha)]``, and these cuts are the output's membership function.

Levels are solved from alpha = 1 (the nominal point: a single evaluation) down to the
support (alpha = 0); each level's IPOPT runs are warm-started, after the usual starts, from
the previous (narrower) level's optima, which lie inside the wider cut. The per-level
bounds are IPOPT's own (no envelope is taken), so nestedness -- the cuts shrink as alpha
grows -- is a check of the optimiser, reported in ``nested``.

Parameters that are not fuzzy are converted by `as_fuzzy` (normal: support mean +- k sigma,
mode the mean; uniform and interval: support their bounds, mode the midpoint); the result
lists every conversion in ``notes``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from casflutter.uq.interval import IntervalResult, interval
from casflutter.uq.parameters import Normal, TriangularFuzzy, UncertainSet
from casflutter.uq.perturbation import context

__all__ = ["DEFAULT_ALPHAS", "FuzzyResult", "as_fuzzy", "fuzzy"]

DEFAULT_ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)


def as_fuzzy(uset: UncertainSet, *, k_sigma: float = 3.0) -> tuple[UncertainSet, tuple]:
    """(set of TriangularFuzzy, notes): non-fuzzy parameters made triangular.

    Normal -> support mean +- ``k_sigma`` std, mode the mean; uniform/interval -> support
    their bounds, mode the midpoint. Correlations are dropped (alpha-cuts are boxes).
    """
    params, notes = [], []
    for p in uset.parameters:
        if isinstance(p, TriangularFuzzy):
            params.append(p)
        elif isinstance(p, Normal):
            lo, hi = p.mean - k_sigma * p.std, p.mean + k_sigma * p.std
            params.append(TriangularFuzzy(p.name, lo, p.mean, hi))
            notes.append(f"{p.name}: normal treated as triangular fuzzy with support mean "
                         f"+- {k_sigma:g} std = [{lo:.6g}, {hi:.6g}], mode {p.mean:.6g}")
        else:
            lo, hi = p.box()
            params.append(TriangularFuzzy(p.name, lo, 0.5 * (lo + hi), hi))
            notes.append(f"{p.name}: {p.kind} treated as triangular fuzzy on [{lo:.6g}, "
                         f"{hi:.6g}] with mode at the midpoint")
    if uset.correlation is not None:
        notes.append("the correlation of the normal parameters is ignored (alpha-cuts are "
                     "boxes)")
    return UncertainSet(tuple(params)), tuple(notes)


@dataclass(frozen=True)
class FuzzyResult:
    """Membership function of a quantity from alpha-cuts of fuzzy parameters.

    ``alphas`` (k,) ascending; ``lower``/``upper`` (k,) the output's alpha-cuts (IPOPT
    optima per level); ``theta_lower``/``theta_upper`` (k, p) where they are attained;
    ``frequency_lower``/``frequency_upper`` (k,) rad/s there; ``nominal`` the value at the
    modes; ``nested`` True when every cut contains the cuts of higher levels (to
    ``nesting_tol``, relative to the support width); ``levels`` the per-level
    `IntervalResult` (same order as ``alphas``); ``notes`` the parameter conversions.
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    parameter: str
    unit: str
    alphas: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    theta_lower: np.ndarray
    theta_upper: np.ndarray
    frequency_lower: np.ndarray
    frequency_upper: np.ndarray
    nominal: float
    nested: bool
    nesting_tol: float
    levels: tuple
    notes: tuple
    elapsed_s: float

    def membership(self, y):
        """Membership grade of output values ``y`` (array-like) in [0, 1].

        Piecewise linear between the cuts on each side of the nominal, from the nested
        envelope of the cuts (identical to the cuts when ``nested``).
        """
        y = np.asarray(y, dtype=float)
        a = self.alphas
        lo = np.minimum.accumulate(self.lower[::-1])[::-1]   # nested envelope
        hi = np.maximum.accumulate(self.upper[::-1])[::-1]
        left = np.interp(y, lo, a, left=0.0, right=1.0)
        right = np.interp(-y, -hi, a, left=0.0, right=1.0)
        return np.minimum(left, right)

    def summary(self) -> str:
        what = (f"flutter {self.parameter}" if self.quantity == "flutter"
                else "Re lam")
        lines = [f"fuzzy alpha-cuts, route {self.route}, {what} of mode {self.mode} "
                 f"({self.unit}): nominal {self.nominal:.8g}; cuts "
                 f"{'nested' if self.nested else 'NOT nested'}"
                 + ("" if self.success else f" -- {self.message}")]
        lines += [f"  note: {n}" for n in self.notes]
        lines.append(f"  {'alpha':>6} {'lower':>15} {'upper':>15} {'width':>12}")
        for a, lo, hi in zip(self.alphas, self.lower, self.upper):
            lines.append(f"  {a:6.3f} {lo:15.8g} {hi:15.8g} {hi - lo:12.5g}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        d = dict(vars(self))
        d["levels"] = [lv.to_dict() for lv in self.levels]
        for k, v in d.items():
            if isinstance(v, np.ndarray):
                d[k] = v.tolist()
            elif isinstance(v, tuple):
                d[k] = list(v)
        return d


def fuzzy(model, uset: UncertainSet, *, alphas=DEFAULT_ALPHAS, quantity: str = "damping",
          route="2", flight=None, mode: int = 2, k_sigma: float = 3.0, multistart: int = 3,
          n_random: int = 0, random_seed: int = 0, vertex_check: bool = True,
          nesting_tol: float = 1e-8, tol: float = 1e-10, max_iter: int = 200,
          ctx=None, start=None) -> FuzzyResult:
    """Membership function of ``quantity`` from alpha-cuts of fuzzy parameters.

    Parameters
    ----------
    model : casflutter.api.Model
    uset : UncertainSet; non-fuzzy parameters are converted by `as_fuzzy` (``k_sigma``)
    alphas : membership levels in [0, 1] (any order; 1 is added if missing)
    quantity, route, flight, mode : as in `casflutter.uq.interval.interval`
    multistart, n_random, vertex_check, tol, max_iter : passed to every level's interval
    nesting_tol : relative (to the support-level width) slack of the nestedness check
    ctx : a prebuilt `UQContext` for the *fuzzy* set of the same quantity
    """
    t0 = time.perf_counter()
    a = np.unique(np.concatenate([np.asarray(alphas, float).ravel(), [1.0]]))
    if a.size < 2 or a[0] < 0.0 or a[-1] > 1.0:
        raise ValueError(f"alphas must lie in [0, 1] and hold at least one level below 1; "
                         f"got {alphas!r}")
    fset, notes = as_fuzzy(uset, k_sigma=k_sigma)
    ctx = context(model, fset, route=route, quantity=quantity, flight=flight,
                  mode=mode, start=start) if ctx is None else ctx
    results: dict[float, IntervalResult] = {}
    prev = None
    for alpha in a[::-1]:                       # 1 (a point) down to the support
        lo, hi = fset.bounds(alpha=float(alpha))
        starts = None if prev is None else {"lower": [prev.theta_lower],
                                            "upper": [prev.theta_upper]}
        if prev is not None and not prev.success:
            starts = None
        res = interval(model, fset, quantity=quantity, route=route, bounds=(lo, hi),
                       multistart=multistart, starts=starts, n_random=n_random,
                       random_seed=random_seed, vertex_check=vertex_check, tol=tol,
                       max_iter=max_iter, ctx=ctx)
        results[float(alpha)] = res
        prev = res
    levels = tuple(results[float(x)] for x in a)
    lower = np.array([r.lower for r in levels])
    upper = np.array([r.upper for r in levels])
    width0 = upper[0] - lower[0]
    slack = nesting_tol * (abs(width0) if math.isfinite(width0) and width0 > 0 else 1.0)
    nested = bool(np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
                  and np.all(np.diff(lower) >= -slack) and np.all(np.diff(upper) <= slack))
    failed = [f"{x:g}" for x, r in zip(a, levels) if not r.success]
    success = not failed and nested
    parts = []
    if failed:
        parts.append(f"interval analysis failed at alpha = {', '.join(failed)}")
    if not nested:
        parts.append("the cuts are not nested (a local optimum at some level)")
    top = levels[-1]
    return FuzzyResult(
        success=success, message="; ".join(parts) or f"{len(a)} alpha-cuts",
        quantity=quantity, route=top.route, mode=top.mode, names=fset.names,
        parameter=top.parameter, unit=top.unit, alphas=a, lower=lower, upper=upper,
        theta_lower=np.array([r.theta_lower for r in levels]),
        theta_upper=np.array([r.theta_upper for r in levels]),
        frequency_lower=np.array([r.frequency_lower for r in levels]),
        frequency_upper=np.array([r.frequency_upper for r in levels]),
        nominal=float(top.nominal), nested=nested, nesting_tol=float(nesting_tol),
        levels=levels, notes=notes, elapsed_s=time.perf_counter() - t0)
