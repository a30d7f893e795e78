"""Single-block O-H wing grids for a 3D finite-volume Euler solver: geometry, patches, I/O.

Only the grid: the 3D flux and residual are not written yet (docs/architecture.md §9).

Lengths are in root chords (root chord = 1, root leading edge at the origin). Axes follow
docs/theory.md: x chordwise aft, y spanwise from the root (the symmetry plane is y = 0),
z up.

Planform (:class:`WingPlanform`): sections stay parallel to the symmetry plane with a
streamwise chord. At span station y (0 <= y <= b, b the semi-span) the chord is
``c(y) = 1 - (1 - taper) y / b``, the leading edge sits at ``x_le = y tan(sweep_le)``,
``z = y tan(dihedral)`` (sweep and dihedral are shears, not rotations), and the section is
rotated nose up by the linear twist ``theta(y) = twist_root + (twist_tip - twist_root) y/b``
about the spanwise line through ``x_le + twist_axis * c`` on the chord line
(``twist_axis`` = 0.25 is the quarter chord; give 0.33 for the Goland elastic axis).

Topology (O-H). Every k-surface holds a 2D O-grid like
:func:`casflutter.aero.euler.grid.make_ogrid` (cubic Hermite radial lines leaving the wall
along the section normal, or on a concave section along the monotone fit described below;
no smoothing sweeps): ``i`` wraps around the section (``i = 0``
the trailing edge, then the *upper* surface, the leading edge at ``i = ni_c/2``, the lower
surface; the reverse of the 2D order, so that (i, j, k) is right-handed with k along +y),
``j`` from the wall (``j = 0``) to the far-field circle. The node array stores the periodic
cut explicitly: node plane ``i = ni_c`` is a copy of ``i = 0``. Spanwise, ``k = 0`` is the
root on the symmetry plane, ``k = k_tip`` the tip section (stations clustered at the tip);
the next planes close the tip with a cap whose section is the tip section with its
thickness scaled by ``f = cos(phi)``, ``phi`` uniform on [0, pi/2], at ``y = b + d sin(phi)``
(an elliptic cap of length d = half the tip thickness), so at ``k = k_cap`` the section is a
slit on the chord line: upper node ``i`` coincides with lower node ``ni_c - i``. From there
to the far-field plane ``k = nk - 1`` the j = 0 line stays that slit; its faces are the
*tip-cap* patch (a cut, like the periodic cut). Far field: the circle of radius R about the
mid point of the wing's root and tip sections (R = ``farfield_chords`` + the largest
distance of those sections from that point) and the plane ``farfield_chords`` beyond the
cap. Near the wall the k-surfaces are the planes y = y_k; away from it they fan out to an
outer distribution (uniform on the wing, mildly stretched beyond the tip) so the cells far
from the wing are not 1e-3 c thick; the root (symmetry), tip and far-field k-planes stay
planar. Beyond the cap the wall clustering in j and the edge clustering in i along the slit
relax towards milder distributions at the far-field plane, where the slit is no wall.
Sections are in y = const planes, so on a swept wing the grid lines leave the wall at up
to the sweep angle from the 3D surface normal, and on the cap (whose surface faces
spanwise) at up to ~80 deg: the quality report gives the wall orthogonality per patch.

Concave and cambered sections. A radial line leaves the wall with the tangent R times its
wall direction, so it runs nearly straight for about a root chord whatever the local
chord. Over a concave stretch of the wall the section normals converge and lines along
them cross at about the local radius of curvature, which shrinks with the chord: on the
NASA SC(2)-0714 (``cases/data/sections/sc20714.dat``) the normal angle drops by 29.5 deg
from x ~ 0.74 on the lower surface to the trailing edge, and its lines crossed within the
section planes: on a rectangular wing, and on a 0.3-taper wing in every plane from the
root out, beyond the tip too (the tip section's lines carried through the cap and along
the slit). So the lines leave along the normals only where the normal angle, taken
around the section from the trailing-edge bisector, never drops by more than
2 ``_CONCAVE_TOL_DEG``; otherwise along its least-squares non-decreasing fit
(:func:`_wall_directions`): no two lines converge at the wall, at the cost of wall
orthogonality where the fit pools the drop (SC(2)-0714: the lower surface aft of 30 %
chord, up to 17.7 deg at the trailing edge; elsewhere < 0.2 deg, the interpolation
wiggles). The symmetric sections (parabolic, NACA 4-digit and 6A, the ONERA D file) drop
by 0.06 deg or less and keep their normals, so their grids are unchanged (the wall row
beyond the tip is the wall nodes themselves, which moved a few of its nodes by ~1e-18).
Camber needs nothing else: the cap closes a section onto the line z = 0 of the unit
section (z scaled by f) like a symmetric one, and the slit closes exactly. The thickness
form's normals (camber removed) are no cure: the SC(2)-0714 thickness form is itself
concave aft (a 9.7 deg drop) and folds the tapered wing the same way.

Cells, faces and ids. ``nodes`` (ni, nj, nk, 3) with ni = ni_c + 1 etc.; cells
(ni_c, nj_c, nk_c) with cell ``(i, j, k)`` between nodes i..i+1, j..j+1, k..k+1 and flat id
``c = i + ni_c (j + nj_c k)`` (i fastest; the 2D :class:`~casflutter.aero.euler.fv.EulerFV`
id ``c = j ni + i`` is this with k absent). Faces in index direction d are the node-index
planes normal to d: ``face_vectors()[d]`` has shape (cells, with n_d + 1 along d, 3) and
points towards increasing index d; its flat ids are the same i-fastest ravel. A face vector
is half the cross product of the face diagonals (the exact area vector of the bilinear
face), so the six outward vectors of a cell sum to zero to round-off. Volumes are
``(1/3) sum_faces xbar_f . S_f`` over the outward faces (xbar = mean of the four face
nodes): the divergence theorem on the bilinear faces, exact for the trilinear hexahedron
(checked against a Gauss integral of det J in tests/euler/test_wing_grid.py). Cell centres
are the means of the eight nodes.

Boundaries (:class:`BoundaryPatch`). The 2D :class:`~casflutter.aero.euler.fv.EulerFV`
gives each boundary face the cells of a stencil: the wall kernel mirrors the two cells
next to the wall, the far-field kernel takes the free stream and the cell next to it, and
the periodic cut is the ``np.mod`` in its cell index. Here each boundary face set names its
ghost cells explicitly, as index maps a dimension-generic core can gather with
``w[ghosts]``: for a face of index direction ``axis`` on the low (``side = 0``) or high
(``side = 1``) end of the block, ``cells[:, m]`` is the interior cell m + 1 layers in and
``ghosts[:, m]`` the source of the ghost cell m + 1 layers out (m = 0, 1: two layers for
the MUSCL stencil), to which ``transform`` is applied:

- ``wall`` (j = 0, k < k_cap: patches "wing", k < k_tip, and "cap"): ghosts are the
  interior cells themselves, ``transform = "mirror"`` (reflect the velocity in the face
  normal: slip wall);
- ``symmetry`` (k = 0): the same mirror about the plane y = 0;
- ``periodic-cut`` (i = 0 and i = ni_c): ghosts are the cells on the other side of the cut,
  ``(ni_c - 1 - m, j, k)`` and ``(m, j, k)``, ``transform = "identity"``;
- ``tip-cap`` (j = 0, k >= k_cap: the slit beyond the tip): ghosts of cell ``(i, 0, k)`` are
  ``(ni_c - 1 - i, m, k)``, the cells across the slit, ``transform = "identity"``;
- ``farfield`` (j = nj_c, and k = nk_c): no source cells (``ghosts = -1``); the ghost
  state is the far-field state.

Levels (:data:`WING_LEVELS`) are nested: every coordinate is a pointwise function of index
fractions m / n (no smoothing sweeps, no level-dependent constants), so the nodes of one
level are every other node of the next to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.optimize import isotonic_regression

from casflutter.aero.euler.grid import GridQuality, airfoil_thickness
from casflutter.case import airfoil_problem
from casflutter.errors import CaseError

__all__ = [
    "PATCH_KINDS",
    "WING_LEVELS",
    "BoundaryPatch",
    "StructuredGrid",
    "TabulatedSection",
    "WingGrid",
    "WingGridQuality",
    "WingPlanform",
    "make_wing_grid",
    "read_plot3d_blocks",
    "read_section",
    "structured_quality",
    "write_plot3d_blocks",
]

PATCH_KINDS = ("wall", "farfield", "symmetry", "periodic-cut", "tip-cap")

# (cells around, cells radial, spanwise cells on the wing, in the tip cap, beyond the cap).
# Each level halves every count of the next, so the family is nested. "coarse" is the
# ~40k-cell size of the founding study's coarse Goland grid; "tiny" is for tests.
WING_LEVELS = {"tiny": (32, 10, 8, 2, 6), "coarse": (64, 20, 16, 4, 12),
               "medium": (128, 40, 32, 8, 24)}

# Radial and beyond-tip stretching parameter (fixed for all levels, so levels nest); with
# R ~ 25 chords it gives a first wall spacing ~ 4e-3 root chords on "coarse".
_STRETCH = 8.0
# Radial stretching the grid relaxes to at the far-field plane beyond the tip.
_RELAX = 3.0
# Stretching of the outer spanwise distribution beyond the tip (see make_wing_grid).
_FAN = 3.0
# Decay length of the cap's wall displacement along the radial lines, in cap lengths.
_CAP_DECAY = 4.0


def _fan_weight(s):
    """Weight of the outer spanwise distribution along a radial line (s: 0 wall, 1 far
    field): quadratic at the wall, so the first j-edges stay in y = const and leave the
    wall along the section normal (a weight s tilted them by 1.6 deg on Goland)."""
    return s**2
# Step in the surface parameter for the wall-normal direction (a level-independent
# pointwise difference, so nesting is kept; small against the finest spacing 2 pi / 512).
_NORMAL_STEP = 1e-4
# Fixed sample of the surface parameter on which the wall directions' monotone fit is
# taken (not the level's nodes: the fit must not depend on the level, or levels would not
# nest).
_ENVELOPE_SAMPLES = 4096
# Sections whose normal angle never drops by more than twice this (deg) keep their own
# normals: the interpolation wiggles of tabulated sections (0.06 deg on the ONERA D file,
# 0.04 deg on the straight aft part of naca64a010) fold nothing and are left bit for bit.
_CONCAVE_TOL_DEG = 0.25


# --------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class TabulatedSection:
    """A section from a coordinate file: upper and lower surface ordinates on [0, 1].

    ``x`` (n,) and ``z_upper``, ``z_lower`` (n,) on the same chord stations, normalised so
    the leading edge is (0, 0) and the chord 1, trailing edge closed (see
    :func:`read_section`).
    """

    name: str
    x_upper: np.ndarray
    z_upper: np.ndarray
    x_lower: np.ndarray
    z_lower: np.ndarray

    def surfaces(self):
        """``(zu(x), zl(x))`` interpolants: PCHIP in sqrt(x), in which z is smooth at a round
        nose (z ~ sqrt(x)); PCHIP does not overshoot between sparse ordinates."""
        from scipy.interpolate import PchipInterpolator

        fu = PchipInterpolator(np.sqrt(self.x_upper), self.z_upper)
        fl = PchipInterpolator(np.sqrt(self.x_lower), self.z_lower)
        return (lambda x: fu(np.sqrt(np.clip(x, 0.0, 1.0))),
                lambda x: fl(np.sqrt(np.clip(x, 0.0, 1.0))))


def read_section(path) -> TabulatedSection:
    """Read section coordinates: one ``x z`` pair per line, around the section.

    Blank lines and lines starting with ``#`` are skipped. The points run from the
    trailing edge over one surface to the leading edge (the point of smallest x) and back
    over the other (either way round; the surface with the larger mean z is the upper).
    Coordinates are shifted and scaled so the leading edge is (0, 0) and the chord 1 (the
    chord line is taken as horizontal: no de-rotation). An open trailing edge is closed by
    a linear correction of each surface to the mean trailing-edge ordinate, as the 2D
    tabulated sections are (:func:`~casflutter.aero.euler.grid.airfoil_thickness`).

    Raises
    ------
    CaseError
        One line ``<path>: line <n>: <problem>`` for a line that is not two numbers, or
        ``<path>: <problem>`` for a point set that is not a section.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CaseError(f"{path}: cannot read section file ({exc.strerror})") from None
    pts, lines = [], []
    for n, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        try:
            if len(parts) != 2:
                raise ValueError
            xy = (float(parts[0]), float(parts[1]))
        except ValueError:
            raise CaseError(f"{path}: line {n}: expected two numbers 'x z', got "
                            f"{s[:40]!r}") from None
        if not all(np.isfinite(xy)):
            raise CaseError(f"{path}: line {n}: coordinates must be finite, got {s[:40]!r}")
        pts.append(xy)
        lines.append(n)
    if len(pts) < 5:
        raise CaseError(f"{path}: need at least 5 points around the section, got {len(pts)}")
    P = np.array(pts)
    ile = int(np.argmin(P[:, 0]))
    if ile in (0, len(P) - 1):
        raise CaseError(f"{path}: the leading edge (smallest x, line {lines[ile]}) must not be "
                        f"an end point: give the points around the section from the trailing "
                        f"edge")
    chord = max(P[0, 0], P[-1, 0]) - P[ile, 0]
    if chord <= 0:
        raise CaseError(f"{path}: the trailing edge must lie aft of the leading edge")
    Q = (P - P[ile]) / chord
    a, b = Q[:ile + 1][::-1], Q[ile:]            # both from the leading edge aft
    la, lb = lines[:ile + 1][::-1], lines[ile:]
    for side, ln in ((a, la), (b, lb)):
        bad = np.nonzero(np.diff(side[:, 0]) <= 0)[0]
        if bad.size:
            raise CaseError(f"{path}: line {ln[bad[0] + 1]}: x must change monotonically from "
                            f"the leading edge to the trailing edge on each surface")
    if a[:, 1].mean() < b[:, 1].mean():
        a, b = b, a
    zm = 0.5 * (a[-1, 1] + b[-1, 1])
    # stretch each surface to x = 1 at its own last point, then close to the mean ordinate
    a[:, 0] /= a[-1, 0]
    b[:, 0] /= b[-1, 0]
    za = a[:, 1] - a[:, 0] * (a[-1, 1] - zm)
    zb = b[:, 1] - b[:, 0] * (b[-1, 1] - zm)
    return TabulatedSection(name=path.stem, x_upper=a[:, 0], z_upper=za, x_lower=b[:, 0],
                            z_lower=zb)


