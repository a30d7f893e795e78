"""Point connections of six-DOF nodes: rigid links, lumped masses, six-component springs.

A node carries (u, v, w, theta_x, theta_y, theta_z) in global axes. Everything here works
on *point rows*: the (6, n) sparse matrix giving a point's six motions from the model's n
DOFs, so a connection is a small product of sparse matrices and assembly stays free of
per-element Python loops.

Rigid link (RBE2-like, all six components): a dependent point at offset r from its
independent point moves as ``u_d = u_i + theta_i x r``, ``theta_d = theta_i``; its DOFs
are eliminated by that transformation (no penalty). Lumped mass: mass m at a centre of
gravity offset r from its node, with the 3x3 inertia tensor I about the CG; its kinetic
energy gives ``M = m R^T R + blockdiag(0, I)`` with ``R = [1, -[r]x]`` (the CG velocity).
Spring: six stiffnesses (k_x, k_y, k_z, k_rx, k_ry, k_rz, global axes) on the relative
motion of two coincident points (a CBUSH), or on one point's motion for a ground spring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["SPRING_COMPONENTS", "skew", "rigid_transform", "LumpedMass", "RigidLink",
           "Spring6", "mass_matrices", "spring_matrix"]

#: component names of a six-component spring (parameter suffixes springs.<name>.<comp>)
SPRING_COMPONENTS = ("kx", "ky", "kz", "krx", "kry", "krz")


def skew(r) -> np.ndarray:
    """[r]x (3, 3) with [r]x a = r x a."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rigid_transform(r) -> np.ndarray:
    """(6, 6) motion of a point at offset r from a node rigidly attached to it."""
    t = np.eye(6)
    t[:3, 3:] = -skew(r)       # theta x r = -r x theta
    return t


@dataclass(frozen=True)
class LumpedMass:
    """Mass ``mass`` (kg) at ``at`` (a point name or plate (x, y)); CG at ``offset`` (m)
    from it; ``inertia`` (3, 3) kg m^2 about the CG in global axes."""

    name: str
    at: object
    mass: float
    offset: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class RigidLink:
    """RBE2: the points ``dependents`` follow ``independent`` rigidly (all 6 components)."""

    name: str
    independent: object
    dependents: tuple


@dataclass(frozen=True)
class Spring6:
    """Six-component spring between ``a`` and ``b`` (b None: to ground), stiffness (6,)
    in N/m and N m/rad; zero components are absent (not parameters)."""

    name: str
    a: object
    b: object
    stiffness: tuple

    def components(self) -> tuple[str, ...]:
        return tuple(c for c, k in zip(SPRING_COMPONENTS, self.stiffness) if k != 0.0)


def mass_matrices(rows: sp.spmatrix, mass: LumpedMass):
    """(M_per_kg, M_inertia) (n, n): the lumped mass is ``m * M_per_kg + M_inertia``."""
    R = sp.csr_matrix(rigid_transform(mass.offset)[:3]) @ rows          # CG velocity rows
    per_kg = (R.T @ R).tocsr()
    rot = rows[3:]
    inertia = (rot.T @ sp.csr_matrix(np.asarray(mass.inertia, float)) @ rot).tocsr()
    return per_kg, inertia


def spring_matrix(rows_a: sp.spmatrix, rows_b: sp.spmatrix | None, component: int):
    """(n, n) stiffness per unit k of one spring component on (b - a) (or a to ground)."""
    d = rows_a[component] if rows_b is None else rows_b[component] - rows_a[component]
    return (d.T @ d).tocsr()
