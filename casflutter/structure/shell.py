"""Flat four-node shell element (MITC4 Mindlin bending + bilinear membrane), batched.

Node DOFs (6, global axes, z up): u, v, w (m) and the right-handed rotations theta_x,
theta_y, theta_z (rad). The normal's tilt is beta_x = theta_y, beta_y = -theta_x, so

    curvatures  k_x = d(theta_y)/dx,  k_y = -d(theta_x)/dy,  k_xy = d(theta_y)/dy - d(theta_x)/dx
    shear       g_xz = dw/dx + theta_y,  g_yz = dw/dy - theta_x
    membrane    e_x = du/dx, e_y = dv/dy, g_xy = du/dy + dv/dx

Transverse shear is MITC4 (Dvorkin & Bathe 1984): the covariant strains e_xi, e_eta are
taken at the edge midpoints (xi = 0, eta = +-1 and xi = +-1, eta = 0) and interpolated
linearly across the element, then turned Cartesian by J^-1 at the Gauss points; a thin
plate does not lock. Drilling: theta_z is tied to the in-plane rotation
omega = (dv/dx - du/dy)/2 by the penalty ``gamma (theta_z - omega)^2`` (Hughes & Brezzi
1989) with gamma = ``drilling`` G12, 2x2 Gauss points; it gives theta_z (needed by rigid
links and springs in the wing plane) a stiffness from the membrane. Triangles are collapsed
quadrilaterals (node 4 = node 3): the bilinear map degenerates to the linear triangle and
the MITC tying on the zero-length edge gives a zero covariant strain, exact for the
constant-strain and constant-curvature states (both patch tests pass, tests/test_plate.py).

The drilling penalty takes G12 of the material axes whatever the angle (it only has to
give theta_z a stiffness of the membrane's order). Every element matrix is returned
normalised by the region's scaling so that the plate's
K and M stay affine in the named region parameters (docs/theory.md, plates):

    K = E t^3/12 K_bend + E t (K_membrane + K_shear + K_drill),   M = rho t M_t + rho t^3/12 M_r

with the material's moduli as E (= E1) times fixed ratios (nu12, E2/E1, G12/E1, G13/E1,
G23/E1), the shear correction 5/6 inside K_shear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Material", "element_matrices", "shape_functions", "SHEAR_CORRECTION"]

SHEAR_CORRECTION = 5.0 / 6.0
_G = 1.0 / np.sqrt(3.0)
_GAUSS = np.array([[-_G, -_G], [_G, -_G], [_G, _G], [-_G, _G]])
_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
U, V, W, TX, TY, TZ = range(6)


@dataclass(frozen=True)
class Material:
    """Linear elastic lamina (MAT8-like); isotropic when E2 = E1, etc.

    E1, E2, G12, G13, G23 in Pa, density in kg/m^3; nu12 the major Poisson ratio;
    ``angle_deg`` the direction 1 measured from the plate's x axis towards y.
    """

    E1: float
    nu12: float
    density: float
    E2: float | None = None
    G12: float | None = None
    G13: float | None = None
    G23: float | None = None
    angle_deg: float = 0.0

    @classmethod
    def isotropic(cls, E: float, nu: float, density: float) -> "Material":
        G = E / (2.0 * (1.0 + nu))
        return cls(E1=E, nu12=nu, density=density, E2=E, G12=G, G13=G, G23=G)

    def __post_init__(self):
        if self.E2 is None:   # unspecified moduli default to the isotropic values
            object.__setattr__(self, "E2", self.E1)
        G = self.E1 / (2.0 * (1.0 + self.nu12))
        for name in ("G12", "G13", "G23"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, G)
        if self.nu12**2 * self.E2 / self.E1 >= 1.0:
            raise ValueError("material: nu12^2 E2/E1 must be < 1 (positive definite)")

    def _rotations(self):
        c, s = np.cos(np.radians(self.angle_deg)), np.sin(np.radians(self.angle_deg))
        # material strains (e_1, e_2, g_12) from plate strains (e_x, e_y, g_xy), and
        # (g_13, g_23) from (g_xz, g_yz)
        T = np.array([[c * c, s * s, c * s], [s * s, c * c, -c * s],
                      [-2 * c * s, 2 * c * s, c * c - s * s]])
        return T, np.array([[c, s], [-s, c]])

    def plane_stress(self) -> np.ndarray:
        """Reduced stiffness Q / E1 (3, 3) in the plate's (e_x, e_y, g_xy)."""
        e2 = self.E2 / self.E1
        nu21 = self.nu12 * e2
        d = 1.0 - self.nu12 * nu21
        Q = np.array([[1.0 / d, nu21 / d, 0.0], [nu21 / d, e2 / d, 0.0],
                      [0.0, 0.0, self.G12 / self.E1]])
        T, _ = self._rotations()
        return T.T @ Q @ T

    def transverse_shear(self) -> np.ndarray:
        """Transverse shear moduli / E1 (2, 2) in the plate's (g_xz, g_yz)."""
        _, R = self._rotations()
        return R.T @ np.diag([self.G13, self.G23]) @ R / self.E1


def shape_functions(xi, eta):
    """Bilinear N (k, 4) and dN/d(xi, eta) (k, 2, 4) at k local points."""
    xi, eta = np.atleast_1d(xi).astype(float), np.atleast_1d(eta).astype(float)
    a, b = _CORNERS[:, 0], _CORNERS[:, 1]
    N = 0.25 * (1 + xi[:, None] * a) * (1 + eta[:, None] * b)
    dxi = 0.25 * a * (1 + eta[:, None] * b)
    deta = 0.25 * b * (1 + xi[:, None] * a)
    return N, np.stack([dxi, deta], axis=1)