def _section_functions(section):
    """``(zu, zl, name)`` for a section name (the 2D names) or a :class:`TabulatedSection`."""
    if isinstance(section, TabulatedSection):
        zu, zl = section.surfaces()
        return zu, zl, section.name
    problem = airfoil_problem(section)
    if problem:
        raise CaseError(f"wing grid: section: {problem}")
    yt = airfoil_thickness(section)
    return yt, (lambda x: -yt(x)), str(section)


def _unit_section(zu, zl, frac):
    """Unit-chord section points (x, z) at surface parameter fractions ``frac`` in [0, 1).

    ``beta = 2 pi frac``; x = (1 + cos beta)/2 (cosine clustering at both edges, as in 2D),
    upper surface for beta <= pi. x is computed from the smaller of beta and 2 pi - beta so
    the upper point of index i and the lower point of index ni - i share x bit for bit
    (the tip-cap slit closes exactly).
    """
    frac = np.asarray(frac, dtype=float)
    upper = frac <= 0.5
    half = np.where(upper, frac, 1.0 - frac)
    x = 0.5 * (1.0 + np.cos(2.0 * np.pi * half))
    z = np.where(upper, zu(x), zl(x))
    return x, z


def _unit_normals(zu, zl, frac):
    """Outward unit normals (nx, nz) of the unit section at ``frac``.

    Sum of the unit chords to the neighbours at +-``_NORMAL_STEP`` (a pointwise stencil, so
    it does not depend on the level), rotated clockwise (the points run counter-clockwise
    in the x-z plane). At a corner (a sharp trailing or leading edge) this is the
    bisector.
    """
    h = _NORMAL_STEP / (2.0 * np.pi)
    x0, z0 = _unit_section(zu, zl, frac)
    xp, zp = _unit_section(zu, zl, np.mod(frac + h, 1.0))
    xm, zm = _unit_section(zu, zl, np.mod(frac - h, 1.0))
    a = np.stack([xp - x0, zp - z0])
    b = np.stack([x0 - xm, z0 - zm])
    t = a / np.linalg.norm(a, axis=0) + b / np.linalg.norm(b, axis=0)
    t /= np.linalg.norm(t, axis=0)
    return t[1], -t[0]


