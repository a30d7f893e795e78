"""Worst cases over an uncertainty set by IPOPT (full-space formulation).

Two quantities (``quantity=``):

``"damping"``  Re lam (1/s) of one aeroelastic mode at a fixed flight condition. NLP
               variables ``[z (p), Re p_s (2m), Im p_s (2m), Re lam, Im lam]``; equality
               constraints ``E(p_s, lam, theta) = 0`` (the route's CasADi residual) and the
               normalisation ``s^H p_s = 1`` (s the mean eigenvector); objective
               ``+- Re lam / lam_scale``.
``"flutter"``  the flutter value of the case's flutter parameter (speed m/s here, altitude
               km for Mach/altitude cases, ...). NLP variables ``[z (p), Re p_s, Im p_s,
               kappa, mu_s]``: the Hopf unknowns of `casflutter.stability.flutter.HopfProblem`
               (lam = i kappa, mu = mu_ref mu_s); equality constraints the Hopf residual
               (E(i kappa) = 0 and the normalisation); objective ``+- mu_s``.

theta = theta_c + h * z, with (theta_c, h) the centre and half-widths of the set's bounding
box, so the scaled variables lie in [-1, 1]. Uncertainty sets (``set_kind=``):

``"box"``        the box of ``uset.bounds(k_sigma)`` (or ``bounds=``) as variable bounds;
``"ellipsoid"``  ``(theta - mean)^T Sigma^-1 (theta - mean) <= r^2`` with Sigma the set's
                 covariance and r from ``confidence`` (chi-square, `ellipsoid_radius`) or
                 ``radius``; one IPOPT inequality ``z^T R^-1 z <= 1`` (R the correlation:
                 the bounding box is mean +- r std);
``"polytope"``   ``A theta <= b`` (and optionally ``A_eq theta = b_eq``, e.g. a fixed total
                 mass) inside the box, as linear IPOPT constraints.

IPOPT with the limited-memory Hessian (docs/architecture.md §7: Callbacks provide first
derivatives only). Multi-start from the first-order (linearised) worst case over the same
set (`worst_case_box` / `worst_case_ellipsoid` / `worst_case_polytope`, reported beside the
optimum), the set's centre, then corners (box corners; scaled onto the ellipsoid; vertices
of the polytope). Each start's unknowns come from the route's numeric solve at the start
theta, and each optimum is re-evaluated independently (the route's Newton for damping, a
plain `solve_flutter` for flutter); an optimum whose re-evaluated value differs from
IPOPT's (another branch) is discarded. Independent checks reported beside the optimum:
every vertex for p <= 10 (box corners, or the polytope's vertices by enumeration), and
``n_random`` seeded points of the set (uniform in the box / polytope, uniform directions on
the ellipsoid's *boundary*).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from casflutter.errors import NonPhysicalError
from casflutter.flight import flight_parameter_expressions
from casflutter.stability.flutter import solve_flutter
from casflutter.stability.residual import normalisation
from casflutter.uq.linearised import (
    LinearisedWorstCase,
    ellipsoid_radius,
    worst_case_box,
    worst_case_ellipsoid,
    worst_case_polytope,
)
from casflutter.uq.perturbation import context, perturbation
from casflutter.uq.sampling import random_box_points, uniform_design, vertices

__all__ = [
    "MAX_VERTEX_P",
    "QUANTITY_UNITS",
    "SET_KINDS",
    "FORMULATIONS",
    "IntervalResult",
    "UncertaintySet",
    "interval",
    "uncertainty_set",
]

MAX_VERTEX_P = 10
SET_KINDS = ("box", "ellipsoid", "polytope")
QUANTITY_UNITS = {"speed": "m/s", "altitude": "km", "density": "kg/m^3",
                  "dynamic_pressure": "Pa"}
# polytope vertex enumeration: at most this many candidate active sets
_MAX_VERTEX_COMBINATIONS = 20000
# an optimum re-evaluated by the numeric solver must agree with IPOPT's value to this
# (relative to max(1, |value|)): otherwise the re-solve found another branch
_BRANCH_RTOL = 1e-6


@dataclass(frozen=True)
class IntervalResult:
    """Lower/upper bound of the quantity over the set, with where they are attained.

    ``lower``/``upper`` are the best IPOPT optima only (each re-evaluated by the route's
    numeric solver); the vertex, random and linearised values are independent checks.

    ``quantity`` "damping" (Re lam, 1/s, at the flight condition ``speed``/``density``)
    or "flutter" (the flutter value of ``parameter``, in ``unit``).
    ``theta_lower``/``theta_upper`` (p,) the optimal parameters; ``active_lower``/
    ``active_upper`` the constraints active there ("name:lower"/"name:upper" box bounds,
    "ellipsoid", "row k" of A theta <= b, "eq k"); ``frequency_lower``/``frequency_upper``
    the mode's frequency (rad/s) there (Im lam, or the flutter frequency);
    ``vertex_*`` the best vertex values (NaN when p > 10, for an ellipsoid, or when the
    polytope has too many candidate vertices), ``random_*`` those of ``random_count`` seeded
    points of the set (NaN when none); ``linearised`` the first-order estimate over the
    same set (IPOPT's first start). ``box_lower``/``box_upper`` the set's bounding box.
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    box_lower: np.ndarray
    box_upper: np.ndarray
    lower: float
    upper: float
    theta_lower: np.ndarray
    theta_upper: np.ndarray
    active_lower: tuple
    active_upper: tuple
    nominal: float
    vertex_lower: float
    vertex_upper: float
    vertex_theta_lower: np.ndarray | None
    vertex_theta_upper: np.ndarray | None
    random_lower: float
    random_upper: float
    linearised: LinearisedWorstCase
    starts: int
    converged_starts: int
    nlp_iterations: int
    speed: float
    density: float
    elapsed_s: float
    set_kind: str = "box"
    parameter: str = ""
    unit: str = "1/s"
    frequency_lower: float = math.nan
    frequency_upper: float = math.nan
    frequency_nominal: float = math.nan
    radius: float = math.nan
    vertex_count: int = 0
    random_count: int = 0
    branch_rejections: int = 0

    @property
    def width(self) -> float:
        return self.upper - self.lower

    def _what(self) -> str:
        if self.quantity == "flutter":
            return f"flutter {self.parameter} of mode {self.mode}"
        return f"Re lam of mode {self.mode} at U = {self.speed:.6g} m/s"

    def summary(self) -> str:
        fmt = lambda th: ", ".join(f"{n}={v:.6g}" for n, v in zip(self.names, th))
        over = self.set_kind + ("" if math.isnan(self.radius) else f" (r = {self.radius:.4g})")
        lines = [(f"interval over a {over}, route {self.route}, {self._what()}: "
                  f"[{self.lower:.8g}, {self.upper:.8g}] {self.unit} (nominal "
                  f"{self.nominal:.8g}); {self.converged_starts}/{self.starts} IPOPT runs "
                  f"converged" + ("" if self.success else f" -- {self.message}")),
                 (f"  lower at {fmt(self.theta_lower)}; frequency "
                  f"{self.frequency_lower:.6g} rad/s; active: "
                  f"{', '.join(self.active_lower) or 'none'}"),
                 (f"  upper at {fmt(self.theta_upper)}; frequency "
                  f"{self.frequency_upper:.6g} rad/s; active: "
                  f"{', '.join(self.active_upper) or 'none'}"),
                 (f"  vertices ({self.vertex_count}): [{self.vertex_lower:.8g}, "
                  f"{self.vertex_upper:.8g}]; random points ({self.random_count}): "
                  f"[{self.random_lower:.8g}, {self.random_upper:.8g}]; linearised: "
                  f"[{self.linearised.minimum:.8g}, {self.linearised.maximum:.8g}]")]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        d = dict(vars(self))
        d["names"] = list(self.names)
        d["linearised"] = self.linearised.to_dict()
        for k, v in d.items():
            if isinstance(v, np.ndarray):
                d[k] = v.tolist()
            elif isinstance(v, tuple):
                d[k] = list(v)
        return d


# -- uncertainty sets ----------------------------------------------------------------------
def _active(theta, lo, hi, names, tol=1e-6):
    act = []
    for n, t, a, b in zip(names, theta, lo, hi):
        w = b - a
        if w <= 0:
            continue
        if abs(t - a) <= tol * w:
            act.append(f"{n}:lower")
        elif abs(t - b) <= tol * w:
            act.append(f"{n}:upper")
    return tuple(act)


@dataclass(frozen=True)
class UncertaintySet:
    """A box, ellipsoid or polytope in the parameters, with its scaled (z) form.

    ``lower``/``upper`` (p,) the bounding box (the box itself for "box" and "polytope");
    ``mean`` (p,) the nominal point (the linearisation point); "ellipsoid": ``cov`` (p, p)
    and ``radius``; "polytope": ``A`` (k, p), ``b`` (k,), optional ``A_eq``, ``b_eq``, all
    on theta itself. Use `uncertainty_set` to build one from an `UncertainSet`.
    """

    kind: str
    names: tuple
    mean: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    cov: np.ndarray | None = None
    radius: float = math.nan
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    A_eq: np.ndarray | None = None
    b_eq: np.ndarray | None = None

    # -- scaling ----------------------------------------------------------------------------
    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def half(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    @property
    def size(self) -> int:
        return self.mean.size

    def to_z(self, theta) -> np.ndarray:
        return np.divide(np.asarray(theta, float) - self.centre, self.half,
                         out=np.zeros(self.size), where=self.half > 0)

    def to_theta(self, z) -> np.ndarray:
        return self.centre + self.half * np.asarray(z, float)

    def _corr_inv(self):
        s = np.sqrt(np.diag(self.cov))
        return np.linalg.inv(self.cov / np.outer(s, s))

    def _linear_z(self, A, b):
        """Rows of A theta <= b in z, each scaled to unit norm: (A_z, b_z)."""
        Az = A * self.half[None, :]
        bz = b - A @ self.centre
        norm = np.linalg.norm(Az, axis=1)
        norm[norm == 0] = 1.0
        return Az / norm[:, None], bz / norm

    # -- NLP pieces -------------------------------------------------------------------------
    def constraints(self, z):
        """(g, lbg, ubg) of the set's constraints on the CasADi vector z (beyond bounds)."""
        if self.kind == "ellipsoid":
            Ri = self._corr_inv()
            return ca.bilin(ca.DM(Ri), z, z) - 1.0, [-np.inf], [0.0]
        if self.kind == "polytope":
            g, lb, ub = [], [], []
            if self.A is not None:
                Az, bz = self._linear_z(self.A, self.b)
                g.append(ca.DM(Az) @ z - ca.DM(bz))
                lb += [-np.inf] * len(bz)
                ub += [0.0] * len(bz)
            if self.A_eq is not None:
                Az, bz = self._linear_z(self.A_eq, self.b_eq)
                g.append(ca.DM(Az) @ z - ca.DM(bz))
                lb += [0.0] * len(bz)
                ub += [0.0] * len(bz)
            if g:
                return ca.vertcat(*g), lb, ub
        return None, [], []

    def project(self, theta) -> np.ndarray:
        """Theta pulled into the set where round-off left it just outside (box clip; onto
        the ellipsoid by radial scaling)."""
        z = np.clip(self.to_z(theta), -1.0, 1.0)
        if self.kind == "ellipsoid":
            q = float(z @ self._corr_inv() @ z)
            if q > 1.0:
                z = z / math.sqrt(q)
        return self.to_theta(z)

    def active(self, theta, tol: float = 1e-6) -> tuple:
        """Constraints holding with equality at theta (relative tolerance ``tol``)."""
        if self.kind == "ellipsoid":
            z = self.to_z(theta)
            return ("ellipsoid",) if float(z @ self._corr_inv() @ z) >= 1.0 - tol else ()
        act = list(_active(theta, self.lower, self.upper, self.names, tol))
        if self.kind == "polytope":
            if self.A is not None:
                Az, bz = self._linear_z(self.A, self.b)
                slack = bz - Az @ self.to_z(theta)
                act += [f"row {k}" for k in np.flatnonzero(slack <= tol)]
            if self.A_eq is not None:
                act += [f"eq {k}" for k in range(self.A_eq.shape[0])]
        return tuple(act)

    def contains(self, theta, tol: float = 1e-9) -> bool:
        z = self.to_z(theta)
        if np.any(np.abs(z) > 1.0 + tol):
            return False
        if self.kind == "ellipsoid":
            return float(z @ self._corr_inv() @ z) <= 1.0 + tol
        if self.kind == "polytope":
            if self.A is not None:
                Az, bz = self._linear_z(self.A, self.b)
                if np.any(Az @ z - bz > tol):
                    return False
            if self.A_eq is not None:
                Az, bz = self._linear_z(self.A_eq, self.b_eq)
                if np.any(np.abs(Az @ z - bz) > tol):
                    return False
        return True

    # -- check points -----------------------------------------------------------------------
    def vertex_points(self) -> np.ndarray | None:
        """Box corners (p <= 10), polytope vertices (enumerated), or None."""
        p = self.size
        if p > MAX_VERTEX_P or self.kind == "ellipsoid":
            return None
        if self.kind == "box":
            V = vertices(self.lower, self.upper)
            return np.unique(V, axis=0)
        # polytope: every choice of p - n_eq active inequalities (box faces and A rows)
        free = self.half > 0
        G = [np.eye(p), -np.eye(p)]
        h = [np.ones(p), np.ones(p)]
        if self.A is not None:
            Az, bz = self._linear_z(self.A, self.b)
            G.append(Az)
            h.append(bz)
        G, h = np.vstack(G), np.concatenate(h)
        E = [np.eye(p)[~free]]
        e = [np.zeros(int((~free).sum()))]
        if self.A_eq is not None:
            Az, bz = self._linear_z(self.A_eq, self.b_eq)
            E.append(Az)
            e.append(bz)
        E, e = np.vstack(E), np.concatenate(e)
        k = p - E.shape[0]
        if k < 0 or math.comb(G.shape[0], max(k, 0)) > _MAX_VERTEX_COMBINATIONS:
            return None
        out = []
        for rows in itertools.combinations(range(G.shape[0]), k):
            M = np.vstack([E, G[list(rows)]])
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            z = np.linalg.solve(M, np.concatenate([e, h[list(rows)]]))
            if np.all(G @ z - h <= 1e-9) and np.all(np.abs(E @ z - e) <= 1e-9):
                out.append(np.clip(z, -1, 1))
        if not out:
            return None
        Z = np.unique(np.round(np.array(out), 12), axis=0)
        return np.array([self.to_theta(z) for z in Z])

    def random_points(self, n: int, seed: int = 0) -> np.ndarray:
        """(n', p) seeded points of the set: uniform in the box; uniform in the box and
        kept where feasible for a polytope (equalities by orthogonal projection first);
        on the *boundary* of the ellipsoid (uniform directions of the whitened ball)."""
        if n <= 0:
            return np.zeros((0, self.size))
        if self.kind == "box":
            return random_box_points(self.lower, self.upper, n, seed=seed)
        if self.kind == "ellipsoid":
            from scipy.special import ndtri

            u = ndtri(uniform_design(n, self.size, method="random", seed=seed))
            s = np.sqrt(np.diag(self.cov))
            Lc = np.linalg.cholesky(self.cov / np.outer(s, s))
            Z = (u / np.linalg.norm(u, axis=1, keepdims=True)) @ Lc.T
            return np.array([self.to_theta(z) for z in Z])
        out = []
        P = None
        if self.A_eq is not None:
            Az, bz = self._linear_z(self.A_eq, self.b_eq)
            pinv = np.linalg.pinv(Az)
            P = (np.eye(self.size) - pinv @ Az, pinv @ bz)
        for trial in range(200):
            Z = 2 * uniform_design(n, self.size, method="random", seed=seed + trial) - 1
            if P is not None:
                Z = Z @ P[0].T + P[1]
            out += [self.to_theta(z) for z in Z if self.contains(self.to_theta(z))]
            if len(out) >= n:
                break
        return np.array(out[:n]) if out else np.zeros((0, self.size))

    def corner_starts(self, count: int) -> list:
        """Up to ``count`` extra starting points: box corners, the corners scaled onto the
        ellipsoid, or the polytope's vertices."""
        if count <= 0:
            return []
        if self.kind == "polytope":
            V = self.vertex_points()
            return [] if V is None else list(V[:count])
        starts = []
        Ri = self._corr_inv() if self.kind == "ellipsoid" else None
        for bits in itertools.islice(itertools.product((-1.0, 1.0), repeat=self.size),
                                     count):
            z = np.array(bits)
            if Ri is not None:
                z = z / math.sqrt(float(z @ Ri @ z))
            starts.append(self.to_theta(z))
        return starts

    def linearised(self, y0, gradient, names) -> LinearisedWorstCase:
        """First-order worst case of ``y0 + g . (theta - mean)`` over this set."""
        if self.kind == "ellipsoid":
            return worst_case_ellipsoid(y0, gradient, self.mean, self.cov,
                                        radius=self.radius, names=names)
        if self.kind == "polytope":
            return worst_case_polytope(y0, gradient, self.mean, self.A, self.b, self.lower,
                                       self.upper, A_eq=self.A_eq, b_eq=self.b_eq,
                                       names=names)
        return worst_case_box(y0, gradient, self.mean, self.lower, self.upper, names=names)


def uncertainty_set(uset, set_kind: str = "box", *, k_sigma: float = 3.0, bounds=None,
                    confidence: float | None = None, radius: float | None = None,
                    A=None, b=None, A_eq=None, b_eq=None) -> UncertaintySet:
    """The uncertainty set of `interval` from an `UncertainSet`.

    ``"box"``: ``bounds`` ``(lower, upper)`` or ``uset.bounds(k_sigma)``. ``"ellipsoid"``:
    the set's covariance with r from ``confidence`` (chi-square with p degrees of freedom)
    or ``radius`` (default r = ``k_sigma``). ``"polytope"``: ``A theta <= b`` (and
    ``A_eq theta = b_eq``) inside the box.
    """
    if set_kind not in SET_KINDS:
        raise ValueError(f"unknown set_kind {set_kind!r}; choose from {SET_KINDS}")
    names = uset.names
    mean = np.asarray(uset.mean, float)
    if set_kind == "ellipsoid":
        if A is not None or A_eq is not None or bounds is not None:
            raise ValueError("an ellipsoid takes no bounds= or A/b constraints")
        if confidence is not None and radius is not None:
            raise ValueError("give confidence= or radius=, not both")
        cov = np.asarray(uset.covariance(), float)
        s = np.sqrt(np.diag(cov))
        if np.linalg.eigvalsh(cov / np.outer(s, s)).min() <= 1e-12:
            raise ValueError("the ellipsoid needs a positive definite covariance")
        r = (ellipsoid_radius(confidence, uset.size) if confidence is not None
             else float(k_sigma if radius is None else radius))
        if not r > 0:
            raise ValueError(f"ellipsoid radius must be positive, not {r}")
        return UncertaintySet("ellipsoid", names, mean, mean - r * s, mean + r * s,
                              cov=cov, radius=r)
    if confidence is not None or radius is not None:
        raise ValueError(f"confidence=/radius= apply to ellipsoids, not a {set_kind}")
    lo, hi = uset.bounds(k_sigma) if bounds is None else (np.asarray(bounds[0], float),
                                                          np.asarray(bounds[1], float))
    if lo.shape != mean.shape or hi.shape != mean.shape or np.any(lo > hi):
        raise ValueError(f"bounds must be two ({uset.size},) arrays with lower <= upper")
    if np.any(mean < lo) or np.any(mean > hi):
        raise ValueError("the nominal parameters lie outside the box")
    if set_kind == "box":
        if A is not None or A_eq is not None:
            raise ValueError("A/b constraints make a polytope: set_kind='polytope'")
        return UncertaintySet("box", names, mean, lo, hi)
    arr = lambda v, nd: None if v is None else (np.atleast_2d(np.asarray(v, float)) if nd == 2
                                                else np.atleast_1d(np.asarray(v, float)))
    A, b, A_eq, b_eq = arr(A, 2), arr(b, 1), arr(A_eq, 2), arr(b_eq, 1)
    if A is None and A_eq is None:
        raise ValueError("a polytope needs A and b (or A_eq and b_eq)")
    for M, v, label in ((A, b, "A/b"), (A_eq, b_eq, "A_eq/b_eq")):
        if (M is None) != (v is None):
            raise ValueError(f"give both of {label}, or neither")
        if M is not None and (M.shape[1] != uset.size or v.shape != (M.shape[0],)):
            raise ValueError(f"{label}: need ({M.shape[0]}, {uset.size}) and "
                             f"({M.shape[0]},), got {M.shape} and {v.shape}")
    return UncertaintySet("polytope", names, mean, lo, hi, A=A, b=b, A_eq=A_eq, b_eq=b_eq)


# -- the full-space NLP -------------------------------------------------------------------
class _Quantity:
    """Per-quantity pieces: NLP unknowns and residual, numeric start/check solves."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.residual = ctx.residual()
        self.m = self.residual.n_modes
        self.n = 4 * self.m + 2


class _Damping(_Quantity):
    def __init__(self, ctx):
        super().__init__(ctx)
        lam = ctx.mean.solution.eigenvalue
        self.scale = max(abs(lam.real), 1e-3 * abs(lam))
        self.to_physical = float(ctx.mean.flight.speed / ctx.model.system.ref_length)

    def equations(self, q, theta):
        m, mean = self.m, self.ctx.mean
        p_re, p_im = q[: 2 * m], q[2 * m: 4 * m]
        fl = mean.flight
        E_re, E_im = self.residual.expression(p_re, p_im, q[4 * m], q[4 * m + 1], theta,
                                              fl.speed, fl.density)
        n_re, n_im = normalisation(mean.solution.eigenvector, p_re, p_im)
        return ca.vertcat(E_re, E_im, n_re, n_im)

    def objective(self, q):
        return q[4 * self.m] / self.scale

    def value_of(self, q):
        return float(q[4 * self.m]) * self.to_physical

    def bounds(self):
        return np.full(self.n, -np.inf), np.full(self.n, np.inf)

    def start(self, full_theta):
        sol = self.ctx.route.eigen(self.ctx.mean, full_theta)
        if not sol.success:
            return None
        s = self.ctx.mean.solution.eigenvector
        pv = sol.eigenvector / np.vdot(s, sol.eigenvector)
        return np.concatenate([pv.real, pv.imag, [sol.eigenvalue.real, sol.eigenvalue.imag]])

    def check(self, full_theta):
        """(value, frequency rad/s) by the numeric solve, NaN if it fails."""
        sol = self.ctx.route.eigen(self.ctx.mean, full_theta)
        if not sol.success:
            return math.nan, math.nan
        lam = sol.eigenvalue_physical
        return float(lam.real), float(lam.imag)


class _Flutter(_Quantity):
    """Hopf unknowns ``[Re p_s, Im p_s, kappa, mu_s]`` (as `solve_flutter`'s), equations
    built here from the route's residual and `flight_parameter_expressions`; the numeric
    start/check is a plain `solve_flutter` from the mean Hopf point."""

    def __init__(self, ctx):
        super().__init__(ctx)
        fp = ctx.flutter
        self.parameter = ctx.parameter
        self.mu_ref = 1.0 if self.parameter == "altitude" else abs(fp.value)
        p0 = np.asarray(fp.eigenvector, complex)
        self.s = p0 / np.vdot(p0, p0)
        self.L = ctx.model.system.ref_length

    def equations(self, q, theta):
        m = self.m
        p_re, p_im = q[: 2 * m], q[2 * m: 4 * m]
        kappa, mu = q[4 * m], self.mu_ref * q[4 * m + 1]
        speed, density = flight_parameter_expressions(self.parameter, mu,
                                                      self.ctx.mean.flight)
        E_re, E_im = self.residual.expression(p_re, p_im, 0, kappa, theta, speed, density)
        n_re, n_im = normalisation(self.s, p_re, p_im)
        return ca.vertcat(E_re, E_im, n_re, n_im)

    def objective(self, q):
        return q[4 * self.m + 1]

    def value_of(self, q):
        return float(q[4 * self.m + 1]) * self.mu_ref

    def bounds(self):
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        lo[4 * self.m] = 0.0                      # kappa >= 0
        if self.parameter != "altitude":
            lo[4 * self.m + 1] = 0.0              # speed, density, q > 0
        return lo, hi

    def _point(self, full_theta):
        fp = self.ctx.flutter
        lam0 = 1j * fp.frequency * self.L / fp.speed
        return solve_flutter(self.residual, self.ctx.mean.flight, self.parameter, fp.value,
                             lam0, fp.eigenvector, theta=full_theta,
                             mode=self.ctx.mean.mode, sensitivities=False)

    def start(self, full_theta):
        pt = self._point(full_theta)
        if not pt.success:
            return None
        p = np.asarray(pt.eigenvector, complex)
        p = p / np.vdot(self.s, p)
        kappa = pt.frequency * self.L / pt.speed
        return np.concatenate([p.real, p.imag, [kappa, pt.value / self.mu_ref]])

    def check(self, full_theta):
        pt = self._point(full_theta)
        if not pt.success:
            return math.nan, math.nan
        return float(pt.value), float(pt.frequency)


class _FullSpaceNLP:
    """The full-space NLP of one route and set, built once and solved from many starts."""

    def __init__(self, quantity: _Quantity, uset_: UncertaintySet, *, tol, max_iter):
        ctx = quantity.ctx
        self.q = quantity
        self.set = uset_
        p = uset_.size
        self.p = p
        sel = np.zeros((ctx.mean.theta.size, p))
        sel[ctx.smap.indices, np.arange(p)] = 1.0
        base = ctx.smap.base.copy()
        base[ctx.smap.indices] = 0.0
        x = ca.MX.sym("x", p + quantity.n)
        z = x[:p]
        theta = ca.DM(base) + ca.DM(sel) @ (ca.DM(uset_.centre) + ca.DM(uset_.half) * z)
        unknowns = x[p:]
        g = [quantity.equations(unknowns, theta)]
        self.n_eq = g[0].shape[0]
        lbg, ubg = [0.0] * self.n_eq, [0.0] * self.n_eq
        gs, lb, ub = uset_.constraints(z)
        if gs is not None:
            g.append(gs)
            lbg += list(lb)
            ubg += list(ub)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        self.sign = ca.MX.sym("sign")
        nlp = {"x": x, "p": self.sign, "f": self.sign * quantity.objective(unknowns),
               "g": ca.vertcat(*g)}
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": tol,
                "ipopt.max_iter": max_iter}
        self.solver = ca.nlpsol("interval", "ipopt", nlp, opts)
        fixed = uset_.half <= 0
        zlo, zhi = np.where(fixed, 0.0, -1.0), np.where(fixed, 0.0, 1.0)
        qlo, qhi = quantity.bounds()
        self.lbx = np.concatenate([zlo, qlo])
        self.ubx = np.concatenate([zhi, qhi])

    def start(self, theta):
        """x0 from the numeric solve at theta (p,), or None if it fails there."""
        x0 = self.q.start(self.q.ctx.smap.full(theta))
        if x0 is None:
            return None
        return np.concatenate([self.set.to_z(theta), x0])

    def solve(self, x0, sign):
        """(theta, IPOPT value, success, iterations)."""
        x0 = np.clip(x0, self.lbx, self.ubx)
        out = self.solver(x0=x0, p=sign, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                          ubg=self.ubg)
        stats = self.solver.stats()
        x = np.array(out["x"]).ravel()
        theta = self.set.project(self.set.to_theta(x[: self.p]))
        return (theta, self.q.value_of(x[self.p:]), bool(stats.get("success", False)),
                int(stats.get("iter_count", 0)))


class _NestedNLP:
    """The nested formulation: IPOPT over the set variables z only; the quantity's
    unknowns come from an inner CasADi rootfinder (started from the solution at the set's
    centre), whose implicit-function derivatives give IPOPT its gradient. Smaller NLP,
    but every IPOPT iterate pays an inner Newton solve."""

    def __init__(self, quantity: _Quantity, uset_: UncertaintySet, *, tol, max_iter):
        ctx = quantity.ctx
        self.q, self.set = quantity, uset_
        p = uset_.size
        self.p = p
        n_theta = ctx.mean.theta.size
        sel = np.zeros((n_theta, p))
        sel[ctx.smap.indices, np.arange(p)] = 1.0
        base = ctx.smap.base.copy()
        base[ctx.smap.indices] = 0.0
        q_sym, th_sym = ca.MX.sym("q", quantity.n), ca.MX.sym("theta", n_theta)
        g = ca.Function("inner", [q_sym, th_sym], [quantity.equations(q_sym, th_sym)])
        self.inner = ca.rootfinder("inner", "newton", g, {"abstol": 1e-11, "max_iter": 40,
                                                          "error_on_fail": False})
        self.q0 = quantity.start(ctx.smap.full(uset_.centre))
        if self.q0 is None:
            raise RuntimeError("the numeric solve failed at the centre of the set")
        z = ca.MX.sym("z", p)
        theta = ca.DM(base) + ca.DM(sel) @ (ca.DM(uset_.centre) + ca.DM(uset_.half) * z)
        q_star = self.inner(ca.DM(self.q0), theta)
        self._q_of_z = ca.Function("q_of_z", [z], [q_star])
        self.sign = ca.MX.sym("sign")
        gs, lb, ub = uset_.constraints(z)
        nlp = {"x": z, "p": self.sign, "f": self.sign * quantity.objective(q_star)}
        if gs is not None:
            nlp["g"] = gs
        self.lbg = np.array(lb) if gs is not None else np.zeros(0)
        self.ubg = np.array(ub) if gs is not None else np.zeros(0)
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": tol,
                "ipopt.max_iter": max_iter}
        self.solver = ca.nlpsol("interval_nested", "ipopt", nlp, opts)
        fixed = uset_.half <= 0
        self.lbx, self.ubx = np.where(fixed, 0.0, -1.0), np.where(fixed, 0.0, 1.0)

    def start(self, theta):
        return self.set.to_z(theta)

    def solve(self, x0, sign):
        x0 = np.clip(x0, self.lbx, self.ubx)
        out = self.solver(x0=x0, p=sign, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                          ubg=self.ubg)
        stats = self.solver.stats()
        z = np.array(out["x"]).ravel()
        q = np.array(self._q_of_z(z)).ravel()
        theta = self.set.project(self.set.to_theta(z))
        return (theta, self.q.value_of(q), bool(stats.get("success", False)),
                int(stats.get("iter_count", 0)))


FORMULATIONS = {"full": _FullSpaceNLP, "nested": _NestedNLP}


def _extra_starts(starts, key):
    if starts is None:
        return []
    if isinstance(starts, dict):
        return [np.asarray(t, float) for t in starts.get(key, ())]
    return [np.asarray(t, float) for t in starts]


def interval(model, uset, *, quantity: str = "damping", route="2", k_sigma: float = 3.0,
             set_kind: str = "box", confidence: float | None = None,
             radius: float | None = None, A=None, b=None, A_eq=None, b_eq=None,
             bounds=None, multistart: int = 3, starts=None, flight=None, mode: int = 2,
             n_random: int = 0, random_seed: int = 0, vertex_check: bool = True,
             formulation: str = "full", tol: float = 1e-10, max_iter: int = 200,
             ctx=None, start=None) -> IntervalResult:
    """Lower and upper bounds of ``quantity`` over an uncertainty set of ``uset``.

    Parameters
    ----------
    model : casflutter.api.Model
    uset : UncertainSet (its mean is the nominal and linearisation point)
    quantity : "damping" (Re lam, 1/s, of ``mode`` at ``flight``) or "flutter" (the
        flutter value of the case's flutter parameter: lowest = worst case)
    route : "1", "2" or "3"
    k_sigma : the box is ``uset.bounds(k_sigma)`` (normals at mean +- k sigma) unless
        ``bounds=(lower, upper)`` is given; the default ellipsoid radius
    set_kind : "box", "ellipsoid" (covariance of ``uset`` at ``confidence`` or
        ``radius``) or "polytope" (``A theta <= b``, ``A_eq theta = b_eq`` inside the box)
    multistart : IPOPT starts per bound: the linearised worst case, the centre, then
        corners (see the module docstring)
    starts : further starting thetas (p,) for both bounds, or ``{"lower": [...],
        "upper": [...]}`` (e.g. the optima of a nested set); tried after the others
    n_random : also evaluate this many seeded points of the set (reported beside)
    vertex_check : evaluate every vertex when p <= 10 (box corners; polytope vertices)
    formulation : "full" (theta and the solver unknowns are NLP variables, the residual
        is a constraint; default) or "nested" (theta only; an inner rootfinder solves
        for the unknowns)
    ctx : a prebuilt `UQContext` of the same quantity (reuse across analyses)
    start : (lam convective, p) of the mean solve (:func:`casflutter.uq.perturbation.context`)
    """
    t0 = time.perf_counter()
    if quantity not in ("damping", "flutter"):
        raise ValueError(f"unknown quantity {quantity!r}; choose 'damping' or 'flutter'")
    if formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {formulation!r}; choose from "
                         f"{sorted(FORMULATIONS)}")
    ctx = context(model, uset, route=route, quantity=quantity, flight=flight,
                  mode=mode, start=start) if ctx is None else ctx
    if ctx.quantity != quantity:
        raise ValueError(f"ctx was built for quantity {ctx.quantity!r}, not {quantity!r}")
    uset_ = uncertainty_set(uset, set_kind, k_sigma=k_sigma, bounds=bounds,
                            confidence=confidence, radius=radius, A=A, b=b, A_eq=A_eq,
                            b_eq=b_eq)
    names = uset.names
    pert = perturbation(model, uset, quantity=quantity, route=route, ctx=ctx)
    lin = uset_.linearised(pert.value, pert.gradient, names)
    q = _Damping(ctx) if quantity == "damping" else _Flutter(ctx)
    def check(theta):
        # points of the set where the model is not physical (e.g. a section with
        # r_alpha^2 < x_alpha^2 at a box corner) are skipped, not fatal
        try:
            return q.check(ctx.smap.full(theta))
        except NonPhysicalError:
            return math.nan, math.nan

    def extremes(points):
        if points is None or len(points) == 0:
            return (math.nan, math.nan, None, None), 0
        vals = np.array([check(t)[0] for t in points])
        if np.all(np.isnan(vals)):
            return (math.nan, math.nan, None, None), len(points)
        i, j = np.nanargmin(vals), np.nanargmax(vals)
        return (float(vals[i]), float(vals[j]), points[i], points[j]), len(points)

    vertex, n_vertex = extremes(uset_.vertex_points() if vertex_check else None)
    random, n_rand = extremes(uset_.random_points(n_random, seed=random_seed))

    best = {}
    runs = converged = iterations = rejected = 0
    if np.all(uset_.half <= 0):
        # degenerate set (a single point, e.g. the alpha = 1 cut of fuzzy numbers)
        v, w = check(uset_.centre)
        runs = converged = int(math.isfinite(v))
        if runs:
            best = {"lower": (v, uset_.centre, w), "upper": (v, uset_.centre, w)}
    else:
        nlp = FORMULATIONS[formulation](q, uset_, tol=tol, max_iter=max_iter)
        corners = uset_.corner_starts(max(multistart - 2, 0))
        for sign, lin_theta, key in ((1.0, lin.theta_min, "lower"),
                                     (-1.0, lin.theta_max, "upper")):
            cand = [uset_.project(lin_theta), uset_.project(uset_.centre)] + corners
            cand = cand[:max(multistart, 1)] + _extra_starts(starts, key)
            for th0 in cand:
                try:
                    x0 = nlp.start(uset_.project(th0))
                except NonPhysicalError:
                    continue
                if x0 is None:
                    continue
                runs += 1
                try:
                    theta, v_nlp, ok, it = nlp.solve(x0, sign)
                    iterations += it
                    if not ok:
                        continue
                    # independent re-evaluation at the optimum: exact value, same branch
                    v, _, _, _, w = ctx.evaluate(theta)
                except (NonPhysicalError, RuntimeError):
                    # IPOPT stepped where the model is not physical (a Callback failed)
                    continue
                if not math.isfinite(v):
                    continue
                if abs(v - v_nlp) > _BRANCH_RTOL * max(1.0, abs(v)):
                    rejected += 1
                    continue
                converged += 1
                if key not in best or sign * v < sign * best[key][0]:
                    best[key] = (v, theta, w)
    success = "lower" in best and "upper" in best
    nan_theta = np.full(uset.size, math.nan)
    lower, th_l, w_l = best.get("lower", (math.nan, nan_theta, math.nan))
    upper, th_u, w_u = best.get("upper", (math.nan, nan_theta, math.nan))
    message = f"{converged} of {runs} IPOPT runs converged"
    if rejected:
        message += f" ({rejected} optima rejected: the re-solve found another branch)"
    fl = ctx.mean.flight
    parameter = ctx.parameter if quantity == "flutter" else ""
    return IntervalResult(
        success=success and converged > 0, message=message,
        quantity=quantity, route=ctx.route.name, mode=int(ctx.mean.mode + 1), names=names,
        box_lower=uset_.lower, box_upper=uset_.upper, lower=float(lower), upper=float(upper),
        theta_lower=np.asarray(th_l, float), theta_upper=np.asarray(th_u, float),
        active_lower=uset_.active(th_l) if "lower" in best else (),
        active_upper=uset_.active(th_u) if "upper" in best else (),
        nominal=float(pert.value), vertex_lower=vertex[0], vertex_upper=vertex[1],
        vertex_theta_lower=vertex[2], vertex_theta_upper=vertex[3],
        random_lower=random[0], random_upper=random[1], linearised=lin, starts=runs,
        converged_starts=converged, nlp_iterations=iterations, speed=float(fl.speed),
        density=float(fl.density), elapsed_s=time.perf_counter() - t0,
        set_kind=uset_.kind, parameter=parameter,
        unit=QUANTITY_UNITS.get(parameter, "") if quantity == "flutter" else "1/s",
        frequency_lower=float(w_l), frequency_upper=float(w_u),
        frequency_nominal=float(pert.frequency), radius=float(uset_.radius),
        vertex_count=n_vertex, random_count=n_rand, branch_rejections=rejected)
