"""Pointwise CasADi SX kernels: Roe flux (ALE, Harten entropy fix), MUSCL / van Albada
reconstruction on primitive variables, slip-wall mirror and Riemann-invariant far field.

All quantities are nondimensional: rho_inf = 1, a_inf = 1 (so p_inf = 1/gamma), chord = 1.
Conserved state ``w = (rho, rho u, rho v[, rho w], E)``, primitive ``P = (rho, u, v[, w], p)``:
every kernel takes its dimension from the length of the face vector, so 2D and 3D share them.

Face kernels share one signature (see :func:`face_kernel`) so that the residual and every
Jacobian block (state slots, face area vector, face grid flux, wall data) come from CasADi AD
of one expression per face kind, mapped over the faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["FACE_KINDS", "N_IN", "FaceFlux", "RoeFlux", "SchemeOptions", "face_kernel",
           "n_inputs", "n_var"]

# kernel input layout for ndim d (n_var = d + 2 conserved variables): 4 state slots
# (a, b, c, d) x n_var, S (d), vS (1), wall aux (S (d), vS (1)); then the free-stream
# primitives (n_var, not differentiated)
FACE_KINDS = ("interior", "nearwall", "wall", "farfield")


def n_var(ndim: int) -> int:
    """Conserved variables per cell: rho, rho u (ndim components), E."""
    return ndim + 2


def n_inputs(ndim: int) -> int:
    """Differentiated kernel inputs per face: 4 states, S, vS, aux S, aux vS."""
    return 4 * n_var(ndim) + 2 * (ndim + 1)


# the 2D layout (kept as names: 16 state inputs, 22 in all)
N_SLOT_IN = 4 * n_var(2)
N_IN = n_inputs(2)


@dataclass(frozen=True)
class SchemeOptions:
    """Numerical parameters of the scheme.

    ``order`` 1 or 2 (MUSCL); ``limiter_eps2`` van Albada epsilon^2 (nondimensional
    primitive units; smooth, so the exact Jacobian exists); ``entropy_fix`` Harten delta as a
    fraction of the Roe sound speed for the acoustic waves and ``entropy_fix_convective`` for
    the convective waves. ``farfield_blend``: half-width, as a fraction of the free-stream
    sound speed, of a C1 blend of the far field's upwind entropy and tangential velocity
    across a tangential boundary-normal velocity (0: the sharp inflow/outflow switch, whose
    jump stalls a Newton solve where the flow runs along the boundary, as at a 3D grid's
    spanwise side).
    """

    gamma: float = 1.4
    order: int = 2
    limiter_eps2: float = 1e-6
    entropy_fix: float = 0.1
    entropy_fix_convective: float = 0.02
    farfield_blend: float = 0.0

    def key(self) -> tuple:
        # the blend only when set: the keys (cached steady states) of the sharp switch stay
        return (self.gamma, self.order, self.limiter_eps2, self.entropy_fix,
                self.entropy_fix_convective) + (
                    (self.farfield_blend,) if self.farfield_blend else ())


def _dot(a, b):
    out = a[0] * b[0]
    for x, y in zip(a[1:], b[1:]):
        out = out + x * y
    return out


def prim(w, gamma):
    """Conserved (rho, rho u..., E) -> primitive (rho, u..., p), any dimension."""
    rho = w[0]
    vel = [w[k] / rho for k in range(1, len(w) - 1)]
    p = (gamma - 1.0) * (w[-1] - 0.5 * rho * _dot(vel, vel))
    return [rho, *vel, p]


def cons(P, gamma):
    """Primitive (rho, u..., p) -> conserved (rho, rho u..., E), any dimension."""
    rho, vel, p = P[0], list(P[1:-1]), P[-1]
    return [rho, *(rho * u for u in vel), p / (gamma - 1.0) + 0.5 * rho * _dot(vel, vel)]


def van_albada(a, b, eps2):
    """Smooth limited slope from one-sided differences a, b (van Albada 1982)."""
    return (a * (b * b + eps2) + b * (a * a + eps2)) / (a * a + b * b + 2.0 * eps2)


def _harten(lam, delta):
    """|lam| with Harten's C1 entropy fix: (lam^2 + delta^2) / (2 delta) for |lam| < delta."""
    alam = ca.fabs(lam)
    return ca.if_else(alam < delta, (lam * lam + delta * delta) / (2.0 * delta), alam)