def _jacobian(X, dN):
    """J (ne, 2, 2) rows (d/dxi, d/deta) of (x, y); X (ne, 4, 2), dN (2, 4)."""
    return np.einsum("ak,eki->eai", dN, X)


def _covariant_shear(X, xi, eta):
    """Rows (ne, 2, 24) of the covariant shear strains (e_xi, e_eta) at one local point."""
    N, dN = shape_functions(xi, eta)
    N, dN = N[0], dN[0]
    J = _jacobian(X, dN)
    ne = X.shape[0]
    rows = np.zeros((ne, 2, 24))
    k = 6 * np.arange(4)
    for a in range(2):
        rows[:, a, k + W] = dN[a]
        # beta . g_a with beta = (theta_y, -theta_x), g_a = (x_a, y_a)
        rows[:, a, k + TY] = N[None, :] * J[:, a, 0:1]
        rows[:, a, k + TX] = -N[None, :] * J[:, a, 1:2]
    return rows


def element_matrices(X, material: Material, *, drilling: float = 1.0, split: bool = False):
    """Normalised element matrices of flat shells with nodes X (ne, 4, 2) (m).

    Returns a dict of (ne, 24, 24) arrays: ``bend`` (times E t^3/12), ``membrane`` (times
    E t; includes transverse shear and the drilling penalty), ``mass_t`` (times rho t) and
    ``mass_r`` (times rho t^3/12). Element DOFs are node-major: 6 k + (u, v, w, tx, ty, tz).
    ``split``: also the three parts of ``membrane`` (each times E t): ``in_plane``,
    ``shear`` (transverse, with the 5/6 correction) and ``drill`` (NASTRAN's PSHELL gives
    membrane, bending and shear their own materials, MID1/MID2/MID3).
    """
    X = np.asarray(X, float)
    ne = X.shape[0]
    Q = material.plane_stress()
    Gs = SHEAR_CORRECTION * material.transverse_shear()
    gamma = drilling * material.G12 / material.E1
    k = 6 * np.arange(4)
    # covariant shear at the four tying points (A: eta=-1, C: eta=+1, D: xi=-1, B: xi=+1)
    tie_A, tie_C = _covariant_shear(X, 0.0, -1.0), _covariant_shear(X, 0.0, 1.0)
    tie_D, tie_B = _covariant_shear(X, -1.0, 0.0), _covariant_shear(X, 1.0, 0.0)
    out = {key: np.zeros((ne, 24, 24))
           for key in ("bend", "in_plane", "shear", "drill", "mass_t", "mass_r")}
    for xi, eta in _GAUSS:
        N, dN = shape_functions(xi, eta)
        N, dN = N[0], dN[0]
        J = _jacobian(X, dN)
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        if np.any(det <= 0):
            raise ValueError("shell element with a non-positive Jacobian (node order must "
                             "be counter-clockwise seen from +z)")
        inv = np.stack([np.stack([J[:, 1, 1], -J[:, 0, 1]], -1),
                        np.stack([-J[:, 1, 0], J[:, 0, 0]], -1)], 1) / det[:, None, None]
        d = np.einsum("eab,bk->eak", inv, dN)               # (ne, 2, 4): dN/dx, dN/dy
        dx, dy = d[:, 0], d[:, 1]
        Bb = np.zeros((ne, 3, 24))
        Bb[:, 0, k + TY] = dx
        Bb[:, 1, k + TX] = -dy
        Bb[:, 2, k + TY] = dy
        Bb[:, 2, k + TX] = -dx
        Bm = np.zeros((ne, 3, 24))
        Bm[:, 0, k + U] = dx
        Bm[:, 1, k + V] = dy
        Bm[:, 2, k + U] = dy
        Bm[:, 2, k + V] = dx
        Bd = np.zeros((ne, 24))
        Bd[:, k + TZ] = N
        Bd[:, k + V] = -0.5 * dx
        Bd[:, k + U] = 0.5 * dy
        e_cov = np.stack([0.5 * (1 - eta) * tie_A[:, 0] + 0.5 * (1 + eta) * tie_C[:, 0],
                          0.5 * (1 - xi) * tie_D[:, 1] + 0.5 * (1 + xi) * tie_B[:, 1]], 1)
        Bs = np.einsum("eab,ebj->eaj", inv, e_cov)          # Cartesian (g_xz, g_yz)
        out["bend"] += np.einsum("e,eai,ab,ebj->eij", det, Bb, Q, Bb)
        out["in_plane"] += np.einsum("e,eai,ab,ebj->eij", det, Bm, Q, Bm)
        out["shear"] += np.einsum("e,eai,ab,ebj->eij", det, Bs, Gs, Bs)
        out["drill"] += gamma * np.einsum("e,ei,ej->eij", det, Bd, Bd)
        Nt = np.zeros((3, 24))
        Nr = np.zeros((3, 24))
        for c in range(3):
            Nt[c, k + c] = N
            Nr[c, k + 3 + c] = N
        out["mass_t"] += det[:, None, None] * (Nt.T @ Nt)[None]
        # theta_z has no physical inertia in a plate; it gets the same rotary inertia as
        # theta_x, theta_y so that M stays positive definite (its modes lie far above)
        out["mass_r"] += det[:, None, None] * (Nr.T @ Nr)[None]
    out["membrane"] = out["in_plane"] + out["shear"] + out["drill"]
    if not split:
        for key in ("in_plane", "shear", "drill"):
            del out[key]
    return out
