"""NASTRAN bulk data in and out as plain data (no assembly here: see structure/frame.py).

:func:`read_bdf` reads a BDF through pyNastran (optional extra ``casflutter[nastran]``) into
a :class:`NastranSpec` of plain numbers: grids in basic coordinates, bar/beam elements with
their orientation vectors, the section properties of PBAR, PBEAM (constant section) and
PBARL/PBEAML (shapes ROD, TUBE, BAR, BOX), MAT1, MAT8, CONM2, CELAS1/CELAS2 (PELAS), CBUSH
(PBUSH K1..K6), RBE2, the SPC set, shell elements (CQUAD4/CTRIA3 with PSHELL: MID1
membrane, MID2 bending, MID3 transverse shear, T, 12I/T^3, TS/T, NSM; element THETA) and
the PARAMs COUPMASS and WTMASS. :func:`write_bdf` writes such a
spec as large-field bulk data (10 significant digits), without pyNastran.
:func:`read_op2_modes` reads real eigenvectors from an OP2 file (pyNastran);
:func:`read_punch_modes` reads eigenvectors from a SORT1 punch (.pch) file with our own
parser (pyNastran 1.4 reads punch *bulk data* but has no reader for punched *results*),
taking the grid positions from a BDF (pyNastran); :func:`write_punch_modes` writes one.

Cards or options the assembly cannot represent (bar offsets, pin flags, tapered beams,
displacement coordinate systems, non-zero enforced SPC values, ...) are refused here with a
one-line CaseError naming the card, never silently dropped.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from math import pi
from pathlib import Path

import numpy as np

from casflutter.errors import CaseError

__all__ = ["Section", "Material", "Mat8", "ShellProperty", "Bar", "Conm2", "Spring", "Bush", "Rbe2", "Shell",
           "NastranSpec", "section_properties", "read_bdf", "write_bdf", "read_op2_modes",
           "read_punch", "read_punch_modes", "write_punch_modes", "read_grid_positions",
           "PBARL_SHAPES"]

#: PBARL/PBEAML shapes with section formulas here (DIMi as in the NASTRAN manuals)
PBARL_SHAPES = ("ROD", "TUBE", "BAR", "BOX")
#: shear area factors NASTRAN applies to PBARL/PBEAML shapes, where measured: ROD 0.9
#: reproduces the beam_modes f06 bending frequencies to 6 digits (docs/validation.md);
#: shapes not listed get no shear flexibility (Euler-Bernoulli)
PBARL_SHEAR = {"ROD": 0.9}


@dataclass(frozen=True)
class Section:
    """A bar/beam property: ``card`` (PBAR, PBEAM, PBARL, PBEAML), material ``mid``.

    ``A`` (area), ``I1``, ``I2`` (bending in element planes 1 and 2), ``J`` (torsion
    constant), ``nsm`` (non-structural mass per length), ``nsm_offset`` (c1, c2) of the NSM
    centre of gravity in element (y, z), ``nsi`` (NSM inertia per length about that CG);
    ``shape``/``dims`` for PBARL/PBEAML; ``shear`` = (K1, K2), the shear area factors of
    planes 1 and 2 (0: no shear flexibility).
    """

    pid: int
    card: str
    mid: int
    A: float
    I1: float
    I2: float
    J: float
    nsm: float = 0.0
    nsm_offset: tuple = (0.0, 0.0)
    nsi: float = 0.0
    shape: str = ""
    dims: tuple = ()
    shear: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class Material:
    """MAT1: Young's modulus ``E``, shear modulus ``G``, density ``rho``; Poisson's ratio
    ``nu`` (None: E/(2G) - 1, NASTRAN's rule when NU is blank)."""

    mid: int
    E: float
    G: float
    rho: float
    nu: float | None = None

    @property
    def poisson(self) -> float:
        return self.E / (2.0 * self.G) - 1.0 if self.nu is None else self.nu


@dataclass(frozen=True)
class Mat8:
    """MAT8 (orthotropic shell material, material axes 1, 2): moduli ``E1``, ``E2``,
    ``G12``, transverse shear moduli ``G1Z``, ``G2Z`` (0: NASTRAN's blank = G12 here),
    Poisson's ratio ``nu12``, density ``rho``."""

    mid: int
    E1: float
    E2: float
    nu12: float
    G12: float
    G1Z: float
    G2Z: float
    rho: float


@dataclass(frozen=True)
class ShellProperty:
    """PSHELL ``pid``: materials ``mid1`` (membrane), ``mid2`` (bending), ``mid3``
    (transverse shear; 0: NASTRAN leaves the plate rigid in shear), thickness ``t``,
    ``bending_ratio`` 12I/T^3, ``shear_ratio`` TS/T, ``nsm`` (mass per area)."""

    pid: int
    mid1: int
    mid2: int
    mid3: int
    t: float
    bending_ratio: float = 1.0
    shear_ratio: float = 0.833333
    nsm: float = 0.0


@dataclass(frozen=True)
class Bar:
    """CBAR/CBEAM ``eid`` between grids ``ga``, ``gb``; ``v`` orientation vector (basic)."""

    eid: int
    card: str
    pid: int
    ga: int
    gb: int
    v: tuple


@dataclass(frozen=True)
class Conm2:
    """CONM2 ``eid`` on grid ``grid``: ``mass``, CG ``offset`` from the grid (basic) and
    the inertia (I11, I21, I22, I31, I32, I33) about the CG (basic axes)."""

    eid: int
    grid: int
    mass: float
    offset: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Spring:
    """CELAS1/CELAS2 ``eid``: stiffness ``k`` between (g1, c1) and (g2, c2); g2 = 0 is
    ground. Components 1-6 in basic axes (T1, T2, T3, R1, R2, R3)."""

    eid: int
    card: str
    k: float
    g1: int
    c1: int
    g2: int = 0
    c2: int = 0
    pid: int = 0


@dataclass(frozen=True)
class Bush:
    """CBUSH ``eid`` between coincident grids ``ga``, ``gb`` (gb = 0: ground) with
    stiffnesses K1..K6 along the basic axes (PBUSH ``pid``)."""

    eid: int
    pid: int
    ga: int
    gb: int
    k: tuple


@dataclass(frozen=True)
class Rbe2:
    """RBE2 ``eid``: the components ``cm`` (e.g. "123456") of the dependent grids
    ``gm`` follow the independent grid ``gn`` rigidly."""

    eid: int
    gn: int
    cm: str
    gm: tuple


@dataclass(frozen=True)
class Shell:
    """CQUAD4/CTRIA3 ``eid`` with property ``pid`` on ``grids`` (3 or 4, NASTRAN order);
    ``theta`` the material angle (deg) from the element x axis (THETA field)."""

    eid: int
    card: str
    pid: int
    grids: tuple
    theta: float = 0.0


@dataclass(frozen=True)
class NastranSpec:
    """A NASTRAN structural model as plain data (lengths, masses in the file's units).

    ``grids`` (n,) IDs and ``xyz`` (n, 3) basic positions; ``spc`` maps grid ID -> the
    constrained components ("123456" style); ``coupled_mass`` is PARAM COUPMASS > 0;
    ``wtmass`` is PARAM WTMASS (multiplies every mass).
    """

    grids: np.ndarray
    xyz: np.ndarray
    bars: tuple = ()
    sections: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    masses: tuple = ()
    springs: tuple = ()
    bushes: tuple = ()
    rbe2: tuple = ()
    spc: dict = field(default_factory=dict)
    shells: tuple = ()
    shell_properties: dict = field(default_factory=dict)
    coupled_mass: bool = False
    wtmass: float = 1.0
    title: str = ""

    def summary(self) -> str:
        counts = {"GRID": len(self.grids), "CBAR/CBEAM": len(self.bars),
                  "CONM2": len(self.masses), "CELAS": len(self.springs),
                  "CBUSH": len(self.bushes), "RBE2": len(self.rbe2),
                  "shells": len(self.shells)}
        return ", ".join(f"{k} {v}" for k, v in counts.items() if v)


def section_properties(shape: str, dims) -> tuple[float, float, float, float]:
    """(A, I1, I2, J) of a PBARL/PBEAML section.

    ROD: DIM1 = radius. TUBE: DIM1 = outer, DIM2 = inner radius. BAR: DIM1 = width along
    element z, DIM2 = height along element y; J by Roark's approximation for a solid
    rectangle a >= b, J = a b^3 (1/3 - 0.21 (b/a) (1 - b^4 / (12 a^4))). BOX: DIM1 = width,
    DIM2 = height, DIM3 = top/bottom wall, DIM4 = side wall thickness; J by Bredt's
    thin-wall formula on the wall mid-lines, 4 A_m^2 / (contour integral of ds/t).
    """
    d = [float(x) for x in dims]
    if shape == "ROD":
        r, = d[:1]
        return pi * r**2, pi * r**4 / 4, pi * r**4 / 4, pi * r**4 / 2
    if shape == "TUBE":
        ro, ri = d[:2]
        i = pi * (ro**4 - ri**4) / 4
        return pi * (ro**2 - ri**2), i, i, 2 * i
    if shape == "BAR":
        b, h = d[:2]
        a, c = max(b, h), min(b, h)
        j = a * c**3 * (1 / 3 - 0.21 * (c / a) * (1 - c**4 / (12 * a**4)))
        return b * h, b * h**3 / 12, h * b**3 / 12, j
    if shape == "BOX":
        b, h, t1, t2 = d[:4]
        bi, hi = b - 2 * t2, h - 2 * t1
        if bi <= 0 or hi <= 0:
            raise ValueError(f"BOX walls thicker than the section: {dims}")
        area_mid = (b - t2) * (h - t1)
        contour = 2 * (b - t2) / t1 + 2 * (h - t1) / t2
        return (b * h - bi * hi, (b * h**3 - bi * hi**3) / 12, (h * b**3 - hi * bi**3) / 12,
                4 * area_mid**2 / contour)
    raise ValueError(f"section shape {shape!r} is not supported ({', '.join(PBARL_SHAPES)})")


# ---------------------------------------------------------------------------------------
# reading (pyNastran)
# ---------------------------------------------------------------------------------------

def _pynastran(what: str):
    try:
        from pyNastran.bdf.bdf import read_bdf as _read
        from pyNastran.op2.op2 import read_op2 as _read_op2
    except ImportError:
        raise CaseError(f"{what} needs pyNastran (pip install 'casflutter[nastran]')") from None
    return _read, _read_op2


def _refuse(card, ident, problem):
    raise CaseError(f"{card} {ident}: {problem}")


def _is_zero(v) -> bool:
    return v is None or np.allclose(np.asarray(v, dtype=float), 0.0)


def _components(c) -> str:
    return "".join(sorted(str(int(c)) if not isinstance(c, str) else c.strip()))


def _spc_set(model, spc_id):
    """grid -> constrained components of SPC set ``spc_id`` (SPCADD resolved)."""
    if spc_id is None:
        ids = set(model.spcs) | set(model.spcadds)
        if not ids:
            return {}
        cc = model.case_control_deck
        for sub in (cc.subcases.values() if cc is not None else ()):
            value = sub.params.get("SPC")
            if value is not None:
                spc_id = int(value[0])
                break
        if spc_id is None:
            if len(ids) > 1:
                raise CaseError(f"the BDF has several SPC sets {sorted(ids)} and no SPC = in "
                                f"case control: choose one with structure.spc")
            spc_id = ids.pop()
    out: dict[int, set] = {}

    def add(sid):
        if sid in model.spcadds:
            for card in model.spcadds[sid]:
                for s in card.sets:
                    add(int(s))
            return
        if sid not in model.spcs:
            raise CaseError(f"SPC set {sid} is not in the BDF")
        for card in model.spcs[sid]:
            if card.type == "SPC1":
                for g in card.nodes:
                    out.setdefault(int(g), set()).update(_components(card.components))
            elif card.type == "SPC":
                for g, c, value in zip(card.nodes, card.components, card.enforced):
                    if value not in (None, 0.0):
                        _refuse("SPC", sid, f"enforced displacement {value} on grid {g} "
                                            f"(only zero SPCs are supported)")
                    out.setdefault(int(g), set()).update(_components(c))
            else:
                _refuse(card.type, sid, "is not supported in an SPC set (SPC, SPC1, SPCADD)")

    add(int(spc_id))
    return {g: "".join(sorted(c)) for g, c in out.items()}


def _orientation(elem, xyz_of):
    """Orientation vector v (basic) of a CBAR/CBEAM/CBUSH from its X or G0 field."""
    if elem.g0 is not None:
        return tuple(xyz_of(int(elem.g0)) - xyz_of(int(elem.nodes[0])))
    if elem.x is None:
        return None
    return tuple(float(x) for x in elem.x)


def read_bdf(path, *, spc=None) -> NastranSpec:
    """Read a BDF into a :class:`NastranSpec` (pyNastran parses; this maps the cards).

    ``spc`` is the SPC set ID (default: case control's SPC =, or the only set).
    Raises CaseError for missing files, pyNastran errors and unsupported cards.
    """
    read, _ = _pynastran("reading a BDF")
    path = Path(path)
    if not path.is_file():
        raise CaseError(f"{path}: no such BDF file")
    try:
        model = read(str(path), xref=True, debug=None, punch=path.suffix.lower() in
                     (".blk", ".pch", ".bulk"))
    except Exception as exc:  # pyNastran raises many kinds; report one line
        raise CaseError(f"{path}: pyNastran could not read it: "
                        f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}") from None
    for nid, node in model.nodes.items():
        if node.cd not in (0, None):
            _refuse("GRID", nid, f"displacement coordinate system CD={node.cd} is not "
                                 f"supported (CD must be 0: basic)")
    grids = np.array(sorted(model.nodes), dtype=int)
    xyz = (np.array([model.nodes[g].get_position() for g in grids], dtype=float)
           if grids.size else np.zeros((0, 3)))
    row = {int(g): i for i, g in enumerate(grids)}
    xyz_of = lambda g: xyz[row[g]]

    # permanent SPCs on GRID cards join the SPC set
    constraints = _spc_set(model, spc)
    for nid, node in model.nodes.items():
        if node.ps:
            constraints[nid] = "".join(sorted(set(constraints.get(nid, "")) |
                                              set(_components(node.ps))))

    materials, sections, shell_props = {}, {}, {}
    for mid, mat in model.materials.items():
        if mat.type == "MAT1":
            materials[mid] = Material(mid, float(mat.e), float(mat.g), float(mat.rho or 0.0),
                                      nu=None if mat.nu is None else float(mat.nu))
        elif mat.type == "MAT8":
            g12 = float(mat.g12 or 0.0)
            materials[mid] = Mat8(mid, float(mat.e11), float(mat.e22), float(mat.nu12 or 0.0),
                                  g12, float(mat.g1z or g12), float(mat.g2z or g12),
                                  float(mat.rho or 0.0))
    bars, shells, springs, bushes = [], [], [], []
    used_pids = set()
    for eid, e in sorted(model.elements.items()):
        if e.type in ("CBAR", "CBEAM"):
            if e.type == "CBAR" and e.offt not in (None, "GGG"):
                _refuse(e.type, eid, f"OFFT={e.offt} is not supported (GGG only)")
            if not (_is_zero(e.wa) and _is_zero(e.wb)):
                _refuse(e.type, eid, "offsets WA/WB are not supported")
            if e.pa or e.pb:
                _refuse(e.type, eid, "pin flags PA/PB are not supported")
            v = _orientation(e, xyz_of)
            if v is None:
                _refuse(e.type, eid, "has no orientation vector (X or G0)")
            bars.append(Bar(eid, e.type, int(e.pid), int(e.nodes[0]), int(e.nodes[1]), v))
            used_pids.add(int(e.pid))
        elif e.type in ("CQUAD4", "CTRIA3"):
            if isinstance(e.theta_mcid, int):
                _refuse(e.type, eid, f"MCID={e.theta_mcid}: a material coordinate system is "
                                     f"not supported (give THETA in degrees)")
            if not _is_zero(e.zoffset):
                _refuse(e.type, eid, "ZOFFS offsets are not supported")
            thick = [t for t in (e.T1, e.T2, e.T3, getattr(e, "T4", None)) if t is not None]
            if thick or e.tflag not in (0, None):
                _refuse(e.type, eid, "corner thicknesses T1..T4 / TFLAG are not supported "
                                     "(the PSHELL T is used)")
            shells.append(Shell(eid, e.type, int(e.pid), tuple(int(g) for g in e.nodes),
                                theta=float(e.theta_mcid or 0.0)))
            used_pids.add(int(e.pid))
        elif e.type in ("CELAS1", "CELAS2"):
            k = float(e.k) if e.type == "CELAS2" else float(model.properties[e.pid].k)
            g = [int(n) if n else 0 for n in e.nodes]
            c = [int(x) if x else 0 for x in (e.c1, e.c2)]
            springs.append(Spring(eid, e.type, k, g[0], c[0], g[1], c[1],
                                  pid=int(e.pid) if e.type == "CELAS1" else 0))
        elif e.type == "CBUSH":
            ga, gb = int(e.nodes[0]), int(e.nodes[1]) if e.nodes[1] else 0
            if gb and not np.allclose(xyz_of(ga), xyz_of(gb)):
                _refuse("CBUSH", eid, "GA and GB must coincide (or GB blank: grounded)")
            if e.cid not in (None, 0):
                _refuse("CBUSH", eid, f"CID={e.cid}: only the basic system is supported")
            prop = model.properties[e.pid]
            k = tuple(float(x or 0.0) for x in (list(prop.Ki) + [0.0] * 6)[:6])
            bushes.append(Bush(eid, int(e.pid), ga, gb, k))
        elif e.type in ("CROD", "CONROD", "CTUBE"):
            _refuse(e.type, eid, "rod elements are not supported (use CBAR/CBEAM)")
        else:
            _refuse(e.type, eid, "element type is not supported")

    for pid in sorted(used_pids):
        p = model.properties[pid]
        if p.type in ("PBAR", "PBEAM", "PBARL", "PBEAML", "PSHELL"):
            if p.type == "PSHELL":
                shell_props[pid] = _shell_property(pid, p, materials)
            else:
                sections[pid] = _section(pid, p)
        else:
            _refuse(p.type, pid, "property type is not supported")
    for sec in sections.values():
        if not isinstance(materials.get(sec.mid), Material):
            _refuse(sec.card, sec.pid, f"material {sec.mid} is not a MAT1")

    masses = []
    for eid, m in sorted(model.masses.items()):
        if m.type != "CONM2":
            _refuse(m.type, eid, "mass element is not supported (CONM2 only)")
        offset = np.asarray(m.X, dtype=float)
        if m.cid == -1:       # X is the CG position in basic
            offset = offset - xyz_of(int(m.nid))
        elif m.cid not in (0, None):
            _refuse("CONM2", eid, f"CID={m.cid}: only CID 0 or -1 are supported")
        masses.append(Conm2(eid, int(m.nid), float(m.mass), tuple(offset),
                            tuple(float(x) for x in m.I)))
    rbe2 = []
    for eid, r in sorted(model.rigid_elements.items()):
        if r.type != "RBE2":
            _refuse(r.type, eid, "rigid element is not supported (RBE2 only)")
        if getattr(r, "alpha", 0.0):
            _refuse("RBE2", eid, "thermal expansion ALPHA is not supported")
        rbe2.append(Rbe2(eid, int(r.gn), _components(r.cm), tuple(int(g) for g in r.Gmi)))

    params = {k: v.values[0] for k, v in model.params.items()}
    coupled = float(params.get("COUPMASS", -1) or -1) > 0
    wtmass = float(params.get("WTMASS", 1.0) or 1.0)
    title = ""
    if model.case_control_deck is not None:
        title = str(model.case_control_deck.subcases[0].params.get("TITLE", [""])[0])
    return NastranSpec(grids=grids, xyz=xyz, bars=tuple(bars), sections=sections,
                       materials=materials, masses=tuple(masses), springs=tuple(springs),
                       bushes=tuple(bushes), rbe2=tuple(rbe2), spc=constraints,
                       shells=tuple(shells), shell_properties=shell_props,
                       coupled_mass=coupled, wtmass=wtmass, title=title)


def _shell_property(pid, p, materials) -> ShellProperty:
    """A PSHELL as a ShellProperty; refuses what the flat MITC4 shell cannot represent."""
    mids = [int(m or 0) for m in (p.mid1, p.mid2, p.mid3)]
    if p.mid4:
        _refuse("PSHELL", pid, "MID4 (membrane-bending coupling) is not supported")
    if not mids[1]:
        _refuse("PSHELL", pid, "MID2 is blank (membrane only): the shell element needs "
                               "bending stiffness")
    if not mids[0]:
        _refuse("PSHELL", pid, "MID1 is blank (bending only) is not supported")
    if not p.t or p.t <= 0:
        _refuse("PSHELL", pid, f"thickness T={p.t} must be positive")
    for m in mids:
        if m and not isinstance(materials.get(m), (Material, Mat8)):
            _refuse("PSHELL", pid, f"material {m} is not a MAT1 or MAT8")
    z1, z2 = (float(z) if z is not None else None for z in (p.z1, p.z2))
    if z1 is not None and z2 is not None and not np.isclose(z1, -z2):
        _refuse("PSHELL", pid, "unsymmetric fibre distances Z1/Z2 are not supported")
    return ShellProperty(pid, *mids, t=float(p.t), bending_ratio=float(p.twelveIt3 or 1.0),
                         shear_ratio=float(p.tst or 0.833333), nsm=float(p.nsm or 0.0))


def _section(pid, p) -> Section:
    nsm = lambda v: float(np.atleast_1d(v)[0] or 0.0) if v is not None else 0.0
    if p.type == "PBAR":
        if p.i12:
            _refuse("PBAR", pid, "a product of inertia I12 is not supported")
        return Section(pid, "PBAR", int(p.mid), float(p.A), float(p.i1), float(p.i2),
                       float(p.j), nsm=float(p.nsm or 0.0),
                       shear=(float(p.k1 or 0.0), float(p.k2 or 0.0)))
    if p.type == "PBEAM":
        arrays = [np.atleast_1d(np.asarray(getattr(p, n), dtype=float))
                  for n in ("A", "i1", "i2", "j", "nsm")]
        if any(not np.allclose(a, a[0]) for a in arrays):
            _refuse("PBEAM", pid, "tapered sections are not supported (constant A, I, J, NSM)")
        if not (_is_zero(p.i12) and _is_zero(p.n1a) and _is_zero(p.n2a)):
            _refuse("PBEAM", pid, "I12 and neutral-axis offsets N1/N2 are not supported")
        m1, m2 = (float(np.atleast_1d(x)[0] or 0.0) for x in (p.m1a, p.m2a))
        return Section(pid, "PBEAM", int(p.mid), *(float(a[0]) for a in arrays[:4]),
                       nsm=float(arrays[4][0]), nsm_offset=(m1, m2),
                       nsi=float(np.atleast_1d(p.nsia)[0] or 0.0),
                       shear=(float(p.k1 or 0.0), float(p.k2 or 0.0)))
    shape = p.beam_type
    dims = np.atleast_2d(np.asarray(p.dim, dtype=float))
    if not np.allclose(dims, dims[0]):
        _refuse(p.type, pid, "tapered sections are not supported")
    try:
        A, I1, I2, J = section_properties(shape, dims[0])
    except ValueError as exc:
        _refuse(p.type, pid, str(exc))
    k = PBARL_SHEAR.get(shape, 0.0)
    return Section(pid, p.type, int(p.mid), A, I1, I2, J, nsm=nsm(p.nsm), shape=shape,
                   dims=tuple(float(x) for x in dims[0]), shear=(k, k))


def read_op2_modes(path):
    """Real eigenvectors of an OP2 file with its geometry: ``(frequency_hz (m,),
    generalised_mass (m,), points (p, 3) basic, shapes (m, p, 6))``, the grid components
    T1..R3 as written (OUGCORD GLOBAL gives basic axes)."""
    try:
        from pyNastran.op2.op2_geom import read_op2_geom
    except ImportError:
        raise CaseError("reading an OP2 file needs pyNastran "
                        "(pip install 'casflutter[nastran]')") from None
    try:
        op2 = read_op2_geom(str(path), debug=None, build_dataframe=False)
    except Exception as exc:
        raise CaseError(f"{path}: pyNastran could not read it: "
                        f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}") from None
    if not op2.eigenvectors:
        raise CaseError(f"{path}: has no real eigenvectors (SOL 103 with DISP output)")
    vec = next(iter(op2.eigenvectors.values()))
    keep = vec.node_gridtype[:, 1] == 1            # grid points, not scalar points
    grids = vec.node_gridtype[keep, 0].astype(int)
    missing = [int(g) for g in grids if g not in op2.nodes]
    if missing:
        raise CaseError(f"{path}: has no geometry for grids {missing[:5]} (write it with "
                        f"PARAM POST -1 or give the data as CSV/NPZ)")
    points = np.array([op2.nodes[g].get_position() for g in grids], dtype=float)
    shapes = np.asarray(vec.data, dtype=float)[:, keep, :6].real
    freq = np.asarray(vec.mode_cycles, dtype=float)
    mass = np.ones_like(freq)
    if op2.eigenvalues:
        table = next(iter(op2.eigenvalues.values()))
        m = shapes.shape[0]
        freq = np.asarray(table.cycles, dtype=float)[:m]
        mass = np.asarray(table.generalized_mass, dtype=float)[:m]
    return freq, mass, points, shapes


# -- punch (.pch) eigenvectors ------------------------------------------------------------

_PUNCH_EIGENVALUE = re.compile(
    r"^\$EIGENVALUE\s*=\s*(?:\(\s*(?P<re>\S+?)\s*,\s*(?P<im>\S+?)\s*\)|(?P<real>\S+))"
    r"\s+MODE\s*=\s*(?P<mode>\d+)")


def read_punch(path):
    """The eigenvector blocks of a SORT1 punch file, as written by NASTRAN.

    Each block: ``$EIGENVECTOR``, ``$REAL OUTPUT`` or ``$REAL-IMAGINARY OUTPUT``,
    ``$EIGENVALUE = lambda MODE = n`` (real: lambda = omega^2; complex: (a, omega)), then
    per grid ``ID G T1 T2 T3`` with ``-CONT-`` lines R1 R2 R3 (and, complex, the imaginary
    T and R lines); scalar points (``S``) and other result blocks are skipped. Columns
    73-80 (the line counter) are ignored. Returns ``(modes (m,), eigenvalues (m,) complex
    for complex blocks else real, grids (p,), shapes (m, p, 6) complex or real)``.
    """
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise CaseError(f"{path}: cannot read: {exc}") from None
    blocks, name, kind, current, record = [], None, None, None, None

    def close_record():
        if record is not None and current is not None and record[1] == "G":
            current["rows"].append((record[0], record[2]))

    for number, raw in enumerate(lines, 1):
        line = raw[:72].rstrip()
        if not line.strip():
            continue
        if line.startswith("$"):
            close_record()
            record = None
            text = line[1:].strip()
            m = _PUNCH_EIGENVALUE.match(line)
            if m:
                if name != "EIGENVECTOR":
                    current = None
                    continue
                if m.group("real") is not None:
                    value = float(m.group("real"))
                else:
                    value = complex(float(m.group("re")), float(m.group("im")))
                current = {"mode": int(m.group("mode")), "value": value, "kind": kind,
                           "rows": []}
                blocks.append(current)
            elif text.endswith("OUTPUT"):
                kind = text
            elif "=" not in text:
                name, current = text.split()[0] if text else "", None
            continue
        if current is None:
            continue
        parts = line.split()
        try:
            if parts[0] == "-CONT-":
                if record is None:
                    raise ValueError("-CONT- without a grid line")
                record[2].extend(float(x) for x in parts[1:])
            else:
                close_record()
                record = (int(parts[0]), parts[1], [float(x) for x in parts[2:]])
        except (ValueError, IndexError):
            raise CaseError(f"{path}: line {number}: cannot read {line.strip()[:40]!r} as "
                            f"a punch eigenvector line") from None
    close_record()
    if not blocks:
        raise CaseError(f"{path}: has no $EIGENVECTOR blocks (punch eigenvectors: "
                        f"SOL 103 with DISP(PUNCH))")
    kinds = {b["kind"] for b in blocks}
    if kinds - {"REAL OUTPUT", "REAL-IMAGINARY OUTPUT"}:
        raise CaseError(f"{path}: {sorted(kinds - {'REAL OUTPUT', 'REAL-IMAGINARY OUTPUT'})[0]}"
                        f" is not supported (REAL or REAL-IMAGINARY output)")
    complex_ = kinds == {"REAL-IMAGINARY OUTPUT"}
    if len(kinds) > 1:
        raise CaseError(f"{path}: mixes real and complex eigenvector blocks")
    width = 12 if complex_ else 6
    grids = [g for g, _ in blocks[0]["rows"]]
    shapes = []
    for b in blocks:
        if [g for g, _ in b["rows"]] != grids:
            raise CaseError(f"{path}: mode {b['mode']} lists other grids than mode "
                            f"{blocks[0]['mode']}")
        if any(len(v) != width for _, v in b["rows"]):
            raise CaseError(f"{path}: mode {b['mode']}: a grid has not {width} values")
        a = np.array([v for _, v in b["rows"]], float).reshape(len(grids), width)
        shapes.append(a[:, :6] + 1j * a[:, 6:] if complex_ else a)
    return (np.array([b["mode"] for b in blocks]), np.array([b["value"] for b in blocks]),
            np.array(grids, int), np.array(shapes))


def read_grid_positions(path, grids) -> np.ndarray:
    """(p, 3) basic positions of ``grids`` from the GRID cards of a BDF (pyNastran)."""
    read, _ = _pynastran("reading grid positions from a BDF")
    path = Path(path)
    if not path.is_file():
        raise CaseError(f"{path}: no such BDF file")
    try:
        model = read(str(path), xref=True, debug=None)
    except Exception as exc:  # pyNastran raises many kinds; report one line
        raise CaseError(f"{path}: pyNastran could not read it: "
                        f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}") from None
    missing = [int(g) for g in grids if int(g) not in model.nodes]
    if missing:
        raise CaseError(f"{path}: has no GRID for {missing[:5]}")
    for g in grids:
        if model.nodes[int(g)].cd not in (0, None):
            _refuse("GRID", int(g), "displacement coordinate system CD is not basic: the "
                                    "punched components are not in basic axes")
    return np.array([model.nodes[int(g)].get_position() for g in grids], float)


def read_punch_modes(path, geometry):
    """Normal modes of a punch file with grid positions from the BDF ``geometry``:
    ``(frequency_hz (m,), generalised_mass (m,), points (p, 3), shapes (m, p, 6))``.

    Real blocks: f = sqrt(lambda)/(2 pi). Complex blocks are accepted when they are normal
    modes (real part of the eigenvalue and imaginary part of the vector below 1e-6 of the
    magnitudes): f = omega/(2 pi). The punch carries no generalised masses: 1 is assumed
    (EIGRL/EIGR NORM=MASS, NASTRAN's default); give CSV/NPZ data otherwise.
    """
    modes, value, grids, shapes = read_punch(path)
    if np.iscomplexobj(shapes):
        scale = np.abs(shapes).max(axis=(1, 2), keepdims=True)
        if np.any(np.abs(shapes.imag) > 1e-6 * np.maximum(scale, 1e-300)) or \
                np.any(np.abs(value.real) > 1e-6 * np.abs(value)):
            raise CaseError(f"{path}: complex modes with damping or phase (not normal modes)")
        freq, shapes = np.abs(value.imag) / (2 * pi), shapes.real
    else:
        if np.any(value < 0):
            raise CaseError(f"{path}: negative eigenvalue {value.min():g} (mode "
                            f"{int(modes[np.argmin(value)])})")
        freq = np.sqrt(value) / (2 * pi)
    return freq, np.ones_like(freq), read_grid_positions(geometry, grids), shapes


def write_punch_modes(path, frequency_hz, grids, shapes, *, title="casflutter") -> Path:
    """Write real modes as SORT1 punch eigenvector blocks (REAL OUTPUT, lambda = omega^2),
    the layout NASTRAN punches for SOL 103 DISP(PUNCH); shapes (m, p, 6) at grids (p,)."""
    out = []

    def put(text):
        out.append(f"{text:<72s}{len(out) + 1:8d}")

    for k, (f, shape) in enumerate(zip(frequency_hz, shapes)):
        for text in (f"$TITLE   = {title[:60]}", "$SUBTITLE=", "$LABEL   =", "$EIGENVECTOR",
                     "$REAL OUTPUT", f"$SUBCASE ID = {1:11d}",
                     f"$EIGENVALUE = {(2 * pi * f) ** 2:14.7E}  MODE = {k + 1:5d}"):
            put(text)
        for g, row in zip(grids, shape):
            put(f"{int(g):10d}       G{row[0]:18.6E}{row[1]:18.6E}{row[2]:18.6E}")
            put(f"-CONT-{'':12s}{row[3]:18.6E}{row[4]:18.6E}{row[5]:18.6E}")
    path = Path(path)
    path.write_text("\n".join(out) + "\n")
    return path


# ---------------------------------------------------------------------------------------
# writing (no pyNastran)
# ---------------------------------------------------------------------------------------

def _field16(value) -> str:
    if isinstance(value, str):
        return f"{value:<16s}"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):16d}"
    return f"{float(value):16.9E}"


