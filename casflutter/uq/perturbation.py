"""First-order perturbation: exact sensitivities, normalised sensitivities, moments.

Quantities (``quantity=``):

``"damping"``  Re lam (1/s) of one aeroelastic mode at a fixed flight condition; the
               gradient is the implicit-function derivative of the route's CasADi residual
               (`casflutter.stability.flutter.eigen_sensitivity`).
``"flutter"``  the flutter value of the case's flutter parameter (speed m/s, altitude km,
               ...) by the direct Hopf solve of the route's residual, warm-started from the
               mean eigen-solution at the flight condition; gradient from
               ``FlutterPoint.sensitivities``.

Normalised sensitivities are ``theta_bar / value * d value / d theta`` (as the founding
study plots them). The first-order mean is the value at the mean, the standard deviation
``sqrt(g^T Sigma g)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from casflutter.stability.flutter import eigen_sensitivity, solve_flutter
from casflutter.stability.routes import RouteNotAvailableError, get_route
from casflutter.uq.adapt import StructureMap
from casflutter.uq.linearised import first_order_moments, gaussian_pdf

__all__ = ["PerturbationResult", "perturbation", "QUANTITIES", "UQContext", "context",
           "flutter_parameter"]

QUANTITIES = ("damping", "flutter")


def flutter_parameter(model) -> str:
    """The case's flutter parameter (analyses.flutter.parameter, else the sweep's)."""
    p = getattr(getattr(model.case.analyses, "flutter", None), "parameter", None)
    if p is None and model.case.flight.sweep is not None:
        p = model.case.flight.sweep.parameter
    return p or "speed"


@dataclass
class UQContext:
    """Everything a UQ analysis shares across samples for one route.

    ``mean`` is the route-independent MeanState at the uncertain set's mean; ``smap``
    maps set vectors to the structure's; ``flutter`` the mean FlutterPoint of the route
    (quantity "flutter" only).
    """

    model: object
    uset: object
    route: object
    quantity: str
    mean: object
    smap: StructureMap
    parameter: str
    flutter: object = None
    #: the interface resolvent of the damping samples ("series": the interface basis;
    #: None: the route's own)
    resolvent: str | None = None
    #: (lam convective, p) the mean solve started from (None: the in-vacuo guess)
    start: tuple | None = None

    def __post_init__(self):
        if self.quantity == "damping":
            self.route.prepare(self.mean, self.smap.names, self.resolvent)

    def residual(self):
        return self.route.residual(self.mean, self.resolvent)

    def sharing_mean(self, *, uset=None, route=None, resolvent=None) -> "UQContext":
        """A damping context on this one's mean solution (no new mean solve) for another
        uncertain set (same mean parameters), route and resolvent: routes 1 and 1+2 share
        the jig-shape mean, route 1+2+3 has its own (the mean equilibrium's)."""
        if self.quantity != "damping":
            raise ValueError("sharing_mean: damping contexts only (a flutter context "
                             "holds its route's flutter point)")
        return context(self.model, self.uset if uset is None else uset,
                       route=self.route.name if route is None else route,
                       flight=self.mean.flight, mode=self.mean.mode + 1,
                       resolvent=resolvent, start=self.start, mean=self.mean)

    def evaluate(self, theta, *, tol: float = 1e-12):
        """(value, converged, residual, message, frequency rad/s) at set vector theta."""
        full = self.smap.full(theta)
        if self.quantity == "damping":
            sol = self.route.eigen(self.mean, full, tol=tol, resolvent=self.resolvent)
            return (float(sol.eigenvalue_physical.real), bool(sol.success),
                    float(sol.residual_history[-1]), sol.message,
                    float(sol.eigenvalue_physical.imag))
        fp = self.flutter
        if self.route.name == "3":
            pt = self.route.flutter(self.mean, full, parameter=self.parameter, start=fp,
                                    sensitivities=False)
            return (float(pt.value), bool(pt.success),
                    float(pt.history[-1]) if pt.history else math.inf, pt.message,
                    float(pt.frequency))
        L = self.model.system.ref_length
        lam0 = 1j * fp.frequency * L / fp.speed
        pt = solve_flutter(self.residual(), self.mean.flight, self.parameter, fp.value, lam0,
                           fp.eigenvector, theta=full, mode=self.mean.mode,
                           sensitivities=False)
        return (float(pt.value), bool(pt.success), float(pt.residual_history[-1]),
                pt.message, float(pt.frequency))


def context(model, uset, *, route="2", quantity: str = "damping", flight=None,
            mode: int = 2, terms: int = 4, resolvent: str | None = None,
            start=None, mean=None) -> UQContext:
    """Build the shared state: mean solution of structural ``mode`` (1-based) at the
    flight condition (default the case's), the route, and for "flutter" the mean Hopf
    point (from the mean eigen-solution). ``resolvent`` "series" evaluates route 1+2
    damping samples on the interface basis, route 1+2+3 ones first order in the
    equilibrium about it (:meth:`Route.eigen`).

    ``start`` = (lam convective, p (2m,)) starts the mean solve there instead of from the
    mode's in-vacuo guess: past a frequency veering the in-vacuo guess of a mode can reach
    another branch than the one a track followed under that number
    (:func:`casflutter.api.tracked_start` gives the track's). ``mean``: the MeanState of
    an earlier context at the same flight condition and mode (routes 1 and 1+2 share one;
    route 1+2+3 needs its own, about the equilibrium), reused instead of a new mean solve.
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; choose from {QUANTITIES}")
    r = get_route(route, model)
    r.check_resolvent(resolvent)             # before the mean solve, not at the first sample
    if quantity == "flutter" and r.name == "3" and resolvent == "series":
        raise RouteNotAvailableError(
            "resolvent 'series' of route 1+2+3 (first order in the equilibrium) is for "
            "damping samples: its flutter samples re-solve the equilibrium at every step")
    smap = StructureMap(model.structure, uset)
    if mean is None:
        mean = r.mean_state(model, flight, mode=mode - 1, theta=smap.base, terms=terms,
                            start=start)
    else:
        _check_mean(mean, r, smap, mode, flight)
    ctx = UQContext(model=model, uset=uset, route=r, quantity=quantity, mean=mean,
                    smap=smap, parameter=flutter_parameter(model), resolvent=resolvent,
                    start=start)
    if quantity == "flutter" and r.name == "3":
        # the equilibrium re-solved at each step (Newton on the speed, secant otherwise)
        ctx.flutter = r.flutter(mean, parameter=ctx.parameter, names=smap.names,
                                on_failure="raise")
    elif quantity == "flutter":
        fl = mean.flight
        mu0 = fl.parameter(ctx.parameter)       # altitude in km, as the Hopf unknown
        ctx.flutter = solve_flutter(ctx.residual(), fl, ctx.parameter, mu0,
                                    mean.solution.eigenvalue, mean.solution.eigenvector,
                                    theta=smap.base, mode=mean.mode, on_failure="raise")
    return ctx


def _check_mean(mean, route, smap, mode: int, flight) -> None:
    """Refuse a given MeanState that is not ``route``'s for ``mode`` (1-based) at the set's
    mean parameters and ``flight`` (None: any), saying why."""
    about_eq = mean.equilibrium is not None
    why = ("route 1+2+3's is about the equilibrium: it cannot share another route's"
           if (route.name == "3") != about_eq else
           "the uncertain set's mean parameters differ"
           if not np.array_equal(mean.theta, smap.base) else
           f"it is mode {mean.mode + 1}'s" if mean.mode != mode - 1 else
           "it is at another flight condition"
           if flight is not None and mean.flight != flight else None)
    if why:
        raise ValueError(f"context: the given mean (mode {mean.mode + 1}"
                         f"{', about an equilibrium' if about_eq else ''}) is not route "
                         f"{route.label}'s for mode {mode} at these parameters and flight "
                         f"condition: {why}")


@dataclass(frozen=True)
class PerturbationResult:
    """First-order sensitivities and moments of one quantity by one route.

    ``value`` at the mean parameters ``theta0`` (p,); ``gradient`` (p,) d value/d theta;
    ``normalised`` (p,) theta0/value * gradient; ``mean``/``std`` first-order moments;
    ``frequency`` (rad/s) of the mode at the mean (Im lam, or the flutter frequency).
    """

    success: bool
    message: str
    quantity: str
    route: str
    mode: int
    names: tuple
    theta0: np.ndarray
    value: float
    frequency: float
    gradient: np.ndarray
    normalised: np.ndarray
    mean: float
    std: float
    speed: float
    density: float
    unit: str

    def pdf(self, y):
        """Gaussian PDF of the first-order estimate at ``y``."""
        return gaussian_pdf(y, self.mean, self.std)

    def summary(self) -> str:
        lines = [f"perturbation, route {self.route}, {self.quantity} of mode {self.mode} "
                 f"at U = {self.speed:.6g} m/s, rho = {self.density:.6g} kg/m^3: "
                 f"{self.value:.8g} {self.unit} (first-order std {self.std:.4g}; mode at "
                 f"{self.frequency / (2 * math.pi):.5g} Hz)",
                 f" {'parameter':>22s} {'d value/d theta':>16s} {'normalised':>12s}"]
        lines += [f" {n:>22s} {g:+16.6e} {s:+12.5f}"
                  for n, g, s in zip(self.names, self.gradient, self.normalised)]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        d = {k: v for k, v in vars(self).items()}
        d["names"] = list(self.names)
        for k in ("theta0", "gradient", "normalised"):
            d[k] = np.asarray(d[k], float).tolist()
        return d


def perturbation(model, uset, *, quantity: str = "damping", route="2", flight=None,
                 mode: int = 2, ctx: UQContext | None = None,
                 start=None) -> PerturbationResult:
    """Exact first-order sensitivities of ``quantity`` for one route.

    Parameters
    ----------
    model : casflutter.api.Model
    uset : UncertainSet (names a subset of the structure's parameters)
    quantity : "damping" (Re lam, 1/s, at ``flight``) or "flutter" (flutter value of the
        case's flutter parameter)
    route : "1", "2" or "3" (3: models with a static equilibrium)
    flight : FlightCondition (default the case's)
    mode : 1-based structural mode followed
    ctx : a prebuilt `UQContext` (reuse across analyses)
    start : (lam convective, p) of the mean solve (see :func:`context`)
    """
    ctx = context(model, uset, route=route, quantity=quantity, flight=flight,
                  mode=mode, start=start) if ctx is None else ctx
    mean = ctx.mean
    theta0 = uset.mean
    if quantity == "damping":
        if ctx.route.name == "3":
            # first order about the equilibrium, its share for the uncertain parameters
            sens, _ = ctx.route.sensitivity(mean, names=ctx.smap.names)
        else:
            sens = eigen_sensitivity(ctx.residual(), mean.flight, mean.solution,
                                     theta=ctx.smap.base)
        value, freq = float(sens.eigenvalue.real), float(sens.eigenvalue.imag)
        grad = ctx.smap.select(sens.d_real)
        unit = "1/s"
    else:
        fp = ctx.flutter
        value, freq = float(fp.value), float(fp.frequency)
        grad = np.array([fp.sensitivities[n][0] for n in uset.names])
        unit = {"speed": "m/s", "altitude": "km", "density": "kg/m^3",
                "dynamic_pressure": "Pa"}.get(ctx.parameter, "")
    normalised = theta0 * grad / value if value != 0 else np.full(grad.shape, math.nan)
    if uset.is_probabilistic:
        mom = first_order_moments(grad, uset.covariance(), value)
        m1, s1 = mom.mean, mom.std
    else:
        m1, s1 = value, math.nan
    message = "exact sensitivities (IFT)"
    if ctx.resolvent == "series":
        message += " of the interface-basis residual (route 1+2 by the mean's series)"
    return PerturbationResult(success=True, message=message,
                              quantity=quantity, route=ctx.route.name, mode=mean.mode + 1,
                              names=uset.names, theta0=theta0, value=value, frequency=freq,
                              gradient=grad, normalised=normalised, mean=m1, std=s1,
                              speed=float(mean.flight.speed),
                              density=float(mean.flight.density), unit=unit)
