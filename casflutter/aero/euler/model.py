"""``EulerAero``: the 2D Euler pitch-plunge aerofoil as an AeroModel (docs/architecture.md)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from casflutter.aero.base import AeroOperators, Interface, SteadyState
from casflutter.aero.euler.flux import SchemeOptions
from casflutter.aero.euler.fv import EulerFV
from casflutter.aero.euler.grid import LEVELS, make_ogrid
from casflutter.aero.euler.linear import linearise
from casflutter.aero.euler.motion import PitchPlungeMotion
from casflutter.aero.euler.steady import solve_steady_sequenced

__all__ = ["EulerAero"]


class EulerAero:
    """Second-order Euler aerodynamics of a rigid aerofoil section in pitch and plunge.

    Interface ``x_if = (h, alpha)``: heave h (m, positive up, perpendicular to the free
    stream) and pitch alpha (rad, nose up) about the elastic axis ``x_ea`` (m from the
    leading edge); forces ``f_if`` = (lift per span N/m up, moment per span about x_ea N m/m
    nose up). ``L_ref`` is the semichord b, ``tau = t U / b``.

    Parameters
    ----------
    airfoil : str
        Name accepted by :func:`~casflutter.aero.euler.grid.airfoil_thickness`.
    level : str or (int, int)
        Grid level (see :data:`~casflutter.aero.euler.grid.LEVELS`).
    semichord : float
        b (m).
    x_ea : float, optional
        Elastic-axis position from the leading edge (m); default the quarter chord b/2.
    alpha_deg : float
        Mean incidence (deg), applied as the free-stream angle.
    farfield_chords : float
        Far-field radius (chords).
    farfield_vortex : bool
        Point-vortex far-field correction (circulation solved with the steady flow, held
        fixed in the linearisation).
    backend : str
        Sparse direct solver for the steady solve ("auto", "pardiso", "superlu"), or
        "krylov": FGMRES preconditioned by the first-order Jacobian's LU, in the steady
        Newton steps and in the resolvent solves of the stability analysis.
    cache_dir : path, optional
        Directory for steady states (npz keyed by a hash of grid + flow + scheme).
    """

    supports_route3 = True

    def __init__(self, airfoil: str = "naca64a010", level="coarse", semichord: float = 1.0,
                 x_ea: float | None = None, alpha_deg: float = 0.0,
                 farfield_chords: float = 50.0, backend: str = "auto", cache_dir=None,
                 scheme: SchemeOptions | None = None, farfield_vortex: bool = False):
        self.airfoil, self.level = airfoil, level
        self.semichord = float(semichord)
        self.x_ea = 0.5 * self.semichord if x_ea is None else float(x_ea)
        self.alpha_deg = float(alpha_deg)
        self.backend = backend
        self.farfield_vortex = bool(farfield_vortex)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        # grid sequencing from "coarse" for the finer named levels (a transonic fine-grid
        # solve from free stream stalls; docs/validation.md, 2D Euler)
        names = list(LEVELS)
        chain = ([lv for lv in names[names.index("coarse"):names.index(level) + 1]]
                 if isinstance(level, str) and names.index(level) > names.index("coarse")
                 else [level])
        self._levels = []
        for lv in chain:
            g = make_ogrid(airfoil, lv, farfield_chords=farfield_chords)
            fv = EulerFV(g, scheme)
            mo = PitchPlungeMotion(g, x_ea=self.x_ea / (2.0 * self.semichord),
                                   heave_angle_deg=self.alpha_deg)
            self._levels.append((fv, mo))
        self.fv, self.motion = self._levels[-1]
        self.grid = self.fv.grid
        self.interface = Interface.sections([0.0], [self.x_ea])

    def _q(self, x_if):
        x = np.zeros(2) if x_if is None else np.asarray(x_if, dtype=float).ravel()
        return np.array([x[0] / (2.0 * self.semichord), x[1]])

    def _key(self, mach, q):
        h = hashlib.sha1()
        h.update(self.grid.digest().encode())
        h.update(json.dumps([round(float(mach), 12), self.alpha_deg, q.round(14).tolist(),
                             self.motion.x_ea, list(self.fv.opts.key())]
                            + (["vortex"] if self.farfield_vortex else [])).encode())
        return h.hexdigest()[:20]

    def steady(self, flight, x_if0=None, *, rtol: float = 1e-10,
               maxiter: int = 300) -> SteadyState:
        """Steady flow at ``flight.mach`` with the section displaced by ``x_if0`` (h, alpha).

        ``maxiter`` PTC steps per grid level (Isogai at M 0.9 on the fine grid: 26 with the
        best-residual CFL law, 130 with the per-step SER law, whose CFL stalled near 1e2
        while the strong shocks settled; benchmarks/README.md)."""
        mach = float(getattr(flight, "mach", flight))
        q = self._q(x_if0)
        x_if0 = np.array([q[0] * 2.0 * self.semichord, q[1]])
        path = None
        if self.cache_dir is not None:
            path = self.cache_dir / f"euler2d_{self._key(mach, q)}.npz"
            if path.exists():
                d = np.load(path, allow_pickle=False)
                info = json.loads(str(d["info"]))
                return SteadyState(mach=mach, x_if0=x_if0, w0=d["w0"],
                                   converged=bool(d["converged"]),
                                   residual_history=tuple(d["history"]), info=info)
        res = solve_steady_sequenced([fv for fv, _ in self._levels], mach, self.alpha_deg,
                                     [mo.positions(q) for _, mo in self._levels], rtol=rtol,
                                     pivot=self.motion.pivot(q), backend=self.backend,
                                     vortex=self.farfield_vortex, maxiter=maxiter)[-1]
        info = {"cl": res.cl, "cd": res.cd, "cm_ea": res.cm, "circulation": res.circulation,
                "n_steps": res.n_steps,
                "wall_time": res.wall_time, "message": res.message, "grid": self.grid.name}
        if path is not None:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            np.savez(path, w0=res.w.ravel(), converged=res.success,
                     history=np.array(res.residual_history), info=json.dumps(info))
        return SteadyState(mach=mach, x_if0=x_if0, w0=res.w.ravel(), converged=res.success,
                           residual_history=res.residual_history, info=info)

    def static_residual(self, w, x_if, mach: float):
        """Steady residual and interface force of a fluid state ``w`` at displacement ``x_if``.

        Returns ``(r, g)``: ``r = -(1/2M) V^-1 R(w, X(x_if))`` (n_f,) -- scaled so that its
        w- and x_if-derivatives at a steady state are ``A_ff`` and ``B0`` of
        :meth:`operators` -- and ``g`` (2,) the nondimensional interface force
        ``G F*(w, X(x_if))`` whose derivatives are ``C`` and ``D0``: the steady lift and
        moment about the elastic axis are ``f_if = q b^2 g`` (N/m, N m/m). The static
        aeroelastic equilibrium (casflutter.stability.equilibrium) is solved on these.
        """
        if self.farfield_vortex:
            raise ValueError("static_residual: the far-field vortex circulation is an extra "
                             "steady unknown not carried by the static equilibrium; use "
                             "farfield_vortex: false")
        mach = float(mach)
        q = self._q(x_if)
        X = self.motion.positions(q)
        w = np.asarray(w, dtype=float).reshape(self.fv.n_cells, 4)
        R = self.fv.residual(w, mach, self.alpha_deg, X)
        r = -(0.5 / mach) * (R / self.fv.volumes(X)[:, None]).ravel()
        f = self.fv.forces(w, mach, self.alpha_deg, X, pivot=self.motion.pivot(q))
        G = np.diag([4.0 / (mach**2 * self.semichord), 8.0 / mach**2])
        return r, G @ np.array([float(f.force @ self.motion.e_h), f.moment])

    def state_at(self, mach: float, w, x_if, *, converged: bool = True,
                 residual_history=(), info=None) -> SteadyState:
        """A :class:`SteadyState` for a given fluid state (e.g. a coupled static solve)
        with CL, CD and CM about the elastic axis in ``info``."""
        mach = float(mach)
        q = self._q(x_if)
        X = self.motion.positions(q)
        w = np.asarray(w, dtype=float).ravel()
        f = self.fv.forces(w, mach, self.alpha_deg, X, pivot=self.motion.pivot(q))
        base = {"cl": f.cl, "cd": f.cd, "cm_ea": f.cm, "circulation": 0.0,
                "grid": self.grid.name}
        base.update(info or {})
        return SteadyState(mach=mach, x_if0=np.array([q[0] * 2.0 * self.semichord, q[1]]),
                           w0=w, converged=converged,
                           residual_history=tuple(residual_history), info=base)

    def linearised(self, steady: SteadyState):
        """The :class:`~casflutter.aero.euler.linear.LinearisedEuler` about ``steady``."""
        return linearise(self.fv, steady.w0, steady.mach, self.alpha_deg, self.motion,
                         self._q(steady.x_if0), self.semichord,
                         circulation=float(steady.info.get("circulation", 0.0)),
                         approx=self.backend == "krylov")

    def operators(self, steady: SteadyState) -> AeroOperators:
        """A_ff (CSC, 4 n_cells square), B0, B1, C, D0, D1 and D2 = 0 (see linear.py)."""
        lin = self.linearised(steady)
        return AeroOperators(A_ff=lin.A_ff, B0=sp.csc_matrix(lin.B0), B1=sp.csc_matrix(lin.B1),
                             C=sp.csr_matrix(lin.C), D0=sp.csr_matrix(lin.D0),
                             D1=sp.csr_matrix(lin.D1), D2=sp.csr_matrix((2, 2)),
                             ref_length=self.semichord, mach=steady.mach,
                             interface=self.interface, has_static_dependence=True,
                             A_ff_approx=lin.A_ff_approx)