def _card(name: str, *fields) -> list[str]:
    """Large-field card: 4 fields of 16 characters per line, '*' continuations."""
    fields = list(fields)
    lines = []
    first = True
    while fields or first:
        chunk, fields = fields[:4], fields[4:]
        head = f"{name + '*':<8s}" if first else "*       "
        lines.append(head + "".join(_field16(f) if f is not None else " " * 16
                                    for f in chunk))
        first = False
    return lines


def write_bdf(spec: NastranSpec, path, *, title: str = "casflutter export") -> Path:
    """Write a :class:`NastranSpec` as a SOL 103 BDF (large-field bulk data). Returns path."""
    out = ["$ written by casflutter (io/nastran.py)", "SOL 103", "CEND",
           f"TITLE = {title[:60]}", "METHOD = 1"]
    if spec.spc:
        out.append("SPC = 1")
    out += ["BEGIN BULK", "EIGRL          1                      20"]
    if spec.coupled_mass:
        out.append("PARAM   COUPMASS       1")
    if spec.wtmass != 1.0:
        out += _card("PARAM", "WTMASS", float(spec.wtmass))
    for g, x in zip(spec.grids, spec.xyz):
        out += _card("GRID", int(g), 0, *map(float, x))
    for m in spec.materials.values():
        if isinstance(m, Mat8):
            out += _card("MAT8", m.mid, m.E1, m.E2, m.nu12, m.G12, m.G1Z, m.G2Z, m.rho)
        else:
            out += _card("MAT1", m.mid, m.E, m.G, m.nu, m.rho)
    for p in spec.shell_properties.values():
        out += _card("PSHELL", p.pid, p.mid1, p.t, p.mid2, p.bending_ratio, p.mid3 or None,
                     p.shear_ratio, p.nsm)
    for e in spec.shells:
        out += _card(e.card, e.eid, e.pid, *e.grids, float(e.theta))
    for s in spec.sections.values():
        if s.card == "PBEAM":
            c1, c2 = s.nsm_offset
            # PBEAM: PID MID A I1 I2 I12 J NSM, C1..F2 (8 blanks), K1 K2 S1 S2 NSIA NSIB
            # CWA CWB, M1A M2A M1B M2B N1A N2A N1B N2B
            out += _card("PBEAM", s.pid, s.mid, s.A, s.I1, s.I2, 0.0, s.J, s.nsm,
                         *([None] * 8), *s.shear, None, None, s.nsi, s.nsi, None, None,
                         c1, c2, c1, c2)
        elif s.card == "PBAR":
            out += _card("PBAR", s.pid, s.mid, s.A, s.I1, s.I2, s.J, s.nsm, None,
                         *([None] * 8), *(k or None for k in s.shear))
        else:
            out += _card(s.card, s.pid, s.mid, "MSCBML0", s.shape, *([None] * 4), *s.dims,
                         s.nsm)
    for b in spec.bars:
        out += _card(b.card, b.eid, b.pid, b.ga, b.gb, *map(float, b.v))
    for m in spec.masses:
        out += _card("CONM2", m.eid, m.grid, 0, m.mass, *map(float, m.offset), None,
                     *map(float, m.inertia))
    for s in spec.springs:
        out += _card("CELAS2", s.eid, s.k, s.g1, s.c1, s.g2 or None, s.c2 or None)
    for b in spec.bushes:
        out += _card("CBUSH", b.eid, b.pid, b.ga, b.gb or None, None, None, None, 0)
        out += _card("PBUSH", b.pid, "K", *map(float, b.k))
    for r in spec.rbe2:
        out += _card("RBE2", r.eid, r.gn, r.cm, *r.gm)
    for g, comps in sorted(spec.spc.items()):
        out += _card("SPC1", 1, comps, int(g))
    out.append("ENDDATA")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out) + "\n")
    return path
