"""The AeroModel contract (docs/architecture.md §3, aero/).

An aerodynamic model is linearised about its steady state and written on an interface
displacement space ``x_if`` (n_if values) in convective time ``tau = t U / L_ref``::

    w_f'  = A_ff w_f + B0 x_if + B1 x_if'
    f_if  = q L_ref^2 (C w_f + D0 x_if + D1 x_if' + D2 x_if'')

``f_if`` are the generalised forces conjugate to ``x_if`` (virtual work ``f_if . dx_if``).
Structural models map their DOFs onto the interface with a transfer matrix T (x_if = T u).
Sign convention shared by every model: z up, heave positive up, pitch positive nose up,
lift positive up, pitching moment positive nose up about the interface point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

__all__ = ["InterfaceDof", "Interface", "SteadyState", "AeroOperators", "AeroModel"]


@dataclass(frozen=True)
class InterfaceDof:
    """One interface displacement: ``kind`` "heave" (m) or "pitch" (rad) at a point.

    ``y`` is the spanwise station (m) and ``x`` the chordwise position (m, from the leading
    edge of the local chord) of the point; "pitch" rotates about that point.
    """

    kind: str
    y: float
    x: float


@dataclass(frozen=True)
class Interface:
    """What the interface vector x_if means, entry by entry."""

    dofs: tuple[InterfaceDof, ...]

    @property
    def size(self) -> int:
        return len(self.dofs)

    def kinds(self) -> list[str]:
        return [d.kind for d in self.dofs]

    @classmethod
    def sections(cls, y, x_ref) -> "Interface":
        """Heave and pitch at reference points of sections: ``[h_0, a_0, h_1, a_1, ...]``."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        x_ref = np.broadcast_to(np.asarray(x_ref, dtype=float), y.shape)
        dofs = []
        for yj, xj in zip(y, x_ref):
            dofs += [InterfaceDof("heave", float(yj), float(xj)),
                     InterfaceDof("pitch", float(yj), float(xj))]
        return cls(tuple(dofs))


@dataclass(frozen=True)
class SteadyState:
    """The steady flow a model is linearised about.

    ``w0`` is the fluid state (empty for linear models), ``x_if0`` the interface
    displacement it was computed for; ``info`` holds solver diagnostics.
    """

    mach: float
    x_if0: np.ndarray
    w0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    converged: bool = True
    residual_history: tuple[float, ...] = ()
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class AeroOperators:
    """Linearised aerodynamic operators in convective time (see module docstring).

    Shapes: A_ff (n_f, n_f); B0, B1 (n_f, n_if); C (n_if, n_f); D0, D1, D2 (n_if, n_if).
    ``ref_length`` is L_ref (m) of tau = t U / L_ref; ``mach`` the Mach number they hold at.
    ``fluid_mass`` is V in ``V w_f' = ...`` when a model needs one (None: identity).
    """

    A_ff: sp.spmatrix
    B0: sp.spmatrix
    B1: sp.spmatrix
    C: sp.spmatrix
    D0: sp.spmatrix
    D1: sp.spmatrix
    D2: sp.spmatrix
    ref_length: float
    mach: float
    interface: Interface
    has_static_dependence: bool = False
    #: optional cheaper approximation of A_ff (the Euler model's first-order Jacobian, only
    #: built for the "krylov" backend): preconditioner of the Krylov resolvent solves
    A_ff_approx: sp.spmatrix | None = None

    def __post_init__(self):
        n_f = self.A_ff.shape[0]
        n_if = self.interface.size
        expected = {"A_ff": (n_f, n_f), "B0": (n_f, n_if), "B1": (n_f, n_if),
                    "C": (n_if, n_f), "D0": (n_if, n_if), "D1": (n_if, n_if),
                    "D2": (n_if, n_if)}
        for name, shape in expected.items():
            m = getattr(self, name)
            if not sp.issparse(m):
                object.__setattr__(self, name, sp.csr_matrix(np.atleast_2d(m)))
                m = getattr(self, name)
            if m.shape != shape:
                raise ValueError(f"AeroOperators.{name} has shape {m.shape}, expected {shape}")
        if self.ref_length <= 0:
            raise ValueError("AeroOperators.ref_length must be positive")

    @property
    def n_fluid(self) -> int:
        return self.A_ff.shape[0]

    @property
    def n_interface(self) -> int:
        return self.interface.size


@runtime_checkable
class AeroModel(Protocol):
    """What every aerodynamic model provides (optionally also ``route3_refusal``: the
    reason route 3 is not available for this instance, which the route check reports)."""

    interface: Interface
    supports_route3: bool

    def steady(self, flight, x_if0=None) -> SteadyState:
        """Steady state at a flight condition for interface displacement ``x_if0``."""
        ...

    def operators(self, steady: SteadyState) -> AeroOperators:
        """Operators linearised about ``steady``."""
        ...