class FaceFlux:
    """Numerical flux interface: ``flux(PL, PR, S, vS) -> F`` (n_var SX expressions).

    ``PL``, ``PR`` primitive states (lists of n_var SX: rho, velocity components, p),
    ``S`` the face area vector (list of ndim SX, area-weighted normal from L to R), ``vS``
    the face grid volume flux ``xdot . S``. ``F`` is the ALE flux through the face
    (conserved components). One expression for every dimension.
    """

    def flux(self, PL, PR, S, vS, opts: SchemeOptions):  # pragma: no cover - interface
        raise NotImplementedError


class RoeFlux(FaceFlux):
    """Roe's approximate Riemann solver with Harten's entropy fix, ALE form.

    Chosen over Osher/AUSM+ because its dissipation is a closed-form smooth function of the
    states away from the (C1) entropy-fix switch, which keeps the exact Jacobian cheap.
    The shear waves are written with the tangential velocity jump as a vector
    (du_t = du - (du . n) n), so the same expression serves 2D and 3D.
    """

    def flux(self, PL, PR, S, vS, opts: SchemeOptions):
        g = opts.gamma
        d = len(S)
        rL, uL, pL = PL[0], list(PL[1:-1]), PL[-1]
        rR, uR, pR = PR[0], list(PR[1:-1]), PR[-1]
        area = ca.sqrt(_dot(S, S))
        n = [s_ / area for s_ in S]
        vn = vS / area
        HL = g / (g - 1.0) * pL / rL + 0.5 * _dot(uL, uL)
        HR = g / (g - 1.0) * pR / rR + 0.5 * _dot(uR, uR)
        thL = _dot(uL, S) - vS
        thR = _dot(uR, S) - vS
        FL = [rL * thL, *(rL * uL[k] * thL + pL * S[k] for k in range(d)),
              rL * HL * thL + pL * vS]
        FR = [rR * thR, *(rR * uR[k] * thR + pR * S[k] for k in range(d)),
              rR * HR * thR + pR * vS]
        sl, sr = ca.sqrt(rL), ca.sqrt(rR)
        rh = sl * sr
        uh = [(sl * uL[k] + sr * uR[k]) / (sl + sr) for k in range(d)]
        Hh = (sl * HL + sr * HR) / (sl + sr)
        qq = 0.5 * _dot(uh, uh)
        ah = ca.sqrt((g - 1.0) * (Hh - qq))
        unh = _dot(uh, n)
        dr, dp = rR - rL, pR - pL
        du = [uR[k] - uL[k] for k in range(d)]
        dun = _dot(du, n)
        dut = [du[k] - dun * n[k] for k in range(d)]
        lam1 = _harten(unh - vn - ah, opts.entropy_fix * ah)
        lam2 = _harten(unh - vn, opts.entropy_fix_convective * ah)
        lam3 = _harten(unh - vn + ah, opts.entropy_fix * ah)
        a1 = (dp - rh * ah * dun) / (2.0 * ah * ah)
        a2 = dr - dp / (ah * ah)
        a3 = (dp + rh * ah * dun) / (2.0 * ah * ah)
        r1 = [1.0, *(uh[k] - ah * n[k] for k in range(d)), Hh - ah * unh]
        r2 = [1.0, *uh, qq]
        r3 = [1.0, *(uh[k] + ah * n[k] for k in range(d)), Hh + ah * unh]
        # shear waves: rho_hat times the tangential jump, its kinetic energy in E
        r4 = [0.0, *(rh * dut[k] for k in range(d)), rh * _dot(uh, dut)]
        out = []
        for k in range(d + 2):
            diss = lam1 * a1 * r1[k] + lam2 * (a2 * r2[k] + r4[k]) + lam3 * a3 * r3[k]
            out.append(0.5 * (FL[k] + FR[k]) - 0.5 * area * diss)
        return out


def mirror(P, Sw, vSw):
    """Slip-wall (and symmetry-plane) ghost state: velocity reflected relative to the
    moving wall, ``u_g = u - 2 (u . n - vn) n`` with ``n = Sw/|Sw|``, ``vn = vSw/|Sw|``;
    rho, p unchanged."""
    rho, u, p = P[0], list(P[1:-1]), P[-1]
    area = ca.sqrt(_dot(Sw, Sw))
    n = [s_ / area for s_ in Sw]
    rel = _dot(u, n) - vSw / area
    return [rho, *(u[k] - 2.0 * rel * n[k] for k in range(len(u))), p]


