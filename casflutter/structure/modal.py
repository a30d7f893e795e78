"""A structure given by modal data only (no FE): route 1 only.

The generalised coordinates q (one per retained mode) are the structural DOFs: K =
diag(omega^2 mu), M = diag(mu) with the generalised masses mu, so the normal modes are the
data's own (frequencies exact, shapes e_j / sqrt(mu_j)). There is no parameter theta:
frequencies and shapes are fixed data, so routes 2 and 3 and uncertain structural
parameters are refused (``casflutter.case.MODAL_ROUTE_LIMIT``).

Interpolation to the aerodynamic interface (heave and nose-up pitch at chord points) by
thin-plate-spline radial basis functions with a linear polynomial
(``scipy.interpolate.RBFInterpolator``, kernel "thin_plate_spline", degree 1):

- points spread over the x-y plane: the heave T3(x, y) is interpolated in 2D and the pitch
  is -dT3/dx of the interpolant (central difference, step 1e-4 of the points' extent);
- points on a line (a beam axis, rank-1 x-y spread): T3, R2 and the line's x are
  interpolated in 1D along y, and a chord point at x heaves T3 - (x - x_line) R2.

The interpolant is linear in the data, so T is the interpolation of unit data: exact at
the data points, smooth between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from casflutter.case import MODAL_ROUTE_LIMIT
from casflutter.errors import CaseError
from casflutter.io.modal import ModalData, read_modal
from casflutter.structure.base import AffineTerm, ParametricStructure

__all__ = ["ModalModel"]


@dataclass(frozen=True)
class _Point:
    kind: str
    y: float
    x: float


@dataclass(frozen=True)
class ModalModel:
    """Modal data with an interface mapping (see the module doc).

    ``leading_edge_x``: x of the aerodynamic leading edge in the points' axes (interface
    chord points lie at leading_edge_x + x); ``chord``, ``reference_axis`` (chord
    fraction) and ``semispan`` describe the planform the aerodynamics are built on.
    """

    data: ModalData
    n_modes: int = 6
    damping: float = 0.0
    chord: float | None = None
    reference_axis: float = 0.25
    leading_edge_x: float = 0.0
    semispan_given: float | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    #: route names this structure supports, and why no others
    routes = ("1",)
    route_limit = MODAL_ROUTE_LIMIT

    @classmethod
    def from_spec(cls, spec) -> "ModalModel":
        """Build from the case section (``casflutter.case.ModalSpec``); reads the file."""
        data = read_modal(spec.file, geometry=spec.geometry)
        if spec.modes > data.frequency_hz.size:
            raise CaseError(f"structure.modes: must be <= the {data.frequency_hz.size} modes "
                            f"in {spec.file}, got {spec.modes}")
        return cls(data=data, n_modes=spec.modes, damping=spec.damping, chord=spec.chord,
                   reference_axis=spec.reference_axis, leading_edge_x=spec.leading_edge_x,
                   semispan_given=spec.semispan)

    # -- the lowest n_modes of the data ------------------------------------------------
    @property
    def _order(self) -> np.ndarray:
        return np.argsort(self.data.frequency_hz, kind="stable")[: self.n_modes]

    @property
    def omega(self) -> np.ndarray:
        return 2 * np.pi * self.data.frequency_hz[self._order]

    @property
    def ndof(self) -> int:
        return self.n_modes

    @property
    def semispan(self) -> float:
        return float(self.semispan_given if self.semispan_given is not None
                     else self.data.points[:, 1].max())

    @property
    def x_reference(self) -> float:
        """Interface reference line aft of the leading edge (m)."""
        if self.chord is None:
            raise CaseError("structure.chord: is required to couple modal data to the "
                            "aerodynamics")
        return self.reference_axis * self.chord

    def parameters(self) -> dict:
        return {}

    def structure(self) -> ParametricStructure:
        """K = diag(omega^2 mu), M = diag(mu) on the modal coordinates (no parameters)."""
        if "structure" not in self._cache:
            mu = self.data.generalised_mass[self._order]
            K = sp.diags(self.omega**2 * mu).tocsr()
            M = sp.diags(mu).tocsr()
            labels = tuple(f"q{j + 1}" for j in range(self.n_modes))
            self._cache["structure"] = ParametricStructure(
                parameters={}, stiffness_terms=(AffineTerm(lambda p: 1.0, K),),
                mass_terms=(AffineTerm(lambda p: 1.0, M),), dof_labels=labels)
        return self._cache["structure"]

    # -- interpolation ----------------------------------------------------------------
    def _interpolator(self):
        """f(kinds, x_b, y) -> (n, m) heave/pitch of the retained modes at the points."""
        if "rbf" in self._cache:
            return self._cache["rbf"]
        from scipy.interpolate import RBFInterpolator

        pts = self.data.points
        shapes = self.data.shapes[self._order]                       # (m, p, 6)
        xy = pts[:, :2]
        centred = xy - xy.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        extent = float(np.max(np.ptp(xy, axis=0))) or 1.0
        if sv.size > 1 and sv[1] > 1e-8 * max(sv[0], 1e-300):        # planar point set
            heave = RBFInterpolator(xy, shapes[:, :, 2].T, kernel="thin_plate_spline",
                                    degree=1)
            h = 1e-4 * extent

            def evaluate(kinds, xb, y):
                p = np.column_stack([xb, y])
                w = heave(p)
                slope = (heave(p + [h, 0.0]) - heave(p - [h, 0.0])) / (2 * h)
                return np.where((kinds == "heave")[:, None], w, -slope)
        else:                                                        # points on a line
            order = np.argsort(pts[:, 1])
            y_pts = pts[order, 1:2]
            if np.any(np.diff(y_pts[:, 0]) <= 0):
                raise CaseError("modal data: points on a line must have distinct y")
            data = np.concatenate([shapes[:, order, 2].T, shapes[:, order, 4].T,
                                   pts[order, 0:1]], axis=1)
            line = RBFInterpolator(y_pts, data, kernel="thin_plate_spline", degree=1)
            m = shapes.shape[0]

            def evaluate(kinds, xb, y):
                v = line(np.asarray(y, float)[:, None])
                w, r2, x_line = v[:, :m], v[:, m:2 * m], v[:, 2 * m]
                heave = w - (xb - x_line)[:, None] * r2
                return np.where((kinds == "heave")[:, None], heave, r2)
        self._cache["rbf"] = evaluate
        return evaluate

    def transfer(self, interface) -> sp.csr_matrix:
        """T (n_if, n_modes): interface heave/pitch per unit modal coordinate."""
        kinds = np.array([d.kind for d in interface.dofs])
        if not np.all(np.isin(kinds, ("heave", "pitch"))):
            raise ValueError("modal interface supports 'heave' and 'pitch' DOFs only")
        y = np.array([d.y for d in interface.dofs], float)
        xb = np.array([d.x for d in interface.dofs], float) + self.leading_edge_x
        return sp.csr_matrix(self._interpolator()(kinds, xb, y))

    def tip_quantities(self, phi) -> dict:
        """Leading-edge heave and pitch at the outermost span station of the points."""
        y = self.data.points[:, 1].max()
        T = self.transfer(type("I", (), {"dofs": (_Point("heave", y, 0.0),
                                                  _Point("pitch", y, 0.0))})())
        v = T @ np.asarray(phi)
        return {"tip_le_bending": np.asarray(v[0]).ravel(),
                "tip_torsion": np.asarray(v[1]).ravel()}

    def describe_modes(self, phi, theta=None) -> list[str]:
        labels = self.data.labels
        return [labels[j] if j < len(labels) and labels[j] else f"mode {j + 1} (data)"
                for j in self._order]
