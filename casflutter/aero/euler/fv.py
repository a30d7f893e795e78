"""Cell-centred finite-volume Euler discretisation on an O-grid: residual, exact Jacobian,
geometric (grid position / grid velocity) derivatives and wall forces.

Semi-discrete ALE form, nondimensional (rho_inf = a_inf = chord = 1, time t* = t a_inf / c)::

    d(V w)/dt* + R(w, X, Xdot) = 0

The far-field state is the free stream, or with ``circulation`` Gamma given, the free
stream plus the compressible point vortex of that circulation at the quarter chord
(:meth:`EulerFV.farfield_state`): the lifting aerofoil's far field to first order in 1/r,
so forces depend much less on the far-field distance.

``w`` (n_cells, 4) conserved states, cell ``c = j * ni + i``; unknown vector ``w.ravel()``
(cell-major, 4 per cell, so Jacobians are 4x4 block sparse). ``X`` (ni, nj, 2) node
coordinates, ``Xdot`` node velocities. ``R`` is the total flux out of each cell. Face grid
fluxes ``vS = (xdot_a + xdot_b)/2 . S`` satisfy the semi-discrete GCL exactly:
``dV/dt* = sum_faces vS`` (shoelace area of a quad; see the GCL test).

Every face is one of four kinds (:data:`~casflutter.aero.euler.flux.FACE_KINDS`), evaluated
by a CasADi SX kernel mapped over the faces of that kind; the Jacobian blocks come from the
same kernels (AD) and are scattered into a fixed CSR pattern by ``np.bincount``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from casflutter.aero.euler.flux import FACE_KINDS, SchemeOptions, face_kernel, n_inputs, n_var
from casflutter.aero.euler.grid import OGrid, quad_areas

__all__ = ["EulerFV", "FiniteVolume", "Forces", "freestream", "vortex_farfield"]


def freestream(mach: float, alpha_deg: float, gamma: float = 1.4) -> np.ndarray:
    """Free-stream primitives (rho, u, v, p) = (1, M cos a, M sin a, 1/gamma)."""
    a = np.radians(alpha_deg)
    return np.array([1.0, mach * np.cos(a), mach * np.sin(a), 1.0 / gamma])


def vortex_farfield(xy, mach: float, alpha_deg: float, circulation: float,
                    centre=(0.25, 0.0), gamma: float = 1.4, *, derivative: bool = False):
    """Free stream plus a compressible point vortex: primitives (rho, u, v, p) at ``xy``.

    ``xy`` (n, 2) points (chords); ``circulation`` Gamma = CL M / 2 (clockwise positive,
    nondimensional by a_inf c), placed at ``centre``. Velocity from the Prandtl-Glauert
    vortex (Thomas & Salas, AIAA J. 24(7), 1986)::

        u = M cos a + K sin t / D,   v = M sin a - K cos t / D,
        K = Gamma beta / (2 pi r),   D = 1 - M^2 sin^2(t - a),   beta = sqrt(1 - M^2)

    with (r, t) polar coordinates about the centre; speed of sound from the free-stream
    total enthalpy and density, pressure isentropic. Returns (n, 4), and with
    ``derivative`` also d/dGamma (n, 4).
    """
    g = gamma
    a = np.radians(alpha_deg)
    d = np.asarray(xy, dtype=float) - np.asarray(centre, dtype=float)
    r = np.hypot(d[:, 0], d[:, 1])
    t = np.arctan2(d[:, 1], d[:, 0])
    beta = np.sqrt(1.0 - mach**2)
    k1 = beta / (2.0 * np.pi * r * (1.0 - mach**2 * np.sin(t - a) ** 2))   # dK/dGamma / D
    du, dv = k1 * np.sin(t), -k1 * np.cos(t)
    u = mach * np.cos(a) + circulation * du
    v = mach * np.sin(a) + circulation * dv
    a2 = 1.0 + 0.5 * (g - 1.0) * (mach**2 - u * u - v * v)
    rho = a2 ** (1.0 / (g - 1.0))
    P = np.stack([rho, u, v, rho**g / g], 1)
    if not derivative:
        return P
    da2 = -(g - 1.0) * (u * du + v * dv)
    drho = rho / ((g - 1.0) * a2) * da2
    return P, np.stack([drho, du, dv, rho ** (g - 1.0) * drho], 1)


def prim_to_cons(P: np.ndarray, gamma: float = 1.4) -> np.ndarray:
    """Primitive (..., n_var) (rho, u..., p) -> conserved (rho, rho u..., E), any dimension."""
    P = np.asarray(P, dtype=float)
    rho, vel, p = P[..., :1], P[..., 1:-1], P[..., -1:]
    E = p / (gamma - 1) + 0.5 * rho * np.sum(vel * vel, -1, keepdims=True)
    return np.concatenate([rho, rho * vel, E], -1)


def cons_to_prim(w: np.ndarray, gamma: float = 1.4) -> np.ndarray:
    """Conserved (..., n_var) -> primitive (rho, u..., p), any dimension."""
    w = np.asarray(w, dtype=float)
    rho = w[..., :1]
    vel = w[..., 1:-1] / rho
    p = (gamma - 1) * (w[..., -1:] - 0.5 * rho * np.sum(vel * vel, -1, keepdims=True))
    return np.concatenate([rho, vel, p], -1)


class _Mapped:
    """A CasADi Function mapped over n faces, evaluated through a buffer (no DM copies)."""

    def __init__(self, fun: ca.Function, n: int, parallel: int = 1):
        self.n = n
        fm = fun.map(n, "thread", parallel) if parallel > 1 else fun.map(n, "serial")
        self._buf, self._eval = fm.buffer()
        self._fm = fm
        self.out_sizes = [fun.numel_out(k) for k in range(fun.n_out())]

    def __call__(self, *args):
        keep = [np.ascontiguousarray(a, dtype=float) for a in args]
        for k, a in enumerate(keep):
            self._buf.set_arg(k, memoryview(a))
        outs = [np.empty((self.n, m)) for m in self.out_sizes]
        for k, o in enumerate(outs):
            self._buf.set_res(k, memoryview(o))
        self._eval()
        return outs


@dataclass(frozen=True)
class FaceSet:
    """Faces of one kind: stencil slots (n, 4) cell ids (-1 unused), left/right cell (-1:
    boundary), face ids into the global face list, the mirror face id of the stencil
    (``aux``, -1: none) and ``sign`` (n,): +1 where the kernel's face vector is the grid's,
    -1 where the kind's convention (wall: into the fluid; far field: out of it) flips it."""

    kind: str
    slots: np.ndarray
    left: np.ndarray
    right: np.ndarray
    face: np.ndarray
    aux: np.ndarray
    sign: np.ndarray