def _wall_directions(zu, zl, frac):
    """Unit directions (nx, nz) in which the radial lines leave the unit section at
    ``frac``: the section normals, or where the section is concave a monotone fit to
    them (module docstring, "Concave and cambered sections").

    Around a convex section the normal angle runs up by 2 pi from the trailing-edge
    bisector; over a concave stretch it drops, and lines along those normals converge.
    If it drops anywhere by more than 2 _CONCAVE_TOL_DEG on a fixed sample of
    _ENVELOPE_SAMPLES points, the angle is replaced by its least-squares non-decreasing
    fit on that sample (the drop and its surroundings pooled at their mean angle, the rest
    unchanged); between samples the point's own angle is clipped to the fit at the two
    neighbouring samples, which gives the fit itself on the sample and keeps the angles
    ordered. A pointwise function of ``frac``, so the levels still nest.
    """
    nx, nz = _unit_normals(zu, zl, frac)
    fd = np.arange(_ENVELOPE_SAMPLES) / _ENVELOPE_SAMPLES
    dx, dz = _unit_normals(zu, zl, fd)
    th_d = np.unwrap(np.arctan2(dz, dx))          # from the trailing-edge bisector up
    drop = np.maximum.accumulate(th_d) - np.minimum.accumulate(th_d[::-1])[::-1]
    if np.degrees(float(drop.max())) <= 2.0 * _CONCAVE_TOL_DEG:
        return nx, nz
    # least-squares non-decreasing fit (pool adjacent violators)
    fit = np.append(isotonic_regression(th_d).x, np.inf)
    j = np.searchsorted(fd, frac, side="right") - 1   # the sample at or before frac
    th = np.arctan2(nz, nx)
    th = th + 2.0 * np.pi * np.round((th_d[j] - th) / (2.0 * np.pi))
    env = np.clip(th, fit[j], fit[j + 1])
    return np.cos(env), np.sin(env)


