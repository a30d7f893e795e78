"""3D frame models (6 DOFs per grid) assembled from a NASTRAN spec, with named parameters.

Elements (casflutter.io.nastran.NastranSpec): CBAR/CBEAM as Euler–Bernoulli frame elements
(linear axial and torsion, cubic Hermite bending in the two element planes with
Timoshenko shear flexibility where the property has shear factors K1/K2; element axes
as in NASTRAN: x from GA to GB, v in plane 1, z = x × v, y = z × x; I1 bends in plane 1,
I2 in plane 2), CONM2 (mass with CG offset and inertia about the CG), CELAS1/CELAS2 and
CBUSH (K1..K6 along the basic axes) springs, RBE2 (dependent DOFs eliminated by the
transformation u = P u_free, no penalty), SPC/SPC1, and NASTRAN's AUTOSPC (DOFs without
stiffness, e.g. rotations carried by nothing, are removed). CQUAD4/CTRIA3 (PSHELL, MAT1 or
MAT8) are the flat MITC4 shells of structure/shell.py (triangles as collapsed quads) in
each element's own plane: local z the normal (G1-G3 x G2-G4), local x NASTRAN's element x
(the bisector of the diagonals for CQUAD4, G1->G2 for CTRIA3), so a MAT8's THETA is
measured from the same axis; the 6 DOFs of a grid are shared with bars, springs and masses.
Membrane from MID1 (with the drilling penalty), bending from MID2 times 12I/T^3, transverse
shear from MID3 times (TS/T)/(5/6); a blank MID3 (NASTRAN: rigid in shear) takes MID2's
moduli, since the Mindlin element needs one. Shell mass: (rho1 T + NSM) consistent on the
translations and rho1 T^3/12 on the rotations (NASTRAN has no rotary plate inertia; it
keeps M definite, the plate module's choice), whatever COUPMASS says.

Mass: NASTRAN's default lumped mass (PARAM COUPMASS absent or <= 0): (rho A + NSM) L/2 on
the translations of each end; CBEAM also lumps its torsional inertia rho (I1 + I2) L/2
(the beam_modes validation in docs/validation.md shows both). Coupled mass (COUPMASS 1):
consistent translational mass of the Hermite/linear shapes, torsional inertia
rho (I1 + I2) + NSI + NSM |c|^2 and the transverse–torsion coupling of a PBEAM NSM centre
of gravity offset c = (M1, M2); the axial and bending-rotation terms of the offset (second
order in the section size) are dropped. PARAM WTMASS multiplies every mass.

Named parameters ``"<field> of <CARD> <id>"``: ``E, G, rho of MAT1 mid``; ``A, I1, I2, J,
nsm of PBAR|PBEAM pid`` (and ``nsi`` of PBEAM); ``nsm of PBARL|PBEAML pid``; ``E1, rho of MAT8 mid``, ``T, nsm of PSHELL
pid`` (a shell material's other moduli keep their ratios to E or E1); ``mass, X1,
X2, X3 of CONM2 eid``; ``K of CELAS1|CELAS2 eid``; ``K1..K6 of CBUSH eid``. K and M are
affine sums of constant matrices with CasADi coefficients of these names (products such as
E A and m X1 X2 included), so ModeMap derivatives and every UQ route work.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from casflutter.case import NASTRAN_PARAMETER_FIELDS, parse_nastran_parameter
from casflutter.errors import CaseError
from casflutter.io.nastran import NastranSpec
from casflutter.structure.base import AffineTerm, ParametricStructure
from casflutter.structure.shell import SHEAR_CORRECTION, element_matrices
from casflutter.structure.shell import Material as ShellMaterial

__all__ = ["FrameModel", "PARAMETER_FIELDS", "parse_parameter", "beam_to_spec", "plate_to_spec"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_XI = 0.5 * (_GAUSS_X + 1.0)
_WQ = 0.5 * _GAUSS_W
_COMPONENTS = ("T1", "T2", "T3", "R1", "R2", "R3")

#: card -> the fields that can be named parameters (defined with the case schema)
PARAMETER_FIELDS = NASTRAN_PARAMETER_FIELDS
parse_parameter = parse_nastran_parameter


# -- element shape functions -----------------------------------------------------------

def _shapes(length):
    """Shape rows at the Gauss points for elements of lengths (e,): dict of (e, q, 12).

    Local DOFs [u, v, w, rx, ry, rz] at A then B; v uses rz = dv/dx, w uses ry = -dw/dx.
    Returns values and x-derivatives: u, du, v, d2v, w, d2w, rx, drx.
    """
    L = np.asarray(length, float)[:, None]                     # (e, 1)
    x = _XI[None, :]
    h = [1 - 3 * x**2 + 2 * x**3, L * (x - 2 * x**2 + x**3), 3 * x**2 - 2 * x**3,
         L * (-x**2 + x**3)]
    h2 = [(-6 + 12 * x) / L**2, (-4 + 6 * x) / L, (6 - 12 * x) / L**2, (-2 + 6 * x) / L]
    ne, nq = L.shape[0], x.shape[1]
    out = {k: np.zeros((ne, nq, 12)) for k in ("u", "du", "v", "d2v", "w", "d2w", "rx", "drx")}
    lin, dlin = [1 - x + 0 * L, x + 0 * L], [-1 / L + 0 * x, 1 / L + 0 * x]
    for node, off in enumerate((0, 6)):
        out["u"][:, :, off] = lin[node]
        out["du"][:, :, off] = dlin[node]
        out["rx"][:, :, off + 3] = lin[node]
        out["drx"][:, :, off + 3] = dlin[node]
        out["v"][:, :, off + 1], out["v"][:, :, off + 5] = h[2 * node], h[2 * node + 1]
        out["d2v"][:, :, off + 1], out["d2v"][:, :, off + 5] = h2[2 * node], h2[2 * node + 1]
        out["w"][:, :, off + 2], out["w"][:, :, off + 4] = h[2 * node], -h[2 * node + 1]
        out["d2w"][:, :, off + 2], out["d2w"][:, :, off + 4] = h2[2 * node], -h2[2 * node + 1]
    return out


def _integrate(length, a, b=None):
    """Element integrals  int a^T b dx  -> (e, 12, 12); b = a when omitted."""
    wq = _WQ[None, :] * np.asarray(length, float)[:, None]
    b = a if b is None else b
    return np.einsum("eq,eqi,eqj->eij", wq, a, b)


def _rotations(xyz_a, xyz_b, v):
    """(e, 3, 3) rows = element axes in basic, and lengths (e,)."""
    d = xyz_b - xyz_a
    length = np.linalg.norm(d, axis=1)
    e1 = d / length[:, None]
    e3 = np.cross(e1, v)
    n3 = np.linalg.norm(e3, axis=1)
    if np.any(n3 < 1e-9 * np.linalg.norm(v, axis=1)):
        raise ValueError("orientation vector parallel to the element axis")
    e3 /= n3[:, None]
    e2 = np.cross(e3, e1)
    return np.stack([e1, e2, e3], axis=1), length


def _skew(r):
    r1, r2, r3 = r
    return np.array([[0.0, -r3, r2], [r3, 0.0, -r1], [-r2, r1, 0.0]])


@dataclass(frozen=True)
class FrameModel:
    """A NASTRAN-spec structure with named parameters (see the module doc).

    ``parameters``: name -> nominal value, or None to take the BDF's value.
    ``reference_grids``: grid IDs of a beam-like reference line (any order; sorted by y)
    for :meth:`transfer`; ``leading_edge_x`` the basic x of the aerodynamic leading edge
    (interface points lie at x = leading_edge_x + their chordwise x); ``mass_matrix``
    "bdf" (PARAM COUPMASS decides), "lumped" or "coupled".
    """

    spec: NastranSpec
    parameters_wanted: dict = field(default_factory=dict)
    reference_grids: tuple | None = None
    leading_edge_x: float = 0.0
    chord: float | None = None
    mass_matrix: str = "bdf"
    damping: float = 0.0
    n_modes: int = 6
    drilling: float = 1.0
    source: str = "structure"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    #: every route works on a frame model (its parameters are real FE parameters)
    route_limit = None

    @classmethod
    def from_spec(cls, spec, nastran: NastranSpec | None = None) -> "FrameModel":
        """Build from the case section (``casflutter.case.NastranSpec``); reads the BDF."""
        from casflutter.io.nastran import read_bdf

        bdf = nastran if nastran is not None else read_bdf(spec.bdf, spc=spec.spc)
        return cls(spec=bdf, parameters_wanted=dict(spec.named_parameters),
                   reference_grids=spec.reference_grids, leading_edge_x=spec.leading_edge_x,
                   chord=spec.chord, mass_matrix=spec.mass_matrix, damping=spec.damping,
                   n_modes=spec.modes)

    # -- bookkeeping ------------------------------------------------------------------
    def _fail(self, key, problem):
        raise CaseError(f"{self.source}.{key}: {problem}" if key else f"{self.source}: {problem}")

    @property
    def coupled(self) -> bool:
        return self.spec.coupled_mass if self.mass_matrix == "bdf" else \
            self.mass_matrix == "coupled"

    def _row(self, grid) -> int:
        rows = self._cache.setdefault("rows", {int(g): i for i, g in enumerate(self.spec.grids)})
        if int(grid) not in rows:
            self._fail("bdf", f"grid {grid} is referenced but not defined")
        return rows[int(grid)]

    def _nominals(self) -> dict:
        """Every parameterisable value of the spec: name -> BDF value."""
        s, out = self.spec, {}
        for m in s.materials.values():
            if hasattr(m, "E1"):                                   # MAT8
                out.update({f"E1 of MAT8 {m.mid}": m.E1, f"rho of MAT8 {m.mid}": m.rho})
            else:
                out.update({f"E of MAT1 {m.mid}": m.E, f"G of MAT1 {m.mid}": m.G,
                            f"rho of MAT1 {m.mid}": m.rho})
        for p in s.shell_properties.values():
            out.update({f"T of PSHELL {p.pid}": p.t, f"nsm of PSHELL {p.pid}": p.nsm})
        for p in s.sections.values():
            out[f"nsm of {p.card} {p.pid}"] = p.nsm
            if p.card in ("PBAR", "PBEAM"):
                out.update({f"{k} of {p.card} {p.pid}": getattr(p, k)
                            for k in ("A", "I1", "I2", "J")})
            if p.card == "PBEAM":
                out[f"nsi of PBEAM {p.pid}"] = p.nsi
        for c in s.masses:
            out[f"mass of CONM2 {c.eid}"] = c.mass
            out.update({f"X{i + 1} of CONM2 {c.eid}": c.offset[i] for i in range(3)})
        for k in s.springs:
            out[f"K of {k.card} {k.eid}"] = k.k
        for b in s.bushes:
            out.update({f"K{i + 1} of CBUSH {b.eid}": b.k[i] for i in range(6)})
        return out

    def parameters(self) -> dict:
        """Nominal values of the named parameters (case order), BDF values where None."""
        nominal = self._nominals()
        out = {}
        for name, value in self.parameters_wanted.items():
            try:
                parse_parameter(name)
            except ValueError as exc:
                self._fail(f"named_parameters[{name!r}]", str(exc))
            if name not in nominal:
                self._fail(f"named_parameters[{name!r}]", "no such card in the BDF")
            fld, card, ident = parse_parameter(name)
            if card == "MAT1" and fld == "G" and ident in self._shell_mids():
                self._fail(f"named_parameters[{name!r}]", f"MAT1 {ident} is used by shells, "
                           f"whose moduli scale with E at a fixed Poisson ratio: name E")
            out[name] = float(nominal[name] if value is None else value)
        return out

    def _value(self, p, name):
        """Parameter ``name`` from the named values p when chosen, else the nominal float."""
        if name in self.parameters_wanted:
            return p[name]
        return self._cache.setdefault("nominals", self._nominals())[name]

    def _shell_mids(self) -> set:
        return {m for p in self.spec.shell_properties.values()
                for m in (p.mid1, p.mid2, p.mid3) if m}

    def _material_scale(self, p, mid):
        """E (MAT1) or E1 (MAT8) of material ``mid``: the named parameter or the float."""
        m = self.spec.materials[mid]
        if hasattr(m, "E1"):
            return self._value(p, f"E1 of MAT8 {mid}")
        return self._value(p, f"E of MAT1 {mid}")

    def _shell_material(self, mid, theta) -> ShellMaterial:
        m = self.spec.materials[mid]
        try:
            if hasattr(m, "E1"):
                return ShellMaterial(E1=m.E1, nu12=m.nu12, density=m.rho, E2=m.E2, G12=m.G12,
                                     G13=m.G1Z, G23=m.G2Z, angle_deg=theta)
            return ShellMaterial.isotropic(m.E, m.poisson, m.rho)
        except ValueError as exc:
            self._fail("bdf", f"material {mid}: {exc}")

    # -- assembly -----------------------------------------------------------------------
    def _shell_frames(self):
        """Local axes R (e, 3, 3) (rows x, y, z in basic), in-plane coordinates (e, 4, 2)
        and grid rows (e, 4) of every shell (a triangle repeats its third grid)."""
        s = self.spec
        rows = np.array([[self._row(g) for g in (e.grids if len(e.grids) == 4 else
                                                 e.grids + e.grids[2:3])] for e in s.shells])
        P = s.xyz[rows]                                            # (e, 4, 3)
        d13, d24 = P[:, 2] - P[:, 0], P[:, 3] - P[:, 1]
        normal = np.cross(d13, d24)
        area2 = np.linalg.norm(normal, axis=1)
        if np.any(area2 <= 0):
            bad = s.shells[int(np.argmin(area2))]
            self._fail("bdf", f"{bad.card} {bad.eid}: degenerate element (zero area)")
        normal /= area2[:, None]
        unit = lambda a: a / np.linalg.norm(a, axis=1)[:, None]
        is_quad = np.array([len(e.grids) == 4 for e in s.shells])
        x_quad = unit(d13) - unit(d24)                             # bisects the diagonals
        x_tria = P[:, 1] - P[:, 0]
        x = np.where(is_quad[:, None], x_quad, x_tria)
        x = unit(x - np.einsum("ei,ei->e", x, normal)[:, None] * normal)
        R = np.stack([x, np.cross(normal, x), normal], axis=1)
        local = np.einsum("eai,eki->eka", R, P - P.mean(axis=1, keepdims=True))
        size = np.sqrt(0.5 * area2)
        warp = np.abs(local[:, :, 2]).max(axis=1) / size
        if np.any(warp > 1e-3):
            bad = s.shells[int(np.argmax(warp))]
            self._fail("bdf", f"{bad.card} {bad.eid}: warped by {warp.max():.2g} of its "
                              f"size (flat shells only; at most 1e-3)")
        return R, local[:, :, :2], rows

    def _shell_terms(self, n_full):
        """(stiffness, mass, kinds) AffineTerm lists of the shells, one set per PSHELL
        (and THETA where a MAT8 makes the matrices depend on it)."""
        s = self.spec
        if not s.shells:
            return [], [], []
        R, X, rows = self._shell_frames()
        lam = np.zeros((len(s.shells), 24, 24))
        for k in range(8):
            lam[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3] = R
        dofs = (6 * rows[:, :, None] + np.arange(6)).reshape(-1, 24)

        def assemble(sel, ke):
            g = np.einsum("eji,ejk,ekl->eil", lam[sel], ke, lam[sel])
            d = dofs[sel]
            r = np.broadcast_to(d[:, :, None], g.shape).ravel()
            c = np.broadcast_to(d[:, None, :], g.shape).ravel()
            return sp.csr_matrix((g.ravel(), (r, c)), shape=(n_full, n_full))

        pids = np.array([e.pid for e in s.shells])
        thetas = np.array([e.theta for e in s.shells])
        stiff, mass, kinds, wt = [], [], [], s.wtmass
        for pid in np.unique(pids):
            prop = s.shell_properties[int(pid)]
            mid3 = prop.mid3 or prop.mid2
            ortho = any(hasattr(s.materials[m], "E1") for m in (prop.mid1, prop.mid2, mid3))
            for theta in (np.unique(thetas[pids == pid]) if ortho else [None]):
                sel = (pids == pid) if theta is None else (pids == pid) & (thetas == theta)
                ang = 0.0 if theta is None else float(theta)
                parts = {}
                for role, mid in (("membrane", prop.mid1), ("bending", prop.mid2),
                                  ("shear", mid3)):
                    parts[role] = element_matrices(X[sel], self._shell_material(mid, ang),
                                                   drilling=self.drilling, split=True)
                T = lambda p, pid=int(pid): self._value(p, f"T of PSHELL {pid}")
                E = lambda mid: (lambda p, mid=mid: self._material_scale(p, mid))
                E1, E2, E3 = E(prop.mid1), E(prop.mid2), E(mid3)
                rho = lambda p, mid=prop.mid1: self._value(
                    p, f"{'rho of MAT8' if hasattr(s.materials[mid], 'E1') else 'rho of MAT1'}"
                       f" {mid}")
                nsm = lambda p, pid=int(pid): self._value(p, f"nsm of PSHELL {pid}")
                b12, ts = prop.bending_ratio, prop.shear_ratio / SHEAR_CORRECTION
                stiff += [
                    AffineTerm(lambda p, E2=E2, T=T: E2(p) * T(p) ** 3 / 12.0 * b12,
                               assemble(sel, parts["bending"]["bend"])),
                    AffineTerm(lambda p, E1=E1, T=T: E1(p) * T(p),
                               assemble(sel, parts["membrane"]["in_plane"]
                                        + parts["membrane"]["drill"])),
                    AffineTerm(lambda p, E3=E3, T=T: E3(p) * T(p) * ts,
                               assemble(sel, parts["shear"]["shear"]))]
                kinds += ["plate bending", "plate membrane", "plate shear"]
                mass += [
                    AffineTerm(lambda p, rho=rho, T=T, nsm=nsm: wt * (rho(p) * T(p) + nsm(p)),
                               assemble(sel, parts["membrane"]["mass_t"])),
                    AffineTerm(lambda p, rho=rho, T=T: wt * rho(p) * T(p) ** 3 / 12.0,
                               assemble(sel, parts["membrane"]["mass_r"]))]
        return stiff, mass, kinds

    def _bar_terms(self, n_full):
        """(stiffness, mass, kinds) AffineTerm lists of every bar property group."""
        s = self.spec
        if not s.bars:
            return [], [], []
        stiff, mass, kinds = [], [], []
        pids = np.array([b.pid for b in s.bars])
        ra = np.array([self._row(b.ga) for b in s.bars])
        rb = np.array([self._row(b.gb) for b in s.bars])
        v = np.array([b.v for b in s.bars], float)
        try:
            R, L = _rotations(s.xyz[ra], s.xyz[rb], v)
        except ValueError as exc:
            self._fail("bdf", f"CBAR/CBEAM: {exc}")
        lam = np.zeros((len(s.bars), 12, 12))
        for k in range(4):
            lam[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3] = R
        dofs = np.concatenate([6 * ra[:, None] + np.arange(6), 6 * rb[:, None] + np.arange(6)],
                              axis=1)
        N = _shapes(L)
        local = {
            "EA": _integrate(L, N["du"]), "EI1": _integrate(L, N["d2v"]),
            "EI2": _integrate(L, N["d2w"]), "GJ": _integrate(L, N["drx"]),
        }
        if self.coupled:
            trans = (_integrate(L, N["u"]) + _integrate(L, N["v"]) + _integrate(L, N["w"]))
            polar = _integrate(L, N["rx"])
            vrx = _integrate(L, N["v"], N["rx"])
            wrx = _integrate(L, N["w"], N["rx"])
            local.update(trans=trans, polar=polar, vrx=vrx + vrx.transpose(0, 2, 1),
                         wrx=wrx + wrx.transpose(0, 2, 1))
        else:
            half = np.zeros((len(L), 12, 12))
            idx = np.array([0, 1, 2, 6, 7, 8])
            half[:, idx, idx] = 0.5 * L[:, None]
            tors = np.zeros((len(L), 12, 12))
            tors[:, [3, 9], [3, 9]] = 0.5 * L[:, None]
            local.update(trans=half, polar=tors)

        def assemble(sel, local_matrix):
            g = np.einsum("eji,ejk,ekl->eil", lam[sel], local_matrix[sel], lam[sel])
            d = dofs[sel]
            rows = np.broadcast_to(d[:, :, None], g.shape).ravel()
            cols = np.broadcast_to(d[:, None, :], g.shape).ravel()
            return sp.csr_matrix((g.ravel(), (rows, cols)), shape=(n_full, n_full))

        is_beam = np.array([b.card == "CBEAM" for b in s.bars])
        wt = s.wtmass
        for pid in np.unique(pids):
            sel = pids == pid
            sec = s.sections[int(pid)]
            mid, card = sec.mid, sec.card
            E = lambda p, mid=mid: self._value(p, f"E of MAT1 {mid}")
            G = lambda p, mid=mid: self._value(p, f"G of MAT1 {mid}")
            rho = lambda p, mid=mid: self._value(p, f"rho of MAT1 {mid}")
            geo = {k: (lambda p, k=k, card=card, pid=pid:
                       self._value(p, f"{k} of {card} {pid}") if card in ("PBAR", "PBEAM")
                       else getattr(sec, k)) for k in ("A", "I1", "I2", "J")}
            nsm = lambda p, card=card, pid=pid: self._value(p, f"nsm of {card} {pid}")
            nsi = (lambda p, pid=pid: self._value(p, f"nsi of PBEAM {pid}")) \
                if card == "PBEAM" else (lambda p: 0.0)
            for key, coeff, kind in (
                    ("EA", lambda p, E=E, g=geo: E(p) * g["A"](p), "axial"),
                    ("GJ", lambda p, G=G, g=geo: G(p) * g["J"](p), "torsion")):
                stiff.append(AffineTerm(coeff, assemble(sel, local[key])))
                kinds.append(kind)
            for plane, (key, inertia, rot) in enumerate((("EI1", "I1", 5), ("EI2", "I2", 4))):
                k_shear = sec.shear[plane]
                if not k_shear:
                    stiff.append(AffineTerm(lambda p, E=E, g=geo, i=inertia: E(p) * g[i](p),
                                            assemble(sel, local[key])))
                    kinds.append("bending")
                    continue
                # Timoshenko: EI/(1+Phi) (int N''N'' + Phi (rotation difference)^2 / L),
                # Phi = 12 EI / (K G A L^2); one pair of terms per distinct element length
                for length in np.unique(np.round(L[sel], 12)):
                    group = sel & (np.abs(L - length) <= 1e-12 * length)
                    rr = np.zeros((len(L), 12, 12))
                    rr[:, [rot, rot + 6], [rot, rot + 6]] = 1.0 / L[:, None]
                    rr[:, rot, rot + 6] = rr[:, rot + 6, rot] = -1.0 / L
                    phi = (lambda p, E=E, G=G, g=geo, i=inertia, ks=k_shear, ln=length:
                           12 * E(p) * g[i](p) / (ks * G(p) * g["A"](p) * ln**2))
                    stiff.append(AffineTerm(lambda p, E=E, g=geo, i=inertia, phi=phi:
                                            E(p) * g[i](p) / (1 + phi(p)),
                                            assemble(group, local[key])))
                    stiff.append(AffineTerm(lambda p, E=E, g=geo, i=inertia, phi=phi:
                                            E(p) * g[i](p) * phi(p) / (1 + phi(p)),
                                            assemble(group, rr)))
                    kinds += ["bending", "bending"]
            c1, c2 = sec.nsm_offset
            if (c1 or c2) and not self.coupled:
                self._fail("mass_matrix", f"{card} {pid}: NSM offsets M1/M2 need the coupled "
                                          f"mass matrix (PARAM COUPMASS 1 or mass_matrix: "
                                          f"coupled)")
            mass.append(AffineTerm(lambda p, rho=rho, g=geo, nsm=nsm:
                                   wt * (rho(p) * g["A"](p) + nsm(p)), assemble(sel, local["trans"])))
            polar = lambda p, rho=rho, g=geo, nsm=nsm, nsi=nsi, c=(c1, c2): wt * (
                rho(p) * (g["I1"](p) + g["I2"](p)) + nsi(p) + nsm(p) * (c[0]**2 + c[1]**2))
            if self.coupled:
                mass.append(AffineTerm(polar, assemble(sel, local["polar"])))
                if c2:
                    mass.append(AffineTerm(lambda p, nsm=nsm, c2=c2: -wt * nsm(p) * c2,
                                           assemble(sel, local["vrx"])))
                if c1:
                    mass.append(AffineTerm(lambda p, nsm=nsm, c1=c1: wt * nsm(p) * c1,
                                           assemble(sel, local["wrx"])))
            elif np.any(sel & is_beam):
                mass.append(AffineTerm(polar, assemble(sel & is_beam, local["polar"])))
        return stiff, mass, kinds

    def _point_terms(self, n_full):
        """CONM2 mass terms and CELAS/CBUSH stiffness terms.

        Masses and springs with no named parameter are assembled together, vectorised, as
        one constant term each; a CONM2 with a named field gets the terms of its expansion
        m [[I, -S(r)], [S(r), |r|^2 I - r r^T]] (S(r) a = r x a) in m, m r_i, m r_i r_j.
        """
        s, wt = self.spec, self.spec.wtmass
        stiff, mass, kinds = [], [], []

        def blocks(rows, matrices):
            """Sum of (k, 6, 6) blocks on the six DOFs of grid rows (k,)."""
            d = 6 * np.asarray(rows)[:, None] + np.arange(6)
            r = np.broadcast_to(d[:, :, None], matrices.shape).ravel()
            c = np.broadcast_to(d[:, None, :], matrices.shape).ravel()
            return sp.csr_matrix((matrices.ravel(), (r, c)), shape=(n_full, n_full))

        named = lambda eid: any(f"{f} of CONM2 {eid}" in self.parameters_wanted
                                for f in ("mass", "X1", "X2", "X3"))
        if s.masses:
            rows = np.array([self._row(c.grid) for c in s.masses])
            m = np.array([c.mass for c in s.masses])
            r = np.array([c.offset for c in s.masses], float)
            i11, i21, i22, i31, i32, i33 = np.array([c.inertia for c in s.masses], float).T
            skew = np.zeros((len(m), 3, 3))
            skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
            skew -= skew.transpose(0, 2, 1)
            tensor = np.stack([np.stack([i11, -i21, -i31], -1), np.stack([-i21, i22, -i32], -1),
                               np.stack([-i31, -i32, i33], -1)], 1)
            full = np.zeros((len(m), 6, 6))
            full[:, :3, :3] = m[:, None, None] * np.eye(3)
            full[:, :3, 3:] = -m[:, None, None] * skew
            full[:, 3:, :3] = m[:, None, None] * skew
            full[:, 3:, 3:] = (m[:, None, None] * (np.einsum("ki,ki->k", r, r)[:, None, None]
                                                  * np.eye(3) - np.einsum("ki,kj->kij", r, r))
                               + tensor)
            is_named = np.array([named(c.eid) for c in s.masses])
            if (~is_named).any():
                mass.append(AffineTerm(lambda p: wt, blocks(rows[~is_named],
                                                            full[~is_named])))
            for k in np.flatnonzero(is_named):
                mass += self._conm2_terms(s.masses[k], int(rows[k]), tensor[k], blocks, wt)

        # every scalar spring as (name, k, full DOF a, full DOF b or -1 for ground)
        springs = []
        for k in s.springs:
            if not k.c1:
                self._fail("bdf", f"{k.card} {k.eid}: scalar points are not supported")
            b = 6 * self._row(k.g2) + k.c2 - 1 if k.g2 else -1
            springs.append((f"K of {k.card} {k.eid}", k.k, 6 * self._row(k.g1) + k.c1 - 1, b))
        for bush in s.bushes:
            for i in range(6):
                name = f"K{i + 1} of CBUSH {bush.eid}"
                if bush.k[i] or name in self.parameters_wanted:
                    b = 6 * self._row(bush.gb) + i if bush.gb else -1
                    springs.append((name, bush.k[i], 6 * self._row(bush.ga) + i, b))
        if springs:
            names = [x[0] for x in springs]
            k = np.array([x[1] for x in springs], float)
            a = np.array([x[2] for x in springs])
            b = np.array([x[3] for x in springs])
            grounded = b < 0
            b = np.where(grounded, a, b)
            is_named = np.array([n in self.parameters_wanted for n in names])

            def matrix(sel, scale):
                # k (e_a - e_b)(e_a - e_b)^T; a grounded spring keeps only the (a, a) entry
                one = np.where(grounded[sel], 0.0, 1.0)
                rows = np.concatenate([a[sel], b[sel], a[sel], b[sel]])
                cols = np.concatenate([a[sel], b[sel], b[sel], a[sel]])
                vals = np.concatenate([scale[sel], scale[sel] * one, -scale[sel] * one,
                                       -scale[sel] * one])
                return sp.csr_matrix((vals, (rows, cols)), shape=(n_full, n_full))

            if (~is_named).any():
                stiff.append(AffineTerm(lambda p: 1.0, matrix(~is_named, k)))
                kinds.append("spring")
            for i in np.flatnonzero(is_named):
                sel = np.zeros(len(k), bool)
                sel[i] = True
                stiff.append(AffineTerm(lambda p, n=names[i]: self._value(p, n),
                                        matrix(sel, np.ones(len(k)))))
                kinds.append("spring")
        return stiff, mass, kinds

    def _conm2_terms(self, c, row, tensor, blocks, wt):
        """The terms of one CONM2 with named fields (mass, offsets X1..X3)."""
        name = lambda f: f"{f} of CONM2 {c.eid}"
        m = lambda p: self._value(p, name("mass"))
        x = [lambda p, i=i: self._value(p, name(f"X{i + 1}")) for i in range(3)]
        e = np.eye(3)
        one = lambda matrix: blocks([row], matrix[None])
        base = np.zeros((6, 6))
        base[:3, :3] = np.eye(3)
        terms = [AffineTerm(lambda p: wt * m(p), one(base))]
        for i in range(3):                        # m r_i: translation-rotation coupling
            lin = np.zeros((6, 6))
            lin[:3, 3:] = -_skew(e[i])
            lin[3:, :3] = _skew(e[i])
            terms.append(AffineTerm(lambda p, xi=x[i]: wt * m(p) * xi(p), one(lin)))
        for i in range(3):                        # m r_i r_j: inertia of the offset mass
            for j in range(i, 3):
                quad = np.zeros((6, 6))
                b_ij = (i == j) * np.eye(3) - np.outer(e[j], e[i])
                quad[3:, 3:] = b_ij + b_ij.T if i != j else b_ij
                terms.append(AffineTerm(lambda p, xi=x[i], xj=x[j]: wt * m(p) * xi(p) * xj(p),
                                        one(quad)))
        if np.any(tensor):
            inertia = np.zeros((6, 6))
            inertia[3:, 3:] = tensor
            terms.append(AffineTerm(lambda p: wt, one(inertia)))
        return terms

    def _reduction(self, n_full, stiffness_pattern):
        """P (n_full, n_free): RBE2 elimination, SPCs and AUTOSPC; and the free DOFs."""
        s = self.spec
        rows, cols, vals = [], [], []
        dependent = {}
        for r in s.rbe2:
            n = self._row(r.gn)
            xn = s.xyz[n]
            for gm in r.gm:
                m = self._row(gm)
                arm = s.xyz[m] - xn
                # u_m = u_n + theta_n x arm (translations), theta_m = theta_n (rotations)
                rigid = np.zeros((6, 6))
                rigid[:3, :3] = np.eye(3)
                rigid[:3, 3:] = -_skew(arm)
                rigid[3:, 3:] = np.eye(3)
                for c in r.cm:
                    d = 6 * m + int(c) - 1
                    if d in dependent:
                        self._fail("bdf", f"RBE2 {r.eid}: grid {gm} component {c} is already "
                                          f"dependent (RBE2 {dependent[d]})")
                    dependent[d] = r.eid
                    nz = np.flatnonzero(rigid[int(c) - 1])
                    rows += [d] * nz.size
                    cols += list(6 * n + nz)
                    vals += list(rigid[int(c) - 1, nz])
        dep = np.array(sorted(dependent), dtype=int)
        independent = np.ones(n_full)
        independent[dep] = 0.0
        T = (sp.diags(independent) + sp.csr_matrix((vals, (rows, cols)),
                                                   shape=(n_full, n_full))).tocsr()
        for _ in range(20):                  # chains: a dependent DOF driving another
            if dep.size == 0 or T[:, dep].nnz == 0:
                break
            T = (T @ T).tocsr()
        else:
            self._fail("bdf", "RBE2 dependencies form a cycle")
        spc = np.zeros(n_full, bool)
        for g, comps in s.spc.items():
            for c in comps:
                d = 6 * self._row(g) + int(c) - 1
                if d in dependent:
                    self._fail("bdf", f"grid {g} component {c} is both SPC'd and dependent "
                                      f"(RBE2 {dependent[d]})")
                spc[d] = True
        keep = np.ones(n_full, bool)
        keep[dep] = False
        keep &= ~spc
        P = T[:, np.flatnonzero(keep)]
        # AUTOSPC: a free DOF that no stiffness reaches has no equation of its own
        diag = (abs(P).T @ stiffness_pattern @ abs(P)).diagonal() if P.shape[1] \
            else np.zeros(0)
        live = diag > 0
        free = np.flatnonzero(keep)[live]
        return P[:, np.flatnonzero(live)].tocsc(), free

    def structure(self) -> ParametricStructure:
        """The parameter-affine K(theta), M(theta) on the free DOFs (cached)."""
        if "structure" in self._cache:
            return self._cache["structure"]
        parameters = self.parameters()
        n_full = 6 * len(self.spec.grids)
        ks, ms, kinds = self._bar_terms(n_full)
        ksh, msh, kinds_sh = self._shell_terms(n_full)
        kp, mp, kinds_p = self._point_terms(n_full)
        stiffness, mass = ks + ksh + kp, ms + msh + mp
        kinds = kinds + kinds_sh
        if not stiffness:
            self._fail("bdf", "no stiffness elements (CBAR, CBEAM, CQUAD4, CTRIA3, CELAS, "
                              "CBUSH)")
        pattern = sum(abs(t.matrix) for t in stiffness)
        P, free = self._reduction(n_full, pattern)
        if P.shape[1] == 0:
            self._fail("bdf", "no free DOFs after SPCs, RBE2 and AUTOSPC")
        reduce = lambda A: (P.T @ A @ P).tocsr()
        stiffness = tuple(AffineTerm(t.coefficient, reduce(t.matrix)) for t in stiffness)
        mass = tuple(AffineTerm(t.coefficient, reduce(t.matrix)) for t in mass)
        labels = tuple(f"{_COMPONENTS[d % 6]}@{self.spec.grids[d // 6]}" for d in free)
        result = ParametricStructure(parameters=parameters, stiffness_terms=stiffness,
                                     mass_terms=mass, dof_labels=labels)
        self._cache.update(structure=result, P=P, free=free, kinds=tuple(kinds + kinds_p))
        return result

    @property
    def P(self) -> sp.csc_matrix:
        """Full grid DOFs (6 per grid, in grid order) from the free DOFs, (6 n_grid, n_free)."""
        self.structure()
        return self._cache["P"]

    def grid_dofs(self, grids, component) -> sp.csr_matrix:
        """Rows (len(grids), n_free): component (1..6) of each grid in basic axes."""
        rows = 6 * np.array([self._row(g) for g in grids]) + int(component) - 1
        return self.P[rows, :].tocsr()

    # -- aerodynamic interface ------------------------------------------------------------
    def reference_line(self):
        """(grids, xyz) of the reference line sorted by basic y (CaseError if unset)."""
        if not self.reference_grids:
            self._fail("reference_grids", "is required to couple a NASTRAN model to the "
                                          "aerodynamics (grid IDs of a beam-like line)")
        grids = np.array(self.reference_grids, int)
        xyz = self.spec.xyz[[self._row(g) for g in grids]]
        order = np.argsort(xyz[:, 1])
        if np.any(np.diff(xyz[order, 1]) <= 0):
            self._fail("reference_grids", "must have distinct span stations y")
        return grids[order], xyz[order]

    @property
    def span_range(self) -> tuple[float, float]:
        _, xyz = self.reference_line()
        return float(xyz[0, 1]), float(xyz[-1, 1])

    @property
    def x_reference(self) -> float:
        """Mean chordwise position of the reference line aft of the leading edge (m)."""
        _, xyz = self.reference_line()
        return float(np.mean(xyz[:, 0]) - self.leading_edge_x)

    def transfer(self, interface) -> sp.csr_matrix:
        """T (n_if, n_free): heave and pitch at interface points from the reference line.

        Beam-line interpolation (stated, not a spline): between consecutive reference grids
        the heave is the cubic Hermite of T3 and its slope R1 = dT3/dy, the nose-up pitch
        R2 is linear, and a chord point at basic x = leading_edge_x + x heaves
        ``T3 - (x_b - x_line(y)) R2`` (rigid chords). For the beam written out by
        :func:`beam_to_spec` this is the beam's own interpolation, so T is the same.
        """
        grids, xyz = self.reference_line()
        kinds = np.array([d.kind for d in interface.dofs])
        y = np.array([d.y for d in interface.dofs], float)
        xb = np.array([d.x for d in interface.dofs], float) + self.leading_edge_x
        if not np.all(np.isin(kinds, ("heave", "pitch"))):
            raise ValueError("frame interface supports 'heave' and 'pitch' DOFs only")
        ys = xyz[:, 1]
        tol = 1e-9 * max(1.0, np.ptp(ys))
        if np.any(y < ys[0] - tol) or np.any(y > ys[-1] + tol):
            self._fail("reference_grids", f"the aerodynamic interface spans y in "
                                          f"[{y.min():.4g}, {y.max():.4g}] m, outside the "
                                          f"reference line [{ys[0]:.4g}, {ys[-1]:.4g}] m")
        k = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2)
        length = ys[k + 1] - ys[k]
        xi = np.clip((y - ys[k]) / length, 0.0, 1.0)
        h = np.stack([1 - 3 * xi**2 + 2 * xi**3, length * (xi - 2 * xi**2 + xi**3),
                      3 * xi**2 - 2 * xi**3, length * (-xi**2 + xi**3)], axis=1)
        w3, r1, r2 = (self.grid_dofs(grids, c) for c in (3, 4, 5))
        pick = lambda A, idx: A[idx, :]
        heave = (sp.diags(h[:, 0]) @ pick(w3, k) + sp.diags(h[:, 1]) @ pick(r1, k)
                 + sp.diags(h[:, 2]) @ pick(w3, k + 1) + sp.diags(h[:, 3]) @ pick(r1, k + 1))
        twist = sp.diags(1 - xi) @ pick(r2, k) + sp.diags(xi) @ pick(r2, k + 1)
        x_line = (1 - xi) * xyz[k, 0] + xi * xyz[k + 1, 0]
        is_heave = (kinds == "heave").astype(float)
        return (sp.diags(is_heave) @ (heave - sp.diags(xb - x_line) @ twist)
                + sp.diags(1 - is_heave) @ twist).tocsr()

    # -- mode characterisation ------------------------------------------------------------
    def tip_quantities(self, phi) -> dict:
        """Leading-edge heave (m) and pitch (rad) at the outermost reference grid."""
        grids, xyz = self.reference_line()
        tip = [grids[-1]]
        w, r2 = self.grid_dofs(tip, 3), self.grid_dofs(tip, 5)
        arm = self.leading_edge_x - xyz[-1, 0]
        return {"tip_le_bending": np.asarray((w - arm * r2) @ phi).ravel(),
                "tip_torsion": np.asarray(r2 @ phi).ravel()}

    def describe_modes(self, phi, theta=None) -> list[str]:
        """Names from the strain energy by stiffness kind: "1st bending", "2nd torsion
        (coupled)", "1st axial", "1st spring"."""
        structure = self.structure()
        theta = structure.pack() if theta is None else np.asarray(theta, float)
        named = structure.unpack(theta)
        kinds = self._cache["kinds"]
        phi = np.atleast_2d(np.asarray(phi).T).T
        energy = {}
        for term, kind in zip(structure.stiffness_terms, kinds):
            e = float(term.coefficient(named)) * np.einsum("im,im->m", phi, term.matrix @ phi)
            energy[kind] = energy.get(kind, 0.0) + e
        names_ = list(energy)
        table = np.array([energy[k] for k in names_])             # (kinds, m)
        total = table.sum(axis=0)
        counts, names = {}, []
        for j in range(phi.shape[1]):
            i = int(np.argmax(table[:, j]))
            family, frac = names_[i], table[i, j] / total[j] if total[j] else 1.0
            counts[family] = counts.get(family, 0) + 1
            n = counts[family]
            suffix = {1: "st", 2: "nd", 3: "rd"}.get(n if n < 20 else n % 10, "th")
            names.append(f"{n}{suffix} {family}" + (" (coupled)" if frac < 0.8 else ""))
        return names