@dataclass(frozen=True)
class Forces:
    """Wall forces on the body (nondimensional, per unit span, chord 1).

    ``force`` (2,) in grid axes (units rho_inf a_inf^2 c), ``moment`` nose up about the
    pivot, ``cl``, ``cd``, ``cm`` coefficients (wind axes of the free stream).
    """

    force: np.ndarray
    moment: float
    cl: float
    cd: float
    cm: float


class FiniteVolume:
    """The dimension-generic core of the cell-centred Euler operator: face kernels mapped
    over face sets, the residual scatter, the exact Jacobian on a fixed block pattern and
    the geometric derivatives.

    A subclass supplies the topology (``self.sets``: :class:`FaceSet` per kind, ``n_cells``,
    ``n_faces``), the geometry (:meth:`geometry`, :meth:`volumes`, reference nodes ``X0``)
    and the free stream (:meth:`freestream_primitives`), then calls :meth:`_finish_topology`.
    The state ``w`` is (n_cells, n_var), unknowns ``w.ravel()`` cell-major, so Jacobians are
    n_var x n_var block sparse.
    """

    ndim = 2
    #: per face kind, the mask of the faces whose mirror boundary is a symmetry plane
    #: (where an antisymmetric perturbation is anti-mirrored); empty: no symmetry plane
    symmetry_faces: dict = {}

    def _init_core(self, opts: SchemeOptions | None, parallel: int):
        self.opts = opts or SchemeOptions()
        self.gamma = self.opts.gamma
        self.nv = n_var(self.ndim)
        self.n = self.nv * self.n_cells
        self._parallel = parallel
        self._kernels: dict = {}

    # ------------------------------------------------------------------ topology
    def _finish_topology(self, parts: dict):
        """``parts[kind]``: list of (slots, left, right, face, aux, sign) tuples."""
        sets = {}
        for kind in FACE_KINDS:
            if kind not in parts:
                continue
            cols = list(zip(*parts[kind]))
            sets[kind] = FaceSet(kind, *(np.concatenate(c) for c in cols[:5]),
                                 np.concatenate(cols[5]).astype(float))
        self.sets = sets
        # scatter matrix: R = Sc @ F_all, +1 on the left cell, -1 on the right cell; a face
        # whose kernel vector is flipped carries the flux of the flipped vector
        rows, cols, vals = [], [], []
        for fs in sets.values():
            for side, sgn in ((fs.left, 1.0), (fs.right, -1.0)):
                m = side >= 0
                rows.append(side[m])
                cols.append(fs.face[m])
                vals.append(sgn * fs.sign[m])
        self.scatter = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                      np.concatenate(cols))), shape=(self.n_cells, self.n_faces))
        self._build_pattern()

    def _build_pattern(self):
        """Fixed CSR pattern of dR/dw and the map from kernel-Jacobian entries into it."""
        nv = self.nv
        self._jmaps = {}
        keys = []
        r4, c4 = np.meshgrid(np.arange(nv), np.arange(nv), indexing="ij")
        for kind, fs in self.sets.items():
            entries = []
            for s in range(4):
                for side, sgn in ((fs.left, 1.0), (fs.right, -1.0)):
                    m = (fs.slots[:, s] >= 0) & (side >= 0)
                    f = np.nonzero(m)[0]
                    row = nv * side[f][:, None, None] + r4[None]
                    col = nv * fs.slots[f, s][:, None, None] + c4[None]
                    entries.append((f, s, sgn * fs.sign[f], row.ravel(), col.ravel()))
                    keys.append(row.ravel().astype(np.int64) * self.n + col.ravel())
            self._jmaps[kind] = entries
        # diagonal blocks always present (pseudo-time term)
        d = np.arange(self.n_cells)
        rd = (nv * d[:, None, None] + r4[None]).ravel()
        cd = (nv * d[:, None, None] + c4[None]).ravel()
        keys.append(rd.astype(np.int64) * self.n + cd)
        allkeys = np.concatenate(keys)
        uniq, inv = np.unique(allkeys, return_inverse=True)
        self._nnz = uniq.size
        rows, cols = uniq // self.n, uniq % self.n
        index_type = np.int32 if self._nnz < 2**31 else np.int64
        self._indptr = np.searchsorted(rows, np.arange(self.n + 1)).astype(index_type)
        self._indices = cols.astype(index_type)
        pos = iter(np.split(inv, np.cumsum([k.size for k in keys])[:-1]))
        for kind in self.sets:
            self._jmaps[kind] = [(f, s, sgn, next(pos)) for (f, s, sgn, _, _) in
                                 self._jmaps[kind]]
        self._diag_pos = next(pos).reshape(self.n_cells, nv, nv)

    def _kernel(self, kind, order, jac, antisymmetric=False):
        key = (kind, order, jac, antisymmetric)
        if key not in self._kernels:
            opts = SchemeOptions(*((self.opts.gamma, order) + self.opts.key()[2:]))
            fF, fJ = face_kernel(kind, opts, ndim=self.ndim, antisymmetric=antisymmetric)
            n = (int(self.symmetry_faces[kind].sum()) if antisymmetric
                 else self.sets[kind].face.size)
            self._kernels[key] = _Mapped(fJ if jac else fF, n, self._parallel)
        return self._kernels[key]

    # ------------------------------------------------------------------ geometry
    def geometry(self, X=None, Xd=None):  # pragma: no cover - interface
        """``(S, vS)`` of all faces: (n_faces, ndim), (n_faces,)."""
        raise NotImplementedError

    def volumes(self, X=None) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def volumes_derivative(self, X, dX) -> np.ndarray:
        """Directional derivative of the cell volumes along node displacement ``dX``.

        Exact by a central difference of unit step: a cell area is quadratic in the nodes
        (2D), a trilinear hexahedron's volume cubic, and for a cubic
        (V(X + dX) - V(X - dX)) / 2 = dV.dX + (1/6) d3V[dX]^3: the cubic term is removed by
        the step-1/2 difference (Richardson)."""
        d1 = 0.5 * (self.volumes(X + dX) - self.volumes(X - dX))
        if self.ndim == 2:
            return d1
        d2 = self.volumes(X + 0.5 * dX) - self.volumes(X - 0.5 * dX)
        return (4.0 * d2 - d1) / 3.0

    def geometry_derivative(self, X, Xd, dX, dXd):
        """Directional derivatives ``(dS, dvS_x, dvS_v)`` of the face vectors and face grid
        fluxes along node displacement ``dX`` and node velocity ``dXd``: exact, since S and
        vS are at most quadratic in X (central difference of unit step) and vS is linear in
        Xd."""
        Xd0 = np.zeros_like(X) if Xd is None else Xd
        Sp, vp = self.geometry(X + dX, Xd0)
        Sm, vm = self.geometry(X - dX, Xd0)
        return 0.5 * (Sp - Sm), 0.5 * (vp - vm), self.geometry(X, dXd)[1]

    def freestream_primitives(self, mach, alpha_deg):  # pragma: no cover - interface
        raise NotImplementedError

    def _farfield_primitives(self, fs, mach, alpha_deg, circulation):
        """Far-field primitives per far-field face (n, n_var)."""
        return np.repeat(np.broadcast_to(self.freestream_primitives(mach, alpha_deg),
                                         (1, self.nv)), fs.face.size, 0)

    # ------------------------------------------------------------------ kernels
    def _inputs(self, fs: FaceSet, w, S, vS):
        slots = np.where(fs.slots >= 0, fs.slots, 0)
        aux = np.where(fs.aux >= 0, fs.aux, fs.face)
        sg = fs.sign[:, None]
        return np.concatenate([w[slots].reshape(-1, 4 * self.nv), sg * S[fs.face],
                               sg * vS[fs.face, None], S[aux], vS[aux, None]], axis=1)

    def face_fluxes(self, w, mach, alpha_deg, X=None, Xd=None, *, order=None, jac=False,
                    circulation: float = 0.0, kinds=None, antisymmetric: bool = False):
        """Per-kind face fluxes (and kernel Jacobians (n, n_in, n_var) if ``jac``), for
        ``kinds`` (default all); ``antisymmetric``: the Jacobians of the
        :attr:`symmetry_faces` are the anti-mirrored ones (see :meth:`jacobian`)."""
        order = order or self.opts.order
        if antisymmetric and not self.symmetry_faces:
            raise ValueError("antisymmetric perturbations need a symmetry plane; this grid "
                             "has none")
        S, vS = self.geometry(X, Xd)
        out = {}
        for kind, fs in self.sets.items():
            if kinds is not None and kind not in kinds:
                continue
            xin = self._inputs(fs, w, S, vS)
            if kind == "farfield":
                pk = self._farfield_primitives(fs, mach, alpha_deg, circulation)
            else:
                pk = np.zeros((fs.face.size, self.nv))
            res = self._kernel(kind, order, jac)(xin, pk)
            if not jac:
                out[kind] = (res[0], None)
                continue
            J = res[1].reshape(-1, n_inputs(self.ndim), self.nv)
            mask = self.symmetry_faces.get(kind) if antisymmetric else None
            if mask is not None:
                J[mask] = self._kernel(kind, order, True, antisymmetric=True)(
                    xin[mask], pk[mask])[1].reshape(-1, n_inputs(self.ndim), self.nv)
            out[kind] = (res[0], J)
        return out

    def _scatter(self, per_kind) -> np.ndarray:
        F = np.zeros((self.n_faces, self.nv))
        for kind, fs in self.sets.items():
            F[fs.face] = per_kind[kind]
        return self.scatter @ F

    def residual(self, w, mach, alpha_deg=0.0, X=None, Xd=None, *, order=None,
                 circulation: float = 0.0):
        """R (n_cells, n_var): net flux out of each cell (2D: far-field vortex of
        ``circulation``)."""
        w = np.asarray(w, dtype=float).reshape(self.n_cells, self.nv)
        ff = self.face_fluxes(w, mach, alpha_deg, X, Xd, order=order, circulation=circulation)
        return self._scatter({k: v[0] for k, v in ff.items()})

    def jacobian(self, w, mach, alpha_deg=0.0, X=None, Xd=None, *, order=None,
                 diag=None, return_residual=False, circulation: float = 0.0,
                 antisymmetric: bool = False):
        """Exact dR/dw (n, n) CSR of the residual of ``order`` (limiter included), at fixed
        far-field ``circulation``.

        ``diag`` (n_cells,) optional: adds ``diag[c] * I`` on the diagonal blocks
        (pseudo-time term) without changing the pattern. ``antisymmetric``: the Jacobian of
        perturbations anti-mirrored at the symmetry plane (:attr:`symmetry_faces`) about a
        symmetric ``w``; the residual returned is the same.
        """
        nv = self.nv
        w = np.asarray(w, dtype=float).reshape(self.n_cells, nv)
        ff = self.face_fluxes(w, mach, alpha_deg, X, Xd, order=order, jac=True,
                              circulation=circulation, antisymmetric=antisymmetric)
        pos_all, val_all = [], []
        for kind in self.sets:
            Jk = ff[kind][1]                      # (n, n_in, n_var): [face, input, output]
            for f, s, sgn, pos in self._jmaps[kind]:
                blk = np.transpose(Jk[f, nv * s:nv * s + nv, :], (0, 2, 1))  # [face, out, in]
                pos_all.append(pos)
                val_all.append((sgn[:, None, None] * blk).ravel())
        if diag is not None:
            pos_all.append(self._diag_pos.ravel())
            val_all.append((np.asarray(diag)[:, None, None] * np.eye(nv)[None]).ravel())
        data = np.bincount(np.concatenate(pos_all), weights=np.concatenate(val_all),
                           minlength=self._nnz)
        A = sp.csr_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))
        if return_residual:
            return A, self._scatter({k: v[0] for k, v in ff.items()})
        return A

    def _geometry_inputs(self, fs, dS, dvS):
        """Kernel geometry-input perturbation (n, 2 (ndim + 1)) of a face set."""
        aux = np.where(fs.aux >= 0, fs.aux, fs.face)
        sg = fs.sign[:, None]
        return np.concatenate([sg * dS[fs.face], sg * dvS[fs.face, None], dS[aux],
                               dvS[aux, None]], 1)

    def geometric_derivatives(self, w, mach, alpha_deg, X, dX_list, dXd_list, Xd=None, *,
                              circulation: float = 0.0):
        """Directional derivatives of R along node displacements and node velocities.

        Returns (dR_dX (n, k), dR_dXd (n, k)) for the k directions given (arrays shaped like
        ``X``). Exact: the kernels give dF/d(S, vS, aux) and :meth:`geometry_derivative` the
        exact change of (S, vS). The 2D far-field vortex is placed on the reference grid, so
        it does not move with X.
        """
        w = np.asarray(w, dtype=float).reshape(self.n_cells, self.nv)
        ff = self.face_fluxes(w, mach, alpha_deg, X, Xd, jac=True, circulation=circulation)
        o = 4 * self.nv
        outx, outv = [], []
        for dX, dXd in zip(dX_list, dXd_list):
            dS, dvS_x, dvS_v = self.geometry_derivative(X, Xd, dX, dXd)
            for dgeom_S, dgeom_v, out in ((dS, dvS_x, outx),
                                          (np.zeros_like(dS), dvS_v, outv)):
                per = {}
                for kind, fs in self.sets.items():
                    g = self._geometry_inputs(fs, dgeom_S, dgeom_v)
                    per[kind] = np.einsum("fk,fko->fo", g, ff[kind][1][:, o:, :])
                out.append(self._scatter(per).ravel())
        return np.stack(outx, 1), np.stack(outv, 1)

    # ------------------------------------------------------------------ misc
    def spectral_radius(self, w, X=None, Xd=None) -> np.ndarray:
        """Sum over the faces of each cell of (|u.S - vS| + a|S|) (n_cells,), for local dt."""
        w = np.asarray(w, dtype=float).reshape(self.n_cells, self.nv)
        S, vS = self.geometry(X, Xd)
        P = cons_to_prim(w, self.gamma)
        a = np.sqrt(self.gamma * np.maximum(P[:, -1], 1e-12) / P[:, 0])
        lam = np.zeros(self.n_cells)
        for fs in self.sets.values():
            for side in (fs.left, fs.right):
                m = side >= 0
                c = side[m]
                Sf = S[fs.face[m]]
                un = np.abs(np.einsum("fk,fk->f", P[c, 1:-1], Sf) - vS[fs.face[m]])
                lam += np.bincount(c, weights=un + a[c] * np.linalg.norm(Sf, axis=1),
                                   minlength=self.n_cells)
        return lam

    def uniform_state(self, mach, alpha_deg) -> np.ndarray:
        """Free-stream conserved state in every cell (n_cells, n_var)."""
        return np.tile(prim_to_cons(self.freestream_primitives(mach, alpha_deg), self.gamma),
                       (self.n_cells, 1))