# --------------------------------------------------------------------------- planform
@dataclass(frozen=True)
class WingPlanform:
    """Wing planform in root chords and degrees (conventions in the module docstring).

    ``twist_axis`` is the chord fraction of the twist axis (0.25: quarter chord).
    """

    semi_span: float
    taper: float = 1.0
    sweep_le_deg: float = 0.0
    twist_root_deg: float = 0.0
    twist_tip_deg: float = 0.0
    twist_axis: float = 0.25
    dihedral_deg: float = 0.0

    def __post_init__(self):
        for key in ("semi_span", "taper", "sweep_le_deg", "twist_root_deg", "twist_tip_deg",
                    "twist_axis", "dihedral_deg"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                 np.integer)):
                raise CaseError(f"wing planform: {key}: must be a number, got {value!r}")
        checks = (
            ("semi_span", self.semi_span > 0, "must be > 0"),
            ("taper", self.taper > 0, "must be > 0"),
            ("sweep_le_deg", abs(self.sweep_le_deg) < 80, "must be within (-80, 80)"),
            ("dihedral_deg", abs(self.dihedral_deg) < 80, "must be within (-80, 80)"),
            ("twist_root_deg", abs(self.twist_root_deg) <= 180, "must be within [-180, 180]"),
            ("twist_tip_deg", abs(self.twist_tip_deg) <= 180, "must be within [-180, 180]"),
            ("twist_axis", 0 <= self.twist_axis <= 1, "must be within [0, 1]"),
        )
        for key, ok, problem in checks:
            value = getattr(self, key)
            if not (np.isfinite(value) and ok):
                raise CaseError(f"wing planform: {key}: {problem}, got {value!r}")

    @classmethod
    def goland(cls) -> WingPlanform:
        """Goland wing: 20 ft x 6 ft rectangle (semi-span 10/3 chords), twist axis at the
        elastic axis (33 % chord)."""
        return cls(semi_span=20.0 / 6.0, twist_axis=0.33)

    def stations(self, y):
        """``(chord, x_le, z, twist_rad)`` at span stations ``y`` (clipped to the tip)."""
        eta = np.clip(np.asarray(y, dtype=float) / self.semi_span, 0.0, 1.0)
        yc = eta * self.semi_span
        chord = 1.0 - (1.0 - self.taper) * eta
        x_le = yc * np.tan(np.radians(self.sweep_le_deg))
        z = yc * np.tan(np.radians(self.dihedral_deg))
        tw = np.radians(self.twist_root_deg + (self.twist_tip_deg - self.twist_root_deg) * eta)
        return chord, x_le, z, tw


def _place(x, z, nx, nz, chord, x_le, z0, tw, axis):
    """Scale, twist (nose up about ``axis`` chords aft of the LE) and shift section points
    and normals; arrays broadcast (..., n_stations)."""
    xa = axis * chord
    xl, zl = x * chord - xa, z * chord
    c, s = np.cos(tw), np.sin(tw)
    X = x_le + xa + xl * c + zl * s
    Z = z0 - xl * s + zl * c
    return X, Z, nx * c + nz * s, -nx * s + nz * c


# --------------------------------------------------------------------------- grid objects
# eq=False on the array-holding classes: a generated __eq__ would compare arrays
# elementwise and fail on truth testing; identity is the useful equality here.
@dataclass(frozen=True, eq=False)
class BoundaryPatch:
    """One boundary face set and its ghost-cell map (see the module docstring).

    ``faces`` (n,) flat ids into ``face_vectors()[axis]``; ``cells`` (n, 2) interior cells,
    nearest first; ``ghosts`` (n, 2) source cells of the ghost layers (-1: none, far field);
    ``transform``: "mirror", "identity" or "none".
    """

    name: str
    kind: str
    axis: int
    side: int
    faces: np.ndarray
    cells: np.ndarray
    ghosts: np.ndarray
    transform: str

    def __post_init__(self):
        if self.kind not in PATCH_KINDS:
            raise ValueError(f"patch kind must be one of {PATCH_KINDS}, got {self.kind!r}")

    @property
    def n_faces(self) -> int:
        return int(self.faces.size)


@dataclass(frozen=True, eq=False)
class StructuredGrid:
    """Single-block structured grid, any number of dimensions.

    ``nodes`` (n_0, ..., n_{d-1}, d) coordinates; ``patches`` the boundary face sets.
    Geometry (d = 3 only for volumes and faces): see the module docstring.
    """

    nodes: np.ndarray
    patches: tuple = ()
    name: str = ""

    @property
    def ndim(self) -> int:
        return self.nodes.ndim - 1

    @property
    def node_shape(self) -> tuple:
        return self.nodes.shape[:-1]

    @property
    def cell_shape(self) -> tuple:
        return tuple(n - 1 for n in self.node_shape)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.cell_shape))

    def cell_id(self, *idx) -> np.ndarray:
        """Flat cell ids of index arrays (i, j, k), i fastest."""
        return np.ravel_multi_index(tuple(np.asarray(a) for a in idx), self.cell_shape,
                                    order="F")

    @cached_property
    def _faces(self):
        return _face_vectors(self.nodes)

    def face_vectors(self) -> tuple:
        """Area vectors per index direction d: arrays with n_d + 1 faces along d, (..., 3),
        pointing towards increasing index d."""
        return self._faces[0]

    def face_centres(self) -> tuple:
        """Mean of the four nodes of every face, same layout as :meth:`face_vectors`."""
        return self._faces[1]

    @cached_property
    def _volumes(self):
        V = np.zeros(self.cell_shape)
        for d, (S, C) in enumerate(zip(*self._faces)):
            flux = np.einsum("...k,...k->...", S, C)
            V += np.diff(flux, axis=d)
        return V / 3.0

    def cell_volumes(self) -> np.ndarray:
        """Cell volumes (cell_shape), exact for trilinear hexahedra."""
        return self._volumes

    def cell_centres(self) -> np.ndarray:
        """Mean of the 2^d nodes of every cell (cell_shape + (d,))."""
        X = self.nodes
        for d in range(self.ndim):
            X = 0.5 * (np.take(X, np.arange(X.shape[d] - 1), axis=d)
                       + np.take(X, np.arange(1, X.shape[d]), axis=d))
        return X

    def closure(self) -> np.ndarray:
        """Sum of the outward face vectors of every cell (cell_shape + (3,)): zero."""
        out = np.zeros(self.cell_shape + (3,))
        for d, S in enumerate(self.face_vectors()):
            out += np.diff(S, axis=d)
        return out

    def quality(self) -> WingGridQuality:
        return structured_quality(self)