def riemann_farfield(Pi, Pinf, S, vS, gamma, blend: float = 0.0):
    """Boundary state from Riemann invariants (subsonic far field, face normal S outward).

    ``R+ = un + 2a/(g-1)`` from the interior, ``R- = un - 2a/(g-1)`` from the free stream;
    entropy and tangential velocity from the upwind side (interior on outflow). With
    ``blend`` > 0 they are weighted ``theta`` (interior) and ``1 - theta`` (free stream),
    ``theta = 1/2 + 3t/4 - t^3/4`` (C1) for ``t = un_b / (blend a_inf)`` in [-1, 1].
    """
    g = gamma
    d = len(S)
    area = ca.sqrt(_dot(S, S))
    n = [s_ / area for s_ in S]
    vn = vS / area
    ri, ui, pi = Pi[0], list(Pi[1:-1]), Pi[-1]
    r0, u0, p0 = Pinf[0], list(Pinf[1:-1]), Pinf[-1]
    ai = ca.sqrt(g * pi / ri)
    a0 = ca.sqrt(g * p0 / r0)
    uni = _dot(ui, n) - vn
    un0 = _dot(u0, n) - vn
    rp = uni + 2.0 * ai / (g - 1.0)
    rm = un0 - 2.0 * a0 / (g - 1.0)
    unb = 0.5 * (rp + rm)
    ab = 0.25 * (g - 1.0) * (rp - rm)
    # entropy and tangential velocity (the normal part removed) of either side
    uni_abs, un0_abs = _dot(ui, n), _dot(u0, n)
    s_in, s_out = pi / ri**g, p0 / r0**g
    ut_in = [ui[k] - uni_abs * n[k] for k in range(d)]
    ut_out = [u0[k] - un0_abs * n[k] for k in range(d)]
    if blend > 0.0:
        t = unb / (blend * a0)
        theta = ca.if_else(t >= 1.0, 1.0, ca.if_else(t <= -1.0, 0.0,
                                                      0.5 + 0.75 * t - 0.25 * t**3))
        sb = theta * s_in + (1.0 - theta) * s_out
        utb = [theta * a + (1.0 - theta) * b for a, b in zip(ut_in, ut_out)]
    else:
        out = unb > 0
        sb = ca.if_else(out, s_in, s_out)
        utb = [ca.if_else(out, a, b) for a, b in zip(ut_in, ut_out)]
    rb = (ab * ab / (g * sb)) ** (1.0 / (g - 1.0))
    pb = rb * ab * ab / g
    unb_abs = unb + vn
    return [rb, *(unb_abs * n[k] + utb[k] for k in range(d)), pb]


def _left(PLL, PL, PR, opts):
    """MUSCL left face state ``P_L + psi(P_L - P_LL, P_R - P_L) / 2``, per component."""
    return [PL[k] + 0.5 * van_albada(PL[k] - PLL[k], PR[k] - PL[k], opts.limiter_eps2)
            for k in range(len(PL))]


def _right(PL, PR, PRR, opts):
    """MUSCL right face state ``P_R - psi(P_R - P_L, P_RR - P_R) / 2``, per component."""
    return [PR[k] - 0.5 * van_albada(PR[k] - PL[k], PRR[k] - PR[k], opts.limiter_eps2)
            for k in range(len(PL))]


