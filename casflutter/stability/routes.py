"""The routes of influence of the structural parameters, by name (docs/architecture.md §5).

=======  ======================================  ========================================
route    what varies with theta                  eigenvalue / residual
=======  ======================================  ========================================
"1"      frequencies omega(theta); mean shapes   series resolvent about the mean eigenvalue
"2"      frequencies and shapes Phi(theta)       exact resolvent (one LU per lam)
"3"      + static aeroelastic equilibrium        exact resolvent about the equilibrium at
         w0(theta), x0(theta)                    theta (aero models with supports_route3)
=======  ======================================  ========================================

A route gives, for a model and a packed parameter vector theta,

- a numeric eigenvalue at a fixed flight condition, warm-started from the mean solution
  (`Route.eigen`), and
- the CasADi residual (`Route.residual`, a :class:`SchurResidual`) whose implicit-function
  derivatives are the route's exact sensitivities.

Both use the *same* equations, so a finite difference of `Route.eigen` checks the
residual's derivative. Route 1 at the mean parameters equals route 2 (the series is exact
at its shift).

The model is duck-typed (``system``, ``structure``, ``basis``, ``aero``, ``flight``):
this module sits below the API and must not import it, nor anything in ``uq``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from casflutter.errors import CaseError
from casflutter.stability.eigen import initial_guess, solve_eigen
from casflutter.stability.residual import SchurResidual
from casflutter.structure.modes import ModeMap

__all__ = ["ROUTES", "RouteNotAvailableError", "MeanState", "Route", "get_route",
           "mean_state", "route_names", "InterfaceCheck", "interface_basis_check"]


class RouteNotAvailableError(CaseError):
    """The requested route does not exist for this aerodynamic model."""


@dataclass
class MeanState:
    """The mean (nominal-theta) eigen-solution of one mode at one flight condition.

    ``theta`` (n_theta,) the packed mean parameters and ``basis`` the modes there (the
    reference of every MAC match and route 1's shapes); ``solution`` the exact (route 2)
    EigenSolution at theta (convective time); ``series`` the interface-resolvent Taylor
    coefficients about its eigenvalue (route 1's resolvent); ``mode`` 0-based.
    """

    model: object
    flight: object
    mode: int
    theta: np.ndarray
    basis: object
    solution: object
    series: object
    mode_map: ModeMap
    equilibrium: object = None
    _residuals: dict = field(default_factory=dict, repr=False)
    #: route 1+2+3's first-order share of d lam/d theta_k by parameter name
    _static_shares: dict = field(default_factory=dict, repr=False)

    @property
    def eigenvalue_physical(self) -> complex:
        return self.solution.eigenvalue_physical


def mean_state(model, flight=None, *, mode: int = 0, theta=None, start=None,
               terms: int = 4, tol: float = 1e-12) -> MeanState:
    """Mean eigen-solution of structural mode ``mode`` (0-based) at ``flight``.

    ``theta`` (n_theta,) packed mean parameters (default the structure's nominal);
    ``start = (lam0 convective, p0)`` overrides the in-vacuo starting guess; ``terms``
    of the route-1 series. Raises ConvergenceError if the mean solve fails (everything
    downstream is warm-started from it).
    """
    flight = model.flight if flight is None else flight
    if theta is None:
        theta, basis = model.structure.pack(), model.basis
    else:
        theta = np.asarray(theta, float)
        basis = ModeMap(model.structure, model.basis).numeric(theta)
    blocks = model.system.blocks(basis.omega, basis.phi, basis.damping, flight)
    lam0, p0 = initial_guess(blocks, mode) if start is None else start
    sol = solve_eigen(model.system, blocks, lam0, p0, method="exact", tol=tol,
                      on_failure="raise")
    series = model.system.resolvent.series(sol.eigenvalue, terms)
    return MeanState(model=model, flight=flight, mode=mode, theta=theta, basis=basis,
                     solution=sol, series=series, mode_map=ModeMap(model.structure, basis))


@dataclass(frozen=True)
class Route:
    """One route: the residual key of :class:`SchurResidual` and how to solve it numerically."""

    name: str
    label: str
    residual_route: str
    varying_shapes: bool
    resolvent: str          # "series" or "exact"

    def check(self, model) -> None:
        """Raise RouteNotAvailableError if the model cannot run this route."""
        _check_structure(self, model)

    def check_resolvent(self, resolvent: str | None) -> None:
        """Raise ValueError for an unknown resolvent name (None: the route's own)."""
        if resolvent not in (None, "series", "exact"):
            raise ValueError(f"resolvent: 'series', 'exact' or None, not {resolvent!r}")

    def prepare(self, mean: MeanState, names, resolvent: str | None = None) -> None:
        """Mean-level work of damping samples in the structure parameters ``names`` (a
        UQ context calls it once, so that no sample pays for it); none for routes 1, 1+2."""

    def mean_state(self, model, flight=None, **kwargs) -> MeanState:
        """The mean solution this route is warm-started from (see :func:`mean_state`)."""
        self.check(model)
        return mean_state(model, flight, **kwargs)

    def residual(self, mean: MeanState, resolvent: str | None = None) -> SchurResidual:
        """The CasADi residual of this route (cached on ``mean``).

        ``resolvent`` as in :meth:`eigen`: "series" gives route 1+2 on the interface basis
        (the mean's series, no factorisation per evaluation: what an IPOPT interval or a
        Hopf solve per sample then costs), default the route's own.
        """
        self.check(mean.model)
        self.check_resolvent(resolvent)
        kind = resolvent or self.resolvent
        key = (self.name, kind)
        if key not in mean._residuals:
            route = self.residual_route
            if kind != self.resolvent:
                route = {("1", "exact"): "exact-mean",
                         ("2", "series"): "series-varying"}[(route, kind)]
            mean._residuals[key] = SchurResidual(
                mean.model.system, mean.model.structure, mean.basis, route=route,
                series=mean.series if kind == "series" else None)
        return mean._residuals[key]

    def blocks(self, mean: MeanState, theta=None, *, basis=None, flight=None):
        """Structural-row blocks of this route at theta (modes by eigh unless given)."""
        self.check(mean.model)
        theta = mean.theta if theta is None else np.asarray(theta, float)
        basis = mean.mode_map.numeric(theta) if basis is None else basis
        ref = mean.basis
        phi = basis.phi if self.varying_shapes else ref.phi
        return mean.model.system.blocks(basis.omega, phi, ref.damping,
                                        mean.flight if flight is None else flight)

    def eigen(self, mean: MeanState, theta=None, *, basis=None, tol: float = 1e-12,
              maxiter: int = 30, on_failure: str = "return", resolvent: str | None = None):
        """EigenSolution of this route at theta and the mean flight condition.

        Warm-started from the mean solution (eigenvalue and eigenvector); the
        normalisation vector is the mean eigenvector, as in the CasADi residual.
        ``resolvent`` "series" evaluates the interface resolvent H by the mean's series
        (the interface basis: no factorisation per sample; for route 1+2 its error is the
        series' at the sample's eigenvalue, :func:`interface_basis_check`), "exact" by
        solves at every Newton iterate; default the route's own.
        """
        self.check_resolvent(resolvent)
        blocks = self.blocks(mean, theta, basis=basis)
        sol = mean.solution
        if (resolvent or self.resolvent) == "series":
            # the series is kept at the mean shift (no refresh), exactly the residual's
            return solve_eigen(mean.model.system, blocks, sol.eigenvalue, sol.eigenvector,
                               s=sol.eigenvector, method="series", series=mean.series,
                               refresh_ratio=np.inf, tol=tol, maxiter=maxiter,
                               on_failure=on_failure)
        return solve_eigen(mean.model.system, blocks, sol.eigenvalue, sol.eigenvector,
                           s=sol.eigenvector, method="exact", tol=tol, maxiter=maxiter,
                           on_failure=on_failure)


def _check_structure(route, model) -> None:
    """Structures without parameters (modal data) run route 1 only: they say why."""
    limit = getattr(getattr(model, "structural", None), "route_limit", None)
    if limit and route.name != "1":
        raise RouteNotAvailableError(f"route {route.name}: {limit}")


@dataclass(frozen=True)
class _Route3(Route):
    def check(self, model) -> None:
        _check_structure(self, model)
        aero = model.aero
        if getattr(aero, "route3_refusal", None):
            raise RouteNotAvailableError(f"route 1+2+3: {aero.route3_refusal}")
        if not getattr(aero, "supports_route3", False):
            kind = type(aero).__name__
            what = "strip theory" if "Strip" in kind else f"aero model {kind}"
            raise RouteNotAvailableError(
                f"{what} has no static aeroelastic equilibrium: route 1+2+3 is not "
                f"available (use route 1 or 2)")
        if getattr(aero, "farfield_vortex", False):
            raise RouteNotAvailableError(
                "route 1+2+3: the static equilibrium does not carry the far-field vortex "
                "circulation (use farfield_vortex: false, or route 1 or 2)")

    def mean_state(self, model, flight=None, *, theta=None, **kwargs) -> MeanState:
        """Mean solution about the static aeroelastic equilibrium at the mean theta (the
        route-2 eigenproblem of the re-linearised model; ``mean.equilibrium`` holds it).

        Without ``start`` it is continued from the same mode's eigen-solution about the
        jig-shape flow, so that routes 1+2 and 1+2+3 follow the same eigenvalue even
        where the equilibrium reorders the branches (from the in-vacuo guess, a twisted
        static shape can lead the Newton to another branch than the jig-shape one).
        """
        from casflutter.stability.equilibrium import equilibrium_model, solve_equilibrium

        self.check(model)
        flight = model.flight if flight is None else flight
        eq = solve_equilibrium(model, flight, theta, on_failure="raise")
        if kwargs.get("start") is None:
            th = model.structure.pack() if theta is None else np.asarray(theta, float)
            basis = (model.basis if theta is None else
                     ModeMap(model.structure, model.basis).numeric(th))
            blocks = model.system.blocks(basis.omega, basis.phi, basis.damping, flight)
            jig = solve_eigen(model.system, blocks, *initial_guess(blocks, kwargs.get(
                "mode", 0)), method="exact", tol=kwargs.get("tol", 1e-12), on_failure="raise")
            kwargs["start"] = (jig.eigenvalue, jig.eigenvector)
        mean = mean_state(equilibrium_model(model, eq), flight, theta=theta, **kwargs)
        mean.equilibrium = eq
        return mean

    def eigen(self, mean: MeanState, theta=None, *, basis=None, tol: float = 1e-12,
              maxiter: int = 30, on_failure: str = "return", resolvent: str | None = None):
        """Route 1+2+3 at theta.

        Default ("exact"): the equilibrium re-solved at theta and re-linearised, the exact
        resolvent of the re-linearised operators. ``resolvent`` "series": first order in
        the equilibrium -- route 1+2 about the *mean* equilibrium on its interface basis
        (modes at theta, no factorisation) plus the equilibrium's share
        ``sum_k s_k (theta_k - theta0_k)`` (:func:`route3_static_share`, computed once per
        parameter that differs from the mean and kept on ``mean``: two linearisations
        each, no factorisation). The eigenvector is the route-1+2 one.
        """
        from casflutter.stability.equilibrium import route3_eigen

        if basis is not None:
            raise ValueError("route 1+2+3 computes the modes at theta itself")
        self.check_resolvent(resolvent)
        if resolvent != "series":
            return route3_eigen(mean, theta, tol=tol, maxiter=maxiter, on_failure=on_failure)
        theta = mean.theta if theta is None else np.asarray(theta, float)
        sol = ROUTES["2"].eigen(mean, theta, tol=tol, maxiter=maxiter, on_failure=on_failure,
                                resolvent="series")
        names = list(mean.model.structure.names)
        moved = np.flatnonzero(theta != mean.theta)
        shares = self.static_shares(mean, [names[k] for k in moved])
        shift = sum(shares[names[k]] * (theta[k] - mean.theta[k]) for k in moved)
        return dataclasses.replace(sol, eigenvalue=complex(sol.eigenvalue + shift),
                                   method=f"{sol.method} + first-order equilibrium")

    def prepare(self, mean: MeanState, names, resolvent: str | None = None) -> None:
        """The first-order samples' equilibrium shares (resolvent "series"), like the mean's
        series: solved before the first sample."""
        if resolvent == "series":
            self.static_shares(mean, names)

    def static_shares(self, mean: MeanState, names) -> dict:
        """The equilibrium's share of the convective d lam/d theta per structure parameter
        name (:func:`route3_static_share`), computed for the names not yet kept on
        ``mean`` (two linearisations each)."""
        from casflutter.stability.equilibrium import route3_static_share

        shares = mean._static_shares
        missing = [n for n in names if n not in shares]
        if missing:
            share = route3_static_share(mean, missing)[0]
            all_names = list(mean.model.structure.names)
            shares.update({n: complex(share[all_names.index(n)]) for n in missing})
        return shares

    def residual(self, mean: MeanState, resolvent: str | None = None) -> SchurResidual:
        raise RouteNotAvailableError(
            "route 1+2+3 has no CasADi residual (the equilibrium re-solve is not in the "
            "expression): use Route.eigen (exact) or Route.sensitivity (first order)")

    def flutter(self, mean: MeanState, theta=None, *, parameter: str = "speed", value=None,
                start=None, sensitivities: bool = True, names=None,
                on_failure: str = "return"):
        """Route 1+2+3 flutter value of ``parameter`` (speed at fixed density, altitude at
        fixed Mach, ...) from ``value`` (default the mean flight's), and first-order
        dmu_F/dtheta (for the structure parameters in ``names``, default all)."""
        from casflutter.stability.equilibrium import route3_flutter

        return route3_flutter(mean, theta, parameter=parameter, value=value, start=start,
                              sensitivities=sensitivities, names=names,
                              on_failure=on_failure)

    def sensitivity(self, mean: MeanState, names=None):
        """First-order d lam/d theta (EigenSensitivity, physical) and diagnostics; the
        equilibrium's share only for the structure parameters in ``names`` (default all)."""
        from casflutter.stability.equilibrium import route3_sensitivity

        return route3_sensitivity(mean, names=names)


ROUTES = {
    "1": Route("1", "1", "1", varying_shapes=False, resolvent="series"),
    "2": Route("2", "1+2", "2", varying_shapes=True, resolvent="exact"),
    "3": _Route3("3", "1+2+3", "2", varying_shapes=True, resolvent="exact"),
}


def route_names(route) -> list[str]:
    """``"all"`` -> the routes available for any model ["1", "2"]; a name -> [name]
    (route "3" depends on the model: ``get_route("3", model)`` checks it)."""
    if route == "all":
        return ["1", "2"]
    return [str(route)]


def get_route(name, model=None) -> Route:
    """Route by name ("1", "2", "3"; labels "1+2", "1+2+3" accepted); checks the model."""
    key = {"1+2": "2", "1+2+3": "3"}.get(str(name), str(name))
    if key not in ROUTES:
        raise ValueError(f"unknown route {name!r}; choose from {sorted(ROUTES)}")
    route = ROUTES[key]
    if model is not None:
        route.check(model)
    return route


# -- interface-basis check ------------------------------------------------------------------
@dataclass(frozen=True)
class InterfaceCheck:
    """Route 2 through the interface resolvent H versus the assembled-G path.

    ``eigenvalue_difference``: worst |lam_H - lam_G| / |lam| over the samples (both exact
    resolvent); ``G_difference``: worst relative Frobenius difference of the modal block G
    at the converged lam; ``series_difference`` / ``series_estimate``: worst relative
    difference of the series-H Schur block from the exact one at the sample eigenvalues,
    and the truncation estimate ratio^K the series reports.
    """

    n_samples: int
    eigenvalue_difference: float
    G_difference: float
    series_difference: float
    series_estimate: float
    series_terms: int

    def summary(self) -> str:
        return (f"interface-basis check over {self.n_samples} samples: route 2 via H vs "
                f"assembled G: eigenvalue {self.eigenvalue_difference:.2e} (relative), "
                f"G {self.G_difference:.2e}; series H ({self.series_terms} terms) vs exact "
                f"G: {self.series_difference:.2e} (truncation estimate "
                f"{self.series_estimate:.2e})")

    def to_dict(self) -> dict:
        return {k: (float(v) if isinstance(v, float) else v) for k, v in vars(self).items()}


def _assembled_G(system, blocks, lam):
    """G = Phi_if^T C (A_ff - lam I)^-1 [B0 Phi_if, B1 Phi_if] by direct modal solves."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    ops = system.operators
    A = sp.csc_matrix(ops.A_ff, dtype=complex) - lam * sp.identity(ops.n_fluid, complex,
                                                                   format="csc")
    rhs = np.hstack([ops.B0 @ blocks.phi_if, ops.B1 @ blocks.phi_if]).astype(complex)
    X = spla.splu(A).solve(np.asarray(rhs))
    return blocks.phi_if.T @ np.asarray(ops.C @ X)


def _newton_G(system, blocks, lam, p, s, tol=1e-13, maxiter=30):
    """Newton on S(lam) p = lam p with S from the assembled G (dS by finite step in lam)."""
    n = p.size
    for _ in range(maxiter):
        S = system.schur_from_G(blocks, _assembled_G(system, blocks, lam))
        r = np.concatenate([S @ p - lam * p, [np.vdot(s, p) - 1.0]])
        if np.linalg.norm(r) <= tol:
            return lam, True
        h = 1e-7 * max(abs(lam), 1.0)
        Sp = system.schur_from_G(blocks, _assembled_G(system, blocks, lam + h))
        Sm = system.schur_from_G(blocks, _assembled_G(system, blocks, lam - h))
        dS = (Sp - Sm) / (2 * h)
        J = np.zeros((n + 1, n + 1), complex)
        J[:n, :n] = S - lam * np.eye(n)
        J[:n, n] = dS @ p - p
        J[n, :n] = s.conj()
        d = np.linalg.solve(J, -r)
        p, lam = p + d[:n], lam + d[n]
    return lam, False


def interface_basis_check(mean: MeanState, thetas) -> InterfaceCheck:
    """Compare, per sample theta (rows of ``thetas``), route 2 by the interface resolvent
    H (what SchurResidual and `Route.eigen` use) with the assembled-G path, and the
    mean-shift series H with the exact one. Returns the worst differences."""
    system = mean.model.system
    route = ROUTES["2"]
    worst_lam = worst_G = worst_series = worst_est = 0.0
    thetas = np.atleast_2d(np.asarray(thetas, float))
    for theta in thetas:
        blocks = route.blocks(mean, theta)
        sol = route.eigen(mean, theta, tol=1e-12)
        if not sol.success:
            raise RuntimeError(f"interface check: route 2 did not converge at {theta}")
        lam = sol.eigenvalue
        G_H = system.project(blocks, system.resolvent.interface(lam))
        G_A = _assembled_G(system, blocks, lam)
        worst_G = max(worst_G, float(np.linalg.norm(G_H - G_A) / np.linalg.norm(G_A)))
        # independent solve from the mean solution, not from the H-path answer
        lam_G, ok = _newton_G(system, blocks, mean.solution.eigenvalue,
                              mean.solution.eigenvector, mean.solution.eigenvector)
        if not ok:
            raise RuntimeError(f"interface check: assembled-G Newton failed at {theta}")
        worst_lam = max(worst_lam, abs(lam_G - lam) / abs(lam))
        G_S = system.project(blocks, mean.series.evaluate(lam))
        worst_series = max(worst_series,
                           float(np.linalg.norm(G_S - G_A) / np.linalg.norm(G_A)))
        worst_est = max(worst_est, mean.series.ratio(lam) ** mean.series.terms)
    return InterfaceCheck(n_samples=len(thetas), eigenvalue_difference=float(worst_lam),
                          G_difference=worst_G, series_difference=worst_series,
                          series_estimate=float(worst_est), series_terms=mean.series.terms)
