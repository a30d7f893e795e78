"""Clamped Euler–Bernoulli bending + St-Venant torsion beam with inertial coupling.

DOFs per node: heave w (m, positive up), bending slope w' = dw/dy, twist theta (rad, nose
up) about the elastic axis. Hermite cubic bending, linear torsion, consistent mass with the
bending–torsion coupling of a chordwise CG offset; point masses (stores) with chordwise and
vertical offset and rotary inertia at any span station; linear springs. The root node is
clamped (its DOFs are removed).

Named parameters (all can be made uncertain): ``EI, GJ, mass_per_length, I_alpha``
(per unit span, about the elastic axis), ``centre_of_gravity`` (chord fraction from the LE),
``density_factor, E_factor, G_factor`` (scale factors, default 1), ``store.mass, store.x``
(CG aft of the LE, m), ``store.z`` (above the chord line, m), ``store.pitch_inertia,
store.roll_inertia`` (about the store CG, kg m^2), ``springs.<name>.stiffness``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from casflutter.structure.base import AffineTerm, ParametricStructure

__all__ = ["Store", "Spring", "BeamModel"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_XI = 0.5 * (_GAUSS_X + 1.0)
_WQ = 0.5 * _GAUSS_W
_DOFS = {"heave": 0, "slope": 1, "twist": 2}


@dataclass(frozen=True)
class Store:
    """Point mass at span station ``y`` (m); offsets and inertias as in the module doc."""

    mass: float
    x: float
    y: float
    z: float = 0.0
    pitch_inertia: float = 0.0
    roll_inertia: float = 0.0


@dataclass(frozen=True)
class Spring:
    """Grounded linear spring on ``dof`` ("heave", "slope" or "twist") at station ``y``."""

    name: str
    y: float
    dof: str
    stiffness: float


def hermite(xi, length):
    """Cubic Hermite values and derivatives (1st, 2nd) along the element at local xi in
    [0, 1] of an element of ``length``; each (len(xi), 4) for (w0, w0', w1, w1')."""
    xi = np.asarray(xi, dtype=float)
    n = np.stack([1 - 3 * xi**2 + 2 * xi**3, length * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, length * (-xi**2 + xi**3)], axis=-1)
    d1 = np.stack([-6 * xi + 6 * xi**2, length * (1 - 4 * xi + 3 * xi**2),
                   6 * xi - 6 * xi**2, length * (-2 * xi + 3 * xi**2)], axis=-1) / length
    d2 = np.stack([-6 + 12 * xi, length * (-4 + 6 * xi), 6 - 12 * xi,
                   length * (-2 + 6 * xi)], axis=-1) / length**2
    return n, d1, d2


def _element_shapes(xi, length):
    """Shape rows (len(xi), 6) over element DOFs [w1, w1', t1, w2, w2', t2]."""
    n, d1, d2 = hermite(xi, length)
    k = len(np.atleast_1d(xi))
    zeros = np.zeros((k, 6))
    w, dw, ddw, t, dt = (zeros.copy() for _ in range(5))
    w[:, [0, 1, 3, 4]] = n
    dw[:, [0, 1, 3, 4]] = d1
    ddw[:, [0, 1, 3, 4]] = d2
    t[:, 2] = 1 - np.asarray(xi)
    t[:, 5] = np.asarray(xi)
    dt[:, 2], dt[:, 5] = -1 / length, 1 / length
    return w, dw, ddw, t, dt


@dataclass(frozen=True)
class BeamModel:
    """Uniform clamped beam of ``elements`` equal elements along ``semispan`` (m).

    ``chord`` (m) and ``elastic_axis`` (chord fraction from the LE) are geometry; the
    remaining arguments are the nominal values of the named parameters.
    """

    semispan: float
    chord: float
    elastic_axis: float
    centre_of_gravity: float
    mass_per_length: float
    I_alpha: float
    EI: float
    GJ: float
    elements: int = 20
    density_factor: float = 1.0
    E_factor: float = 1.0
    G_factor: float = 1.0
    store: Store | None = None
    springs: tuple = ()
    damping: float = 0.0
    n_modes: int = 6
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_spec(cls, spec) -> "BeamModel":
        """Build from the typed case section (``casflutter.case.BeamSpec``)."""
        store = None
        if getattr(spec, "store", None) is not None:
            s = spec.store
            store = Store(mass=s.mass, x=s.x, y=spec.semispan if s.y is None else s.y, z=s.z,
                          pitch_inertia=s.pitch_inertia, roll_inertia=s.roll_inertia)
        springs = tuple(Spring(sp_.name, sp_.y, sp_.dof, sp_.stiffness)
                        for sp_ in getattr(spec, "springs", ()) or ())
        return cls(semispan=spec.semispan, chord=spec.chord, elastic_axis=spec.elastic_axis,
                   centre_of_gravity=spec.centre_of_gravity,
                   mass_per_length=spec.mass_per_length, I_alpha=spec.I_alpha, EI=spec.EI,
                   GJ=spec.GJ, elements=spec.elements, density_factor=spec.density_factor,
                   E_factor=spec.E_factor, G_factor=spec.G_factor, store=store,
                   springs=springs, damping=spec.damping, n_modes=spec.modes)

    # -- geometry ---------------------------------------------------------------------
    @property
    def element_length(self) -> float:
        return self.semispan / self.elements

    @property
    def nodes(self) -> np.ndarray:
        """Span stations of the nodes (m), root included, (elements + 1,)."""
        return np.linspace(0.0, self.semispan, self.elements + 1)

    @property
    def x_elastic_axis(self) -> float:
        """Chordwise position of the elastic axis aft of the LE (m)."""
        return self.elastic_axis * self.chord

    @property
    def ndof(self) -> int:
        return 3 * self.elements

    def dof_labels(self) -> tuple[str, ...]:
        y = self.nodes[1:]
        return tuple(f"{q}@{yi:.4g}" for yi in y for q in ("w", "slope", "theta"))

    # -- parameters -------------------------------------------------------------------
    def parameters(self) -> dict:
        """Nominal values of the named parameters, in packing order."""
        p = {"EI": self.EI, "GJ": self.GJ, "mass_per_length": self.mass_per_length,
             "I_alpha": self.I_alpha, "centre_of_gravity": self.centre_of_gravity,
             "density_factor": self.density_factor, "E_factor": self.E_factor,
             "G_factor": self.G_factor}
        if self.store is not None:
            s = self.store
            p.update({"store.mass": s.mass, "store.x": s.x, "store.z": s.z,
                      "store.pitch_inertia": s.pitch_inertia,
                      "store.roll_inertia": s.roll_inertia})
        for spring in self.springs:
            p[f"springs.{spring.name}.stiffness"] = spring.stiffness
        return p

    # -- point interpolation ----------------------------------------------------------
    def point_matrix(self, y, quantity: str) -> sp.csr_matrix:
        """Rows (len(y), ndof) giving ``quantity`` ("heave", "slope", "twist") at stations y."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        if np.any(y < -1e-12) or np.any(y > self.semispan * (1 + 1e-12)):
            raise ValueError(f"span stations must lie in [0, {self.semispan}] m")
        l = self.element_length
        elem = np.minimum((y / l).astype(int), self.elements - 1)
        xi = y / l - elem
        w, dw, _, t, _ = _element_shapes(xi, l)
        rows = {"heave": w, "slope": dw, "twist": t}[quantity]
        cols = 3 * elem[:, None] + np.arange(6)[None, :] - 3     # drop the clamped root
        keep = cols >= 0
        r = np.broadcast_to(np.arange(len(y))[:, None], cols.shape)
        return sp.csr_matrix((rows[keep], (r[keep], cols[keep])), shape=(len(y), self.ndof))

    def transfer(self, interface) -> sp.csr_matrix:
        """T (n_if, ndof): FE DOFs -> interface displacements (heave at a chord point, pitch).

        Heave at chordwise point x (m from the LE) is ``w - (x - x_ea) theta``.
        """
        kinds = np.array([d.kind for d in interface.dofs])
        y = np.array([d.y for d in interface.dofs])
        x = np.array([d.x for d in interface.dofs])
        if not np.all(np.isin(kinds, ("heave", "pitch"))):
            raise ValueError("beam interface supports 'heave' and 'pitch' DOFs only")
        heave = self.point_matrix(y, "heave")
        twist = self.point_matrix(y, "twist")
        arm = np.where(kinds == "heave", x - self.x_elastic_axis, 0.0)
        is_heave = sp.diags((kinds == "heave").astype(float))
        return (is_heave @ heave - sp.diags(arm) @ twist
                + sp.diags((kinds == "pitch").astype(float)) @ twist).tocsr()

    # -- assembly ---------------------------------------------------------------------
    def _assemble(self, element_matrix) -> sp.csr_matrix:
        ne = self.elements
        idx = 3 * np.arange(ne)[:, None] + np.arange(6)[None, :]
        rows = np.broadcast_to(idx[:, :, None], (ne, 6, 6)).ravel()
        cols = np.broadcast_to(idx[:, None, :], (ne, 6, 6)).ravel()
        data = np.broadcast_to(element_matrix, (ne, 6, 6)).ravel()
        full = sp.csr_matrix((data, (rows, cols)), shape=(3 * ne + 3, 3 * ne + 3))
        return full[3:, 3:].tocsr()

    def structure(self) -> ParametricStructure:
        """The parameter-affine K(theta), M(theta) of this beam (cached)."""
        if "structure" in self._cache:
            return self._cache["structure"]
        l = self.element_length
        w, _, ddw, t, dt = _element_shapes(_XI, l)
        wq = _WQ * l
        k_bend = self._assemble(np.einsum("q,qi,qj->ij", wq, ddw, ddw))
        k_tors = self._assemble(np.einsum("q,qi,qj->ij", wq, dt, dt))
        m_bend = self._assemble(np.einsum("q,qi,qj->ij", wq, w, w))
        m_tors = self._assemble(np.einsum("q,qi,qj->ij", wq, t, t))
        wt = np.einsum("q,qi,qj->ij", wq, w, t)
        m_coup = self._assemble(-(wt + wt.T))      # kinetic energy term -m x_c w' theta'
        chord, x_ea = self.chord, self.x_elastic_axis

        stiffness = [AffineTerm(lambda p: p["E_factor"] * p["EI"], k_bend),
                     AffineTerm(lambda p: p["G_factor"] * p["GJ"], k_tors)]
        mass = [AffineTerm(lambda p: p["density_factor"] * p["mass_per_length"], m_bend),
                AffineTerm(lambda p: p["density_factor"] * p["I_alpha"], m_tors),
                AffineTerm(lambda p: p["density_factor"] * p["mass_per_length"]
                           * (p["centre_of_gravity"] * chord - x_ea), m_coup)]
        for spring in self.springs:
            e = self.point_matrix([spring.y], spring.dof)
            key = f"springs.{spring.name}.stiffness"
            stiffness.append(AffineTerm(lambda p, key=key: p[key], (e.T @ e).tocsr()))
        if self.store is not None:
            y = [self.store.y]
            wv, sv, tv = (self.point_matrix(y, q) for q in ("heave", "slope", "twist"))
            outer = lambda a, b: (a.T @ b).tocsr()
            cross = outer(wv, tv) + outer(tv, wv)
            mass += [
                # vertical motion of the store CG: w - d theta, d = x_store - x_ea
                AffineTerm(lambda p: p["store.mass"], outer(wv, wv)),
                AffineTerm(lambda p: -p["store.mass"] * (p["store.x"] - x_ea), cross),
                AffineTerm(lambda p: p["store.mass"] * ((p["store.x"] - x_ea) ** 2
                                                        + p["store.z"] ** 2)
                           + p["store.pitch_inertia"], outer(tv, tv)),
                # spanwise motion -z w' of an offset store, and its roll inertia
                AffineTerm(lambda p: p["store.mass"] * p["store.z"] ** 2
                           + p["store.roll_inertia"], outer(sv, sv)),
            ]
        result = ParametricStructure(parameters=self.parameters(),
                                     stiffness_terms=tuple(stiffness),
                                     mass_terms=tuple(mass), dof_labels=self.dof_labels())
        self._cache["structure"] = result
        return result

    # -- mode characterisation --------------------------------------------------------
    def tip_quantities(self, phi) -> dict:
        """Tip leading-edge bending (m) and tip torsion (rad) of mode shapes phi (ndof, m)."""
        tip = [self.semispan]
        le = (self.point_matrix(tip, "heave")
              + self.x_elastic_axis * self.point_matrix(tip, "twist"))
        return {"tip_le_bending": np.asarray(le @ phi).ravel(),
                "tip_torsion": np.asarray(self.point_matrix(tip, "twist") @ phi).ravel()}

    def energy_fractions(self, phi, theta=None) -> np.ndarray:
        """Fraction of each mode's strain energy carried by torsion, (m,).

        K has no bending–torsion coupling, so the two fractions add up to one exactly.
        """
        M, _ = self.structure().matrices(theta)
        twist = np.zeros(self.ndof, bool)
        twist[2::3] = True
        phi = np.atleast_2d(np.asarray(phi).T).T
        e_twist = np.einsum("im,ij,jm->m", phi[twist], M[np.ix_(twist, twist)], phi[twist])
        e_bend = np.einsum("im,ij,jm->m", phi[~twist], M[np.ix_(~twist, ~twist)], phi[~twist])
        return e_twist / (e_twist + e_bend)

    def describe_modes(self, phi, theta=None) -> list[str]:
        """Names like "1st bending", "1st torsion (coupled)" for mode shapes (ndof, m)."""
        frac = self.energy_fractions(phi, theta)
        counts = {"bending": 0, "torsion": 0}
        names = []
        for f in frac:
            family = "torsion" if f > 0.5 else "bending"
            counts[family] += 1
            n = counts[family]
            suffix = {1: "st", 2: "nd", 3: "rd"}.get(n if n < 20 else n % 10, "th")
            coupled = " (coupled)" if 0.2 < f < 0.8 else ""
            names.append(f"{n}{suffix} {family}{coupled}")
        return names
