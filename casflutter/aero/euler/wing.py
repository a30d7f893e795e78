"""``EulerWing``: the 3D Euler half wing (root on a symmetry plane) as an AeroModel.

Interface: heave and pitch at the wing's span stations (the grid's wing node planes), at the
elastic axis of each local chord -- the strip-theory interface, so a beam's transfer matrix
T, the interface basis and every UQ route work unchanged. The grid moves with rigid
chordwise sections (:mod:`~casflutter.aero.euler.motion3d`); the generalised forces are the
virtual work of the wall pressure forces on those section motions.

Scaling (root chord c = 2b, b = ``L_ref``; grid lengths in root chords, q = S_q x_if with
heave / c and pitch): the fluid rows are those of the 2D model (linear.py),
``f_if = q_inf b^2 (C w + D0 x_if + D1 x_if')`` with ``C = G dg/dw``, ``D0 = G dg/dX X_q S_q``,
``D1 = 2M G dg/dXdot X_q S_q``, ``G`` = 8 / M^2 on heave rows (N) and 16 b / M^2 on pitch
rows (N m), from rho a^2 = 2 q / M^2.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from casflutter.aero.base import AeroOperators, Interface, SteadyState
from casflutter.aero.euler.flux import SchemeOptions
from casflutter.aero.euler.fv3d import EulerFV3D
from casflutter.aero.euler.linear import fluid_operators
from casflutter.aero.euler.motion3d import WingSectionMotion
from casflutter.aero.euler.steady import solve_steady_sequenced
from casflutter.aero.euler.wing_grid import WING_LEVELS, WingPlanform, make_wing_grid
from casflutter.errors import CaseError

__all__ = ["EulerWing", "planform_in_root_chords", "prolong_wing"]


def planform_in_root_chords(semispan: float, root_chord: float, ea_fraction: float,
                            **planform) -> WingPlanform:
    """The grid planform of a wing given in metres: lengths in root chords, twisted about
    the elastic axis (``planform``: taper, sweep_le_deg, dihedral_deg, twist_*_deg)."""
    return WingPlanform(semi_span=semispan / root_chord, twist_axis=ea_fraction, **planform)


def prolong_wing(w_coarse, coarse: EulerFV3D, fine: EulerFV3D) -> np.ndarray:
    """Inject a coarse-level state into the next finer level of a nested wing-grid family
    (fine cell (i, j, k) takes coarse cell (i//2, j//2, k//2))."""
    cs, fs = coarse.cell_shape, fine.cell_shape
    if tuple(2 * n for n in cs) != tuple(fs):
        raise ValueError(f"grids are not nested: {cs} -> {fs}")
    wc = np.asarray(w_coarse).reshape(cs + (coarse.nv,), order="F")
    wf = wc.repeat(2, 0).repeat(2, 1).repeat(2, 2)
    return wf.reshape(-1, fine.nv, order="F")


class EulerWing:
    """Second-order Euler aerodynamics of a half wing with rigid-section motion.

    Parameters
    ----------
    semispan, root_chord : float
        m; the grid is built in root chords.
    ea_fraction : float
        Elastic axis as a fraction of the local chord (interface points, pitch axis).
    section : str or TabulatedSection
        Section at every station (:func:`~casflutter.aero.euler.wing_grid.make_wing_grid`).
    level : str
        Grid level (a key of :data:`WING_LEVELS`); finer levels start from the coarser ones.
    taper, sweep_le_deg, dihedral_deg, twist_root_deg, twist_tip_deg : float
        Planform (:class:`~casflutter.aero.euler.wing_grid.WingPlanform`; twist about the
        elastic axis).
    alpha_deg : float
        Free-stream angle to the grid x axis.
    backend : str
        "auto" and "krylov": the steady Newton steps by FGMRES with block ILU(0) of each
        step's matrix (no factorisation: measured 6x faster than a direct LU per step on
        the tiny grid); "pardiso" or "superlu": direct steps. The resolvent of the
        stability analysis (the case's choice, see api.build_model) is direct for "auto"
        -- the modal series needs 2 m K right-hand sides per shift, which one LU serves
        far cheaper than as many Krylov solves -- and FGMRES for "krylov".
    cache_dir : path, optional
        Steady states (npz keyed by a hash of grid, flow and scheme).
    symmetry : str
        The motion of the full wing this half wing stands for: "symmetric" (the
        perturbation mirrored at the root plane) or "antisymmetric" (anti-mirrored: the
        wings move in opposite senses, e.g. a roll-type flutter). The steady flow is
        symmetric either way. Antisymmetric needs the root section at rest (a clamped
        or antisymmetrically constrained root: the motion does not move the plane) and
        has no route 3 (a symmetric steady load does no work on antisymmetric motion; the
        static shape is the symmetric model's).
    """

    def __init__(self, semispan: float, root_chord: float, ea_fraction: float = 0.33, *,
                 section="parabolic4", level="coarse", taper: float = 1.0,
                 sweep_le_deg: float = 0.0, dihedral_deg: float = 0.0,
                 twist_root_deg: float = 0.0, twist_tip_deg: float = 0.0,
                 alpha_deg: float = 0.0, farfield_chords: float = 20.0,
                 backend: str = "auto", cache_dir=None, scheme: SchemeOptions | None = None,
                 symmetry: str = "symmetric"):
        if not (np.isfinite(semispan) and semispan > 0):
            raise CaseError(f"euler3d: semispan: must be > 0, got {semispan!r}")
        if not (np.isfinite(root_chord) and root_chord > 0):
            raise CaseError(f"euler3d: root_chord: must be > 0, got {root_chord!r}")
        if symmetry not in ("symmetric", "antisymmetric"):
            raise CaseError(f"euler3d: symmetry: must be symmetric or antisymmetric, got "
                            f"{symmetry!r}")
        self.symmetry = symmetry
        self.supports_route3 = symmetry == "symmetric"
        #: why route 3 is not available (read by the route check), or None
        self.route3_refusal = (None if self.supports_route3 else
                               "an antisymmetric half model has no static aeroelastic "
                               "equilibrium of its own (the symmetric steady load does no "
                               "work on antisymmetric motion; use the symmetric model for "
                               "the static shape)")
        self.semispan, self.root_chord = float(semispan), float(root_chord)
        self.semichord = 0.5 * self.root_chord
        self.ea_fraction = float(ea_fraction)
        self.alpha_deg = float(alpha_deg)
        self.backend = backend
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.planform = planform_in_root_chords(
            self.semispan, self.root_chord, self.ea_fraction, taper=taper,
            sweep_le_deg=sweep_le_deg, dihedral_deg=dihedral_deg,
            twist_root_deg=twist_root_deg, twist_tip_deg=twist_tip_deg)
        names = list(WING_LEVELS)
        if isinstance(level, str) and level in names:
            chain = names[:names.index(level) + 1]
            # start one level below the requested one at most two levels down
            chain = chain[-2:]
        else:
            chain = [level]
        self._levels = []
        for lv in chain:
            g = make_wing_grid(self.planform, section, lv, farfield_chords=farfield_chords)
            self._levels.append((EulerFV3D(g, scheme), WingSectionMotion(g, self.ea_fraction)))
        self.fv, self.motion = self._levels[-1]
        self.grid = self.fv.grid
        y = self.motion.station_y * self.root_chord
        x_ea = self.ea_fraction * self.motion.local_chord() * self.root_chord
        self.interface = Interface.sections(y, x_ea)
        self._phi_faces = self.fv.face_mode_values(self.motion.directions())

    # ------------------------------------------------------------------ scaling
    @property
    def _sq(self) -> np.ndarray:
        """q = S_q x_if (heave / c_root, pitch)."""
        return np.tile([1.0 / self.root_chord, 1.0], self.motion.n_stations)

    def _G(self, mach) -> np.ndarray:
        b = self.semichord
        return np.tile([8.0 / mach**2, 16.0 * b / mach**2], self.motion.n_stations)

    def _q(self, x_if):
        if x_if is None:
            return np.zeros(self.motion.n_q)
        return self._sq * np.asarray(x_if, dtype=float).ravel()

    def _key(self, mach, q):
        h = hashlib.sha1()
        h.update(np.ascontiguousarray(self.grid.nodes).tobytes())
        h.update(json.dumps([round(float(mach), 12), self.alpha_deg, q.round(14).tolist(),
                             self.ea_fraction, list(self.fv.opts.key())]).encode())
        return h.hexdigest()[:20]

    # ------------------------------------------------------------------ AeroModel
    def steady(self, flight, x_if0=None, *, rtol: float = 1e-10,
               maxiter: int = 150) -> SteadyState:
        """Steady flow at ``flight.mach`` with the sections displaced by ``x_if0``; grid
        sequencing from the next coarser level. CL, CD (on the half-wing planform area) and
        the PTC record in ``info``."""
        mach = float(getattr(flight, "mach", flight))
        q = self._q(x_if0)
        path = None
        if self.cache_dir is not None:
            path = self.cache_dir / f"euler3d_{self._key(mach, q)}.npz"
            if path.exists():
                d = np.load(path, allow_pickle=False)
                return SteadyState(mach=mach, x_if0=q / self._sq, w0=d["w0"],
                                   converged=bool(d["converged"]),
                                   residual_history=tuple(d["history"]),
                                   info=json.loads(str(d["info"])))
        direct = self.backend in ("pardiso", "superlu")
        results = solve_steady_sequenced(
            [fv for fv, _ in self._levels], mach, self.alpha_deg,
            [mo.positions(q) for _, mo in self._levels], prolong=prolong_wing,
            stop_on_failure=True, rtol=rtol, maxiter=maxiter,
            backend=self.backend if direct else "krylov", preconditioner="ilu0",
            pivot=(0.25, 0.0))
        res, steps = results[-1], [r.n_steps for r in results]
        info = {"cl": res.cl, "cd": res.cd, "n_steps": steps, "wall_time": res.wall_time,
                "message": res.message, "grid": self.grid.name,
                "cells": int(self.fv.n_cells), "timings": res.timings}
        if path is not None:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            np.savez(path, w0=res.w.ravel(), converged=res.success,
                     history=np.array(res.residual_history), info=json.dumps(info))
        return SteadyState(mach=mach, x_if0=q / self._sq, w0=res.w.ravel(),
                           converged=res.success and len(steps) == len(self._levels),
                           residual_history=res.residual_history, info=info)

    def static_residual(self, w, x_if, mach: float):
        """``(r, g)``: ``r = -(1/2M) V^-1 R(w, X(x_if))`` (n_f,) and the nondimensional
        interface force ``g`` (n_if,) with ``f_if = q b^2 g`` -- their derivatives at a
        steady state are A_ff, B0, C and D0 (the static aeroelastic equilibrium)."""
        mach = float(mach)
        X = self.motion.positions(self._q(x_if))
        w = np.asarray(w, dtype=float).reshape(self.fv.n_cells, self.fv.nv)
        R = self.fv.residual(w, mach, self.alpha_deg, X)
        r = -(0.5 / mach) * (R / self.fv.volumes(X)[:, None]).ravel()
        g = self.fv.generalised_forces(w, mach, self.alpha_deg, X, None, self._phi_faces)
        return r, self._G(mach) * g

    def state_at(self, mach: float, w, x_if, *, converged: bool = True,
                 residual_history=(), info=None) -> SteadyState:
        """A :class:`SteadyState` for a given fluid state, with CL and CD in ``info``."""
        mach = float(mach)
        q = self._q(x_if)
        w = np.asarray(w, dtype=float).ravel()
        f = self.fv.forces(w, mach, self.alpha_deg, self.motion.positions(q))
        base = {"cl": f.cl, "cd": f.cd, "grid": self.grid.name}
        base.update(info or {})
        return SteadyState(mach=mach, x_if0=q / self._sq, w0=w, converged=converged,
                           residual_history=tuple(residual_history), info=base)

    def operators(self, steady: SteadyState) -> AeroOperators:
        """A_ff (CSC, 5 n_cells square), B0, B1, C, D0, D1 and D2 = 0 (module docstring)."""
        mach = float(steady.mach)
        q0 = self._q(steady.x_if0)
        X = self.motion.positions(q0)
        Xq = self.motion.directions(q0)
        Sq = np.diag(self._sq)
        w0 = np.asarray(steady.w0, dtype=float).reshape(self.fv.n_cells, self.fv.nv)
        # the first-order A_ff too (one more Jacobian, no factorisation): the Krylov
        # resolvent's "lu1" preconditioner; a direct resolvent leaves it unused
        A, A1, B0, B1 = fluid_operators(self.fv, w0, mach, self.alpha_deg, X, Xq, Sq,
                                        approx=True,
                                        antisymmetric=self.symmetry == "antisymmetric")
        C, DX, DXd = self.fv.generalised_force_derivatives(w0, mach, self.alpha_deg, X,
                                                           self._phi_faces, Xq, Xq)
        G = sp.diags(self._G(mach))
        return AeroOperators(A_ff=A, B0=sp.csc_matrix(B0), B1=sp.csc_matrix(B1),
                             C=sp.csr_matrix(G @ C), D0=sp.csr_matrix(G @ DX @ Sq),
                             D1=sp.csr_matrix(2.0 * mach * (G @ DXd @ Sq)),
                             D2=sp.csr_matrix((self.interface.size,) * 2),
                             ref_length=self.semichord, mach=mach, interface=self.interface,
                             has_static_dependence=self.supports_route3, A_ff_approx=A1)