def _face_vectors(X):
    """Area vectors and centres of the faces of every index direction of a 3D block.

    A face normal to d spans the directions p = d+1, q = d+2 (cyclic, e_p x e_q = e_d):
    S = (x_{+p+q} - x_0) x (x_{+q} - x_{+p}) / 2.
    """
    if X.shape[-1] != 3 or X.ndim != 4:
        raise ValueError("face vectors need a 3D block of nodes (ni, nj, nk, 3)")
    S_all, C_all = [], []
    for d in range(3):
        p, q = (d + 1) % 3, (d + 2) % 3
        n = X.shape

        def sl(dp, dq):
            idx = [slice(None)] * 3
            idx[p] = slice(dp, n[p] - 1 + dp)
            idx[q] = slice(dq, n[q] - 1 + dq)
            return X[tuple(idx)]

        x0, xp, xq, xpq = sl(0, 0), sl(1, 0), sl(0, 1), sl(1, 1)
        S_all.append(0.5 * np.cross(xpq - x0, xq - xp))
        C_all.append(0.25 * (x0 + xp + xq + xpq))
    return tuple(S_all), tuple(C_all)


@dataclass(frozen=True, eq=False)
class WingGrid(StructuredGrid):
    """O-H wing grid: a :class:`StructuredGrid` with its topology.

    ``k_tip`` node plane of the tip section, ``k_cap`` the plane where the cap closes to a
    slit; ``planform``, ``section`` (name), ``farfield_radius`` (R, root chords),
    ``tip_farfield`` (y of the far-field plane beyond the tip).
    """

    k_tip: int = 0
    k_cap: int = 0
    planform: WingPlanform | None = None
    section: str = ""
    farfield_radius: float = 0.0
    tip_farfield: float = 0.0
    level: tuple = field(default=())


def wing_patches(cell_shape, k_tip, k_cap) -> tuple:
    """The boundary patches of an O-H block of ``cell_shape`` (ni_c, nj_c, nk_c) whose
    j = 0 faces are wall for cells k < ``k_cap`` (patch "wing" below ``k_tip``, "cap"
    above) and the tip-cap slit beyond."""
    nic, njc, nkc = cell_shape

    def cid(i, j, k):
        return np.ravel_multi_index((i, j, k), cell_shape, order="F")

    def fid(axis, i, j, k):
        shp = list(cell_shape)
        shp[axis] += 1
        return np.ravel_multi_index((i, j, k), tuple(shp), order="F")

    def grid(*ranges):
        return [a.ravel(order="F") for a in np.meshgrid(*ranges, indexing="ij")]

    ai, aj, ak = np.arange(nic), np.arange(njc), np.arange(nkc)
    m = np.arange(2)
    patches = []
    # periodic cut, both sides (the two coincident face sets of the cut)
    J, K = grid(aj, ak)
    for side, i_face, inner, across in ((0, 0, m, nic - 1 - m), (1, nic, nic - 1 - m, m)):
        patches.append(BoundaryPatch(
            f"cut-{'lo' if side == 0 else 'hi'}", "periodic-cut", 0, side,
            fid(0, np.full_like(J, i_face), J, K),
            cid(inner[None, :], J[:, None], K[:, None]),
            cid(across[None, :], J[:, None], K[:, None]), "identity"))
    # j = 0: wall on the wing and on the cap (two patches of kind wall, so quality is
    # reported for each), then the slit (cells across it: ni_c - 1 - i)
    for name, kind, ks in (("wing", "wall", ak[ak < k_tip]),
                           ("cap", "wall", ak[(ak >= k_tip) & (ak < k_cap)]),
                           ("tip-cap", "tip-cap", ak[ak >= k_cap])):
        if ks.size == 0:
            continue
        I, K = grid(ai, ks)
        cells = cid(I[:, None], m[None, :], K[:, None])
        ghosts = cells if kind == "wall" else cid(nic - 1 - I[:, None], m[None, :],
                                                  K[:, None])
        patches.append(BoundaryPatch(name, kind, 1, 0, fid(1, I, np.zeros_like(I), K), cells,
                                     ghosts, "mirror" if kind == "wall" else "identity"))
    I, K = grid(ai, ak)
    patches.append(BoundaryPatch("farfield-outer", "farfield", 1, 1,
                                 fid(1, I, np.full_like(I, njc), K),
                                 cid(I[:, None], njc - 1 - m[None, :], K[:, None]),
                                 np.full((I.size, 2), -1), "none"))
    I, J = grid(ai, aj)
    sym = cid(I[:, None], J[:, None], m[None, :])
    patches.append(BoundaryPatch("symmetry", "symmetry", 2, 0, fid(2, I, J, np.zeros_like(I)),
                                 sym, sym, "mirror"))
    patches.append(BoundaryPatch("farfield-tip", "farfield", 2, 1,
                                 fid(2, I, J, np.full_like(I, nkc)),
                                 cid(I[:, None], J[:, None], nkc - 1 - m[None, :]),
                                 np.full((I.size, 2), -1), "none"))
    return tuple(patches)