# -- our beam as a NASTRAN spec ----------------------------------------------------------

def beam_to_spec(beam) -> NastranSpec:
    """The :class:`~casflutter.structure.beam.BeamModel` as an equivalent NASTRAN spec.

    Grids along y at the elastic axis (x = x_ea aft of the leading edge at x = 0), z up;
    one CBEAM per element with v = z, so plane 1 is the heave plane: I1 = EI/E, J = GJ/G
    (MAT1 E = 70 GPa, G = 27 GPa, rho = 0: all mass is PBEAM NSM with its CG offset
    (0, x_cg - x_ea) and NSI = I_alpha - m d^2), COUPMASS 1; SPC 126 everywhere (the beam
    has no axial, chordwise or in-plane motion) and 123456 at the root. A store becomes a
    CONM2 (offsets, pitch and roll inertia about its CG), springs CELAS2 (on nodes only).
    The model's factors (E_factor, ...) are applied to the written values.
    """
    from casflutter.io.nastran import Bar, Conm2, Material, Section, Spring

    y = beam.nodes
    x_ea = beam.x_elastic_axis
    grids = np.arange(1, y.size + 1)
    xyz = np.column_stack([np.full(y.size, x_ea), y, np.zeros(y.size)])
    E, G = 7.0e10, 2.7e10
    m = beam.density_factor * beam.mass_per_length
    d = (beam.centre_of_gravity - beam.elastic_axis) * beam.chord
    i_alpha = beam.density_factor * beam.I_alpha
    # the in-plane bending and axial stiffness do not matter (SPC'd); keep them finite
    sec = Section(pid=1, card="PBEAM", mid=1, A=1.0, I1=beam.E_factor * beam.EI / E,
                  I2=beam.E_factor * beam.EI / E, J=beam.G_factor * beam.GJ / G, nsm=m,
                  nsm_offset=(0.0, d), nsi=i_alpha - m * d * d)
    bars = tuple(Bar(eid=i + 1, card="CBEAM", pid=1, ga=int(grids[i]), gb=int(grids[i + 1]),
                     v=(0.0, 0.0, 1.0)) for i in range(beam.elements))
    masses = ()
    if beam.store is not None:
        st = beam.store
        node = int(np.argmin(abs(y - st.y)))
        if abs(y[node] - st.y) > 1e-9 * beam.semispan:
            raise CaseError(f"store.y: {st.y:g} m is not a beam node: the BDF export needs "
                            f"the store on a node")
        masses = (Conm2(eid=1001, grid=int(grids[node]), mass=st.mass,
                        offset=(st.x - x_ea, 0.0, st.z),
                        inertia=(st.roll_inertia, 0.0, st.pitch_inertia, 0.0, 0.0, 0.0)),)
    springs = []
    comp = {"heave": 3, "slope": 4, "twist": 5}
    for i, s in enumerate(beam.springs):
        node = int(np.argmin(abs(y - s.y)))
        if abs(y[node] - s.y) > 1e-9 * beam.semispan:
            raise CaseError(f"springs.{s.name}.y: {s.y:g} m is not a beam node: the BDF "
                            f"export needs springs on nodes")
        springs.append(Spring(eid=2001 + i, card="CELAS2", k=s.stiffness,
                              g1=int(grids[node]), c1=comp[s.dof]))
    spc = {int(g): "126" for g in grids}
    spc[int(grids[0])] = "123456"
    return NastranSpec(grids=grids, xyz=xyz, bars=bars, sections={1: sec},
                       materials={1: Material(1, E, G, 0.0)}, masses=masses,
                       springs=tuple(springs), spc=spc, coupled_mass=True,
                       title="casflutter beam")


