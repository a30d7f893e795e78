"""Surface pressure of a 3D Euler wing: Cp on the body faces and chordwise station cuts.

The wall pressure is read from the wall kernel's momentum flux, the same flux the forces
and the generalised forces are summed from: on a slip wall the face momentum flux is
``p S``, and the fluid's (gauge) force on a body face is ``f_b = -(p - p_inf) S`` (``S``
the face area vector, pointing into the fluid on the wing's j = 0 wall), so
``p = p_inf - (f_b . S) / |S|^2``.
Nondimensional as the solver: ``p_inf = 1/gamma``, ``q_inf = M^2 / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from casflutter.aero.euler.fv3d import EulerFV3D
from casflutter.errors import CaseError

__all__ = ["StationCut", "body_pressure", "pressure_coefficient", "station_cuts"]


def body_pressure(fv: EulerFV3D, w, mach: float, alpha_deg: float, X=None) -> np.ndarray:
    """Wall pressure (n_body,) on the body faces of ``fv`` (order of ``fv.body_faces``)."""
    fb = fv.body_loads(w, mach, alpha_deg, X)
    S = fv.face_vectors(X)[fv.body_faces]
    return 1.0 / fv.gamma - np.einsum("fk,fk->f", fb, S) / np.einsum("fk,fk->f", S, S)


def pressure_coefficient(fv: EulerFV3D, w, mach: float, alpha_deg: float, X=None) -> np.ndarray:
    """``Cp = (p - 1/gamma) / (M^2 / 2)`` (n_body,) on the body faces."""
    p = body_pressure(fv, w, mach, alpha_deg, X)
    return (p - 1.0 / fv.gamma) / (0.5 * mach**2)


@dataclass(frozen=True)
class StationCut:
    """Chordwise Cp at span fraction ``eta`` (``y`` root chords): ``x_upper`` (n,) x/c of
    the upper-surface face centres from leading to trailing edge and ``cp_upper`` (n,), the
    same for the lower surface; ``k_planes`` the two wing cell planes interpolated
    between and ``weight`` the weight of the outer one."""

    eta: float
    y: float
    x_upper: np.ndarray
    cp_upper: np.ndarray
    x_lower: np.ndarray
    cp_lower: np.ndarray
    k_planes: tuple
    weight: float

    def summary(self) -> str:
        return (f"eta {self.eta:.3f}: {self.x_upper.size} faces per surface, min Cp upper "
                f"{self.cp_upper.min():.3f}, lower {self.cp_lower.min():.3f} (planes "
                f"{self.k_planes}, weight {self.weight:.3f})")


def station_cuts(fv: EulerFV3D, w, mach: float, alpha_deg: float, etas, X=None) -> list:
    """Cp cuts at span fractions ``etas`` of a wing on a
    :class:`~casflutter.aero.euler.wing_grid.WingGrid` (O-H topology, wall at j = 0).

    At each station the wall faces of the two wing cell planes k whose face-centre span
    positions bracket ``y = eta b`` are interpolated linearly in y, face by face (same i):
    x and Cp both, then ``x/c = (x - x_le(y)) / c(y)`` with the planform's leading edge and
    chord at the station. Faces i < ni/2 are the upper surface (the grid runs from the
    trailing edge over the upper surface first). Stations inboard of the first cell plane's
    centre take that plane (no extrapolation). Returns a list of :class:`StationCut`.
    """
    grid = fv.grid
    pf = getattr(grid, "planform", None)
    if pf is None or not hasattr(grid, "k_tip"):
        raise CaseError("station cuts: the grid is not a wing grid (no planform)")
    etas = np.atleast_1d(np.asarray(etas, dtype=float))
    if np.any(~np.isfinite(etas)) or np.any((etas < 0) | (etas > 1)):
        raise CaseError(f"station cuts: etas: must lie in [0, 1], got {etas.tolist()}")
    X = fv.X0 if X is None else X
    nic = fv.cell_shape[0]
    cp = pressure_coefficient(fv, w, mach, alpha_deg, X)
    centre = X.reshape(-1, 3, order="F")[fv.body_face_nodes()].mean(1)
    i, j, k = np.unravel_index(fv.body_faces - fv._face_offset[1], fv._face_shape(1),
                               order="F")
    if np.any(fv.body_faces < fv._face_offset[1]) or np.any(j != 0):
        raise CaseError("station cuts: body faces off the j = 0 wall (not an O-H wing grid)")
    wing = k < grid.k_tip
    nk = grid.k_tip
    # (ni, nk) tables of the wing faces
    order = np.lexsort((i[wing], k[wing]))
    ii, kk = i[wing][order], k[wing][order]
    if ii.size != nic * nk or np.any(ii != np.tile(np.arange(nic), nk)):
        raise CaseError("station cuts: the wing wall is not a full ni x nk face array")
    C = centre[wing][order].reshape(nk, nic, 3).transpose(1, 0, 2)
    P = cp[wing][order].reshape(nk, nic).T
    y_k = C[:, :, 1].mean(0)                      # span position of each cell plane
    b = pf.semi_span
    out = []
    for eta in etas:
        y = eta * b
        m = int(np.clip(np.searchsorted(y_k, y) - 1, 0, nk - 2))
        t = float(np.clip((y - y_k[m]) / (y_k[m + 1] - y_k[m]), 0.0, 1.0))
        x = (1 - t) * C[:, m, 0] + t * C[:, m + 1, 0]
        c = (1 - t) * P[:, m] + t * P[:, m + 1]
        chord, x_le, _, _ = pf.stations(y)
        xc = (x - x_le) / chord
        up = np.arange(nic) < nic // 2
        # upper faces run trailing -> leading edge, lower leading -> trailing
        out.append(StationCut(eta=float(eta), y=float(y), x_upper=xc[up][::-1],
                              cp_upper=c[up][::-1], x_lower=xc[~up], cp_lower=c[~up],
                              k_planes=(m, m + 1), weight=t))
    return out
