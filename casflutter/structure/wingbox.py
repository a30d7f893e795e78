"""Swept, tapered wing-box beam: flap and in-plane bending and torsion from a thin-walled box.

Planform (y spanwise, normal to the free stream; x streamwise aft; z up): semispan b, root
chord c_r, taper lambda, chord c(y) = c_r (1 - (1 - lambda) y / b), quarter-chord sweep
Lambda_qc. The elastic axis (EA) is the straight line at chord fraction ``elastic_axis`` of
the local chord; its sweep Lambda follows from the planform (``axis_sweep_deg``). The beam
lies along the EA, s in [0, L] with L = b / cos Lambda, clamped at the root (y = 0).

Local frame (right-handed like x, y, z): e_s = (sin L, cos L, 0) along the axis, e_n =
(cos L, -sin L, 0) in the wing plane aft, e_z up. DOFs per node: flap w (m, up) and its
slope w' = dw/ds, in-plane ("chord") bending v (m, along e_n) and v', twist theta (rad,
nose up = positive rotation about e_s). The rotation vector of a section is
(w', theta, -v') in (e_n, e_s, e_z). Hermite cubic bending in both planes, linear
torsion; element properties from the section at four Gauss points per element (tapered
walls and chords enter exactly up to the quadrature's polynomial degree).

Section (cut normal to the axis). A single-cell box between the front and rear spars at
chord fractions x_f, x_r of the local streamwise chord: the normal cut of the streamwise
section is the streamwise section with its chordwise lengths times cos L (spars taken
parallel to the axis), so the box width is (x_r - x_f) c(y) cos L. The spar heights are
*given* fractions h_f, h_r of the local chord (the section's thickness at the spars, read
off its ordinates); skins are straight between the spar caps, so the box is a trapezoid
symmetric about z = 0. Walls: skin thickness t_s, web thickness t_w (both spars), each
scaled by 1 + (wall_taper - 1) y / b; smeared skin stringers (area ``stringers`` times
the skin's) add to the direct-stress area and the mass, not to the shear path. Thin-walled line integrals give the wall area A,
I_flap = int z^2 dA (about z = 0), I_chord about the centroid's chordwise position, and
Bredt-Batho J = 4 A_e^2 / oint ds/t (A_e the enclosed area). Assumption: the elastic
axis is an input chord fraction (the shear centre of a near-rectangular box lies close to
mid-box; ``box_section`` reports the centroid, not the shear centre). Rotary inertia of
the bending rotations of the box is neglected.

Named parameters: ``rho`` (kg/m^3), ``E``, ``G`` (Pa) of the box material, so
K = E K_E + G K_G and M = rho M_box + (non-structural terms); ``distributed.<name>.factor``
(scales a distributed non-structural mass), ``masses.<name>.mass, .x, .z,
.pitch_inertia, .roll_inertia, .yaw_inertia`` of lumped masses (x m streamwise aft of the
EA at the station, negative forward; z m above the axis, negative below; inertias about
the mass's CG on axes parallel to e_s, e_n, e_z).

Distributed non-structural mass (fuel, systems) is given per unit span y, mu_y(y),
linear between its inboard and outboard ends, CG at a chord fraction, radius of gyration
a fraction of the chord; per unit axis length it is mu_y cos L, placed in the normal cut
(its streamwise offset times cos L from the EA). Lumped masses are rigidly attached to
the axis point at their span station with the full 3D arm (x cos L, x sin L, z).

Transfer to the aerodynamic surface: sections are *streamwise*, rigid and pivoting about
the EA. A point x aft of the local leading edge at span y moves up by

    w(x, y) = w(s) - (x - x_ea(y)) alpha_s(s),   alpha_s = theta cos L - w' sin L,

s = y / cos L, alpha_s the nose-up streamwise pitch (docs/theory.md, wing box), with w,
w' and theta Hermite/linearly interpolated along the axis. Aft sweep and upward bending
(w' > 0) reduce the streamwise incidence (the wash-out of a swept wing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import atan, cos, degrees, radians, sin, tan

import numpy as np
import scipy.sparse as sp

from casflutter.structure.base import AffineTerm, ParametricStructure
from casflutter.structure.beam import hermite

__all__ = ["BoxSection", "box_section", "DistributedMass", "LumpedMass", "WingboxBeam"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_XI = 0.5 * (_GAUSS_X + 1.0)
_WQ = 0.5 * _GAUSS_W
_NODE = 5                                   # w, w', v, v', theta
_FAMILIES = {"bending": (0, 1), "in-plane": (2, 3), "torsion": (4,)}


@dataclass(frozen=True)
class BoxSection:
    """Geometric properties of thin-walled box sections (arrays of one shape, SI).

    area (m^2) wall area; centroid (m) chordwise centroid aft of the EA; I_flap, I_chord
    (m^4) second moments about z = 0 and about the centroid; J (m^4) Bredt-Batho torsion
    constant; polar (m^4) int (n^2 + z^2) dA about the EA; enclosed (m^2) cell area.
    EI_flap = E I_flap, GJ = G J, mass per length rho area, torsional inertia rho polar.
    """

    area: np.ndarray
    centroid: np.ndarray
    I_flap: np.ndarray
    I_chord: np.ndarray
    J: np.ndarray
    polar: np.ndarray
    enclosed: np.ndarray


def box_section(n_front, n_rear, h_front, h_rear, t_skin, t_web,
                stringers=0.0) -> BoxSection:
    """Symmetric trapezoidal single-cell box: spar webs at chordwise positions n_front <
    n_rear (m aft of the EA) with heights h_front, h_rear (m), skins straight between the
    caps. Thin-walled (midline) integrals, exact for straight walls; inputs broadcast.

    ``stringers``: smeared stringer area per unit skin area. Stringers carry direct stress
    and mass (skin thickness t_skin (1 + stringers) in A, I and the inertia) but no shear
    flow (t_skin alone in J)."""
    nf, nr, hf, hr, ts, tw = np.broadcast_arrays(*(np.asarray(a, float) for a in
                                                   (n_front, n_rear, h_front, h_rear,
                                                    t_skin, t_web)))
    width = nr - nf
    skin = np.hypot(width, 0.5 * (hr - hf))
    tb = ts * (1.0 + stringers)
    # walls as straight segments (n1, z1) -> (n2, z2), thickness t: front, rear, upper, lower
    walls = [(nf, -hf / 2, nf, hf / 2, tw, hf), (nr, -hr / 2, nr, hr / 2, tw, hr),
             (nf, hf / 2, nr, hr / 2, tb, skin), (nf, -hf / 2, nr, -hr / 2, tb, skin)]
    area = sum(t * l for *_, t, l in walls)
    s_n = sum(t * l * (n1 + n2) / 2 for n1, _, n2, _, t, l in walls)
    i_nn = sum(t * l * (n1**2 + n1 * n2 + n2**2) / 3 for n1, _, n2, _, t, l in walls)
    i_zz = sum(t * l * (z1**2 + z1 * z2 + z2**2) / 3 for _, z1, _, z2, t, l in walls)
    centroid = s_n / area
    enclosed = width * 0.5 * (hf + hr)
    contour = (hf + hr) / tw + 2.0 * skin / ts
    return BoxSection(area=area, centroid=centroid, I_flap=i_zz,
                      I_chord=i_nn - area * centroid**2, J=4.0 * enclosed**2 / contour,
                      polar=i_nn + i_zz, enclosed=enclosed)


@dataclass(frozen=True)
class DistributedMass:
    """Non-structural mass per unit span (kg/m of y), linear from ``inboard`` at span
    fraction ``start`` to ``outboard`` at ``end``; CG at chord fraction ``x``, radius of
    gyration ``gyration`` (chord fraction) about its CG."""

    name: str
    inboard: float
    outboard: float
    start: float = 0.0
    end: float = 1.0
    x: float = 0.4
    gyration: float = 0.0
    factor: float = 1.0


@dataclass(frozen=True)
class LumpedMass:
    """Point mass on a rigid arm from the axis at span station ``y`` (m); offsets and
    inertias as in the module doc (an engine: x < 0 forward, z < 0 below)."""

    name: str
    mass: float
    y: float
    x: float = 0.0
    z: float = 0.0
    pitch_inertia: float = 0.0
    roll_inertia: float = 0.0
    yaw_inertia: float = 0.0


def _shapes(xi, length) -> dict:
    """Shape rows (len(xi), 10) over element DOFs [w, w', v, v', theta] x 2 nodes."""
    xi = np.atleast_1d(np.asarray(xi, float))
    n, d1, d2 = hermite(xi, length)
    out = {k: np.zeros((xi.size, 2 * _NODE)) for k in
           ("w", "dw", "ddw", "v", "dv", "ddv", "t", "dt")}
    bend_w, bend_v = [0, 1, 5, 6], [2, 3, 7, 8]
    for key, rows in (("w", n), ("dw", d1), ("ddw", d2)):
        out[key][:, bend_w] = rows
        out[key.replace("w", "v")][:, bend_v] = rows
    out["t"][:, 4], out["t"][:, 9] = 1 - xi, xi
    out["dt"][:, 4], out["dt"][:, 9] = -1 / length, 1 / length
    return out


@dataclass(frozen=True)
class WingboxBeam:
    """Clamped swept, tapered wing-box beam (see the module doc for geometry and frames).

    Lengths in m, ``sweep_deg`` the quarter-chord sweep (deg); chord fractions
    ``elastic_axis, front_spar, rear_spar`` and spar heights ``front_height, rear_height``
    (of the local chord); root wall thicknesses ``skin_thickness, spar_thickness`` (m)
    scaled linearly to ``wall_taper`` times at the tip; ``stringers`` smeared stringer
    area per unit skin area; ``rho, E, G`` the nominal named
    material parameters; ``distributed``/``masses`` tuples of DistributedMass/LumpedMass.
    """

    semispan: float
    root_chord: float
    taper: float
    sweep_deg: float
    elastic_axis: float
    front_spar: float
    rear_spar: float
    front_height: float
    rear_height: float
    skin_thickness: float
    spar_thickness: float
    rho: float
    E: float
    G: float
    wall_taper: float = 1.0
    stringers: float = 0.0
    distributed: tuple = ()
    masses: tuple = ()
    elements: int = 20
    damping: float = 0.0
    n_modes: int = 6
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if not 0 < self.front_spar < self.rear_spar < 1:
            raise ValueError("need 0 < front_spar < rear_spar < 1")
        if abs(self.axis_sweep_deg) >= 80.0:
            raise ValueError(f"elastic-axis sweep {self.axis_sweep_deg:.1f} deg is beyond 80")

    @classmethod
    def from_spec(cls, spec) -> "WingboxBeam":
        """Build from the typed case section (``casflutter.case.WingboxSpec``)."""
        distributed = tuple(DistributedMass(d.name, d.inboard, d.outboard, d.start, d.end,
                                            d.x, d.gyration, d.factor)
                            for d in spec.distributed)
        masses = tuple(LumpedMass(m.name, m.mass, m.y, m.x, m.z, m.pitch_inertia,
                                  m.roll_inertia, m.yaw_inertia) for m in spec.masses)
        return cls(semispan=spec.semispan, root_chord=spec.root_chord, taper=spec.taper,
                   sweep_deg=spec.sweep_deg, elastic_axis=spec.elastic_axis,
                   front_spar=spec.front_spar, rear_spar=spec.rear_spar,
                   front_height=spec.front_height, rear_height=spec.rear_height,
                   skin_thickness=spec.skin_thickness, spar_thickness=spec.spar_thickness,
                   wall_taper=spec.wall_taper, stringers=spec.stringers, rho=spec.rho,
                   E=spec.E, G=spec.G,
                   distributed=distributed, masses=masses, elements=spec.elements,
                   damping=spec.damping, n_modes=spec.modes)

    # -- planform -----------------------------------------------------------------------
    def chord(self, y):
        """Local streamwise chord c(y) (m)."""
        return self.root_chord * (1.0 - (1.0 - self.taper) * np.asarray(y, float)
                                  / self.semispan)

    def _sweep_at(self, fraction) -> float:
        """Sweep (rad) of the line at a chord fraction (straight on a trapezoidal wing)."""
        dc = self.root_chord * (1.0 - self.taper) / self.semispan      # -dc/dy
        return atan(tan(radians(self.sweep_deg)) + (0.25 - fraction) * dc)

    @property
    def leading_edge_sweep_deg(self) -> float:
        return degrees(self._sweep_at(0.0))

    @property
    def axis_sweep_deg(self) -> float:
        """Sweep of the elastic axis (deg)."""
        return degrees(self._sweep_at(self.elastic_axis))

    @property
    def axis_length(self) -> float:
        return self.semispan / cos(self._sweep_at(self.elastic_axis))

    @property
    def element_length(self) -> float:
        return self.axis_length / self.elements

    @property
    def nodes(self) -> np.ndarray:
        """Span stations y (m) of the nodes, root included, (elements + 1,)."""
        return np.linspace(0.0, self.semispan, self.elements + 1)

    def x_elastic_axis(self, y):
        """Elastic axis aft of the local leading edge (m) at span stations y."""
        return self.elastic_axis * self.chord(y)

    @property
    def ndof(self) -> int:
        return _NODE * self.elements

    def dof_labels(self) -> tuple[str, ...]:
        return tuple(f"{q}@{yi:.4g}" for yi in self.nodes[1:]
                     for q in ("w", "slope", "v", "v_slope", "theta"))

    # -- sections -------------------------------------------------------------------------
    def section(self, y) -> BoxSection:
        """Box properties of the cut normal to the axis at span stations y."""
        y = np.asarray(y, float)
        c, lam = self.chord(y), cos(self._sweep_at(self.elastic_axis))
        walls = 1.0 + (self.wall_taper - 1.0) * y / self.semispan
        return box_section((self.front_spar - self.elastic_axis) * c * lam,
                           (self.rear_spar - self.elastic_axis) * c * lam,
                           self.front_height * c, self.rear_height * c,
                           self.skin_thickness * walls, self.spar_thickness * walls,
                           self.stringers)

    # -- parameters -----------------------------------------------------------------------
    def parameters(self) -> dict:
        """Nominal values of the named parameters, in packing order."""
        p = {"rho": self.rho, "E": self.E, "G": self.G}
        for d in self.distributed:
            p[f"distributed.{d.name}.factor"] = d.factor
        for m in self.masses:
            for key in ("mass", "x", "z", "pitch_inertia", "roll_inertia", "yaw_inertia"):
                p[f"masses.{m.name}.{key}"] = getattr(m, key)
        return p

    # -- point interpolation --------------------------------------------------------------
    def point_matrix(self, y, quantity: str) -> sp.csr_matrix:
        """Rows (len(y), ndof) of ``quantity`` at span stations y: "heave" w, "slope" w',
        "chord" v, "chord_slope" v', "twist" theta, "pitch" alpha_s (streamwise)."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        if np.any(y < -1e-12) or np.any(y > self.semispan * (1 + 1e-12)):
            raise ValueError(f"span stations must lie in [0, {self.semispan}] m")
        if quantity == "pitch":
            lam = self._sweep_at(self.elastic_axis)
            return (cos(lam) * self.point_matrix(y, "twist")
                    - sin(lam) * self.point_matrix(y, "slope")).tocsr()
        key = {"heave": "w", "slope": "dw", "chord": "v", "chord_slope": "dv",
               "twist": "t"}[quantity]
        s = y / cos(self._sweep_at(self.elastic_axis))
        l = self.element_length
        elem = np.minimum((s / l).astype(int), self.elements - 1)
        rows = _shapes(s / l - elem, l)[key]
        cols = _NODE * elem[:, None] + np.arange(2 * _NODE)[None, :] - _NODE
        keep = cols >= 0                                          # the clamped root node
        r = np.broadcast_to(np.arange(y.size)[:, None], cols.shape)
        return sp.csr_matrix((rows[keep], (r[keep], cols[keep])), shape=(y.size, self.ndof))

    def transfer(self, interface) -> sp.csr_matrix:
        """T (n_if, ndof): heave ``w - (x - x_ea(y)) alpha_s`` at chord point x (m aft of
        the local leading edge) and streamwise pitch ``alpha_s`` (module doc)."""
        kinds = np.array([d.kind for d in interface.dofs])
        y = np.array([d.y for d in interface.dofs])
        x = np.array([d.x for d in interface.dofs])
        if not np.all(np.isin(kinds, ("heave", "pitch"))):
            raise ValueError("wingbox interface supports 'heave' and 'pitch' DOFs only")
        heave, pitch = self.point_matrix(y, "heave"), self.point_matrix(y, "pitch")
        is_heave = (kinds == "heave").astype(float)
        arm = is_heave * (x - self.x_elastic_axis(y))
        return (sp.diags(is_heave) @ heave - sp.diags(arm) @ pitch
                + sp.diags(1.0 - is_heave) @ pitch).tocsr()

    # -- assembly -------------------------------------------------------------------------
    def _assemble(self, element_matrices) -> sp.csr_matrix:
        """Sum (ne, 10, 10) element matrices into the free DOFs (root node removed)."""
        ne, n = self.elements, _NODE
        idx = n * np.arange(ne)[:, None] + np.arange(2 * n)[None, :]
        rows = np.broadcast_to(idx[:, :, None], (ne, 2 * n, 2 * n)).ravel()
        cols = np.broadcast_to(idx[:, None, :], (ne, 2 * n, 2 * n)).ravel()
        full = sp.csr_matrix((np.asarray(element_matrices).ravel(), (rows, cols)),
                             shape=(n * ne + n, n * ne + n))
        return full[n:, n:].tocsr()

    def _weight(self, element_matrices) -> np.ndarray:
        """(ndof,) free rows of the unconstrained assembly of (ne, 10, 10) element mass
        matrices times the rigid unit heave of every node, the clamped root's included
        (the consistent load of the root element reaches the first free node)."""
        ne, n = self.elements, _NODE
        idx = n * np.arange(ne)[:, None] + np.arange(2 * n)[None, :]
        heave = (np.arange(2 * n) % n == 0).astype(float)     # w = 1, rotations 0
        load = np.zeros(n * ne + n)
        np.add.at(load, idx, np.einsum("eij,j->ei", np.asarray(element_matrices), heave))
        return load[n:]

    def _gauss(self):
        """Span stations y (ne, 4) of the Gauss points and the shape rows there."""
        l = self.element_length
        s = (np.arange(self.elements)[:, None] + _XI[None, :]) * l
        return s * cos(self._sweep_at(self.elastic_axis)), _shapes(_XI, l)

    def _integrate(self, weight, a, b):
        """Element matrices int weight(s) a_i b_j ds, (ne, 10, 10); weight (ne, 4)."""
        return np.einsum("eq,q,qi,qj->eij", weight, _WQ * self.element_length, a, b)

    def structure(self) -> ParametricStructure:
        """The parameter-affine K(theta), M(theta) of this wing box (cached)."""
        if "structure" in self._cache:
            return self._cache["structure"]
        y, N = self._gauss()
        box = self.section(y)
        sym = lambda m: m + np.swapaxes(m, 1, 2)
        k_E = (self._integrate(box.I_flap, N["ddw"], N["ddw"])
               + self._integrate(box.I_chord, N["ddv"], N["ddv"]))
        k_G = self._integrate(box.J, N["dt"], N["dt"])
        stiffness = [AffineTerm(lambda p: p["E"], self._assemble(k_E)),
                     AffineTerm(lambda p: p["G"], self._assemble(k_G))]
        m_box = self._section_mass(box.area, box.area * box.centroid, box.polar, N, sym)
        mass = [AffineTerm(lambda p: p["rho"], self._assemble(m_box), self._weight(m_box))]
        lam = cos(self._sweep_at(self.elastic_axis))
        for d in self.distributed:
            mu = self._distributed_profile(d, y) * lam              # per unit axis length
            c = self.chord(y)
            arm = (d.x - self.elastic_axis) * c * lam
            inertia = mu * (arm**2 + (d.gyration * c) ** 2)
            key = f"distributed.{d.name}.factor"
            m_d = self._section_mass(mu, mu * arm, inertia, N, sym)
            mass.append(AffineTerm(lambda p, key=key: p[key], self._assemble(m_d),
                                   self._weight(m_d)))
        for m in self.masses:
            mass += self._lumped_terms(m)
        result = ParametricStructure(parameters=self.parameters(),
                                     stiffness_terms=tuple(stiffness),
                                     mass_terms=tuple(mass), dof_labels=self.dof_labels())
        self._cache["structure"] = result
        return result

    def _section_mass(self, mu, first_moment, inertia, N, sym):
        """Element mass of a section with mass mu, first moment mu n_cg (aft of the EA) and
        inertia about the EA per unit axis length: delta z = w - n theta, delta n = v."""
        return (self._integrate(mu, N["w"], N["w"]) + self._integrate(mu, N["v"], N["v"])
                + self._integrate(inertia, N["t"], N["t"])
                - sym(self._integrate(first_moment, N["w"], N["t"])))

    def _distributed_profile(self, d: DistributedMass, y):
        """mu_y at span stations y (kg per m of span), zero outside [start, end]."""
        eta = np.asarray(y) / self.semispan
        frac = np.clip((eta - d.start) / max(d.end - d.start, 1e-12), 0.0, 1.0)
        inside = (eta >= d.start) & (eta <= d.end)
        return np.where(inside, d.inboard + (d.outboard - d.inboard) * frac, 0.0)

    def _lumped_terms(self, m: LumpedMass) -> list:
        """Mass terms of a rigidly attached point mass: delta = A + x B + z C per frame
        component with the arm (x cos L, x sin L, z) (module doc), plus rotary inertias."""
        lam = self._sweep_at(self.elastic_axis)
        c, s = cos(lam), sin(lam)
        P = {q: self.point_matrix([m.y], q) for q in
             ("heave", "slope", "chord", "chord_slope", "twist")}
        zero = sp.csr_matrix((1, self.ndof))
        # (n, s, z) components of u + phi x r, phi = (w', theta, -v'), r = (x c, x s, z)
        A = [P["chord"], zero, P["heave"]]
        B = [s * P["chord_slope"], -c * P["chord_slope"], s * P["slope"] - c * P["twist"]]
        C = [P["twist"], -P["slope"], zero]
        outer = lambda a, b: sum((ai.T @ bi) for ai, bi in zip(a, b)).tocsr()
        both = lambda a, b: (outer(a, b) + outer(b, a)).tocsr()
        k = f"masses.{m.name}."
        # the rigid unit heave moves the point by (0, 0, 1) (A) and rotates nothing (B, C
        # vanish on it): the weight loads are the z rows, A_z and B_z, on the m and m x terms
        none = np.zeros(self.ndof)
        row = lambda a: np.asarray(a.todense()).ravel()
        return [AffineTerm(lambda p: p[k + "mass"], outer(A, A), row(A[2])),
                AffineTerm(lambda p: p[k + "mass"] * p[k + "x"], both(A, B), row(B[2])),
                AffineTerm(lambda p: p[k + "mass"] * p[k + "z"], both(A, C), none),
                AffineTerm(lambda p: p[k + "mass"] * p[k + "x"] ** 2, outer(B, B), none),
                AffineTerm(lambda p: p[k + "mass"] * p[k + "z"] ** 2, outer(C, C), none),
                AffineTerm(lambda p: p[k + "mass"] * p[k + "x"] * p[k + "z"], both(B, C),
                           none),
                AffineTerm(lambda p: p[k + "pitch_inertia"], outer([P["twist"]], [P["twist"]]),
                           none),
                AffineTerm(lambda p: p[k + "roll_inertia"], outer([P["slope"]], [P["slope"]]),
                           none),
                AffineTerm(lambda p: p[k + "yaw_inertia"],
                           outer([P["chord_slope"]], [P["chord_slope"]]), none)]

    # -- mode characterisation ------------------------------------------------------------
    def tip_quantities(self, phi) -> dict:
        """Tip leading-edge heave (m) and tip twist theta (rad) of mode shapes (ndof, m)."""
        tip = [self.semispan]
        le = (self.point_matrix(tip, "heave")
              + self.x_elastic_axis(self.semispan) * self.point_matrix(tip, "pitch"))
        return {"tip_le_bending": np.asarray(le @ phi).ravel(),
                "tip_torsion": np.asarray(self.point_matrix(tip, "twist") @ phi).ravel()}

    def energy_fractions(self, phi, theta=None) -> dict:
        """Strain-energy fraction of each mode in flap bending, in-plane bending and
        torsion: family -> (m,). K has no coupling between the families, so they add to 1."""
        K, _ = self.structure().matrices(theta)
        phi = np.atleast_2d(np.asarray(phi).T).T
        out = {}
        for family, local in _FAMILIES.items():
            sel = np.zeros(self.ndof, bool)
            for j in local:
                sel[j::_NODE] = True
            out[family] = np.einsum("im,ij,jm->m", phi[sel], K[np.ix_(sel, sel)], phi[sel])
        total = sum(out.values())
        return {k: v / total for k, v in out.items()}

    def describe_modes(self, phi, theta=None) -> list[str]:
        """Names like "1st bending", "2nd torsion (coupled)" for mode shapes (ndof, m)."""
        frac = self.energy_fractions(phi, theta)
        names_ = list(frac)
        table = np.array([frac[k] for k in names_])                # (3, m)
        counts = dict.fromkeys(names_, 0)
        names = []
        for j in range(table.shape[1]):
            family = names_[int(np.argmax(table[:, j]))]
            counts[family] += 1
            n = counts[family]
            suffix = {1: "st", 2: "nd", 3: "rd"}.get(n if n < 20 else n % 10, "th")
            coupled = " (coupled)" if table[:, j].max() < 0.8 else ""
            names.append(f"{n}{suffix} {family}{coupled}")
        return names
