"""Normal modes: mean modes, MAC identity, and a CasADi-differentiable map theta -> (omega, Phi).

Modes are mass-normalised (Phi^T M Phi = I). Identity and sign follow a reference basis:
the retained reference modes are matched by Hungarian assignment on the mass-weighted MAC
against a wider window of computed modes, and each matched mode takes the sign that makes
``phi^T M phi_ref > 0``.

The differentiable map solves ``(K - omega^2 M) phi = 0, phi^T M phi = 1`` for each
retained mode with a CasADi rootfinder (derivatives by the implicit function theorem,
i.e. Nelson's method). Its starting point is the exact eigh solution at theta, passed
through ``stop_diff``, so Newton starts converged and the branch is the MAC-matched one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import linear_sum_assignment

from casflutter.errors import NonPhysicalError
from casflutter.results import Result

__all__ = ["ModalBasis", "mac", "normal_modes", "ModeMap", "track_modes", "ModeVariation",
           "mode_variation"]


@dataclass(frozen=True)
class ModalBasis(Result):
    """Retained normal modes at one parameter point.

    omega : (m,) rad/s;  phi : (ndof, m) mass-normalised;  damping : (m,) modal ratios;
    theta : (n_theta,) packed parameters they belong to;  labels : mode descriptions.
    """

    omega: np.ndarray
    phi: np.ndarray
    damping: np.ndarray
    theta: np.ndarray
    labels: tuple = ()

    @property
    def n_modes(self) -> int:
        return self.omega.size

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def summary(self) -> str:
        lines = [" mode   f [Hz]      omega [rad/s]  description"]
        for j, (f, w) in enumerate(zip(self.frequency_hz, self.omega)):
            label = self.labels[j] if j < len(self.labels) else ""
            lines.append(f" {j + 1:4d}  {f:9.4f}  {w:14.4f}   {label}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"omega": self.omega.tolist(), "frequency_hz": self.frequency_hz.tolist(),
                "damping": self.damping.tolist(), "theta": self.theta.tolist(),
                "labels": list(self.labels)}


def mac(phi_a, phi_b, mass=None) -> np.ndarray:
    """Modal assurance criterion matrix (m_a, m_b), mass-weighted when ``mass`` is given."""
    phi_a = np.atleast_2d(np.asarray(phi_a).T).T
    phi_b = np.atleast_2d(np.asarray(phi_b).T).T
    wb = phi_b if mass is None else mass @ phi_b
    wa = phi_a if mass is None else mass @ phi_a
    cross = np.abs(phi_a.conj().T @ wb) ** 2
    na = np.real(np.einsum("im,im->m", phi_a.conj(), wa))
    nb = np.real(np.einsum("im,im->m", phi_b.conj(), wb))
    return cross / np.outer(na, nb)


def normal_modes(structure, theta=None, n_modes: int = 6, *, damping: float = 0.0,
                 reference: ModalBasis | None = None, window: int = 4,
                 describe=None) -> ModalBasis:
    """Retained normal modes of a :class:`ParametricStructure` at packed ``theta``.

    Without a reference the lowest ``n_modes`` are kept, signed so that the largest
    component is positive. With one, modes are matched to it (Hungarian on MAC over the
    lowest ``n_modes + window``) and sign-aligned.
    """
    theta = structure.pack() if theta is None else np.asarray(theta, dtype=float)
    n_window = min(n_modes + (window if reference is not None else 0), structure.ndof)
    K, M, lam, vec = _lowest_pairs(structure, theta, n_window)
    if reference is None:
        keep = np.arange(n_modes)
        vec = vec[:, keep]
        lam = lam[keep]
        signs = np.sign(vec[np.argmax(np.abs(vec), axis=0), np.arange(n_modes)])
    else:
        rows, cols = linear_sum_assignment(-mac(reference.phi, vec, M))
        vec, lam = vec[:, cols[np.argsort(rows)]], lam[cols[np.argsort(rows)]]
        signs = np.sign(np.einsum("im,im->m", vec, M @ reference.phi))
    vec = vec * np.where(signs == 0, 1.0, signs)
    # overflow in the refinement (entries near the float range) is caught just below
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        vec, lam = _refine(K, M, vec, lam)
    # a clamped structure has no rigid-body modes: a zero, negative or non-finite
    # eigenvalue means the parameters left the range where K and M are meaningful (e.g.
    # an inertia 1e300 against a stiffness 1e6); report it instead of printing 0 Hz or NaN
    bad = ~(np.isfinite(lam) & (lam > 0)) | ~np.all(np.isfinite(vec), axis=0)
    if bad.any():
        named = _named_values(structure, theta)
        raise NonPhysicalError(f"mode {int(np.argmax(bad)) + 1} has a non-positive or "
                               f"non-finite eigenvalue {lam[np.argmax(bad)]:.3g} "
                               f"(omega^2) at {named}")
    omega = np.sqrt(lam)
    labels = tuple(describe(vec, theta)) if describe is not None else ()
    return ModalBasis(omega=omega, phi=vec, damping=np.full(omega.size, float(damping)),
                      theta=theta, labels=labels)


def _massless_dofs(K, M, n_window):
    """Lowest modes when M is only semi-definite (massless DOFs: NASTRAN's lumped mass
    leaves bar rotations without inertia), from the inverse problem M x = mu K x with K
    positive definite, omega^2 = 1/mu over the largest mu. (None, None) when M is
    indefinite or K is not positive definite."""
    scale = float(np.max(np.abs(M))) if M.size else 0.0
    if scale == 0.0 or np.linalg.eigvalsh(M).min() < -1e-12 * scale:
        return None, None
    n = K.shape[0]
    try:
        mu, vec = sla.eigh(M, K, subset_by_index=[n - n_window, n - 1])
    except sla.LinAlgError:
        return None, None
    mu, vec = mu[::-1], vec[:, ::-1]
    if mu[-1] <= 0:
        return None, None
    vec = vec / np.sqrt(np.einsum("im,im->m", vec, M @ vec))
    return 1.0 / mu, vec


#: above this many DOFs the modes come from sparse shift-invert Lanczos instead of dense
#: eigh (beams stay below it: at most 1500 DOFs; a 2112-DOF plate: 0.2 s instead of 3 s)
SPARSE_ABOVE = 1500


def _lowest_pairs(structure, theta, n_window):
    """(K, M, lambda (n_window,), vectors) of the lowest eigenpairs; K, M dense or, for
    large structures, sparse CSC."""
    sparse = structure.ndof > SPARSE_ABOVE and n_window < structure.ndof // 2
    if sparse:
        from casflutter.structure.sensitivity import sparse_matrices

        K, M = sparse_matrices(structure, theta)
        finite = np.all(np.isfinite(K.data)) and np.all(np.isfinite(M.data))
    else:
        K, M = structure.matrices(theta)
        finite = np.all(np.isfinite(K)) and np.all(np.isfinite(M))
    if not finite:
        named = _named_values(structure, theta)
        raise NonPhysicalError(f"stiffness or mass matrix not finite at {named}")
    try:
        if not sparse:
            lam, vec = sla.eigh(K, M, subset_by_index=[0, n_window - 1])
        else:
            lam, vec = spla.eigsh(K, n_window, M, sigma=0.0, which="LM", tol=1e-13)
            order = np.argsort(lam)
            lam, vec = lam[order], vec[:, order]
            vec = vec / np.sqrt(np.einsum("im,im->m", vec, M @ vec))
    except sla.LinAlgError:
        lam, vec = (None, None) if sparse else _massless_dofs(K, M, n_window)
        if lam is None:
            named = _named_values(structure, theta)
            raise NonPhysicalError(f"mass matrix not positive definite at {named}") from None
    except (RuntimeError, spla.ArpackError) as exc:  # singular K: a mechanism
        named = _named_values(structure, theta)
        raise NonPhysicalError(f"no eigenvalues about 0 ({exc}) at {named}") from None
    return K, M, lam, vec


def _named_values(structure, theta, limit: int = 8) -> str:
    """``name=value, ...`` for messages; models with many parameters (plates) list the
    first ``limit`` and count the rest, so the message stays one readable line."""
    items = [f"{k}={v:.6g}" for k, v in zip(structure.names, theta)]
    more = f", ... ({len(items) - limit} more)" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


def _refine(K, M, vec, lam):
    """One step of inverse iteration and a Rayleigh quotient per mode.

    eigh's small eigenvalues carry an error of order eps * lambda_max / lambda (the beam's
    slope DOFs make K badly scaled); the refined pairs are accurate to round-off, which
    keeps finite-difference checks and sample-to-sample differences clean.
    """
    out = np.empty_like(vec)
    for j in range(vec.shape[1]):
        shifted = K - lam[j] * (1.0 + 1e-10) * M
        try:
            v = (spla.splu(sp.csc_matrix(shifted)).solve(M @ vec[:, j]) if sp.issparse(K)
                 else np.linalg.solve(shifted, M @ vec[:, j]))
        except (np.linalg.LinAlgError, RuntimeError):
            # exactly singular: a zero eigenvalue (a mechanism), which the caller reports
            out[:, j] = vec[:, j]
            continue
        v /= np.sqrt(v @ M @ v)
        out[:, j] = v * np.sign(v @ M @ vec[:, j])
    lam = np.einsum("im,im->m", out, K @ out) / np.einsum("im,im->m", out, M @ out)
    return out, lam


class _EighStart(ca.Callback):
    """theta -> scaled eigh solution matched to the reference (no derivatives: stop_diff)."""

    def __init__(self, mode_map: "ModeMap"):
        ca.Callback.__init__(self)
        self._map = mode_map
        self.construct("modes_start", {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(len(self._map.structure.parameters), 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self._map.n_unknowns, 1)

    def eval(self, args):
        basis = self._map.numeric(np.asarray(args[0]).ravel())
        return [ca.DM(self._map.scale_unknowns(basis.omega, basis.phi))]


@dataclass
class ModeMap:
    """Differentiable map theta -> (omega (m,), Phi (ndof, m)) following a reference basis."""

    structure: object
    reference: ModalBasis
    window: int = 4
    _built: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self._omega_ref = self.reference.omega.copy()
        self._phi_scale = np.max(np.abs(self.reference.phi), axis=0)
        K, _ = self.structure.matrices(self.reference.theta)
        # residual rows are scaled by |K|: stiffness and inertia terms nearly cancel, so
        # round-off is relative to the stiffness entries, not to the result
        self._stiffness_scale = float(np.max(np.abs(K)))

    @property
    def n_modes(self) -> int:
        return self.reference.n_modes

    @property
    def n_unknowns(self) -> int:
        return self.n_modes * (self.structure.ndof + 1)

    def numeric(self, theta) -> ModalBasis:
        """Modes at theta by eigh, matched to the reference (fast path, no CasADi)."""
        return normal_modes(self.structure, theta, self.n_modes, reference=self.reference,
                            window=self.window, damping=float(self.reference.damping[0])
                            if self.reference.n_modes else 0.0)

    def scale_unknowns(self, omega, phi) -> np.ndarray:
        psi = np.asarray(phi) / self._phi_scale
        s = np.asarray(omega) ** 2 / self._omega_ref**2
        return np.concatenate([psi.T.ravel(), s])

    def _unscale(self, x):
        n, m = self.structure.ndof, self.n_modes
        psi = ca.reshape(x[: n * m], n, m)
        phi = psi @ ca.diag(ca.DM(self._phi_scale))
        omega2 = x[n * m:] * ca.DM(self._omega_ref**2)
        return omega2, phi

    def function(self) -> ca.Function:
        """CasADi Function ``theta -> (omega, phi)``; differentiable to any order in theta."""
        if "modes" in self._built:
            return self._built["modes"]
        n_theta = len(self.structure.parameters)
        x = ca.MX.sym("x", self.n_unknowns)
        theta = ca.MX.sym("theta", n_theta)
        K, M = self.structure.matrices_function()(theta)
        omega2, phi = self._unscale(x)
        residual = []
        for j in range(self.n_modes):
            phi_j = phi[:, j]
            r = (K @ phi_j - omega2[j] * (M @ phi_j)) / (self._stiffness_scale
                                                        * self._phi_scale[j])
            residual.append(r)
        for j in range(self.n_modes):
            residual.append(ca.bilin(M, phi[:, j], phi[:, j]) - 1.0)
        g = ca.Function("mode_residual", [x, theta], [ca.vertcat(*residual)])
        solver = ca.rootfinder("mode_solver", "newton", g,
                               {"abstol": 1e-12, "abstolStep": 1e-14, "max_iter": 20,
                                "error_on_fail": True})
        start = _EighStart(self)
        x_sol = solver(ca.stop_diff(start(theta), 1), theta)
        omega2_sol, phi_sol = self._unscale(x_sol)
        fn = ca.Function("modes", [theta], [ca.sqrt(omega2_sol), phi_sol],
                         ["theta"], ["omega", "phi"])
        # references keep the Callback alive with the Function (docs/architecture.md §7)
        self._built.update(modes=fn, start=start, solver=solver, residual=g)
        return fn


def track_modes(structure, name: str, values, n_modes: int = 6, *, window: int = 4,
                describe=None) -> list[ModalBasis]:
    """Modes along a sweep of one named parameter, identity kept by MAC continuation."""
    bases = []
    reference = None
    for value in np.asarray(values, dtype=float):
        theta = structure.pack({name: value})
        basis = normal_modes(structure, theta, n_modes, reference=reference, window=window,
                             describe=describe)
        if reference is None:
            basis = normal_modes(structure, theta, n_modes, describe=describe)
        bases.append(basis)
        reference = basis
    return bases


@dataclass(frozen=True)
class ModeVariation(Result):
    """Frequencies, tip LE bending and tip torsion of tracked modes versus a parameter.

    values : (k,); omega, tip_le_bending, tip_torsion : (k, m); labels : nominal descriptions.
    """

    parameter: str
    values: np.ndarray
    omega: np.ndarray
    tip_le_bending: np.ndarray
    tip_torsion: np.ndarray
    labels: tuple

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def summary(self) -> str:
        m = self.omega.shape[1]
        head = f" {self.parameter:>14s} " + "".join(f"  f{j + 1} [Hz]" for j in range(m))
        rows = [head]
        for v, f in zip(self.values, self.frequency_hz):
            rows.append(f" {v:14.6g} " + "".join(f" {fj:9.4f}" for fj in f))
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "values": self.values.tolist(),
                "frequency_hz": self.frequency_hz.tolist(),
                "tip_le_bending": self.tip_le_bending.tolist(),
                "tip_torsion": self.tip_torsion.tolist(), "labels": list(self.labels)}


def mode_variation(model, name: str, values, n_modes: int | None = None) -> ModeVariation:
    """Characterise mode variation of a structural model (beam or section) versus ``name``."""
    structure = model.structure()
    n_modes = model.n_modes if n_modes is None else n_modes
    bases = track_modes(structure, name, values, n_modes, describe=model.describe_modes)
    tips = [model.tip_quantities(b.phi) for b in bases]
    return ModeVariation(parameter=name, values=np.asarray(values, dtype=float),
                         omega=np.array([b.omega for b in bases]),
                         tip_le_bending=np.array([t["tip_le_bending"] for t in tips]),
                         tip_torsion=np.array([t["tip_torsion"] for t in tips]),
                         labels=bases[0].labels)