# --------------------------------------------------------------------------- generation
def make_wing_grid(planform: WingPlanform | None = None, section="parabolic4",
                   level="coarse", *, farfield_chords: float = 25.0) -> WingGrid:
    """O-H grid around a wing (module docstring: planform, topology, patches).

    Parameters
    ----------
    planform : WingPlanform
        Default: :meth:`WingPlanform.goland`.
    section : str or TabulatedSection
        A 2D aerofoil name (``naca00tt``, ``naca64a010``, ``naca65a004``, ``parabolicT``;
        ``casflutter.case.airfoil_problem``) or coordinates from :func:`read_section`.
        The same section at every station.
    level : str or tuple
        A key of :data:`WING_LEVELS` or (around, radial, wing span, cap, beyond the tip)
        cell counts; around even.
    farfield_chords : float
        Least distance of the far field from the wing, in root chords (>= 20).

    Raises
    ------
    CaseError
        Bad arguments, or a folded grid (a cell with volume <= 0; the message names the
        first such cell and its position).
    """
    pf = planform or WingPlanform.goland()
    if isinstance(level, str):
        if level not in WING_LEVELS:
            raise CaseError(f"wing grid: level: must be one of {sorted(WING_LEVELS)} or a "
                            f"tuple of 5 cell counts, got {level!r}")
        counts = WING_LEVELS[level]
    else:
        counts = tuple(level)
        if (len(counts) != 5 or not all(isinstance(n, (int, np.integer)) for n in counts)
                or counts[0] < 8 or counts[0] % 2 or counts[1] < 4 or min(counts[2:]) < 1):
            raise CaseError(f"wing grid: level: need (around >= 8 and even, radial >= 4, "
                            f"wing >= 1, cap >= 1, beyond >= 1) cells, got {level!r}")
    if not (np.isfinite(farfield_chords) and farfield_chords >= 20.0):
        raise CaseError(f"wing grid: farfield_chords: must be >= 20, got {farfield_chords!r}")
    nic, njc, nkw, nkc, nko = counts
    zu, zl, sec_name = _section_functions(section)

    # level-independent geometry constants from a fixed dense sample of the section
    dense = np.arange(1024) / 1024
    xd, zd = _unit_section(zu, zl, dense)
    tip = pf.stations(pf.semi_span)
    root = pf.stations(0.0)
    d_cap = 0.5 * float(np.max(zu(xd) - zl(xd))) * float(tip[0])
    pts = []
    for st in (root, tip):
        X, Z, _, _ = _place(xd, zd, 0.0, 0.0, *st, pf.twist_axis)
        pts.append(np.stack([X, Z], 1))
    pts = np.concatenate(pts)
    centre = 0.5 * (pts.min(0) + pts.max(0))
    R = farfield_chords + float(np.hypot(*(pts - centre).T).max())

    # spanwise node planes: wing (clustered at the tip), elliptic cap, stretched beyond
    s_w = np.arange(nkw + 1) / nkw
    y_w = pf.semi_span * np.sin(0.5 * np.pi * s_w)
    phi = 0.5 * np.pi * np.arange(1, nkc + 1) / nkc
    f_cap = np.cos(phi)
    f_cap[-1] = 0.0                          # exactly closed: the slit
    y_c = pf.semi_span + d_cap * np.sin(phi)
    y_c[-1] = pf.semi_span + d_cap
    s_o = np.arange(1, nko + 1) / nko
    y_o = y_c[-1] + farfield_chords * np.expm1(_STRETCH * s_o) / np.expm1(_STRETCH)
    y = np.concatenate([y_w, y_c, y_o])
    f = np.concatenate([np.ones(nkw + 1), f_cap, np.zeros(nko)])

    # wall nodes and normals per plane (ni_c, nk)
    frac = np.arange(nic) / nic
    xs, zs = _unit_section(zu, zl, frac)
    nx, nz = _wall_directions(zu, zl, frac)
    chord, x_le, z0, tw = pf.stations(y)
    # along the slit beyond the cap the cosine clustering at the edges (for the wall) is
    # relaxed towards uniform spacing by the weight v of the radial relaxation below; v
    # grows with the distance beyond the cap (not the plane index), so it changes little
    # between the closely spaced planes next to the cap: a weight (k - k_cap)/n tilted the
    # cells there by ~80 deg
    v = np.zeros(y.size)
    v[nkw + nkc:] = ((y[nkw + nkc:] - y[nkw + nkc]) / farfield_chords) ** 2
    half = np.minimum(frac, 1.0 - frac)
    xk = (1.0 - v[None, :]) * xs[:, None] + v[None, :] * (1.0 - 2.0 * half)[:, None]
    Xw, Zw, Nx, Nz = _place(xk, zs[:, None] * f[None, :], nx[:, None], nz[:, None],
                            chord[None], x_le[None], z0[None], tw[None], pf.twist_axis)
    # far-field circle, uniform in angle; radial cubic Hermite lines as in make_ogrid
    beta = 2.0 * np.pi * frac
    ex, ez = np.cos(beta), np.sin(beta)
    xf, zf = centre[0] + R * ex, centre[1] + R * ez
    # radial node distribution: clustered at the wall (exponential, as make_ogrid), and
    # relaxed beyond the cap towards a mild stretch, since far beyond the tip the slit is
    # no wall and wall-clustered cells there would be ~1e-3 c thick and ~10 c long
    eta = np.arange(njc + 1) / njc
    s_wall = np.expm1(_STRETCH * eta) / np.expm1(_STRETCH)
    s_far = np.expm1(_RELAX * eta) / np.expm1(_RELAX)
    s = (1.0 - v[None, None, :]) * s_wall[None, :, None] + v[None, None, :] * s_far[None, :, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    # Beyond the tip the wall nodes move off the tip section (the cap shrinks it, the slit
    # relaxes its spacing). Carried out by h00, which is still ~0.9 chords away from the
    # wall, that motion would tilt the thin cap cells by the cap's slope (~45 deg) far out;
    # so the lines are those of the tip section plus the wall's displacement decaying over
    # _CAP_DECAY cap lengths from the wall (s R ~ the distance from the wall).
    dXw = np.where(np.arange(y.size) >= nkw, Xw - Xw[:, nkw:nkw + 1], 0.0)
    dZw = np.where(np.arange(y.size) >= nkw, Zw - Zw[:, nkw:nkw + 1], 0.0)
    decay = (1.0 - s) * np.exp(-s * R / (_CAP_DECAY * d_cap))
    X = (h00 * (Xw - dXw)[:, None] + decay * dXw[:, None] + h10 * R * Nx[:, None]
         + h01 * xf[:, None, None] + h11 * R * ex[:, None, None])
    Z = (h00 * (Zw - dZw)[:, None] + decay * dZw[:, None] + h10 * R * Nz[:, None]
         + h01 * zf[:, None, None] + h11 * R * ez[:, None, None])
    # At the wall (s = 0) every radial line starts at its wall node; the sum above gives
    # (Xw - dXw) + dXw there, Xw only to round-off, and the two nodes of a slit pair could
    # round apart (by ~1e-18 in z on a twisted tip without dihedral): the wall row is the
    # wall nodes themselves, whose slit pairs coincide exactly.
    X[:, 0], Z[:, 0] = Xw, Zw
    # Planes clustered at the tip and the cap would make cells of aspect ratio ~1e3-1e4
    # far from the wing (y-spacing ~1e-3 c against ~2 c around). Away from the wall the
    # planes fan out towards an outer distribution y_far (uniform on the wing, mildly
    # stretched beyond the tip), blended in by _fan_weight(s), s the radial parameter.
    # The root, tip and far-field planes keep y_far = y, so the symmetry plane and the
    # far-field plane stay planar.
    u = np.arange(nkc + nko + 1) / (nkc + nko)
    y_far = pf.semi_span + (y[-1] - pf.semi_span) * np.expm1(_FAN * u) / np.expm1(_FAN)
    y_far[-1] = y[-1]
    yb = np.concatenate([pf.semi_span * s_w[:nkw], y_far])
    w = _fan_weight(s)
    Y = (1.0 - w) * y[None, None, :] + w * yb[None, None, :]
    Y = np.broadcast_to(Y, X.shape)
    nodes = np.stack([X, Y, Z], -1)
    nodes = np.concatenate([nodes, nodes[:1]], axis=0)         # explicit periodic cut
    k_tip, k_cap = nkw, nkw + nkc
    grid = WingGrid(nodes=nodes, patches=wing_patches((nic, njc, nkw + nkc + nko), nkw, nkw + nkc),
                    name=f"wing-{sec_name}-{nic}x{njc}x{nkw}+{nkc}+{nko}", k_tip=k_tip,
                    k_cap=k_cap, planform=pf, section=sec_name, farfield_radius=R,
                    tip_farfield=float(y[-1]), level=counts)
    _check_folded(grid)
    return grid


def _check_folded(grid: StructuredGrid) -> None:
    V = grid.cell_volumes()
    if V.min() > 0:
        return
    bad = np.argwhere(V <= 0)
    i, j, k = (int(v) for v in bad[0])
    xc = grid.cell_centres()[i, j, k]
    raise CaseError(f"wing grid: {bad.shape[0]} folded cell(s) (volume <= 0), first at cell "
                    f"(i, j, k) = ({i}, {j}, {k}), x, y, z = ({xc[0]:.3f}, {xc[1]:.3f}, "
                    f"{xc[2]:.3f}) root chords, volume {V[i, j, k]:.3e}: reduce the twist "
                    f"or sweep")


# --------------------------------------------------------------------------- quality
@dataclass(frozen=True)
class WingGridQuality(GridQuality):
    """Quality of a 3D structured grid, extending the 2D :class:`GridQuality`.

    Inherited fields, in 3D: ``min_area`` smallest face area; ``max_aspect_ratio`` longest /
    shortest edge of a cell; ``max_wall_skew_deg`` largest angle at a wall node between the
    first j-edge and the surface normal (orthogonality at the wall; the 2D measure at
    nodes), over all wall patches, and per patch in ``wall_skew_by_patch`` ((name, deg),
    ...); ``farfield_radius`` least distance of a far-field face centre from the bounding
    box of the wall nodes; ``first_spacing`` mean length of the first j-edges at the wall
    nodes. New: ``min_volume``, ``max_volume``, ``n_folded`` (cells with volume <= 0),
    ``min_volume_cell`` (i, j, k), ``max_skew_deg`` largest angle between the line joining
    two neighbouring cell centres and the normal of their shared face.
    """

    min_volume: float = np.nan
    max_volume: float = np.nan
    n_folded: int = 0
    min_volume_cell: tuple = ()
    max_skew_deg: float = np.nan
    wall_skew_by_patch: tuple = ()

    def summary(self) -> str:
        return (f"volume {self.min_volume:.3e} .. {self.max_volume:.3e} (folded "
                f"{self.n_folded}, min at {self.min_volume_cell}), max AR "
                f"{self.max_aspect_ratio:.1f}, max skew {self.max_skew_deg:.1f} deg, wall "
                f"skew {self.max_wall_skew_deg:.2f} deg, far field {self.farfield_radius:.1f} "
                f"c, first spacing {self.first_spacing:.2e} c, min face {self.min_area:.2e}")


def _edges(X, d):
    return np.linalg.norm(np.diff(X, axis=d), axis=-1)


def structured_quality(grid: StructuredGrid) -> WingGridQuality:
    """Quality report of a 3D :class:`StructuredGrid` (wall and far field from its
    patches; NaN where it has none)."""
    X = grid.nodes
    V = grid.cell_volumes()
    S = grid.face_vectors()
    area = min(float(np.linalg.norm(s, axis=-1).min()) for s in S)
    # the 12 edges of each cell: 4 per direction (the edge lengths at both ends of the
    # other two directions)
    lo = np.full(grid.cell_shape, np.inf)
    hi = np.zeros(grid.cell_shape)
    for d in range(3):
        e = _edges(X, d)
        p, q = [a for a in range(3) if a != d]
        for a in (0, 1):
            for b in (0, 1):
                idx = [slice(None)] * 3
                idx[p] = slice(a, e.shape[p] - 1 + a)
                idx[q] = slice(b, e.shape[q] - 1 + b)
                lo = np.minimum(lo, e[tuple(idx)])
                hi = np.maximum(hi, e[tuple(idx)])
    # skew across interior faces: centre-to-centre line against the face normal
    C = grid.cell_centres()
    skew = 0.0
    for d in range(3):
        dc = np.diff(C, axis=d)
        Sd = np.take(S[d], np.arange(1, S[d].shape[d] - 1), axis=d)
        cosang = np.einsum("...k,...k->...", dc, Sd) / (
            np.linalg.norm(dc, axis=-1) * np.linalg.norm(Sd, axis=-1))
        skew = max(skew, float(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))).max()))
    walls = [p for p in grid.patches if p.kind == "wall"]
    ffs = [p for p in grid.patches if p.kind == "farfield"]
    wall_skew, first, ff, by_patch = np.nan, np.nan, np.nan, []
    if walls:
        lengths, wall_pts = [], []
        for p in walls:
            ang, le, pts = _wall_orthogonality(grid, p)
            by_patch.append((p.name, float(ang.max())))
            lengths.append(le)
            wall_pts.append(pts)
        wall_skew = max(v for _, v in by_patch)
        first = float(np.concatenate(lengths).mean())
        wp = np.concatenate(wall_pts)
        lo_b, hi_b = wp.min(0), wp.max(0)
        if ffs:
            dists = []
            for p in ffs:
                shp = list(grid.cell_shape)
                shp[p.axis] += 1
                idx = np.unravel_index(p.faces, tuple(shp), order="F")
                Pf = grid.face_centres()[p.axis][idx]
                gap = np.maximum(np.maximum(lo_b - Pf, Pf - hi_b), 0.0)
                dists.append(np.linalg.norm(gap, axis=-1))
            ff = float(np.concatenate(dists).min())
    imin = tuple(int(a) for a in np.unravel_index(np.argmin(V), V.shape))
    return WingGridQuality(min_area=area, max_aspect_ratio=float((hi / lo).max()),
                           max_wall_skew_deg=wall_skew, farfield_radius=ff,
                           first_spacing=first, min_volume=float(V.min()),
                           max_volume=float(V.max()), n_folded=int((V <= 0).sum()),
                           min_volume_cell=imin, max_skew_deg=skew,
                           wall_skew_by_patch=tuple(by_patch))