class EulerFV(FiniteVolume):
    """Second-order Roe / MUSCL finite-volume Euler operator on a 2D :class:`OGrid`.

    Parameters
    ----------
    grid : OGrid
        Reference grid (its nodes are the default ``X``).
    opts : SchemeOptions
        Scheme parameters (the first-order operator is built alongside).
    parallel : int
        CasADi map threads.
    """

    def __init__(self, grid: OGrid, opts: SchemeOptions | None = None, parallel: int = 1):
        self.grid = grid
        self.ni, self.nj = grid.ni, grid.nj
        self.ncj = self.nj - 1
        self.n_cells = self.ni * self.ncj
        self.X0 = grid.xy
        self._init_core(opts, parallel)
        self._build_faces()

    # ------------------------------------------------------------------ topology
    def cell(self, i, j):
        return (np.asarray(j) * self.ni + np.mod(i, self.ni)).astype(np.int64)

    def _build_faces(self):
        ni, nj, ncj = self.ni, self.nj, self.ncj
        # global faces: i-faces (i, j) j < ncj, id = i*ncj + j; then j-faces (i, j) j < nj
        self.n_ifaces = ni * ncj
        self.n_faces = self.n_ifaces + ni * nj
        I, J = np.meshgrid(np.arange(ni), np.arange(ncj), indexing="ij")
        I, J = I.ravel(), J.ravel()
        fid_i = I * ncj + J
        sets = {}
        slots = np.stack([self.cell(I - 2, J), self.cell(I - 1, J), self.cell(I, J),
                          self.cell(I + 1, J)], 1)
        left, right = self.cell(I - 1, J), self.cell(I, J)
        aux_none = np.full(I.size, -1)
        parts = {"interior": [(slots, left, right, fid_i, aux_none)]}

        def jfid(i, j):
            return self.n_ifaces + np.asarray(i) * nj + np.asarray(j)

        i1 = np.arange(ni)
        # interior j-faces j = 2 .. ncj-1 (between cells j-1 and j)
        Ij, Jj = np.meshgrid(i1, np.arange(2, ncj), indexing="ij")
        Ij, Jj = Ij.ravel(), Jj.ravel()
        rr = np.where(Jj + 1 <= ncj - 1, Jj + 1, Jj)   # last interior face: RR := R
        parts["interior"].append((np.stack([self.cell(Ij, Jj - 2), self.cell(Ij, Jj - 1),
                                            self.cell(Ij, Jj), self.cell(Ij, rr)], 1),
                                  self.cell(Ij, Jj - 1), self.cell(Ij, Jj), jfid(Ij, Jj),
                                  np.full(Ij.size, -1)))
        neg = np.full(ni, -1)
        parts["nearwall"] = [(np.stack([neg, self.cell(i1, 0), self.cell(i1, 1),
                                        self.cell(i1, 2)], 1),
                              self.cell(i1, 0), self.cell(i1, 1), jfid(i1, 1), jfid(i1, 0))]
        parts["wall"] = [(np.stack([neg, neg, self.cell(i1, 0), self.cell(i1, 1)], 1),
                          neg, self.cell(i1, 0), jfid(i1, 0), neg)]
        parts["farfield"] = [(np.stack([neg, self.cell(i1, ncj - 1), neg, neg], 1),
                              self.cell(i1, ncj - 1), neg, jfid(i1, nj - 1), neg)]
        for kind, lst in parts.items():
            parts[kind] = [p + (np.ones(p[0].shape[0]),) for p in lst]
        self._finish_topology(parts)

    # ------------------------------------------------------------------ geometry
    @staticmethod
    def face_vectors(X: np.ndarray, ncj: int) -> np.ndarray:
        """Face area vectors of all faces (n_faces, 2); linear in ``X`` (ni, nj, 2)."""
        Xa = X[:, :ncj]
        di = X[:, 1:ncj + 1] - Xa                                     # i-faces (ni, ncj)
        Si = np.stack([di[..., 1], -di[..., 0]], -1)
        dj = np.roll(X, -1, axis=0) - X                               # j-faces (ni, nj)
        Sj = np.stack([-dj[..., 1], dj[..., 0]], -1)
        return np.concatenate([Si.reshape(-1, 2), Sj.reshape(-1, 2)])

    @staticmethod
    def face_midvel(Xd: np.ndarray, ncj: int) -> np.ndarray:
        """Mean node velocity of each face (n_faces, 2)."""
        vi = 0.5 * (Xd[:, :ncj] + Xd[:, 1:ncj + 1])
        vj = 0.5 * (Xd + np.roll(Xd, -1, axis=0))
        return np.concatenate([vi.reshape(-1, 2), vj.reshape(-1, 2)])

    def geometry(self, X=None, Xd=None):
        """``(S, vS)`` of all faces: (n_faces, 2), (n_faces,)."""
        X = self.X0 if X is None else X
        S = self.face_vectors(X, self.ncj)
        if Xd is None:
            return S, np.zeros(self.n_faces)
        return S, np.einsum("fk,fk->f", self.face_midvel(Xd, self.ncj), S)

    def volumes(self, X=None) -> np.ndarray:
        """Cell areas (n_cells,) in cell order."""
        X = self.X0 if X is None else X
        return quad_areas(X[..., 0], X[..., 1]).T.ravel()

    def freestream_primitives(self, mach, alpha_deg):
        return freestream(mach, alpha_deg, self.gamma)

    def _farfield_primitives(self, fs, mach, alpha_deg, circulation):
        if circulation:
            return self.farfield_state(mach, alpha_deg, circulation)
        return super()._farfield_primitives(fs, mach, alpha_deg, circulation)

    # ------------------------------------------------------------------ forces
    def farfield_points(self) -> np.ndarray:
        """Midpoints (ni, 2) of the far-field faces of the reference grid, face order."""
        Xf = self.X0[:, -1]
        return 0.5 * (Xf + np.roll(Xf, -1, axis=0))

    def farfield_state(self, mach, alpha_deg, circulation, *, derivative=False):
        """Far-field primitives (ni, 4) with the vortex of ``circulation`` (and d/dGamma)."""
        return vortex_farfield(self.farfield_points(), mach, alpha_deg, circulation,
                               gamma=self.gamma, derivative=derivative)

    def circulation_derivative(self, w, mach, alpha_deg, circulation, X=None, *, order=None):
        """dR/dGamma (n,): the residual's sensitivity to the far-field vortex strength."""
        order = order or self.opts.order
        w = np.asarray(w, dtype=float).reshape(self.n_cells, 4)
        fs = self.sets["farfield"]
        S, vS = self.geometry(X, None)
        key = ("farfield_pinf", order)
        if key not in self._kernels:
            opts = SchemeOptions(*((self.opts.gamma, order) + self.opts.key()[2:]))
            self._kernels[key] = _Mapped(face_kernel("farfield", opts,
                                                     with_pinf_jacobian=True)[2],
                                         fs.face.size, self._parallel)
        P, dP = self.farfield_state(mach, alpha_deg, circulation, derivative=True)
        Jp = self._kernels[key](self._inputs(fs, w, S, vS), P)[0].reshape(-1, 4, 4)
        dF = np.einsum("fio,fi->fo", Jp, dP)          # CasADi column-major: [face, in, out]
        out = np.zeros((self.n_cells, 4))
        np.add.at(out, fs.left, dF)
        return out.ravel()

    def lift_force(self, w, mach, alpha_deg, X=None, *, gradient: bool = True):
        """Lift force (rho_inf a_inf^2 c units) and, if ``gradient``, its d/dw (n,)."""
        a = np.radians(alpha_deg)
        e_l = np.array([-np.sin(a), np.cos(a)])
        X = self.X0 if X is None else X
        lift = float(self.forces(w, mach, alpha_deg, X).force @ e_l)
        if not gradient:
            return lift
        C, _, _ = self.force_derivatives(w, mach, alpha_deg, X, (0.25, 0.0), e_l, [], [], [])
        return lift, C.getrow(0).toarray().ravel()

    def wall_nodes(self, X=None):
        X = self.X0 if X is None else X
        return X[:, 0]

    def forces(self, w, mach, alpha_deg, X=None, Xd=None, pivot=(0.25, 0.0)) -> Forces:
        """Pressure forces on the body from the wall-face momentum fluxes."""
        w = np.asarray(w, dtype=float).reshape(self.n_cells, 4)
        ff = self.face_fluxes(w, mach, alpha_deg, X, Xd, kinds=("wall",))
        return self._forces_from(ff["wall"][0], mach, alpha_deg, X, pivot)

    def _forces_from(self, Fw, mach, alpha_deg, X, pivot):
        Xw = self.wall_nodes(X)
        r = 0.5 * (Xw + np.roll(Xw, -1, axis=0))        # wall face midpoints (ni, 2)
        fb = -Fw[:, 1:3]                                 # force of the fluid on the body
        force = fb.sum(0)
        arm = r - np.asarray(pivot)
        moment = float(-(arm[:, 0] * fb[:, 1] - arm[:, 1] * fb[:, 0]).sum())
        a = np.radians(alpha_deg)
        qinf = 0.5 * mach**2
        ed, el = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        return Forces(force=force, moment=moment, cl=float(force @ el / qinf),
                      cd=float(force @ ed / qinf), cm=moment / qinf)

    def force_derivatives(self, w, mach, alpha_deg, X, pivot, e_h, dX_list, dXd_list,
                          dpivot_list):
        """Linearisation of (F_h, M) = (force . e_h, moment about pivot).

        Returns ``C`` (2, n) sparse d/dw, ``DX`` (2, k) along node displacements (with the
        pivot moving by ``dpivot``), ``DXd`` (2, k) along node velocities.
        """
        w = np.asarray(w, dtype=float).reshape(self.n_cells, 4)
        ff = self.face_fluxes(w, mach, alpha_deg, X, None, jac=True, kinds=("wall",))
        Fw, Jw = ff["wall"]
        fs = self.sets["wall"]
        Xw = self.wall_nodes(X)
        r = 0.5 * (Xw + np.roll(Xw, -1, axis=0))
        arm = r - np.asarray(pivot)
        e_h = np.asarray(e_h, dtype=float)
        nwf = Fw.shape[0]
        # F_h = -sum e_h . Fm ; M = sum (arm_x Fm_y - arm_y Fm_x)
        wts = np.zeros((2, nwf, 4))
        wts[0, :, 1], wts[0, :, 2] = -e_h[0], -e_h[1]
        wts[1, :, 1], wts[1, :, 2] = -arm[:, 1], arm[:, 0]
        rows, cols, vals = [], [], []
        for s in (2, 3):
            blk = np.einsum("qfo,fio->qfi", wts, Jw[:, 4 * s:4 * s + 4, :])  # (2, nwf, 4)
            for q in range(2):
                rows.append(np.full(4 * nwf, q))
                cols.append((4 * fs.slots[:, s][:, None] + np.arange(4)).ravel())
                vals.append(blk[q].ravel())
        C = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(2, self.n))
        S0, _ = self.geometry(X, None)
        DX, DXd = [], []
        for dX, dXd, dp in zip(dX_list, dXd_list, dpivot_list):
            dS = self.face_vectors(dX, self.ncj)[fs.face]
            dvS = np.einsum("fk,fk->f", self.face_midvel(dXd, self.ncj), S0)[fs.face]
            dFx = np.einsum("fk,fko->fo", dS, Jw[:, 16:18, :])
            dFv = dvS[:, None] * Jw[:, 18, :]
            dXw = dX[:, 0]
            darm = 0.5 * (dXw + np.roll(dXw, -1, axis=0)) - np.asarray(dp)
            dM_arm = (darm[:, 0] * Fw[:, 2] - darm[:, 1] * Fw[:, 1]).sum()
            DX.append([np.einsum("fo,fo->", wts[0], dFx),
                       np.einsum("fo,fo->", wts[1], dFx) + dM_arm])
            DXd.append([np.einsum("fo,fo->", wts[0], dFv), np.einsum("fo,fo->", wts[1], dFv)])
        return C, np.array(DX).T, np.array(DXd).T
