"""Wing grid motion linear in the beam interface: rigid chordwise sections at the span
stations of the grid, carried into the volume along the radial grid lines.

Interface coordinates ``q`` (nondimensional), two per span station s (the wing's node
planes k = 0 .. k_tip): heave ``h_s`` in root chords (+z) and pitch ``alpha_s`` (rad, nose
up) about the station's elastic-axis point ``p_s = (x_ea, z_ea)``. A wall node of station s
at (x, z) moves by (small rotation, linear in q)::

    dx = alpha_s (z - z_ea),   dz = h_s - alpha_s (x - x_ea),   dy = 0

so sections stay in their y = const planes and the root stays on the symmetry plane.
Beyond the tip (the cap and the slit beyond it) every node follows the tip station: the
tip section's rigid motion, held. A grid node (i, j, k) takes the displacement of its wall
foot (i, 0, k) times a blending ``b`` that is 1 within ``r_inner`` root chords of the wing
and decays by a C2 quintic step to 0 at ``r_outer``; the distance is the arc length along
the radial line from the foot, combined with the spanwise distance of the foot beyond the
tip. Node positions are ``X(q) = X0 + sum_k q_k D_k``, exactly linear, so the directions
``D_k`` are the exact derivatives and the grid velocities are ``sum_k qdot_k D_k``.

Coincident nodes (the periodic cut's copy plane, the two sides of the tip slit) have the
same foot coordinates and arc lengths, so they move together and the cuts stay closed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from casflutter.aero.euler.wing_grid import WingGrid, _place

__all__ = ["WingSectionMotion"]


def _quintic_step(t):
    t = np.clip(t, 0.0, 1.0)
    return 1.0 - t**3 * (10.0 - 15.0 * t + 6.0 * t**2)


@dataclass(frozen=True, eq=False)
class WingSectionMotion:
    """Grid motion of a :class:`WingGrid` for the section interface (module docstring).

    ``ea_fraction`` elastic-axis position as a fraction of the local chord; ``r_inner``,
    ``r_outer`` (root chords) the blending radii (``r_outer`` default 0.4 R, R the far-field
    radius).
    """

    grid: WingGrid
    ea_fraction: float = 0.25
    r_inner: float = 0.5
    r_outer: float | None = None

    @property
    def n_stations(self) -> int:
        return self.grid.k_tip + 1

    @property
    def n_q(self) -> int:
        return 2 * self.n_stations

    @cached_property
    def station_y(self) -> np.ndarray:
        """Span stations (root chords) of the interface: the wing node planes' y."""
        return self.grid.nodes[0, 0, : self.n_stations, 1].copy()

    @cached_property
    def axis_points(self) -> np.ndarray:
        """Elastic-axis points (n_stations, 3) of the undeformed sections."""
        plan = self.grid.planform
        y = self.station_y
        chord, x_le, z0, tw = plan.stations(y)
        X, Z, _, _ = _place(np.full_like(y, self.ea_fraction), np.zeros_like(y), 0.0, 0.0,
                            chord, x_le, z0, tw, plan.twist_axis)
        return np.stack([X, y, Z], 1)

    def local_chord(self) -> np.ndarray:
        """Chord (root chords) at the stations."""
        return self.grid.planform.stations(self.station_y)[0]

    @cached_property
    def blend(self) -> np.ndarray:
        """Blending weights (ni, nj, nk)."""
        X0 = self.grid.nodes
        seg = np.linalg.norm(np.diff(X0, axis=1), axis=-1)
        arc = np.concatenate([np.zeros_like(seg[:, :1]), np.cumsum(seg, axis=1)], axis=1)
        y_tip = self.station_y[-1]
        beyond = np.maximum(X0[:, :1, :, 1] - y_tip, 0.0)
        dist = np.sqrt(arc**2 + beyond**2)
        r_out = self.r_outer if self.r_outer is not None else 0.4 * self.grid.farfield_radius
        if not r_out > self.r_inner:
            raise ValueError("WingSectionMotion: r_outer must exceed r_inner")
        return _quintic_step((dist - self.r_inner) / (r_out - self.r_inner))

    @cached_property
    def _directions(self) -> list:
        X0 = self.grid.nodes
        ni, nj, nk, _ = X0.shape
        station = np.minimum(np.arange(nk), self.n_stations - 1)   # held beyond the tip
        foot = X0[:, 0]                                            # (ni, nk, 3)
        p = self.axis_points[station]                              # (nk, 3)
        b = self.blend[..., None]
        out = []
        for s in range(self.n_stations):
            on = (station == s).astype(float)[None, :]             # (1, nk)
            heave = np.zeros((ni, nk, 3))
            heave[..., 2] = on
            pitch = np.zeros((ni, nk, 3))
            pitch[..., 0] = on * (foot[..., 2] - p[None, :, 2])
            pitch[..., 2] = -on * (foot[..., 0] - p[None, :, 0])
            out += [b * heave[:, None], b * pitch[:, None]]
        return out

    def directions(self, q=None) -> list[np.ndarray]:
        """dX/dq_k: n_q arrays (ni, nj, nk, 3) in interface order (h_0, a_0, h_1, ...)."""
        return self._directions

    def positions(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float).ravel()
        X = self.grid.nodes.copy()
        for c, D in zip(q, self._directions):
            if c:
                X += c * D
        return X

    def velocities(self, q, qdot) -> np.ndarray:
        qdot = np.asarray(qdot, dtype=float).ravel()
        V = np.zeros_like(self.grid.nodes)
        for c, D in zip(qdot, self._directions):
            if c:
                V += c * D
        return V