def plate_to_spec(plate) -> NastranSpec:
    """The :class:`~casflutter.structure.plate.PlateModel` as an equivalent NASTRAN spec.

    Grids 1..n at the plate nodes (z = 0) then the extra points; per region r (0-based) a
    PSHELL r+1 with MID1 = MID2 = MID3 = r+1 (MAT1 when isotropic, else MAT8 with the
    element THETA = the material angle less the element x axis angle), 12I/T^3 = 1,
    TS/T = 5/6; CQUAD4 per quad, CTRIA3 per collapsed quad; lumped masses as CONM2,
    rigid links as RBE2 123456, springs as one CELAS2 per component, clamped nodes and the
    centre-plane conditions as SPC1. Read back it gives the plate's K and M to the 10
    written digits (drilling penalty 1 G12: NASTRAN has no field for another one).
    """
    from casflutter.io.nastran import Conm2, Mat8, Material, Rbe2, Shell, ShellProperty, Spring
    from casflutter.structure.plate import SYMMETRY_CONDITIONS
    from casflutter.structure.shell import SHEAR_CORRECTION

    if plate.drilling != 1.0:
        raise CaseError(f"structure.drilling: {plate.drilling:g} cannot be written to a BDF "
                        f"(the reader uses 1 G12)")
    xyz = plate.node_xyz()
    grids = np.arange(1, len(xyz) + 1)
    gid = lambda at: int(grids[plate.node_of(at)])
    materials, props = {}, {}
    for k, r in enumerate(plate.regions):
        m = r.material
        iso = (m.E2 == m.E1 and np.allclose([m.G12, m.G13, m.G23],
                                            m.E1 / (2 * (1 + m.nu12)), rtol=1e-14))
        materials[k + 1] = (Material(k + 1, m.E1, m.E1 / (2 * (1 + m.nu12)), m.density,
                                     nu=m.nu12) if iso else
                            Mat8(k + 1, m.E1, m.E2, m.nu12, m.G12, m.G13, m.G23, m.density))
        props[k + 1] = ShellProperty(k + 1, k + 1, k + 1, k + 1, t=r.thickness,
                                     bending_ratio=1.0, shear_ratio=SHEAR_CORRECTION)
    el = plate.mesh.elements
    P = plate.mesh.nodes[el]                                  # (e, 4, 2)
    tri = el[:, 2] == el[:, 3]
    unit = lambda a: a / np.linalg.norm(a, axis=1)[:, None]
    x_axis = np.where(tri[:, None], P[:, 1] - P[:, 0],
                      unit(P[:, 2] - P[:, 0]) - unit(P[:, 3] - P[:, 1]))
    element_angle = np.degrees(np.arctan2(x_axis[:, 1], x_axis[:, 0]))
    shells = []
    for e in range(len(el)):
        reg = int(plate.mesh.region[e])
        theta = 0.0 if isinstance(materials[reg + 1], Material) else \
            plate.regions[reg].material.angle_deg - float(element_angle[e])
        nodes = tuple(int(grids[n]) for n in (el[e, :3] if tri[e] else el[e]))
        shells.append(Shell(e + 1, "CTRIA3" if tri[e] else "CQUAD4", reg + 1, nodes, theta))
    masses = tuple(Conm2(eid=1001 + i, grid=gid(m.at), mass=m.mass, offset=tuple(m.offset),
                         # CONM2 I21, I31, I32 are minus the tensor's products
                         inertia=tuple(np.asarray(m.inertia, float)[[0, 1, 1, 2, 2, 2],
                                                                    [0, 0, 1, 0, 1, 2]]
                                       * [1, -1, 1, -1, -1, 1]))
                   for i, m in enumerate(plate.masses))
    rbe2 = tuple(Rbe2(eid=3001 + i, gn=gid(k.independent), cm="123456",
                      gm=tuple(gid(d) for d in k.dependents)) for i, k in enumerate(plate.links))
    springs = []
    for s in plate.springs:
        for c, k in enumerate(s.stiffness):
            if k:
                springs.append(Spring(eid=2001 + len(springs), card="CELAS2", k=float(k),
                                      g1=gid(s.a), c1=c + 1,
                                      g2=0 if s.b is None else gid(s.b),
                                      c2=0 if s.b is None else c + 1))
    spc = {}
    for node in plate.clamped:
        spc[int(grids[node])] = "123456"
    plane = np.flatnonzero(np.abs(plate.mesh.nodes[:, 1]) <= 1e-9 * max(
        1.0, float(np.ptp(plate.mesh.nodes[:, 1]))))
    comps = "".join(str(c + 1) for c in SYMMETRY_CONDITIONS[plate.symmetry])
    for node in plane if comps else ():
        g = int(grids[node])
        spc[g] = "".join(sorted(set(spc.get(g, "")) | set(comps)))
    return NastranSpec(grids=grids, xyz=xyz, materials=materials, masses=masses,
                       springs=tuple(springs), rbe2=rbe2, spc=spc, shells=tuple(shells),
                       shell_properties=props, title="casflutter plate")