def _wall_orthogonality(grid: StructuredGrid, patch: BoundaryPatch):
    """Per wall node of a j = 0 ``patch``: the angle (deg) between the first j-edge and
    the node normal (sum of the area vectors of the patch faces at the node, the 2D
    measure of :func:`~casflutter.aero.euler.grid.grid_quality` generalised), the j-edge
    lengths and the node positions. The two copies of a node on the periodic cut share
    their faces; at a sharp edge the normal is the bisector, as the 2D measure leaves the
    trailing-edge corner out."""
    X = grid.nodes
    nic, njc, nkc = grid.cell_shape
    i, _, k = np.unravel_index(patch.faces, (nic, njc + 1, nkc), order="F")
    Sw = grid.face_vectors()[1][i, 0, k]
    nrm = np.zeros((nic + 1, nkc + 1, 3))
    hit = np.zeros((nic + 1, nkc + 1), dtype=bool)
    for a in (0, 1):
        for b in (0, 1):
            np.add.at(nrm, (i + a, k + b), Sw)
            hit[i + a, k + b] = True
    nrm[0] = nrm[-1] = nrm[0] + nrm[-1]
    ii, kk = np.nonzero(hit)
    edge = X[ii, 1, kk] - X[ii, 0, kk]
    n = nrm[ii, kk]
    cosang = np.einsum("nk,nk->n", edge, n) / (np.linalg.norm(edge, axis=-1)
                                                * np.linalg.norm(n, axis=-1))
    return (np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))), np.linalg.norm(edge, axis=-1),
            X[ii, 0, kk])


