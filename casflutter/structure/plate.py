"""Wing plates: planform meshing, regions, connections, symmetry and the affine K(theta), M(theta).

The plate lies in z = 0 with x aft and y along the (right) span; its elements are the flat
shells of :mod:`casflutter.structure.shell` (6 DOFs per node). Named parameters, per region
r: ``regions.<r>.E`` (Pa, the material's E1; the other moduli keep their ratios to it),
``regions.<r>.density`` (kg/m^3) and ``regions.<r>.thickness`` (m); per lumped mass
``masses.<m>.mass`` (kg); per spring component ``springs.<s>.<kx|ky|kz|krx|kry|krz>``.
K and M are sums of constant sparse matrices times E t^3, E t, rho t, rho t^3 (per region),
the masses and the stiffnesses, as :class:`~casflutter.structure.base.ParametricStructure`
needs.

Constraints are one transformation u_full = T u (no penalty): clamped nodes and the
centre-plane conditions drop DOFs, rigid links express their dependent points through
their independent point. Centre plane y = 0 (mirror y -> -y): displacements are vectors,
rotations pseudo-vectors, so under the mirror u, w, theta_y are even and v, theta_x,
theta_z odd. A symmetric motion therefore has ``v = theta_x = theta_z = 0`` on the plane,
an antisymmetric one ``u = w = theta_y = 0``. Point features on the plane (springs,
masses) act with their full value in the half model: halve them for a half of a full one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import radians, tan

import numpy as np
import scipy.sparse as sp

from casflutter.structure.base import AffineTerm, ParametricStructure
from casflutter.structure.connections import (SPRING_COMPONENTS, LumpedMass, RigidLink,
                                               Spring6, mass_matrices, rigid_transform,
                                               spring_matrix)
from casflutter.structure.shell import Material, element_matrices, shape_functions

__all__ = ["Planform", "PlateMesh", "PlateRegion", "PlatePoint", "PlateModel", "mesh_planform",
           "mirror_mesh", "rectangle_mesh", "SYMMETRY_CONDITIONS", "DOF_NAMES"]

DOF_NAMES = ("u", "v", "w", "tx", "ty", "tz")
#: DOFs that vanish on the centre plane y = 0 (see the module doc)
SYMMETRY_CONDITIONS = {"none": (), "symmetric": (1, 3, 5), "antisymmetric": (0, 2, 4)}


@dataclass(frozen=True)
class Planform:
    """Straight-LE wing outline: root chord, tip chord (m), LE sweep (deg), semispan (m),
    and an optional trailing-edge kink at span fraction ``kink`` with chord ``kink_chord``."""

    root_chord: float
    tip_chord: float
    sweep_deg: float
    semispan: float
    kink: float | None = None
    kink_chord: float | None = None

    def _stations(self):
        eta, c = [0.0, 1.0], [self.root_chord, self.tip_chord]
        if self.kink is not None:
            eta.insert(1, self.kink)
            c.insert(1, self.kink_chord)
        return np.array(eta), np.array(c)

    def chord(self, y):
        eta, c = self._stations()
        return np.interp(np.abs(y) / self.semispan, eta, c)

    def leading_edge(self, y):
        return np.abs(y) * tan(radians(self.sweep_deg))

    @property
    def breaks(self) -> tuple:
        """Span fractions where the outline bends (node lines of any mesh)."""
        return () if self.kink is None else (self.kink,)


@dataclass(frozen=True)
class PlateMesh:
    """Nodes (n, 2) m, quads (ne, 4) counter-clockwise (a triangle repeats its 3rd node),
    region index per element (ne,), region names, and the spanwise station index and
    chord fraction of each node (structured meshes; -1 / nan elsewhere)."""

    nodes: np.ndarray
    elements: np.ndarray
    region: np.ndarray
    region_names: tuple
    station: np.ndarray | None = None
    chord_fraction: np.ndarray | None = None
    planform: Planform | None = None

    @property
    def n_nodes(self) -> int:
        return self.nodes.shape[0]

    def nearest_node(self, xy) -> int:
        d = np.linalg.norm(self.nodes - np.asarray(xy, float)[None, :2], axis=1)
        return int(np.argmin(d))


def _span_lines(breaks, spanwise: int):
    """Span fractions of the node lines: every break is one, elements shared by length."""
    pts = np.unique(np.concatenate([[0.0, 1.0], np.asarray(breaks, float)]))
    lengths = np.diff(pts)
    n = np.maximum(1, np.round(spanwise * lengths).astype(int))
    return np.unique(np.concatenate([np.linspace(a, b, k + 1)
                                     for a, b, k in zip(pts[:-1], pts[1:], n)]))


def mesh_planform(planform: Planform, regions, *, chordwise: int = 8,
                  spanwise: int = 20) -> PlateMesh:
    """Structured quads on a planform; ``regions`` ((name, eta_end), ...) in span order
    with the last eta_end = 1 (region k spans [eta_end_{k-1}, eta_end_k])."""
    names = tuple(r[0] for r in regions)
    ends = np.array([float(r[1]) for r in regions])
    if abs(ends[-1] - 1.0) > 1e-12 or np.any(np.diff(ends) <= 0) or ends[0] <= 0:
        raise ValueError("regions: span fractions must increase to 1")
    eta = _span_lines(tuple(ends[:-1]) + planform.breaks, spanwise)
    xi = np.linspace(0.0, 1.0, chordwise + 1)
    y = eta * planform.semispan
    X = planform.leading_edge(y)[None, :] + xi[:, None] * planform.chord(y)[None, :]
    Y = np.broadcast_to(y[None, :], X.shape)
    nx, ny = X.shape
    node = np.arange(nx * ny).reshape(nx, ny)            # node (i chordwise, j spanwise)
    # counter-clockwise seen from +z (x aft, y outboard): (i,j) (i+1,j) (i+1,j+1) (i,j+1)
    quads = np.column_stack([node[:-1, :-1].ravel(), node[1:, :-1].ravel(),
                             node[1:, 1:].ravel(), node[:-1, 1:].ravel()])
    mid = 0.5 * (eta[:-1] + eta[1:])
    region_of_strip = np.searchsorted(ends, mid)
    region = np.broadcast_to(region_of_strip[None, :], (nx - 1, ny - 1)).ravel()
    return PlateMesh(nodes=np.column_stack([X.ravel(), Y.ravel()]), elements=quads,
                     region=region.copy(), region_names=names,
                     station=np.broadcast_to(np.arange(ny)[None, :], (nx, ny)).ravel().copy(),
                     chord_fraction=np.broadcast_to(xi[:, None], (nx, ny)).ravel().copy(),
                     planform=planform)


def rectangle_mesh(a: float, b: float, nx: int, ny: int, *, distort: float = 0.0,
                   seed: int = 0) -> PlateMesh:
    """[0, a] x [0, b] in nx x ny quads, one region "plate"; ``distort`` moves interior
    nodes randomly by up to that fraction of an element (a distorted patch)."""
    x, y = np.linspace(0, a, nx + 1), np.linspace(0, b, ny + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    if distort:
        rng = np.random.default_rng(seed)
        inner = (slice(1, -1), slice(1, -1))
        X[inner] += distort * a / nx * rng.uniform(-1, 1, X[inner].shape)
        Y[inner] += distort * b / ny * rng.uniform(-1, 1, Y[inner].shape)
    node = np.arange(X.size).reshape(X.shape)
    quads = np.column_stack([node[:-1, :-1].ravel(), node[1:, :-1].ravel(),
                             node[1:, 1:].ravel(), node[:-1, 1:].ravel()])
    return PlateMesh(nodes=np.column_stack([X.ravel(), Y.ravel()]), elements=quads,
                     region=np.zeros(len(quads), int), region_names=("plate",),
                     station=np.broadcast_to(np.arange(ny + 1)[None, :], X.shape).ravel().copy(),
                     chord_fraction=(X / a).ravel())


def mirror_mesh(mesh: PlateMesh, *, tol: float = 1e-9) -> PlateMesh:
    """The full-span mesh: ``mesh`` (y >= 0) and its mirror in y = 0, merged on the plane."""
    on_plane = np.abs(mesh.nodes[:, 1]) <= tol
    image = np.full(mesh.n_nodes, -1)
    off = np.flatnonzero(~on_plane)
    image[off] = mesh.n_nodes + np.arange(off.size)
    image[on_plane] = np.flatnonzero(on_plane)
    nodes = np.vstack([mesh.nodes, mesh.nodes[off] * [1.0, -1.0]])
    # the mirror reverses the orientation: reversed node order keeps it counter-clockwise
    mirrored = image[mesh.elements[:, ::-1]]
    # a collapsed quad (triangle) must keep its repeated node last
    tri = mirrored[:, 0] == mirrored[:, 1]
    mirrored[tri] = mirrored[tri][:, [1, 2, 3, 0]]
    cat = lambda a: None if a is None else np.concatenate([a, a[off]])
    return PlateMesh(nodes=nodes, elements=np.vstack([mesh.elements, mirrored]),
                     region=np.concatenate([mesh.region, mesh.region]),
                     region_names=mesh.region_names, station=cat(mesh.station),
                     chord_fraction=cat(mesh.chord_fraction), planform=mesh.planform)


@dataclass(frozen=True)
class PlateRegion:
    """Region ``name``: its material and thickness (m)."""

    name: str
    material: Material
    thickness: float


@dataclass(frozen=True)
class PlatePoint:
    """An extra six-DOF node (not on the plate) at (x, y, z) m, e.g. a pylon or store point."""

    name: str
    xyz: tuple


def _ordinal(n: int) -> str:
    return f"{n}{ {1: 'st', 2: 'nd', 3: 'rd'}.get(n if n < 20 else n % 10, 'th')}"


@dataclass(frozen=True)
class PlateModel:
    """A plate with regions, extra points, connections and boundary conditions.

    ``clamped``: plate node indices with all six DOFs fixed; ``symmetry`` "none",
    "symmetric" or "antisymmetric" (conditions on the nodes at y = 0, module doc);
    ``drilling``: the drilling penalty in units of G12 (shell module doc). Connection
    endpoints are point names or plate coordinates (x, y) (the nearest node).
    """

    mesh: PlateMesh
    regions: tuple
    points: tuple = ()
    masses: tuple = ()
    links: tuple = ()
    springs: tuple = ()
    clamped: tuple = ()
    symmetry: str = "none"
    drilling: float = 1.0
    n_modes: int = 6
    damping: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self.symmetry not in SYMMETRY_CONDITIONS:
            raise ValueError(f"symmetry must be one of {', '.join(SYMMETRY_CONDITIONS)}")
        if [r.name for r in self.regions] != list(self.mesh.region_names):
            raise ValueError("regions must follow the mesh's region names in order")

    @classmethod
    def from_spec(cls, spec) -> "PlateModel":
        """Build from the typed case section (``casflutter.case.PlateSpec``)."""
        pf = spec.planform
        planform = Planform(pf.root_chord, pf.tip_chord, pf.sweep_deg, pf.semispan,
                            pf.kink, pf.kink_chord)
        mesh = mesh_planform(planform, tuple((r.name, r.end) for r in spec.regions),
                             chordwise=spec.mesh.chordwise, spanwise=spec.mesh.spanwise)
        regions = tuple(PlateRegion(r.name, Material(E1=r.E, nu12=r.nu, density=r.density,
                                                     E2=r.E2, G12=r.G12, G13=r.G13,
                                                     G23=r.G23, angle_deg=r.angle_deg),
                                     r.thickness)
                        for r in spec.regions)
        points = tuple(PlatePoint(p.name, (p.x, p.y, p.z)) for p in spec.points)
        masses = tuple(LumpedMass(m.name, m.at, m.mass, m.offset, m.inertia)
                       for m in spec.masses)
        links = tuple(RigidLink(k.name, k.independent, k.dependents) for k in spec.links)
        springs = tuple(Spring6(s.name, s.a, s.b, tuple(getattr(s, c)
                                                        for c in SPRING_COMPONENTS))
                        for s in spec.springs)
        clamped = (tuple(np.flatnonzero(np.abs(mesh.nodes[:, 1]) <= 1e-12))
                   if spec.clamped == "root" else ())
        return cls(mesh, regions, points=points, masses=masses, links=links, springs=springs,
                   clamped=clamped, symmetry=spec.symmetry, drilling=spec.drilling,
                   n_modes=spec.modes, damping=spec.damping)

    # -- DOF bookkeeping -------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes + len(self.points)

    @property
    def n_full(self) -> int:
        return 6 * self.n_nodes

    def node_of(self, at) -> int:
        """Node index of a point name or plate coordinates (x, y)."""
        if isinstance(at, str):
            names = [p.name for p in self.points]
            if at not in names:
                raise ValueError(f"unknown point {at!r}")
            return self.mesh.n_nodes + names.index(at)
        return self.mesh.nearest_node(at)

    def node_xyz(self) -> np.ndarray:
        """(n_nodes, 3) coordinates of the plate nodes and the extra points."""
        plate = np.column_stack([self.mesh.nodes, np.zeros(self.mesh.n_nodes)])
        extra = np.array([p.xyz for p in self.points], float).reshape(-1, 3)
        return np.vstack([plate, extra])

    def _full_rows(self, node: int) -> sp.csr_matrix:
        return sp.csr_matrix((np.ones(6), (np.arange(6), 6 * node + np.arange(6))),
                             shape=(6, self.n_full))

    def transformation(self) -> sp.csr_matrix:
        """T (n_full, ndof): u_full = T u for the clamps, the centre plane and the links."""
        if "T" in self._cache:
            return self._cache["T"]
        n = self.n_full
        xyz = self.node_xyz()
        fixed = np.zeros(n, bool)
        for node in self.clamped:
            fixed[6 * node: 6 * node + 6] = True
        plane = np.flatnonzero(np.abs(self.mesh.nodes[:, 1]) <= 1e-9 * max(
            1.0, float(np.ptp(self.mesh.nodes[:, 1]))))
        for c in SYMMETRY_CONDITIONS[self.symmetry]:
            fixed[6 * plane + c] = True
        dependent = {}
        for link in self.links:
            ind = self.node_of(link.independent)
            for at in link.dependents:
                node = self.node_of(at)
                if node == ind or node in dependent:
                    raise ValueError(f"links.{link.name}: node {node} is already dependent "
                                     "or is the independent node")
                dependent[node] = ind
        if set(dependent.values()) & set(dependent):
            raise ValueError("links: a link's independent node is another link's dependent")
        for node in dependent:
            if fixed[6 * node: 6 * node + 6].any():
                raise ValueError(f"links: dependent node {node} is also constrained")
        free = ~fixed
        for node in dependent:
            free[6 * node: 6 * node + 6] = False
        col = np.full(n, -1)
        col[free] = np.arange(free.sum())
        rows, cols, vals = [np.flatnonzero(free)], [col[free]], [np.ones(free.sum())]
        for node, ind in dependent.items():
            t = rigid_transform(xyz[node] - xyz[ind])
            r, c = np.nonzero(t)
            target = col[6 * ind + c]
            keep = target >= 0        # a fixed independent DOF drives nothing
            rows.append(6 * node + r[keep])
            cols.append(target[keep])
            vals.append(t[r, c][keep])
        T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n, int(free.sum())))
        self._cache["T"] = T
        self._cache["free"] = np.flatnonzero(free)
        return T

    @property
    def ndof(self) -> int:
        return self.transformation().shape[1]

    def dof_labels(self) -> tuple[str, ...]:
        self.transformation()
        free = self._cache["free"]
        return tuple(f"{DOF_NAMES[i % 6]}@{i // 6}" for i in free)

    # -- parameters ------------------------------------------------------------------
    def parameters(self) -> dict:
        p = {}
        for r in self.regions:
            p.update({f"regions.{r.name}.E": r.material.E1,
                      f"regions.{r.name}.density": r.material.density,
                      f"regions.{r.name}.thickness": r.thickness})
        for m in self.masses:
            p[f"masses.{m.name}.mass"] = m.mass
        for s in self.springs:
            for comp, k in zip(SPRING_COMPONENTS, s.stiffness):
                if k != 0.0:
                    p[f"springs.{s.name}.{comp}"] = k
        return p

    # -- assembly --------------------------------------------------------------------
    def _assemble(self, ke, elements) -> sp.csr_matrix:
        """Sparse (n_full, n_full) sum of element matrices ke (ne, 24, 24)."""
        dofs = (6 * elements[:, :, None] + np.arange(6)[None, None, :]).reshape(-1, 24)
        rows = np.broadcast_to(dofs[:, :, None], ke.shape).ravel()
        cols = np.broadcast_to(dofs[:, None, :], ke.shape).ravel()
        return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(self.n_full, self.n_full))

    def full_matrices(self) -> dict:
        """Unconstrained normalised matrices: key -> (n_full, n_full) (cached)."""
        if "full" in self._cache:
            return self._cache["full"]
        out = {}
        for k, region in enumerate(self.regions):
            sel = self.mesh.region == k
            if not sel.any():
                continue
            elements = self.mesh.elements[sel]
            X = self.mesh.nodes[elements]
            mats = element_matrices(X, region.material, drilling=self.drilling)
            for key, ke in mats.items():
                out[(region.name, key)] = self._assemble(ke, elements)
        self._cache["full"] = out
        return out

    def structure(self) -> ParametricStructure:
        """The parameter-affine K(theta), M(theta) on the constrained DOFs (cached)."""
        if "structure" in self._cache:
            return self._cache["structure"]
        T = self.transformation()
        red = lambda A: (T.T @ A @ T).tocsr()
        full = self.full_matrices()
        stiffness, mass = [], []
        for r in self.regions:
            pre = f"regions.{r.name}."
            E, rho, t = pre + "E", pre + "density", pre + "thickness"
            if (r.name, "bend") not in full:
                continue
            stiffness += [
                AffineTerm(lambda p, E=E, t=t: p[E] * p[t] ** 3 / 12.0, red(full[r.name, "bend"])),
                AffineTerm(lambda p, E=E, t=t: p[E] * p[t], red(full[r.name, "membrane"]))]
            mass += [
                AffineTerm(lambda p, rho=rho, t=t: p[rho] * p[t], red(full[r.name, "mass_t"])),
                AffineTerm(lambda p, rho=rho, t=t: p[rho] * p[t] ** 3 / 12.0,
                           red(full[r.name, "mass_r"]))]
        for m in self.masses:
            per_kg, inertia = mass_matrices(self._full_rows(self.node_of(m.at)), m)
            key = f"masses.{m.name}.mass"
            mass.append(AffineTerm(lambda p, key=key: p[key], red(per_kg)))
            if inertia.nnz:
                mass.append(AffineTerm(lambda p: 1.0, red(inertia)))
        for s in self.springs:
            ra = self._full_rows(self.node_of(s.a))
            rb = None if s.b is None else self._full_rows(self.node_of(s.b))
            for c, comp in enumerate(SPRING_COMPONENTS):
                if s.stiffness[c] == 0.0:
                    continue
                key = f"springs.{s.name}.{comp}"
                stiffness.append(AffineTerm(lambda p, key=key: p[key],
                                            red(spring_matrix(ra, rb, c))))
        M_diag = sum(abs(term.matrix).sum(axis=1).A.ravel() for term in mass)
        if np.any(M_diag <= 0):
            bad = self.dof_labels()[int(np.argmin(M_diag))]
            raise ValueError(f"DOF {bad} carries no mass (an extra point needs a mass or a "
                             "rigid link to the plate)")
        result = ParametricStructure(parameters=self.parameters(),
                                     stiffness_terms=tuple(stiffness), mass_terms=tuple(mass),
                                     dof_labels=self.dof_labels())
        self._cache["structure"] = result
        return result

    def sparse_matrices(self, theta=None):
        """(K, M) sparse (ndof, ndof) at packed ``theta`` (default nominal)."""
        s = self.structure()
        named = s.unpack(s.pack() if theta is None else np.asarray(theta, float))
        K = sum(float(t.coefficient(named)) * t.matrix for t in s.stiffness_terms)
        M = sum(float(t.coefficient(named)) * t.matrix for t in s.mass_terms)
        return K.tocsc(), M.tocsc()

    # -- interpolation ---------------------------------------------------------------
    def _locate(self, xy):
        """Element (k,) and local (xi, eta) (k, 2) of plate points xy (k, 2)."""
        xy = np.atleast_2d(np.asarray(xy, float))
        X = self.mesh.nodes[self.mesh.elements]                       # (ne, 4, 2)
        centre = X.mean(axis=1)
        cand = np.argsort(np.linalg.norm(xy[:, None] - centre[None], axis=2), axis=1)
        elem, loc, ok = self._inverse_map(xy, cand[:, : min(8, len(centre))], X)
        if not ok.all():   # stretched elements: search every element for the few left
            e2, l2, ok2 = self._inverse_map(xy[~ok], cand[~ok], X)
            elem[~ok], loc[~ok], ok[~ok] = e2, l2, ok2
        if not ok.all():
            bad = xy[np.argmin(ok)]
            raise ValueError(f"point ({bad[0]:.4g}, {bad[1]:.4g}) m lies outside the plate")
        return elem, loc

    @staticmethod
    def _inverse_map(xy, cand, X):
        """Newton on the bilinear map of the candidate elements cand (k, c) of each point:
        (element, local coordinates, found) per point."""
        Xc = X[cand]                                                  # (k, c, 4, 2)
        loc = np.zeros(cand.shape + (2,))
        for _ in range(12):                                           # Newton on the map
            N, dN = shape_functions(loc[..., 0].ravel(), loc[..., 1].ravel())
            N = N.reshape(cand.shape + (4,))
            dN = dN.reshape(cand.shape + (2, 4))
            res = np.einsum("kcn,kcni->kci", N, Xc) - xy[:, None]
            J = np.einsum("kcan,kcni->kcai", dN, Xc)                   # rows d/dxi, d/deta
            J = J + 1e-14 * np.eye(2)                                 # collapsed corners
            loc = loc - np.linalg.solve(np.swapaxes(J, -1, -2), res[..., None])[..., 0]
            loc = np.clip(loc, -2.0, 2.0)
        inside = np.all(np.abs(loc) <= 1 + 1e-7, axis=-1)
        pick = np.argmax(inside, axis=1)
        k = np.arange(len(xy))
        return cand[k, pick], np.clip(loc[k, pick], -1, 1), inside.any(axis=1)

    def interpolation_matrix(self, xy, quantity: str) -> sp.csr_matrix:
        """Rows (k, ndof) giving ``quantity`` at plate points xy (k, 2): a DOF name
        (u, v, w, tx, ty, tz) interpolated bilinearly, or "dw_dx", "dw_dy"."""
        elem, loc = self._locate(xy)
        N, dN = shape_functions(loc[:, 0], loc[:, 1])
        nodes = self.mesh.elements[elem]                              # (k, 4)
        if quantity in DOF_NAMES:
            comp, coef = DOF_NAMES.index(quantity), N
        elif quantity in ("dw_dx", "dw_dy"):
            X = self.mesh.nodes[nodes]
            J = np.einsum("kan,kni->kai", dN, X)
            d = np.linalg.solve(J, dN)                                # (k, 2, 4) d/dx, d/dy
            comp, coef = 2, d[:, 0 if quantity == "dw_dx" else 1]
        else:
            raise ValueError(f"unknown plate quantity {quantity!r}")
        k = np.broadcast_to(np.arange(len(elem))[:, None], nodes.shape)
        full = sp.csr_matrix((coef.ravel(), (k.ravel(), (6 * nodes + comp).ravel())),
                             shape=(len(elem), self.n_full))
        return (full @ self.transformation()).tocsr()

    @property
    def semispan(self) -> float:
        """Largest y of the plate (m)."""
        return float(self.mesh.nodes[:, 1].max())

    def point_matrix(self, y, quantity: str) -> sp.csr_matrix:
        """Beam-like rows (len(y), ndof) at the local mid-chord of span stations y:
        "heave" (w), "slope" (dw/dy) or "twist" (theta_y, nose up)."""
        y = np.atleast_1d(np.asarray(y, float))
        x = self._leading_edge(y) + 0.5 * self._chord(y)
        q = {"heave": "w", "slope": "dw_dy", "twist": "ty"}[quantity]
        return self.interpolation_matrix(np.column_stack([x, y]), q)

    def _chord(self, y):
        if self.mesh.planform is not None:
            return self.mesh.planform.chord(y)
        nodes = self.mesh.nodes
        near = np.abs(nodes[None, :, 1] - np.asarray(y)[:, None])
        mask = near <= near.min(axis=1, keepdims=True) + 1e-12
        x = nodes[None, :, 0]
        return np.where(mask, x, -np.inf).max(axis=1) - np.where(mask, x, np.inf).min(axis=1)

    def transfer(self, interface) -> sp.csr_matrix:
        """T (n_if, ndof) onto heave/pitch interface points (strip theory, DLM).

        An interface point (y, x from the local leading edge) sits at plate coordinates
        (x_LE(y) + x, y). Heave is w there; pitch (nose up) is theta_y, the rotation of
        the chordwise section (= -dw/dx up to the plate's transverse shear).
        """
        kinds = np.array([d.kind for d in interface.dofs])
        if not np.all(np.isin(kinds, ("heave", "pitch"))):
            raise ValueError("plate interface supports 'heave' and 'pitch' DOFs only")
        y = np.array([d.y for d in interface.dofs])
        x = np.array([d.x for d in interface.dofs]) + self._leading_edge(y)
        xy = np.column_stack([x, y])
        heave, pitch = self.interpolation_matrix(xy, "w"), self.interpolation_matrix(xy, "ty")
        is_heave = sp.diags((kinds == "heave").astype(float))
        return (is_heave @ heave + (sp.identity(len(kinds)) - is_heave) @ pitch).tocsr()

    def _leading_edge(self, y):
        if self.mesh.planform is not None:
            return self.mesh.planform.leading_edge(y)
        # no outline: the most forward plate node of the nearest spanwise station
        nodes = self.mesh.nodes
        near = np.abs(nodes[None, :, 1] - np.asarray(y)[:, None])
        mask = near <= near.min(axis=1, keepdims=True) + 1e-12
        return np.where(mask, nodes[None, :, 0], np.inf).min(axis=1)

    # -- mode characterisation -------------------------------------------------------
    def _tip_points(self):
        nodes = self.mesh.nodes
        y_tip = nodes[:, 1].max()
        tip = np.abs(nodes[:, 1] - y_tip) <= 1e-9 * max(1.0, y_tip)
        x = nodes[tip, 0]
        return (x.min(), y_tip), (0.5 * (x.min() + x.max()), y_tip)

    def tip_quantities(self, phi) -> dict:
        """Tip leading-edge heave (m) and tip torsion theta_y (rad, nose up) of phi (ndof, m)."""
        le, mid = self._tip_points()
        return {"tip_le_bending": np.asarray(self.interpolation_matrix([le], "w") @ phi).ravel(),
                "tip_torsion": np.asarray(self.interpolation_matrix([mid], "ty") @ phi).ravel()}

    def energy_fractions(self, phi, theta=None) -> np.ndarray:
        """Fraction of each mode's heave that is chordwise rotation (torsion), (m,).

        Per spanwise node line, the nodal w are fitted by heave + pitch (w = h - s x, least
        squares weighted by the nodes' translational mass): torsion/(heave + torsion) of the
        fitted motion's kinetic energy. Plates without stations use x about the mean.
        """
        phi = np.atleast_2d(np.asarray(phi).T).T
        w = self.transformation()[2: 6 * self.mesh.n_nodes: 6] @ phi          # (nodes, m)
        nodes = self.mesh.nodes
        station = (self.mesh.station if self.mesh.station is not None
                   else np.zeros(len(nodes), int))
        station = np.unique(np.column_stack([station, np.sign(nodes[:, 1])]), axis=0,
                            return_inverse=True)[1].ravel()
        ns = station.max() + 1
        S = sp.csr_matrix((np.ones(len(nodes)), (station, np.arange(len(nodes)))),
                          shape=(ns, len(nodes)))
        count = np.asarray(S.sum(axis=1)).ravel()
        dx = nodes[:, 0] - (S @ nodes[:, 0] / count)[station]
        sxx = S @ (dx * dx)
        h = (S @ w) / count[:, None]
        s = (S @ (dx[:, None] * w)) / np.where(sxx > 0, sxx, 1.0)[:, None]
        e_h = np.sum(count[:, None] * h**2, axis=0)
        e_t = np.sum(sxx[:, None] * s**2, axis=0)
        return e_t / np.where(e_h + e_t > 0, e_h + e_t, 1.0)

    def describe_modes(self, phi, theta=None) -> list[str]:
        """Names like "1st bending", "2nd torsion (coupled)" (from energy_fractions), with
        "in-plane" for modes without heave."""
        phi = np.atleast_2d(np.asarray(phi).T).T
        frac = self.energy_fractions(phi, theta)
        w = self.transformation()[2: 6 * self.mesh.n_nodes: 6] @ phi
        full = self.transformation() @ phi
        uvw = np.sum(full[: 6 * self.mesh.n_nodes].reshape(-1, 6, phi.shape[1])[:, :3] ** 2,
                     axis=(0, 1))
        heave_share = np.sum(w**2, axis=0) / np.maximum(uvw, 1e-300)
        counts = {"bending": 0, "torsion": 0, "in-plane": 0}
        names = []
        for f, share in zip(frac, heave_share):
            family = "in-plane" if share < 1e-3 else ("torsion" if f > 0.5 else "bending")
            counts[family] += 1
            coupled = " (coupled)" if family != "in-plane" and 0.2 < f < 0.8 else ""
            names.append(f"{_ordinal(counts[family])} {family}{coupled}")
        return names
