"""Doublet-lattice aerodynamics (PanelAero's VLM/DLM kernels) on strip interface points,
in state space by a Roger rational-function fit.

Lifting surface. The planform (semispan s, root chord c_r, taper ratio lambda, leading-edge
sweep Lambda, dihedral Gamma) is cut into ``chordwise`` x ``spanwise`` trapezoidal panels,
equal in chord fraction and in span. Each panel carries a doublet line on its quarter
chord, its downwash (collocation) point at 3/4 chord and mid span, its load point at 1/4
chord and mid span, area A_p and unit normal n_p. PanelAero gives the aerodynamic influence
coefficients: pressure jumps ``cp = Q_jj(M, k) w`` from normal washes ``w`` (normalised by U)
with the dimensional reduced frequency k / L; at k = 0 its DLM is its VLM.

Centre-plane image (``symmetry``). "none": the half wing alone. "symmetric" or
"antisymmetric": the wing is mirrored in the root plane by R = diag(1, -1, 1) and the half
wing models the symmetric or antisymmetric motion of the full wing. The image panels are
built from left to right with their normals up (n' = R n), as PanelAero's kernels expect,
and only the pressures on the real half are kept. Derivation: a motion of the full wing
with u(R x) = s R u(x) (s = +1 symmetric, s = -1 antisymmetric; the heave of a flat wing
is then even or odd in y) gives at the image of a downwash point the normal wash
n'.u'(R x) = (R n).(s R u) = s n.u: the image's wash is s times the original's, for any
dihedral. The full mirrored system [[A_hh, A_hi], [A_ih, A_ii]] maps to itself under the
mirror (A_ii = A_hh, A_ih = A_hi panel for panel), so its solution has the image pressures
cp' = s cp, and (A_hh + s A_hi) cp = w. For a planar wing this is how it is evaluated
(A_hi by a second n x n influence matrix, half wing's receiving points, image panels
sending; see ``_grids``); with dihedral PanelAero's kernels cannot form A_hi alone (they
take the receiving panel's normal from the sending list), so the full mirrored wing is
solved with the wash [w; s w]. (PanelAero's own ``mirror_aerogrid_xz`` flips the image
normals instead; its DLM kernel takes the panel dihedral from arcsin of the normal's
sine, which cannot see that flip, and a test here found its unsteady increment
inconsistent with its VLM part for such images.)

Spline to the interface (rigid chordwise sections). Every spanwise column of panels is one
strip with the interface DOFs of :class:`~casflutter.aero.strip.StripTheory`: heave h
(normal to the wing plane, up) and pitch alpha (nose up, about a spanwise axis) of the
point x_r at chord fraction ``x_ref`` of the strip's mid-span chord. A point x of the strip
moves normal to the wing plane by ``d(x) = h - (x - x_r) alpha``; the normal wash at a
downwash point is ``alpha - (p / L) d(x_j)`` (positive down, as strip theory's 3/4-chord
downwash) with p the Laplace variable of convective time (p = ik at harmonic motion). Panel forces ``q A_p cp_p n_p`` are summed into the strip's generalised forces
with the transposed displacement map (virtual work): lift ``sum F_p`` and moment
``-sum F_p (x_k - x_r)`` about x_r, nose up. Hence on the interface

    f_if = q L^2 Q(ik) x_if,   Q(ik) = -(1/L^2) S^T diag(A) A_jj(M, k)^-1 (W0 + ik W1)

(A_jj = PanelAero's downwash-from-pressure matrix, -A_jj^-1 = Q_jj), evaluated by one
complex solve per k with the 2 n_strip interface columns as right-hand sides. For a
planar mirrored wing the image enters as the second n x n influence matrix above, half
the kernel work of the full mirrored wing.

State space: Q(k) tabulated at ``reduced_frequencies`` (k = 0 included, matched exactly)
is fitted by :func:`casflutter.aero.rfa.fit_roger` with ``lags`` lag roots (or Karpel's
minimum-state form, ``rfa="minimum_state"``, with ``lags`` shared lag states), and
``operators`` returns the fit; ``fit(mach)`` gives it with its error per k, and
``frequency_response`` the DLM values themselves (the p-k cross-check's input).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from math import cos, radians, sin, tan

import numpy as np

from casflutter.aero.base import AeroOperators, Interface, SteadyState
from casflutter.aero.rfa import RationalFit, default_lags, fit_minimum_state, fit_roger
from casflutter.errors import CaseError

__all__ = ["DoubletLattice", "DEFAULT_REDUCED_FREQUENCIES", "reduced_frequency_grid",
           "panelaero_modules", "IMAGE_SYMMETRIES"]

#: centre-plane images: none, or the symmetric / antisymmetric motion of the mirrored wing
IMAGE_SYMMETRIES = ("none", "symmetric", "antisymmetric")

#: ten reduced frequencies k = omega L / U (L the mean semichord), k = 0 the VLM
DEFAULT_REDUCED_FREQUENCIES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.3)

INSTALL_HINT = 'pip install "casflutter[dlm]"'

#: PanelAero's normal wash w in cp = Q_jj w is this sign times the downwash (positive down)
_WASH_SIGN = 1.0


def reduced_frequency_grid(k_max: float, n: int) -> tuple:
    """n reduced frequencies from 0 to k_max, denser at low k (k_i = k_max (i/(n-1))^1.5)."""
    return tuple(float(k_max) * (np.arange(n) / (n - 1)) ** 1.5)


def panelaero_modules():
    """(VLM, DLM) modules of PanelAero, or a one-line CaseError naming the extra."""
    try:
        from panelaero import DLM, VLM
    except ImportError as exc:  # pragma: no cover - exercised by monkeypatching in tests
        raise CaseError(f"aero.model: dlm needs PanelAero, which is not installed "
                        f"({exc.__class__.__name__}); install it with {INSTALL_HINT}") from None
    return VLM, DLM


@dataclass(frozen=True)
class DoubletLattice:
    """Doublet-lattice wing on heave/pitch strip interface points (see the module doc).

    Lengths in m, angles in degrees; ``x_ref`` chord fraction of the interface points;
    ``lags`` a number of lag roots (spread by :func:`~casflutter.aero.rfa.default_lags`
    over the tabulated k) or the roots themselves; ``rfa`` "roger" (``lags`` x n_if lag
    states) or "minimum_state" (Karpel: ``lags`` lag states in all); ``constrain`` an
    optional second reduced frequency of the table matched exactly (Roger only);
    ``symmetry`` the centre-plane image, one of :data:`IMAGE_SYMMETRIES`.
    """

    semispan: float
    root_chord: float
    x_ref: float
    taper: float = 1.0
    sweep_deg: float = 0.0
    dihedral_deg: float = 0.0
    chordwise: int = 10
    spanwise: int = 40
    reduced_frequencies: tuple = DEFAULT_REDUCED_FREQUENCIES
    lags: object = 4
    constrain: float | None = None
    rfa: str = "roger"
    symmetry: str = "symmetric"
    kernel: str = "parabolic"
    ref_length: float | None = None
    supports_route3: bool = field(default=False, init=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        panelaero_modules()
        if self.ref_length is None:
            object.__setattr__(self, "ref_length",
                               0.25 * self.root_chord * (1.0 + self.taper))
        k = np.asarray(self.reduced_frequencies, float)
        if k.size < 3 or not np.any(k == 0) or np.any(k < 0):
            raise ValueError("reduced_frequencies need k = 0 and at least two k > 0")
        object.__setattr__(self, "reduced_frequencies", tuple(np.sort(k)))
        if self.rfa not in ("roger", "minimum_state"):
            raise ValueError(f"rfa must be 'roger' or 'minimum_state', not {self.rfa!r}")
        if self.rfa == "minimum_state" and self.constrain is not None:
            raise ValueError("a constrained second reduced frequency needs rfa='roger'")
        if self.symmetry not in IMAGE_SYMMETRIES:
            raise ValueError(f"symmetry must be one of {IMAGE_SYMMETRIES}, "
                             f"not {self.symmetry!r}")
        object.__setattr__(self, "_cache", {"Q": {}, "fit": {}})

    @property
    def image_sign(self) -> float:
        """s of the image: +1 symmetric, -1 antisymmetric, 0 no image."""
        return {"none": 0.0, "symmetric": 1.0, "antisymmetric": -1.0}[self.symmetry]

    # -- geometry -------------------------------------------------------------------
    def _edges(self):
        """Span coordinate eta of the strip edges, (spanwise + 1,)."""
        return np.linspace(0.0, self.semispan, self.spanwise + 1)

    def _chord(self, eta):
        return self.root_chord * (1.0 - (1.0 - self.taper) * eta / self.semispan)

    def _point(self, eta, xi):
        """Global (x, y, z) of chord fraction xi at span coordinate eta (broadcast; eta < 0
        is the mirror image in the root plane)."""
        eta, xi = np.broadcast_arrays(np.asarray(eta, float), np.asarray(xi, float))
        g, r = radians(self.dihedral_deg), np.abs(eta)
        x = r * tan(radians(self.sweep_deg)) + xi * self._chord(r)
        return np.stack([x, eta * cos(g), r * sin(g)], axis=-1)

    def aerogrid(self, mirrored: bool = False) -> dict:
        """PanelAero's panel description (numpy arrays), chordwise-fastest ordering:
        panel p = j * chordwise + i for strip j, chordwise box i. ``mirrored`` appends the
        mirror image in the root plane, panel for panel in the same order, each defined
        from left to right (normal up), as PanelAero's kernels expect."""
        key = ("grid", mirrored)
        if key in self._cache:
            return copy.deepcopy(self._cache[key])
        nx, ny = self.chordwise, self.spanwise
        xi = np.linspace(0.0, 1.0, nx + 1)
        edges = self._edges()
        xf, xa = xi[None, :-1], xi[None, 1:]                      # (1, nx)
        halves = [(edges[:-1, None], edges[1:, None])]            # (left, right) edges
        if mirrored:
            halves.append((-edges[1:, None], -edges[:-1, None]))
        parts = []
        for e_left, e_right in halves:
            c1, c2 = self._point(e_left, xf), self._point(e_left, xa)    # fore/aft, left
            c4, c3 = self._point(e_right, xf), self._point(e_right, xa)  # fore/aft, right
            P1 = c1 + 0.25 * (c2 - c1)
            P3 = c4 + 0.25 * (c3 - c4)
            j_pt = 0.5 * ((c1 + 0.75 * (c2 - c1)) + (c4 + 0.75 * (c3 - c4)))
            k_pt = 0.5 * (P1 + P3)
            normal = np.cross(c3 - c1, c4 - c2)
            area = 0.5 * np.linalg.norm(normal, axis=-1)
            normal = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
            chord = 0.5 * ((c2 - c1)[..., 0] + (c3 - c4)[..., 0])
            flat = lambda a: a.reshape(nx * ny, *a.shape[2:])
            parts.append({"offset_P1": flat(P1), "offset_P3": flat(P3),
                          "offset_j": flat(j_pt), "offset_k": flat(k_pt),
                          "offset_l": flat(k_pt), "N": flat(normal), "A": flat(area),
                          "l": flat(chord)})
        grid = {key_: np.concatenate([p[key_] for p in parts]) for key_ in parts[0]}
        grid["n"] = nx * ny * len(parts)
        self._cache[key] = grid
        return copy.deepcopy(grid)

    @property
    def strip_span(self) -> np.ndarray:
        """Mid-span coordinate eta of each strip, (spanwise,)."""
        e = self._edges()
        return 0.5 * (e[1:] + e[:-1])

    @property
    def interface(self) -> Interface:
        eta = self.strip_span
        y = eta * cos(radians(self.dihedral_deg))
        return Interface.sections(y, self.x_ref * self._chord(eta))

    def _spline(self):
        """W0, W1 (n_p, n_if) wash per unit x_if (w = (W0 + p W1) x), S (n_p, n_if)
        displacement of the load points, and A (n_p,) panel areas."""
        if "spline" in self._cache:
            return self._cache["spline"]
        grid = self.aerogrid()
        nx, ny = self.chordwise, self.spanwise
        L = float(self.ref_length)
        eta = self.strip_span
        x_r = self._point(eta, self.x_ref)[:, 0]                 # (ny,) global x of ref pts
        strip = np.repeat(np.arange(ny), nx)                     # strip of each panel
        rows = np.arange(nx * ny)
        arm_j = grid["offset_j"][:, 0] - x_r[strip]
        arm_k = grid["offset_k"][:, 0] - x_r[strip]
        n_if = 2 * ny
        W0, W1, S = (np.zeros((nx * ny, n_if)) for _ in range(3))
        h, a = 2 * strip, 2 * strip + 1
        # downwash (positive down) alpha - (p / L) d(x_j), in PanelAero's sign
        W0[rows, a] = _WASH_SIGN
        W1[rows, h] = -_WASH_SIGN / L
        W1[rows, a] = _WASH_SIGN * arm_j / L
        S[rows, h] = 1.0
        S[rows, a] = -arm_k
        self._cache["spline"] = (W0, W1, S, grid["A"])
        return self._cache["spline"]

    # -- aerodynamics ---------------------------------------------------------------
    def _grids(self):
        """The grids PanelAero evaluates: ``[grid]`` whose AIC is solved with the wash
        as it is (no image), or with the wash [w; s w] (the mirrored wing in full, when it
        has dihedral), or, for a planar mirrored wing, ``[half, cross]``: the half wing and
        a grid whose receiving points are the half wing's while its sending panels are the
        images. Then A_jj = A(half) + s A(cross) acts on the half wing's pressures (the
        image carries s times them, panel for panel): half the kernel evaluations of the
        full mirrored wing. Exact only when every normal is (0, 0, 1): the kernels take the
        receiving panel's normal and dihedral from the sending list's row."""
        if self.symmetry == "none":
            return [self.aerogrid()]
        if self.dihedral_deg != 0.0:
            return [self.aerogrid(mirrored=True)]
        half, full = self.aerogrid(), self.aerogrid(mirrored=True)
        n = half["n"]
        cross = {key: (value[n:] if key != "n" else n) for key, value in full.items()}
        cross["offset_j"] = half["offset_j"].copy()
        return [half, cross]

    def _steady_aic(self, mach):
        VLM, _ = panelaero_modules()
        key = ("vlm", float(mach))
        if key not in self._cache:
            grids = self._grids()
            self._cache[key] = (grids, [VLM.calc_Ajj(aerogrid=copy.deepcopy(g), Ma=mach)[0]
                                        for g in grids])
        return self._cache[key]

    def _solve(self, mach, k):
        """Interface Q(ik) of one reduced frequency by one complex solve."""
        _, DLM = panelaero_modules()
        grids, A_vlm = self._steady_aic(mach)
        L = float(self.ref_length)
        A_jj = np.zeros(A_vlm[0].shape, complex)
        # the cross grid (second of a planar image) carries the image sign s
        for sign, grid, A in zip((1.0, self.image_sign), grids, A_vlm):
            A_jj += sign * A
            if k != 0.0:
                A_jj += sign * DLM.calc_Ajj(aerogrid=copy.deepcopy(grid), Ma=mach,
                                            k=k / L, method=self.kernel)
        W0, W1, S, area = self._spline()
        wash = W0 + 1j * k * W1
        if A_jj.shape[0] == 2 * W0.shape[0]:
            # full mirrored wing (dihedral): the image's wash is s times the original's
            wash = np.vstack([wash, self.image_sign * wash])
        cp = -np.linalg.solve(A_jj, wash)[: W0.shape[0]]
        return (S.T @ (area[:, None] * cp)) / L**2

    def frequency_response(self, k, mach: float = 0.0) -> np.ndarray:
        """DLM Q(ik) on the interface, (n_k, n_if, n_if) complex (cached per Mach, k)."""
        store = self._cache["Q"]
        out = []
        for kk in np.atleast_1d(np.asarray(k, float)):
            key = (float(mach), float(kk))
            if key not in store:
                store[key] = self._solve(float(mach), float(kk))
            out.append(store[key])
        return np.array(out)

    def lag_roots(self) -> np.ndarray:
        if np.ndim(self.lags) == 0:
            return default_lags(max(self.reduced_frequencies), int(self.lags))
        return np.asarray(self.lags, float)

    def fit(self, mach: float = 0.0) -> RationalFit:
        """The rational fit (Roger or minimum-state) of the tabulated Q(k) at this Mach
        number (cached)."""
        key = float(mach)
        if key not in self._cache["fit"]:
            k = np.asarray(self.reduced_frequencies)
            Q = self.frequency_response(k, mach)
            self._cache["fit"][key] = (
                fit_roger(k, Q, self.lag_roots(), constrain=self.constrain)
                if self.rfa == "roger" else fit_minimum_state(k, Q, self.lag_roots()))
        return self._cache["fit"][key]

    def steady(self, flight, x_if0=None) -> SteadyState:
        """Linear model: the steady state is trivial (no fluid state)."""
        x0 = np.zeros(self.interface.size) if x_if0 is None else np.asarray(x_if0, float)
        mach = float(getattr(flight, "mach", 0.0) or 0.0)
        if not 0.0 <= mach < 1.0:
            raise CaseError(f"aero.model: dlm is subsonic (0 <= Mach < 1), got {mach:g}")
        return SteadyState(mach=mach, x_if0=x0)

    def operators(self, steady: SteadyState) -> AeroOperators:
        return self.fit(steady.mach).operators(self.interface, self.ref_length, steady.mach)