def face_kernel(kind: str, opts: SchemeOptions, flux: FaceFlux | None = None,
                with_pinf_jacobian: bool = False, ndim: int = 2, antisymmetric: bool = False):
    """CasADi Functions ``(x[n_in], pinf[n_var]) -> F[n_var]`` and ``-> (F, J[n_var x n_in])``
    for one face kind in ``ndim`` dimensions (and ``-> dF/dpinf`` if
    ``with_pinf_jacobian``; only the far field depends on it). ``n_in = n_inputs(ndim)``.

    ``x = [w_a, w_b, w_c, w_d, S, vS, Sw, vSw]``: the four conserved states of the stencil
    (LL, L, R, RR), the face area vector, the face grid flux, and wall data (area vector and
    grid flux of the mirror face of the stencil; used by "nearwall").

    kinds
    -----
    interior : MUSCL from (LL, L, R, RR).
    nearwall : first face off a mirror boundary (wall, symmetry plane); LL is the mirror of
               L across that boundary face.
    wall     : mirror boundary face; slot c = first cell, d = second; ghost = mirror(c),
               W_L = mirror(W_R) (S points into the fluid).
    farfield : slot b = last cell (first order); W_R = Riemann-invariant boundary state (S
               points out of the fluid).

    ``antisymmetric`` (nearwall and wall only): the Jacobian ``J`` of a perturbation that is
    anti-mirrored across the boundary, as at a symmetry plane under antisymmetric motion of
    a symmetric steady flow. There the ghost perturbation is ``-M dP`` instead of ``+M dP``
    (M the velocity reflection), so every mirrored state is taken as ``mirror(2 P0 - P)``
    about the linearisation point ``P0 = P``: the flux ``F`` is unchanged and ``J`` is the
    anti-mirrored one, exactly. Only the state columns of ``J`` are meaningful for the
    symmetry-plane faces this serves (an antisymmetric motion does not move the plane).
    """
    flux = flux or RoeFlux()
    g = opts.gamma
    nv = n_var(ndim)
    x = ca.SX.sym("x", n_inputs(ndim))
    pinf = ca.SX.sym("pinf", nv)
    wa, wb, wc, wd = (x[nv * k:nv * k + nv] for k in range(4))
    o = 4 * nv
    S = [x[o + k] for k in range(ndim)]
    vS = x[o + ndim]
    Sw = [x[o + ndim + 1 + k] for k in range(ndim)]
    vSw = x[o + 2 * ndim + 1]
    Pa, Pb, Pc, Pd = (prim([w[k] for k in range(nv)], g) for w in (wa, wb, wc, wd))
    Pinf = [pinf[k] for k in range(nv)]
    second = opts.order == 2
    if antisymmetric and kind not in ("nearwall", "wall"):
        raise ValueError(f"an antisymmetric kernel exists for nearwall and wall faces, not {kind!r}")
    # x0: the linearisation point of an anti-mirrored ghost (substituted by x below)
    x0 = ca.SX.sym("x0", x.numel()) if antisymmetric else None

    def ghost(P, Sm, vSm):
        if not antisymmetric:
            return mirror(P, Sm, vSm)
        P0 = [ca.substitute(p_, x, x0) for p_ in P]
        return mirror([2.0 * a - b for a, b in zip(P0, P)], Sm, vSm)

    if kind == "interior" or kind == "nearwall":
        if kind == "nearwall":
            Pa = ghost(Pb, Sw, vSw)
        if second:
            WL = _left(Pa, Pb, Pc, opts)
            WR = _right(Pb, Pc, Pd, opts)
        else:
            WL, WR = Pb, Pc
    elif kind == "wall":
        if second:
            Pg = ghost(Pc, S, vS)
            WR = _right(Pg, Pc, Pd, opts)
        else:
            WR = Pc
        WL = ghost(WR, S, vS)
    elif kind == "farfield":
        WL = Pb
        WR = riemann_farfield(Pb, Pinf, S, vS, g, opts.farfield_blend)
    else:
        raise ValueError(f"unknown face kind {kind!r}")
    F = ca.densify(ca.vertcat(*flux.flux(WL, WR, S, vS, opts)))
    # dense: the mapped buffer output is read as a dense (n_var x n_in) column-major block
    J = ca.densify(ca.jacobian(F, x))
    name = f"face_{kind}_o{opts.order}_{ndim}d"
    if antisymmetric:
        F, J = (ca.substitute(e, x0, x) for e in (F, J))
        name += "_anti"
    fF = ca.Function(name, [x, pinf], [F], ["x", "pinf"], ["F"])
    fJ = ca.Function(name + "_jac", [x, pinf], [F, J], ["x", "pinf"], ["F", "J"])
    if with_pinf_jacobian:
        Jp = ca.densify(ca.jacobian(F, pinf))
        return fF, fJ, ca.Function(name + "_jac_pinf", [x, pinf], [Jp], ["x", "pinf"], ["Jp"])
    return fF, fJ