# --------------------------------------------------------------------------- Plot3D
def write_plot3d_blocks(blocks, path) -> None:
    """Write node blocks as an ASCII multi-block Plot3D grid (whole format, i fastest).

    ``blocks``: one array or a list of arrays (n_0, ..., n_{d-1}, d), all of the same
    dimension d (2 or 3). ``%.17e`` keeps every double exactly (round trip is bitwise).
    """
    blocks = [blocks] if isinstance(blocks, np.ndarray) else list(blocks)
    dims = {b.shape[-1] for b in blocks}
    if len(dims) != 1 or any(b.ndim - 1 != b.shape[-1] for b in blocks):
        raise ValueError("Plot3D blocks must all be (n_0, ..., n_{d-1}, d) of one dimension")
    with open(Path(path), "w") as fh:
        fh.write(f"{len(blocks)}\n")
        for b in blocks:
            fh.write(" ".join(str(n) for n in b.shape[:-1]) + "\n")
        for b in blocks:
            for c in range(b.shape[-1]):
                np.savetxt(fh, b[..., c].ravel(order="F")[:, None], fmt="%.17e")


def read_plot3d_blocks(path, ndim: int = 3) -> list:
    """Read an ASCII multi-block Plot3D grid of dimension ``ndim`` (whole format).

    Returns a list of node arrays (n_0, ..., n_{d-1}, d). The file must hold exactly the
    values its header announces (CaseError naming the file otherwise).
    """
    path = Path(path)
    tokens = path.read_text().split()
    try:
        nb = int(tokens[0])
        dims = [tuple(int(t) for t in tokens[1 + b * ndim:1 + (b + 1) * ndim])
                for b in range(nb)]
        vals = np.array(tokens[1 + nb * ndim:], dtype=float)
    except (ValueError, IndexError):
        raise CaseError(f"{path}: not an ASCII {ndim}D Plot3D grid (bad header or "
                        f"values)") from None
    need = sum(ndim * int(np.prod(d)) for d in dims)
    if nb < 1 or any(len(d) != ndim or min(d) < 1 for d in dims) or vals.size != need:
        raise CaseError(f"{path}: header announces {need} values for {nb} {ndim}D "
                        f"block(s), file holds {vals.size}")
    out, pos = [], 0
    for d in dims:
        n = int(np.prod(d))
        comps = [vals[pos + c * n:pos + (c + 1) * n].reshape(d, order="F")
                 for c in range(ndim)]
        out.append(np.stack(comps, -1))
        pos += ndim * n
    return out
