"""Unsteady strip theory: Theodorsen/Wagner aerodynamics per strip in state-space form.

Each strip j (span width dy_j, semichord b_j, reference point a_j semichords aft of
midchord) carries one lag state per term of an approximation of Wagner's function,
``phi(s) = 1 - sum_i A_i exp(-b_i s)`` with s = U t / b_j: R.T. Jones' two terms
(``wagner="jones"``) or a least-squares fit of the exact Theodorsen function
(``"theodorsen"``, six terms, :func:`casflutter.aero.rfa.theodorsen_lags`); as a rational
function, C(k) ~ 1 - sum_i A_i ik / (ik + b_i). With the 3/4-chord downwash (heave h up,
pitch alpha nose up)

    w/U = alpha - h_dot/U + b (1/2 - a) alpha_dot / U,

the circulatory lift is ``2 pi rho U b U (phi(0) w/U + sum_i A_i b_i z_i)`` with
``dz_i/ds = w/U - b_i z_i``, acting at the quarter chord; the non-circulatory (apparent
mass) lift and moment are Theodorsen's. Prandtl–Glauert compressibility and a tip-loss
factor scale the circulatory lift slope. The model is linear and has no steady dependence
on the structure, so it supports routes 1 and 1+2 only. ``frequency_response`` gives the
same model with the exact C(k) at harmonic motion (the p-k cross-check's input).

Centre-plane symmetry: strips do not interact spanwise, so the same Q serves a symmetric
and an antisymmetric half model (no image to mirror); nothing refuses either. (Case files
pair plates with the doublet lattice only, for the plate's outline, not for symmetry.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import pi, sqrt

import numpy as np
import scipy.sparse as sp

from casflutter.aero.base import AeroOperators, Interface, SteadyState
from casflutter.aero.rfa import theodorsen, theodorsen_lags

__all__ = ["JONES_WAGNER", "WAGNER_APPROXIMATIONS", "StripTheory"]

#: R.T. Jones' two-lag approximation of Wagner's function: (A1, b1, A2, b2)
JONES_WAGNER = (0.165, 0.0455, 0.335, 0.3)

#: number of lags of the ``theodorsen`` choice: a fit of the exact C(k) (see
#: :func:`casflutter.aero.rfa.theodorsen_lags`; Hodges & Pierce section flutter within 1e-4
#: of the exact-C(k) p-k solution)
THEODORSEN_LAGS = 6


#: the named Wagner approximations (the choices of the case's aero.wagner) -> their lags
WAGNER_APPROXIMATIONS = {"jones": lambda: JONES_WAGNER,
                         "theodorsen": lambda: theodorsen_lags(THEODORSEN_LAGS)}


def wagner_lags(name: str) -> tuple:
    """The lag pairs of a named approximation: "jones" or "theodorsen" (exact C(k) fit)."""
    try:
        return WAGNER_APPROXIMATIONS[name]()
    except KeyError:
        raise ValueError(f"unknown Wagner approximation {name!r} "
                         f"({' | '.join(WAGNER_APPROXIMATIONS)})") from None


@dataclass(frozen=True)
class StripTheory:
    """Strips along a straight wing, reference points on a chordwise line.

    Parameters
    ----------
    y : (n,) span stations of the strip centres (m)
    width : (n,) strip widths (m)
    semichord : (n,) or float, semichord b (m)
    x_ref : (n,) or float, interface (reference) point aft of the leading edge (m)
    lift_slope : per rad, replaces 2 pi in the circulatory lift
    compressibility : "none" or "prandtl_glauert" (lift slope / sqrt(1 - M^2))
    tip_loss : factor on the circulatory lift slope
    ref_length : L_ref of the convective time (m); default the mean semichord
    """

    y: np.ndarray
    width: np.ndarray
    semichord: np.ndarray
    x_ref: np.ndarray
    lift_slope: float = 2 * pi
    compressibility: str = "none"
    tip_loss: float = 1.0
    wagner: tuple = JONES_WAGNER
    ref_length: float | None = None
    supports_route3: bool = field(default=False, init=False)

    def __post_init__(self):
        y = np.atleast_1d(np.asarray(self.y, dtype=float))
        for name in ("width", "semichord", "x_ref"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), y.shape)
            object.__setattr__(self, name, value.copy())
        object.__setattr__(self, "y", y)
        if self.compressibility not in ("none", "prandtl_glauert"):
            raise ValueError(f"compressibility must be 'none' or 'prandtl_glauert', "
                             f"not {self.compressibility!r}")
        if self.ref_length is None:
            object.__setattr__(self, "ref_length", float(np.mean(self.semichord)))

    @classmethod
    def uniform_wing(cls, semispan, chord, x_ref, strips, **options) -> "StripTheory":
        """Equal strips over a rectangular semispan (m); reference line x_ref (m from LE)."""
        edges = np.linspace(0.0, semispan, strips + 1)
        return cls(y=0.5 * (edges[1:] + edges[:-1]), width=np.diff(edges),
                   semichord=0.5 * chord, x_ref=x_ref, **options)

    @classmethod
    def section(cls, semichord, x_ref, **options) -> "StripTheory":
        """One strip of unit span: the typical section (forces per unit span)."""
        return cls(y=np.zeros(1), width=np.ones(1), semichord=semichord, x_ref=x_ref,
                   ref_length=semichord, **options)

    @property
    def interface(self) -> Interface:
        return Interface.sections(self.y, self.x_ref)

    @property
    def a(self) -> np.ndarray:
        """Reference point aft of midchord in semichords, (n,)."""
        return self.x_ref / self.semichord - 1.0

    def lift_slope_at(self, mach: float) -> float:
        slope = self.lift_slope * self.tip_loss
        if self.compressibility == "prandtl_glauert":
            if not 0.0 <= mach < 1.0:
                raise ValueError(f"Prandtl–Glauert needs 0 <= Mach < 1, got {mach}")
            slope /= sqrt(1.0 - mach**2)
        return slope

    def steady(self, flight, x_if0=None) -> SteadyState:
        """Linear model: the steady state is trivial (no fluid state)."""
        x0 = np.zeros(self.interface.size) if x_if0 is None else np.asarray(x_if0, float)
        return SteadyState(mach=float(getattr(flight, "mach", 0.0) or 0.0), x_if0=x0)

    def _lag_pairs(self):
        """(A_i, b_i) arrays of the Wagner approximation 1 - sum A_i exp(-b_i s)."""
        w = np.asarray(self.wagner, dtype=float)
        if w.size % 2:
            raise ValueError(f"wagner must hold pairs (A1, b1, A2, b2, ...), got {self.wagner}")
        return w[0::2], w[1::2]

    def operators(self, steady: SteadyState) -> AeroOperators:
        n = self.y.size
        L = float(self.ref_length)
        b, a, dy = self.semichord, self.a, self.width
        A_lag, b_lag = self._lag_pairs()
        nl = A_lag.size
        phi0 = 1.0 - float(np.sum(A_lag))
        slope = self.lift_slope_at(steady.mach)
        strip = np.arange(n)
        h_col, a_col = 2 * strip, 2 * strip + 1          # interface columns of strip j
        rate = L / b                                     # ds/dtau on strip j
        lag_row = lambda i: nl * strip + i               # lag-state row i of strip j

        def mat(rows, cols, vals, shape):
            if not vals:
                return sp.csr_matrix(shape)
            return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                        np.concatenate(cols))), shape=shape)

        # lag states: z_i' = rate (w/U - b_i z_i), w/U = alpha + (-h' + b(1/2 - a) alpha') / L
        nf = nl * n
        rows = [lag_row(i) for i in range(nl)]
        A_ff = sp.csc_matrix((np.concatenate([-rate * b_lag[i] for i in range(nl)]),
                              (np.concatenate(rows), np.concatenate(rows))), shape=(nf, nf)) \
            if nl else sp.csc_matrix((0, 0))
        B0 = mat(rows, [a_col] * nl, [rate] * nl, (nf, 2 * n))
        c1h, c1a = -rate / L, rate * b * (0.5 - a) / L
        B1 = mat(rows + rows, [h_col] * nl + [a_col] * nl, [c1h] * nl + [c1a] * nl,
                 (nf, 2 * n))

        # circulatory lift / (q L^2) = (slope 2 b dy / L^2) (phi0 w/U + sum A_i b_i z_i)
        gain = slope * 2.0 * b * dy / L**2
        arm = b * (0.5 + a)                             # quarter chord ahead of the ref point
        lift, moment = 2 * strip, 2 * strip + 1          # force rows of strip j
        C = mat([lift] * nl + [moment] * nl, rows + rows,
                [gain * A_lag[i] * b_lag[i] for i in range(nl)]
                + [arm * gain * A_lag[i] * b_lag[i] for i in range(nl)], (2 * n, nf))
        D0 = mat([lift, moment], [a_col, a_col], [gain * phi0, arm * gain * phi0],
                 (2 * n, 2 * n))
        c_h, c_a = -1.0 / L, b * (0.5 - a) / L
        nc = 2.0 * pi * b**2 * dy / L**4                # (pi rho b^2 U^2 / L^2) / (q L^2)
        D1 = mat([lift, lift, moment, moment, lift],
                 [h_col, a_col, h_col, a_col, a_col],
                 [gain * phi0 * c_h, gain * phi0 * c_a, arm * gain * phi0 * c_h,
                  arm * gain * phi0 * c_a - nc * L * b * (0.5 - a), nc * L],
                 (2 * n, 2 * n))
        D2 = self._apparent_mass(mat)
        return AeroOperators(A_ff=A_ff, B0=B0, B1=B1, C=C, D0=D0, D1=D1,
                             D2=D2, ref_length=L, mach=steady.mach, interface=self.interface)

    def _apparent_mass(self, mat):
        # apparent mass (Theodorsen, h up): L_nc = pi rho b^2 (-h_dd + U alpha_d - b a alpha_dd)
        # M_nc = pi rho b^2 (-b a h_dd - U b (1/2 - a) alpha_d - b^2 (1/8 + a^2) alpha_dd)
        n, L = self.y.size, float(self.ref_length)
        b, a, dy = self.semichord, self.a, self.width
        strip = np.arange(n)
        h_col, a_col, lift, moment = 2 * strip, 2 * strip + 1, 2 * strip, 2 * strip + 1
        nc = 2.0 * pi * b**2 * dy / L**4
        return mat([lift, lift, moment, moment], [h_col, a_col, h_col, a_col],
                   [-nc, -nc * b * a, -nc * b * a, -nc * b**2 * (0.125 + a**2)],
                   (2 * n, 2 * n))

    def frequency_response(self, k, mach: float = 0.0, *, circulation=None) -> np.ndarray:
        """Q(ik) (n_k, n_if, n_if) complex with ``f_if = q L^2 Q x_if`` at reduced
        frequencies k = omega L / U, with the exact Theodorsen function (or
        ``circulation``, a function of the semichord reduced frequency, e.g. this model's
        own Wagner approximation for checks). Block diagonal: one 2x2 block per strip."""
        k = np.atleast_1d(np.asarray(k, dtype=float))
        n, L = self.y.size, float(self.ref_length)
        b, a, dy = self.semichord, self.a, self.width
        gain = self.lift_slope_at(mach) * 2.0 * b * dy / L**2
        arm = b * (0.5 + a)
        nc = 2.0 * pi * b**2 * dy / L**4
        p = 1j * k[:, None]                                      # (n_k, 1) against (n,)
        kb = k[:, None] * (b / L)[None, :]
        Ck = (theodorsen(kb) if circulation is None else circulation(kb))
        w_h, w_a = -p / L, 1.0 + p * b * (0.5 - a) / L           # w/U per unit h, alpha
        Q = np.zeros((k.size, 2 * n, 2 * n), dtype=complex)
        s = np.arange(n)
        lift_h, lift_a = gain * Ck * w_h, gain * Ck * w_a + p * nc * L
        mom_h, mom_a = arm * gain * Ck * w_h, arm * gain * Ck * w_a - p * nc * L * b * (0.5 - a)
        Q[:, 2 * s, 2 * s] = lift_h - p**2 * nc
        Q[:, 2 * s, 2 * s + 1] = lift_a - p**2 * nc * b * a
        Q[:, 2 * s + 1, 2 * s] = mom_h - p**2 * nc * b * a
        Q[:, 2 * s + 1, 2 * s + 1] = mom_a - p**2 * nc * b**2 * (0.125 + a**2)
        return Q

    def wagner_circulation(self, kb) -> np.ndarray:
        """This model's approximation of C(k): 1 - sum A_i ik/(ik + b_i)."""
        A_lag, b_lag = self._lag_pairs()
        p = 1j * np.asarray(kb, dtype=float)[..., None]
        return 1.0 - np.sum(A_lag * p / (p + b_lag), axis=-1)
