"""The 3D cell-centred Euler operator on a single-block structured grid with boundary patches.

Same scheme, kernels, Jacobian pattern machinery and geometric derivatives as the 2D
operator (:class:`~casflutter.aero.euler.fv.FiniteVolume`); this module supplies only the
3D topology, read from the grid's :class:`~casflutter.aero.euler.wing_grid.BoundaryPatch`
index maps, the 3D geometry and the wall forces.

State ``w`` (n_cells, 5) = (rho, rho u, rho v, rho w, E) per cell, nondimensional
(rho_inf = a_inf = 1, lengths in root chords, time t* = t a_inf / c_root), cell id
``c = i + ni_c (j + nj_c k)``. Axes: x chordwise aft, y spanwise, z up; the free stream is
``M (cos a, 0, sin a)``. Global faces: the i-, j- and k-faces of the block in that order,
each in the grid's i-fastest order.

Faces and stencils. Every face between two cells is an "interior" kernel with the MUSCL
stencil (LL, L, R, RR) along its index direction; across a periodic cut or the tip-cap slit
the stencil continues through the cells the patch names (the cut's two coincident face sets
are one set of faces). Next to a mirror boundary (wall, symmetry plane) LL is the mirror of
L ("nearwall"); next to the far field the missing neighbour is replaced by the cell itself
(first order there, as in 2D). Mirror boundary faces are "wall" kernels and far-field faces
"farfield" kernels; both are oriented by ``FaceSet.sign`` so the kernel sees its own
convention whichever end of the block they lie on.

Geometry. Face vectors are the exact area vectors of the bilinear faces, volumes exact for
the trilinear hexahedra (:mod:`~casflutter.aero.euler.wing_grid`). The face grid flux
``vS = int_f xdot . n dA`` is integrated exactly (2 x 2 Gauss points: the integrand is
biquadratic on the bilinear face), so ``sum_faces vS = dV/dt`` for every cell to round-off
(the semi-discrete GCL; tests/euler/test_fv3d.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from casflutter.aero.euler.flux import SchemeOptions
from casflutter.aero.euler.fv import FaceSet, FiniteVolume
from casflutter.aero.euler.wing_grid import StructuredGrid, _face_vectors

__all__ = ["EulerFV3D", "WallForces", "freestream3d"]

_TRANSFORM_CODE = {"mirror": 0, "identity": 1, "none": 2}
_G = 0.5 / np.sqrt(3.0)
_GAUSS = (0.5 - _G, 0.5 + _G)


def freestream3d(mach: float, alpha_deg: float, gamma: float = 1.4) -> np.ndarray:
    """Free-stream primitives (rho, u, v, w, p) = (1, M cos a, 0, M sin a, 1/gamma)."""
    a = np.radians(alpha_deg)
    return np.array([1.0, mach * np.cos(a), 0.0, mach * np.sin(a), 1.0 / gamma])


@dataclass(frozen=True)
class WallForces:
    """Pressure forces on the body walls (nondimensional: rho_inf a_inf^2 c_root^2).

    ``force`` (3,) grid axes, ``moment`` (3,) about ``pivot``; ``cl``, ``cd`` wind-axis
    coefficients on the reference area, ``cm`` the pitching moment coefficient (nose up,
    about the pivot's spanwise axis) on reference area x reference chord (1).
    """

    force: np.ndarray
    moment: np.ndarray
    cl: float
    cd: float
    cm: float


def _node_slices(shape, d):
    """Index grids of the four nodes (0, +p, +q, +p+q) of every face normal to d."""
    p, q = (d + 1) % 3, (d + 2) % 3
    out = []
    for dp, dq in ((0, 0), (1, 0), (0, 1), (1, 1)):
        rng = [np.arange(n) for n in shape]
        rng[p] = np.arange(dp, shape[p] - 1 + dp)
        rng[q] = np.arange(dq, shape[q] - 1 + dq)
        out.append(np.meshgrid(*rng, indexing="ij"))
    return out


class EulerFV3D(FiniteVolume):
    """Second-order Roe / MUSCL finite-volume Euler operator on a 3D :class:`StructuredGrid`.

    Parameters
    ----------
    grid : StructuredGrid
        Nodes (ni, nj, nk, 3) and boundary patches (every boundary face in exactly one).
    opts : SchemeOptions
    reference_area : float, optional
        Area for the force coefficients (root chords^2); default the wall area projected
        on the x-y plane / 2 (the planform area of a closed wing).
    parallel : int
        CasADi map threads.
    """

    ndim = 3

    def __init__(self, grid: StructuredGrid, opts: SchemeOptions | None = None,
                 reference_area: float | None = None, parallel: int = 1):
        if grid.ndim != 3:
            raise ValueError("EulerFV3D needs a 3D grid")
        if min(grid.cell_shape) < 3:
            raise ValueError(f"every index direction needs >= 3 cells, got {grid.cell_shape}")
        self.grid = grid
        self.cell_shape = grid.cell_shape
        self.node_shape = grid.node_shape
        self.n_cells = grid.n_cells
        self.X0 = grid.nodes
        self._init_core(opts, parallel)
        self._build_faces()
        S, _ = self.geometry()
        Sw = S[self.body_faces]
        self.reference_area = (float(reference_area) if reference_area is not None
                               else 0.5 * float(np.abs(Sw[:, 2]).sum()))

    # ------------------------------------------------------------------ topology
    def _face_shape(self, d):
        shp = list(self.cell_shape)
        shp[d] += 1
        return tuple(shp)

    def _build_faces(self):
        cs = self.cell_shape
        sizes = [int(np.prod(self._face_shape(d))) for d in range(3)]
        self._face_offset = np.concatenate([[0], np.cumsum(sizes)])
        self.n_faces = int(self._face_offset[-1])
        # boundary plane tables per (axis, side): transform code, two ghost sources, the
        # global face id and the patch index, over the plane's transverse cell indices
        tables = {}
        for d in range(3):
            tshape = tuple(n for a, n in enumerate(cs) if a != d)
            for side in (0, 1):
                tables[d, side] = {"code": np.full(tshape, -1), "ghost": np.full(tshape + (2,), -1),
                                   "cells": np.full(tshape + (2,), -1),
                                   "face": np.full(tshape, -1), "patch": np.full(tshape, -1)}
        for ip, patch in enumerate(self.grid.patches):
            d, side = patch.axis, patch.side
            idx = np.unravel_index(patch.faces, self._face_shape(d), order="F")
            plane = cs[d] if side == 1 else 0
            if np.any(idx[d] != plane):
                raise ValueError(f"patch {patch.name!r}: faces off its boundary plane")
            trans = tuple(idx[a] for a in range(3) if a != d)
            t = tables[d, side]
            if np.any(t["code"][trans] >= 0):
                raise ValueError(f"patch {patch.name!r} overlaps another patch")
            t["code"][trans] = _TRANSFORM_CODE[patch.transform]
            t["ghost"][trans] = patch.ghosts
            t["cells"][trans] = patch.cells
            t["face"][trans] = self._face_offset[d] + patch.faces
            t["patch"][trans] = ip
        for (d, side), t in tables.items():
            if np.any(t["code"] < 0):
                raise ValueError(f"boundary plane axis {d} side {side}: faces in no patch")
        self._tables = tables
        parts: dict = {"interior": [], "nearwall": [], "wall": [], "farfield": []}
        wall_patch = []
        for d in range(3):
            self._interior_faces(d, parts)
            for side in (0, 1):
                self._boundary_faces(d, side, parts, wall_patch)
        self._dedupe_cut_faces(parts)
        self._finish_topology(parts)
        kinds = np.array([self.grid.patches[i].kind for i in np.concatenate(wall_patch)])
        # the body: wall patches (not the symmetry plane, which the "wall" kernel also serves)
        self.body_mask = kinds == "wall"
        self.body_faces = self.sets["wall"].face[self.body_mask]
        plane = self.sets["wall"].face[kinds == "symmetry"]
        self.symmetry_faces = {}
        if plane.size:
            self.symmetry_faces = {"wall": kinds == "symmetry",
                                   "nearwall": np.isin(self.sets["nearwall"].aux, plane)}

    def _cells(self, d, planes, trans):
        """Cell ids at index ``planes`` along d and transverse index arrays ``trans``."""
        idx = list(trans)
        idx.insert(d, planes)
        return np.ravel_multi_index(tuple(idx), self.cell_shape, order="F")

    def _interior_faces(self, d, parts):
        cs = self.cell_shape
        n = cs[d]
        tshape = tuple(m for a, m in enumerate(cs) if a != d)
        T = [a.ravel(order="F") for a in np.meshgrid(*(np.arange(m) for m in tshape),
                                                       indexing="ij")]
        nt = T[0].size
        for p in range(1, n):
            P = np.full(nt, p)
            L, R = self._cells(d, P - 1, T), self._cells(d, P, T)
            fidx = list(T)
            fidx.insert(d, P)
            face = self._face_offset[d] + np.ravel_multi_index(tuple(fidx), self._face_shape(d),
                                                               order="F")
            aux = np.full(nt, -1)
            kind = np.full(nt, "interior", dtype=object)
            if p >= 2:
                LL = self._cells(d, P - 2, T)
            else:
                t = self._tables[d, 0]
                code = t["code"][tuple(T)]
                LL = np.where(code == 1, t["ghost"][tuple(T)][:, 0], L)
                mirror = code == 0
                LL[mirror] = -1
                aux[mirror] = t["face"][tuple(T)][mirror]
                kind[mirror] = "nearwall"
            if p <= n - 2:
                RR = self._cells(d, P + 1, T)
            else:
                t = self._tables[d, 1]
                code = t["code"][tuple(T)]
                if np.any(code == 0):
                    raise ValueError("a mirror boundary on the high end of an index direction "
                                     "is not supported (put walls and symmetry planes on the "
                                     "low end)")
                RR = np.where(code == 1, t["ghost"][tuple(T)][:, 0], R)
            for k in ("interior", "nearwall"):
                m = kind == k
                if m.any():
                    parts[k].append((np.stack([LL[m], L[m], R[m], RR[m]], 1), L[m], R[m],
                                     face[m], aux[m], np.ones(m.sum())))

    def _boundary_faces(self, d, side, parts, wall_patch):
        t = self._tables[d, side]
        code = t["code"].ravel(order="F")
        ghost = t["ghost"].reshape(-1, 2, order="F")
        cells = t["cells"].reshape(-1, 2, order="F")
        face = t["face"].ravel(order="F")
        patch = t["patch"].ravel(order="F")
        neg = np.full(code.size, -1)
        # mirror: the wall kernel wants S into the fluid (the grid's vector on the low end)
        sign = 1.0 if side == 0 else -1.0
        m = code == 0
        if m.any():
            c0, c1 = cells[m, 0], cells[m, 1]
            parts["wall"].append((np.stack([neg[m], neg[m], c0, c1], 1), neg[m], c0, face[m],
                                  neg[m], np.full(m.sum(), sign)))
            wall_patch.append(patch[m])
        m = code == 2
        if m.any():
            # the kernel's vector points out of the fluid (-sign times the grid's); the cell
            # is on the grid vector's right on the low end, on its left on the high end
            c0 = cells[m, 0]
            left, right = (neg[m], c0) if side == 0 else (c0, neg[m])
            parts["farfield"].append((np.stack([neg[m], c0, neg[m], neg[m]], 1), left, right,
                                      face[m], neg[m], np.full(m.sum(), -sign)))
        m = code == 1
        if m.any():
            if side == 0:
                LL, L, R, RR = ghost[m, 1], ghost[m, 0], cells[m, 0], cells[m, 1]
            else:
                LL, L, R, RR = cells[m, 1], cells[m, 0], ghost[m, 0], ghost[m, 1]
            parts["interior"].append((np.stack([LL, L, R, RR], 1), L, R, face[m], neg[m],
                                      np.ones(m.sum())))

    def _dedupe_cut_faces(self, parts):
        """Keep one of the two coincident copies of every cut face (same cell pair, same
        index direction: the slit's cell pairs next to the edges are also i-neighbours)."""
        slots, L, R, face, aux, sign = (np.concatenate(c) for c in zip(*parts["interior"]))
        axis = np.searchsorted(self._face_offset, face, side="right") - 1
        n = np.int64(self.n_cells)
        key = (axis * n + np.minimum(L, R)) * n + np.maximum(L, R)
        _, first = np.unique(key, return_index=True)
        keep = np.sort(first)
        parts["interior"] = [(slots[keep], L[keep], R[keep], face[keep], aux[keep], sign[keep])]

    # ------------------------------------------------------------------ geometry
    def face_vectors(self, X=None) -> np.ndarray:
        """Area vectors of all faces (n_faces, 3), pointing towards increasing index."""
        X = self.X0 if X is None else X
        S_all, _ = _face_vectors(X)
        return np.concatenate([S.reshape(-1, 3, order="F") for S in S_all])

    def face_grid_flux(self, X, Xd) -> np.ndarray:
        """``int_f xdot . n dA`` of all faces (n_faces,): exact for bilinear faces with
        bilinear velocity fields (2 x 2 Gauss)."""
        out = []
        for d in range(3):
            nodes = _node_slices(self.node_shape, d)
            x = [X[tuple(ix)] for ix in nodes]
            v = [Xd[tuple(ix)] for ix in nodes]
            total = 0.0
            for a in _GAUSS:          # along p
                for b in _GAUSS:      # along q
                    x_a = (x[1] - x[0]) * (1 - b) + (x[3] - x[2]) * b
                    x_b = (x[2] - x[0]) * (1 - a) + (x[3] - x[1]) * a
                    vel = ((1 - a) * (1 - b) * v[0] + a * (1 - b) * v[1]
                           + (1 - a) * b * v[2] + a * b * v[3])
                    total = total + 0.25 * np.einsum("...k,...k->...", vel,
                                                     np.cross(x_a, x_b))
            out.append(total.ravel(order="F"))
        return np.concatenate(out)

    def geometry(self, X=None, Xd=None):
        """``(S, vS)`` of all faces: (n_faces, 3), (n_faces,)."""
        X = self.X0 if X is None else X
        S = self.face_vectors(X)
        if Xd is None:
            return S, np.zeros(self.n_faces)
        return S, self.face_grid_flux(X, Xd)

    def volumes(self, X=None) -> np.ndarray:
        """Cell volumes (n_cells,) in cell order (exact for trilinear hexahedra)."""
        X = self.X0 if X is None else X
        S_all, C_all = _face_vectors(X)
        V = 0.0
        for d, (S, C) in enumerate(zip(S_all, C_all)):
            V = V + np.diff(np.einsum("...k,...k->...", S, C), axis=d)
        return (V / 3.0).ravel(order="F")

    def freestream_primitives(self, mach, alpha_deg):
        return freestream3d(mach, alpha_deg, self.gamma)

    # ------------------------------------------------------------------ forces
    def body_face_nodes(self) -> np.ndarray:
        """Flat node ids (n_body, 4) of the body faces (for displacements at the faces)."""
        out = np.empty((self.body_faces.size, 4), dtype=np.int64)
        for d in range(3):
            m = (self.body_faces >= self._face_offset[d]) & (self.body_faces
                                                             < self._face_offset[d + 1])
            if not m.any():
                continue
            idx = np.unravel_index(self.body_faces[m] - self._face_offset[d],
                                   self._face_shape(d), order="F")
            p, q = (d + 1) % 3, (d + 2) % 3
            for col, (dp, dq) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
                node = [a.copy() for a in idx]
                node[p] = node[p] + dp
                node[q] = node[q] + dq
                out[m, col] = np.ravel_multi_index(tuple(node), self.node_shape, order="F")
        return out

    def _body_vectors(self, X=None) -> np.ndarray:
        """Kernel face vectors of the body faces (n_body, 3): into the fluid."""
        body = self._body_set()
        return body.sign[:, None] * self.face_vectors(X)[body.face]

    def body_loads(self, w, mach, alpha_deg, X=None, Xd=None, *, jac=False):
        """Force of the fluid on each body face (n_body, 3), from the gauge pressure
        p - p_inf, and with ``jac`` the wall kernel Jacobian rows of the body faces
        (n_body, n_in, 5).

        Gauge, not absolute: the two give the same total force and moment on the closed
        wall, but the generalised forces of the linear grid motion (whose "rotations"
        x + q D change the volume at second order) would see p_inf dV/dq, a spurious
        torsional stiffness 2 p_inf V (measured: it moved the quasi-steady aerodynamic
        centre of the tiny Goland grid from 0.27 c to 0.32 c)."""
        w = np.asarray(w, dtype=float).reshape(self.n_cells, self.nv)
        F, J = self.face_fluxes(w, mach, alpha_deg, X, Xd, jac=jac, kinds=("wall",))["wall"]
        fb = -F[self.body_mask, 1:4] + (1.0 / self.gamma) * self._body_vectors(X)
        return (fb, J[self.body_mask]) if jac else fb

    def forces(self, w, mach, alpha_deg, X=None, Xd=None, pivot=(0.25, 0.0, 0.0)) -> WallForces:
        """Total pressure force and moment on the body walls; ``pivot`` (x, y, z), or
        (x, z) for a spanwise axis through that point (the 2D solvers' convention)."""
        X = self.X0 if X is None else X
        pivot = np.asarray(pivot, dtype=float)
        if pivot.size == 2:
            pivot = np.array([pivot[0], 0.0, pivot[1]])
        fb = self.body_loads(w, mach, alpha_deg, X, Xd)
        r = X.reshape(-1, 3, order="F")[self.body_face_nodes()].mean(1)
        arm = r - pivot
        force = fb.sum(0)
        moment = np.cross(arm, fb).sum(0)
        a = np.radians(alpha_deg)
        qS = 0.5 * mach**2 * self.reference_area
        e_d = np.array([np.cos(a), 0.0, np.sin(a)])
        e_l = np.array([-np.sin(a), 0.0, np.cos(a)])
        # nose up is a positive rotation about +y (x aft, y spanwise, z up)
        return WallForces(force=force, moment=moment, cl=float(force @ e_l / qS),
                          cd=float(force @ e_d / qS), cm=float(moment[1] / qS))

    # ------------------------------------------------------------------ generalised forces
    def _body_set(self) -> FaceSet:
        fs, m = self.sets["wall"], self.body_mask
        return FaceSet("wall", fs.slots[m], fs.left[m], fs.right[m], fs.face[m], fs.aux[m],
                       fs.sign[m])

    def face_mode_values(self, directions) -> np.ndarray:
        """Node direction fields (each shaped like ``X0``) averaged over the four nodes of
        every body face: (n_q, n_body, 3)."""
        nodes = self.body_face_nodes()
        return np.stack([np.asarray(D).reshape(-1, 3, order="F")[nodes].mean(1)
                         for D in directions])

    def generalised_forces(self, w, mach, alpha_deg, X, Xd, phi_faces) -> np.ndarray:
        """``g_k = sum_body f_b . phi_k(face)`` (n_q,) for face mode values ``phi_faces``
        (from :meth:`face_mode_values`): the virtual work of the wall pressure forces."""
        fb = self.body_loads(w, mach, alpha_deg, X, Xd)
        return np.einsum("kfo,fo->k", phi_faces, fb)

    def generalised_force_derivatives(self, w, mach, alpha_deg, X, phi_faces, dX_list,
                                      dXd_list):
        """Linearisation of :meth:`generalised_forces` (the mode values held fixed: the
        motion is linear in q). Returns ``C`` (n_q, n) CSR d/dw, ``DX`` (n_q, k) along node
        displacements, ``DXd`` (n_q, k) along node velocities."""
        nv = self.nv
        _, J = self.body_loads(w, mach, alpha_deg, X, None, jac=True)
        Jm = -J[:, :, 1:4]                                 # d f_b / d kernel input
        body = self._body_set()
        n_q = phi_faces.shape[0]
        rows, cols, vals = [], [], []
        for s in (2, 3):
            blk = np.einsum("kfo,fio->kfi", phi_faces, Jm[:, nv * s:nv * s + nv, :])
            c = nv * body.slots[:, s][:, None] + np.arange(nv)[None, :]
            rows.append(np.repeat(np.arange(n_q), c.size))
            cols.append(np.tile(c.ravel(), n_q))
            vals.append(blk.ravel())
        C = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                  np.concatenate(cols))), shape=(n_q, self.n))
        o = 4 * nv
        DX, DXd = [], []
        for dX, dXd in zip(dX_list, dXd_list):
            dS, dvS_x, dvS_v = self.geometry_derivative(X, None, dX, dXd)
            gx = self._geometry_inputs(body, dS, dvS_x)
            gv = self._geometry_inputs(body, np.zeros_like(dS), dvS_v)
            # the gauge term p_inf S of body_loads moves with the faces
            dgauge = (1.0 / self.gamma) * body.sign[:, None] * dS[body.face]
            DX.append(np.einsum("kfo,fo->k", phi_faces, np.einsum("fi,fio->fo", gx,
                                                                  Jm[:, o:, :]) + dgauge))
            DXd.append(np.einsum("kfo,fo->k", phi_faces, np.einsum("fi,fio->fo", gv,
                                                                   Jm[:, o:, :])))
        return C, np.array(DX).T, np.array(DXd).T
