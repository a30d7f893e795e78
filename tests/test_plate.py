"""Plate/shell structures: patch tests, Leissa's plate frequencies, connections, symmetry,
interface transfer and differentiable modes (casflutter.structure.plate, shell)."""

import time

import casadi as ca
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from casflutter.aero.base import Interface
from casflutter.structure.connections import LumpedMass, RigidLink, Spring6
from casflutter.structure.modes import ModeMap, normal_modes
from casflutter.structure.plate import (Planform, PlateMesh, PlateModel, PlatePoint,
                                        PlateRegion, mesh_planform, mirror_mesh,
                                        rectangle_mesh)
from casflutter.structure.shell import Material

ALU = Material.isotropic(70e9, 0.3, 2700.0)
ORTHO = Material(E1=130e9, E2=9e9, nu12=0.3, G12=5e9, G13=5e9, G23=3e9, density=1600.0)


def _with_triangles(mesh, elements):
    """The mesh with the quads ``elements`` split into two collapsed-quad triangles."""
    quads = [q for i, q in enumerate(mesh.elements) if i not in elements]
    region = [r for i, r in enumerate(mesh.region) if i not in elements]
    for i in elements:
        n0, n1, n2, n3 = mesh.elements[i]
        quads += [[n0, n1, n2, n2], [n0, n2, n3, n3]]
        region += [mesh.region[i]] * 2
    return PlateMesh(nodes=mesh.nodes, elements=np.array(quads), region=np.array(region),
                     region_names=mesh.region_names)


def _sparse_modes(model, k):
    K, M = model.sparse_matrices()
    lam = spla.eigsh(K, k, M, sigma=0, which="LM", tol=1e-14)[0]
    return np.sort(lam)


# -- patch tests --------------------------------------------------------------------------
ORTHO_30 = Material(E1=130e9, E2=9e9, nu12=0.3, G12=5e9, G13=5e9, G23=3e9, density=1600.0,
                    angle_deg=30.0)


@pytest.mark.parametrize("material", [ALU, ORTHO, ORTHO_30],
                         ids=["isotropic", "orthotropic", "orthotropic-30deg"])
def test_patch_constant_curvature_and_membrane_strain(material):
    """Boundary nodes take an exact state of constant curvature and membrane strain (zero
    transverse shear and drilling strain); the free interior nodes of a distorted mesh
    with two triangles must reproduce it, and the strain energy must be exact."""
    a, b, t = 2.0, 1.5, 0.05
    mesh = _with_triangles(rectangle_mesh(a, b, 4, 3, distort=0.35, seed=3), [5])
    model = PlateModel(mesh, (PlateRegion("plate", material, t),))
    x, y = mesh.nodes.T
    A, B, C = 0.3, -0.2, 0.15                     # w = (A x^2 + B y^2 + C x y) / 2
    a1, a2, b1, b2 = 1e-3, 2e-4, -3e-4, 5e-4      # u = a1 x + a2 y, v = b1 x + b2 y
    exact = np.column_stack([a1 * x + a2 * y, b1 * x + b2 * y,
                             0.5 * (A * x**2 + B * y**2 + C * x * y),
                             B * y + 0.5 * C * x, -(A * x + 0.5 * C * y),
                             np.full_like(x, 0.5 * (b1 - a2))]).ravel()
    K, _ = model.sparse_matrices()
    K = K.toarray()
    boundary = (x < 1e-9) | (x > a - 1e-9) | (y < 1e-9) | (y > b - 1e-9)
    known = np.repeat(boundary, 6)
    u = exact.copy()
    u[~known] = np.linalg.solve(K[np.ix_(~known, ~known)], -K[np.ix_(~known, known)] @ exact[known])
    assert np.max(np.abs(u - exact)) < 1e-10 * np.max(np.abs(exact))
    kappa = -np.array([A, B, C])
    eps = np.array([a1, b2, a2 + b1])
    Q = material.E1 * material.plane_stress()
    energy = 0.5 * a * b * (t**3 / 12 * kappa @ Q @ kappa + t * eps @ Q @ eps)
    assert 0.5 * exact @ K @ exact == pytest.approx(energy, rel=1e-10)


def test_element_rigid_body_modes():
    """Each element (a distorted quad, a triangle) has exactly six zero-energy modes."""
    mesh = _with_triangles(rectangle_mesh(1.0, 1.0, 2, 1, distort=0.0), [1])
    mesh = PlateMesh(nodes=mesh.nodes + np.array([[0.1, 0.0]]) * mesh.nodes[:, 1:2],
                     elements=mesh.elements, region=mesh.region, region_names=("plate",))
    for e in range(len(mesh.elements)):
        used, local = np.unique(mesh.elements[e], return_inverse=True)
        sub = PlateMesh(nodes=mesh.nodes[used], elements=local.reshape(1, 4),
                        region=np.zeros(1, int), region_names=("plate",))
        K, _ = PlateModel(sub, (PlateRegion("plate", ALU, 0.01),)).sparse_matrices()
        lam = np.linalg.eigvalsh(K.toarray())
        assert np.sum(np.abs(lam) < 1e-8 * lam.max()) == 6


# -- Leissa (1969) ------------------------------------------------------------------------
def _square(n, support, t=0.001):
    mesh = rectangle_mesh(1.0, 1.0, n, n)
    x, y = mesh.nodes.T
    edge = {"clamped": (x < 1e-9) | (x > 1 - 1e-9) | (y < 1e-9) | (y > 1 - 1e-9),
            "cantilever": y < 1e-9}[support]
    model = PlateModel(mesh, (PlateRegion("plate", ALU, t),),
                       clamped=tuple(np.flatnonzero(edge)))
    D = ALU.E1 * t**3 / (12 * (1 - ALU.nu12**2))
    return np.sqrt(_sparse_modes(model, 4)) * np.sqrt(ALU.density * t / D)  # a = 1 m


def test_leissa_clamped_square_plate():
    """lambda = omega a^2 sqrt(rho h / D) = 35.99 (Leissa, NASA SP-160, 1969, clamped square
    plate, mode 1). MITC4 converges from above at O(h^2); a/h = 1000 (thin)."""
    coarse, fine = _square(16, "clamped")[0], _square(32, "clamped")[0]
    assert 35.99 < fine < coarse
    assert fine == pytest.approx(35.99, rel=3e-3)
    richardson = (4 * fine - coarse) / 3
    assert richardson == pytest.approx(35.99, rel=1e-3)


def test_no_shear_locking():
    """MITC4 does not lock: a 16 x 16 clamped plate gives the same lambda_1 at a/h = 1e4 as
    at a/h = 1e3 (a locking element stiffens without bound as h -> 0)."""
    thin, thinner = _square(16, "clamped", t=1e-3)[0], _square(16, "clamped", t=1e-4)[0]
    assert thinner == pytest.approx(thin, rel=1e-3)


def test_leissa_cantilever_square_plate():
    """Cantilever square plate (one edge clamped), nu = 0.3: lambda = 3.494, 8.547, 21.44
    (Leissa, NASA SP-160, 1969). Leissa's values are Ritz upper bounds; the converged
    MITC4 values lie 0.5-0.7 % below them."""
    lam = _square(32, "cantilever")[:3]
    np.testing.assert_allclose(lam, [3.494, 8.547, 21.44], rtol=1e-2)
    assert np.all(lam < [3.494, 8.547, 21.44])


# -- connections and symmetry -------------------------------------------------------------
PLAN = Planform(root_chord=2.0, tip_chord=0.8, sweep_deg=30.0, semispan=4.0)
REGIONS = (PlateRegion("fuselage", ALU, 0.02), PlateRegion("wing", ALU, 0.008))


def _half_mesh():
    return mesh_planform(PLAN, (("fuselage", 0.2), ("wing", 1.0)), chordwise=4, spanwise=10)


def _connections(side):
    """Store on a rigid pylon at mid-span, a lumped mass near the tip, ground springs at
    the fuselage side: on the right (side = +1) or left (-1) wing, mirror images."""
    s = f"{'r' if side > 0 else 'l'}"
    y = 2.0 * side
    x_le, c = float(PLAN.leading_edge(y)), float(PLAN.chord(y))
    pylon, store = (x_le + 0.45 * c, y, -0.3), (x_le + 0.45 * c, y, -0.3)
    points = (PlatePoint(f"pylon_{s}", pylon), PlatePoint(f"store_{s}", store))
    inertia = ((20.0, 0.0, 3.0), (0.0, 80.0, 0.0), (3.0, 0.0, 90.0))   # Ixz is mirror-even
    masses = (LumpedMass(f"store_{s}", f"store_{s}", 150.0, (0.2, 0.05 * side, -0.1), inertia),
              LumpedMass(f"tip_{s}", (PLAN.leading_edge(3.6) + 0.3, 3.6 * side), 8.0,
                         (0.05, 0.02 * side, 0.0), ((0.1, 0, 0), (0, 0.2, 0), (0, 0, 0.3))))
    links = (RigidLink(f"pylon_{s}", f"pylon_{s}",
                       ((x_le + 0.25 * c, y), (x_le + 0.75 * c, y))),)
    y_f = 0.8 * side
    springs = (Spring6(f"store_{s}", f"pylon_{s}", f"store_{s}",
                       (2e6, 1e6, 3e6, 2e6, 5e5, 1e6)),
               Spring6(f"ground_le_{s}", (float(PLAN.leading_edge(y_f)), y_f), None,
                       (1e7,) * 6),
               Spring6(f"ground_te_{s}", (float(PLAN.leading_edge(y_f) + PLAN.chord(y_f)), y_f),
                       None, (0.0, 0.0, 1e7, 0.0, 0.0, 0.0)))
    return points, masses, links, springs


def _model(full, symmetry="none"):
    sides = (1, -1) if full else (1,)
    parts = [_connections(s) for s in sides]
    join = lambda k: tuple(x for p in parts for x in p[k])
    mesh = mirror_mesh(_half_mesh()) if full else _half_mesh()
    return PlateModel(mesh, REGIONS, points=join(0), masses=join(1), links=join(2),
                      springs=join(3), symmetry=symmetry)


def test_symmetric_and_antisymmetric_halves_give_the_full_spectrum():
    """Two swept wings joined through a fuselage plate, each with a store on a rigid pylon
    (six springs), a lumped mass and ground springs: the lowest eigenvalues of the full
    model are the union of the symmetric and antisymmetric half models' (rel 1e-8)."""
    k = 14
    full = _sparse_modes(_model(True), k)
    sym = _sparse_modes(_model(False, "symmetric"), k)
    anti = _sparse_modes(_model(False, "antisymmetric"), k)
    union = np.sort(np.concatenate([sym, anti]))[:k]
    np.testing.assert_allclose(union, full, rtol=1e-8)
    # both halves contribute, and differently (the centre plane conditions matter)
    assert np.sum(sym <= union[-1]) >= 4 and np.sum(anti <= union[-1]) >= 4
    assert abs(sym[0] / anti[0] - 1) > 1e-2


def test_half_model_symmetry_is_the_parity_of_the_full_models_heave():
    """The sense of each half model: the full model's modes whose heave w is even in y
    (w(x, -y) = w(x, y)) are the symmetric half model's, those with odd w the
    antisymmetric one's (u = w = theta_y = 0 on y = 0); the union test alone cannot tell a
    swapped pair of conditions."""
    k = 12
    full = _model(True)
    K, M = full.sparse_matrices()
    lam, vec = spla.eigsh(K, k, M, sigma=0, which="LM", tol=1e-14)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    n = full.mesh.n_nodes
    w = (full.transformation() @ vec).reshape(full.n_nodes, 6, k)[:n, 2]
    nodes = full.mesh.nodes
    mirror = np.array([full.mesh.nearest_node((x, -y)) for x, y in nodes])
    np.testing.assert_allclose(nodes[mirror], nodes * [1.0, -1.0], atol=1e-12)
    parity = np.einsum("nk,nk->k", w[mirror], w) / np.einsum("nk,nk->k", w, w)
    assert np.all(np.abs(np.abs(parity) - 1.0) < 1e-6)
    sym = _sparse_modes(_model(False, "symmetric"), k)
    anti = _sparse_modes(_model(False, "antisymmetric"), k)
    even, odd = lam[parity > 0], lam[parity < 0]
    assert even.size >= 4 and odd.size >= 4
    np.testing.assert_allclose(even, sym[:even.size], rtol=1e-8)
    np.testing.assert_allclose(odd, anti[:odd.size], rtol=1e-8)


def test_rigid_link_is_a_transformation_and_springs_are_parameters():
    """The pylon point moves rigidly with its wing nodes (u_d = u_i + theta_i x r, exact
    in every mode), K is exactly affine in a spring parameter, and a massless free point
    is refused."""
    model = _model(False, "symmetric")
    T = model.transformation()
    structure = model.structure()
    assert structure.ndof == T.shape[1] < model.n_full
    basis = normal_modes(structure, None, 4)
    u = (T @ basis.phi).reshape(model.n_nodes, 6, -1)
    pylon = model.node_of("pylon_r")
    xyz = model.node_xyz()
    for at in ((float(PLAN.leading_edge(2.0)) + 0.25 * float(PLAN.chord(2.0)), 2.0),):
        node = model.node_of(at)
        r = xyz[node] - xyz[pylon]
        moved = u[pylon, :3] + np.cross(u[pylon, 3:].T, r).T
        np.testing.assert_allclose(u[node, :3], moved, atol=1e-12 * np.abs(u).max())
        np.testing.assert_allclose(u[node, 3:], u[pylon, 3:], atol=1e-12 * np.abs(u).max())
    name = "springs.store_r.krx"
    K0, _ = structure.matrices()
    K1, _ = structure.matrices(structure.pack({name: 2 * structure.parameters[name]}))
    K2, _ = structure.matrices(structure.pack({name: 3 * structure.parameters[name]}))
    np.testing.assert_allclose(K2 - K1, K1 - K0, atol=1e-6 * np.abs(K0).max())
    assert np.abs(K1 - K0).max() > 0
    lonely = PlateModel(_half_mesh(), REGIONS, points=(PlatePoint("p", (0.0, 1.0, 0.0)),))
    with pytest.raises(ValueError, match="carries no mass"):
        lonely.structure()


# -- differentiable modes -----------------------------------------------------------------
def _small_wing():
    mesh = mesh_planform(PLAN, (("root", 0.4), ("pylon", 0.6), ("tip", 1.0)), chordwise=3,
                         spanwise=6)
    regions = tuple(PlateRegion(n, ALU, t) for n, t in (("root", 0.02), ("pylon", 0.015),
                                                        ("tip", 0.01)))
    points, masses, links, springs = _connections(1)
    root = tuple(np.flatnonzero(mesh.nodes[:, 1] < 1e-9))
    return PlateModel(mesh, regions, points=points, masses=masses, links=links,
                      springs=springs[:1], clamped=root)


def test_mode_derivatives_match_the_mode_map_and_finite_differences():
    """Sparse Nelson derivatives of omega and Phi equal ModeMap's implicit-function
    derivatives (CasADi), and d omega agrees with central differences of the eigh modes."""
    from casflutter.structure.sensitivity import mode_derivatives

    model = _small_wing()
    structure = model.structure()
    basis = normal_modes(structure, None, 4)
    names = ("regions.root.E", "regions.pylon.density", "regions.tip.thickness",
             "springs.store_r.krx", "masses.store_r.mass")
    fast = mode_derivatives(structure, None, names=names, omega=basis.omega, phi=basis.phi)
    theta = ca.MX.sym("theta", len(structure.names))
    omega, phi = ModeMap(structure, basis).function()(theta)
    jac = ca.Function("j", [theta], [ca.jacobian(omega, theta), ca.jacobian(ca.vec(phi), theta)])
    d_omega, d_phi = (np.asarray(a) for a in jac(structure.pack()))
    cols = [structure.index(n) for n in names]
    np.testing.assert_allclose(fast.domega, d_omega[:, cols], rtol=1e-6,
                               atol=1e-9 * np.abs(d_omega).max())
    d_phi = d_phi[:, cols].reshape(4, structure.ndof, len(names)).transpose(1, 0, 2)
    np.testing.assert_allclose(fast.dphi, d_phi, atol=1e-6 * np.abs(d_phi).max())
    for k, name in enumerate(names):
        h = 1e-5 * structure.parameters[name]
        up, down = (normal_modes(structure, structure.pack({name: structure.parameters[name] + s}),
                                 4, reference=basis).omega for s in (h, -h))
        np.testing.assert_allclose(fast.domega[:, k], (up - down) / (2 * h), rtol=1e-5,
                                   atol=1e-7 * np.abs(fast.domega).max())
    assert "regions.root.E" in fast.summary()


def test_frequencies_are_homogeneous_in_moduli_and_densities():
    """Scaling every E by s scales omega by sqrt(s), every density by 1/sqrt(s): the
    logarithmic derivatives over the regions sum to +omega/2 and -omega/2 (no springs,
    no lumped masses here)."""
    from casflutter.structure.sensitivity import mode_derivatives

    mesh = mesh_planform(PLAN, (("root", 0.4), ("pylon", 0.6), ("tip", 1.0)), chordwise=4,
                         spanwise=8)
    model = PlateModel(mesh, tuple(PlateRegion(n, ORTHO, 0.01) for n in ("root", "pylon", "tip")),
                       clamped=tuple(np.flatnonzero(mesh.nodes[:, 1] < 1e-9)))
    s = model.structure()
    E = [f"regions.{r}.E" for r in ("root", "pylon", "tip")]
    rho = [f"regions.{r}.density" for r in ("root", "pylon", "tip")]
    d = mode_derivatives(s, None, 5, names=E + rho)
    log = d.domega * d.theta[None, :]
    np.testing.assert_allclose(log[:, :3].sum(axis=1), d.omega / 2, rtol=1e-7)
    np.testing.assert_allclose(log[:, 3:].sum(axis=1), -d.omega / 2, rtol=1e-7)


def test_target_2000_dof_modes_and_six_derivatives_within_5_s():
    """Issue 12 target: a ~2000-DOF plate, 6 modes and their derivatives by 6 parameters
    (measured 0.15 s on one core; ModeMap's CasADi route takes ~45 s on this model)."""
    from casflutter.structure.sensitivity import mode_derivatives

    mesh = mesh_planform(Planform(4.0, 1.2, 40.0, 4.5), (("root", 0.4), ("pylon", 0.6),
                         ("tip", 1.0)), chordwise=10, spanwise=32)
    model = PlateModel(mesh, tuple(PlateRegion(n, ALU, t) for n, t in
                                   (("root", 0.03), ("pylon", 0.02), ("tip", 0.012))),
                       clamped=tuple(np.flatnonzero(mesh.nodes[:, 1] < 1e-9)))
    start = time.perf_counter()
    s = model.structure()
    d = mode_derivatives(s, None, 6, names=s.names[:6])
    elapsed = time.perf_counter() - start
    assert 1900 <= s.ndof <= 2200 and d.dphi.shape == (s.ndof, 6, 6)
    assert elapsed < 5.0


# -- interface transfer -------------------------------------------------------------------
def test_transfer_reproduces_rigid_section_motion_on_strip_points():
    """A rigid heave h and pitch alpha (nose up) of the swept plate, w = h - (x - x_r) alpha
    with theta_y = alpha, reaches the strip interface points (local-LE x) exactly."""
    model = PlateModel(_half_mesh(), REGIONS)
    y = np.linspace(0.1, 3.9, 7)
    x_ref = 0.3 * PLAN.chord(y)
    interface = Interface.sections(y, x_ref)
    T = model.transfer(interface)
    assert T.shape == (2 * y.size, model.ndof)
    h, alpha, x_r = 0.02, 0.01, 1.1
    x = model.mesh.nodes[:, 0]
    u = np.zeros((model.mesh.n_nodes, 6))
    u[:, 2] = h - (x - x_r) * alpha
    u[:, 4] = alpha
    got = T @ u.ravel()
    x_global = PLAN.leading_edge(y) + x_ref
    np.testing.assert_allclose(got[0::2], h - (x_global - x_r) * alpha, atol=1e-14)
    np.testing.assert_allclose(got[1::2], alpha, atol=1e-14)
    with pytest.raises(ValueError, match="outside the plate"):
        model.transfer(Interface.sections([4.5], [0.1]))


def test_mode_characterisation_of_a_plate_wing():
    """describe_modes names the cantilever wing's first mode bending and finds a torsion
    among the first four; tip quantities come per mode."""
    model = _small_wing()
    basis = normal_modes(model.structure(), None, 4, describe=model.describe_modes)
    assert basis.labels[0] == "1st bending"
    assert any("torsion" in label for label in basis.labels)
    tips = model.tip_quantities(basis.phi)
    assert tips["tip_le_bending"].shape == tips["tip_torsion"].shape == (4,)
    frac = model.energy_fractions(basis.phi)
    assert np.all((0 <= frac) & (frac <= 1)) and frac[0] < 0.2


# -- case schema and the command line -----------------------------------------------------
PLATE_CASE = {
    "name": "plate_dlm_small",
    "structure": {
        "model": "plate",
        "planform": {"root_chord": 2.0, "tip_chord": 0.8, "sweep_deg": 30.0, "semispan": 4.0},
        "mesh": {"chordwise": 4, "spanwise": 10},
        "regions": {"root": {"end": 0.4, "E": 7.0e10, "density": 2700.0, "thickness": 0.03},
                    "pylon": {"end": 0.6, "E": 7.0e10, "density": 2700.0, "thickness": 0.025},
                    "tip": {"end": 1.0, "E": 7.0e10, "density": 2700.0, "thickness": 0.02}},
        "points": {"pylon": {"x": 2.05, "y": 2.0, "z": -0.3},
                   "store": {"x": 2.05, "y": 2.0, "z": -0.3}},
        "masses": {"store": {"at": "store", "mass": 100.0, "offset": [0.1, 0.0, -0.05],
                             "inertia": [5.0, 40.0, 40.0]}},
        "links": {"pylon": {"independent": "pylon", "dependents": [[1.7, 2.0], [2.3, 2.0]]}},
        "springs": {"store": {"a": "pylon", "b": "store", "kx": 1e7, "ky": 1e7, "kz": 1e7,
                              "krx": 2e6, "kry": 2e6, "krz": 2e6}},
        "modes": 4,
    },
    "aero": {"model": "dlm", "chordwise": 3, "spanwise": 8, "lags": 3},
    "flight": {"speed": 100.0, "density": 1.225,
               "sweep": {"parameter": "speed", "start": 100.0, "stop": 160.0, "steps": 4}},
    "uncertain": [{"parameter": "regions.root.E", "distribution": "normal", "cov": 0.015},
                  {"parameter": "springs.store.krx", "distribution": "normal", "cov": 0.015}],
}


def _plate_case(**changes):
    import copy

    data = copy.deepcopy(PLATE_CASE)
    for path, value in changes.items():
        *head, last = path.split("__")
        node = data
        for key in head:
            node = node[key]
        if value is None:
            node.pop(last)
        else:
            node[last] = value
    return data


def test_plate_case_parameters_and_model():
    from casflutter.api import build_structural
    from casflutter.case import parse_case

    case = parse_case(_plate_case())
    p = case.parameters()
    assert p["regions.pylon.thickness"] == 0.025 and p["springs.store.krz"] == 2e6
    assert "springs.store.kx" in p and "masses.store.mass" in p
    new = case.with_parameters({"regions.tip.density": 2800.0, "springs.store.krx": 3e6})
    assert new.parameters()["regions.tip.density"] == 2800.0
    model = build_structural(case.structure)
    assert model.structure().parameters == p
    assert case.uncertain[1].std == pytest.approx(0.015 * 2e6)


@pytest.mark.parametrize("changes, where, text", [
    ({"structure__regions__tip__end": 0.9}, "structure.regions.tip.end", "must end at 1"),
    ({"structure__regions__pylon__end": 0.4}, "structure.regions.", "distinct ends"),
    ({"structure__regions__root__thickness": -1.0}, "structure.regions.root.thickness", ">="),
    ({"structure__regions__root__nu": 0.5, "structure__regions__root__E2": 1e13},
     "structure.regions.root.nu", "non-physical"),
    ({"structure__masses__store__at": "stor"}, "structure.masses.store.at", "did you mean"),
    ({"structure__masses__store__inertia": [1.0, -2.0, 1.0]},
     "structure.masses.store.inertia", "positive semidefinite"),
    ({"structure__masses__store__inertia": [[1, 0, 0], [0, 1, 0.5], [0, 0, 1]]},
     "structure.masses.store.inertia", "symmetric"),
    ({"structure__springs__store__a": [9.0, 2.0]}, "structure.springs.store.a",
     "outside the chord"),
    ({"structure__springs__store__b": [1.0, 5.0]}, "structure.springs.store.b",
     "outside the plate's span"),
    ({"structure__links__pylon__independent": "store"}, "structure.points.pylon",
     "carries no mass"),
    ({"structure__clamped": "none"}, "structure.clamped", "ground springs"),
    ({"structure__mesh__spanwise": 300}, "structure.mesh", "nodes exceed"),
    ({"structure__mesh__spanwise": 1, "structure__mesh__chordwise": 1, "structure__modes": 100},
     "structure.modes", "free DOFs"),
    ({"structure__planform__kink": 0.5}, "structure.planform.kink_chord", "together"),
    ({"structure__planform__kink": 0.5, "structure__planform__kink_chord": 1.2},
     "structure.planform.kink", "no kink"),
    ({"aero__taper": 0.5}, "aero.taper", "must match the plate planform"),
    ({"structure__symmetry": "antisymmetric"}, "aero.symmetry", "must be antisymmetric"),
    ({"structure__symmetry": "symmetric", "aero__symmetry": "none"}, "aero.symmetry",
     "must be symmetric for the symmetric half model"),
    ({"structure__springs__store__krq": 1.0}, "structure.springs.store.krq", "did you mean"),
    ({"uncertain": [{"parameter": "regions.root.E", "distribution": "uniform",
                     "lower": 1.0, "upper": 2e10}]}, "uncertain[0].lower", "bound of"),
])
def test_plate_case_errors_name_the_field(changes, where, text):
    from casflutter.case import parse_case
    from casflutter.errors import CaseError

    with pytest.raises(CaseError) as err:
        parse_case(_plate_case(**changes), "f.yaml")
    message = str(err.value)
    assert "\n" not in message and f"f.yaml: {where}" in message and text in message


def test_plate_case_runs_modes_and_track(tmp_path, capsys):
    import yaml

    from casflutter.cli import main

    path = tmp_path / "plate.yaml"
    path.write_text(yaml.safe_dump(PLATE_CASE))
    assert main(["modes", str(path), "--out", str(tmp_path), "--parameter",
                 "regions.root.E", "--range", "6e10", "8e10", "--steps", "3"]) == 0
    out = capsys.readouterr().out
    assert "1st bending" in out and (tmp_path / "mode_shapes.png").stat().st_size > 0
    assert (tmp_path / "mode_variation.png").stat().st_size > 0
    assert main(["track", str(path), "--out", str(tmp_path)]) == 0
    assert "tracked modes [1, 2, 3, 4]" in capsys.readouterr().out


def test_plate_problems_only_the_mesh_shows_are_case_errors(tmp_path, capsys):
    """Two link dependents on one node: found when the model is built, reported as one
    line naming the file and the section."""
    import yaml

    from casflutter.cli import main

    data = _plate_case(structure__links__pylon__dependents=[[2.0, 2.0], [2.01, 2.0]])
    path = tmp_path / "plate.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{path}: structure: links.pylon:" in err


def test_points_on_stretched_elements_are_found():
    """Interpolation at random points of a mesh of long thin elements reproduces a
    bilinear field and its slope exactly."""
    model = PlateModel(rectangle_mesh(20.0, 1.0, 2, 40), (PlateRegion("plate", ALU, 0.01),))
    rng = np.random.default_rng(1)
    xy = rng.uniform([0.0, 0.0], [20.0, 1.0], (50, 2))
    x, y = model.mesh.nodes.T
    u = np.zeros((model.mesh.n_nodes, 6))
    u[:, 2] = 0.1 + 0.02 * x - 0.3 * y
    np.testing.assert_allclose(model.interpolation_matrix(xy, "w") @ u.ravel(),
                               0.1 + 0.02 * xy[:, 0] - 0.3 * xy[:, 1], atol=1e-13)
    np.testing.assert_allclose(model.interpolation_matrix(xy, "dw_dx") @ u.ravel(), 0.02,
                               atol=1e-13)


def test_sparse_normal_modes_equal_the_dense_ones(monkeypatch):
    """Above SPARSE_ABOVE DOFs normal_modes uses shift-invert Lanczos: on a small wing with
    the threshold lowered it gives the dense path's modes (also when matched to a
    reference)."""
    from casflutter.structure import modes

    structure = _small_wing().structure()
    dense = normal_modes(structure, None, 5)
    monkeypatch.setattr(modes, "SPARSE_ABOVE", 50)
    sparse = normal_modes(structure, None, 5)
    np.testing.assert_allclose(sparse.omega, dense.omega, rtol=1e-10)
    np.testing.assert_allclose(sparse.phi, dense.phi, atol=1e-8 * np.abs(dense.phi).max())
    theta = structure.pack({"regions.tip.thickness": 0.011})
    matched = normal_modes(structure, theta, 5, reference=dense)
    monkeypatch.setattr(modes, "SPARSE_ABOVE", 10**6)
    np.testing.assert_allclose(matched.omega,
                               normal_modes(structure, theta, 5, reference=dense).omega,
                               rtol=1e-10)


def test_planform_mesh_follows_the_outline():
    """Kink and region boundaries are node lines, the chord at the kink is the given one,
    and the element areas add up to the area of the kinked outline."""
    plan = Planform(4.0, 1.0, 35.0, 5.0, kink=0.3, kink_chord=2.5)
    mesh = mesh_planform(plan, (("root", 0.45), ("pylon", 0.6), ("tip", 1.0)), chordwise=5,
                         spanwise=13)
    y = np.unique(mesh.nodes[:, 1])
    for eta in (0.3, 0.45, 0.6):
        assert np.min(np.abs(y - eta * 5.0)) < 1e-12
    at_kink = mesh.nodes[np.abs(mesh.nodes[:, 1] - 1.5) < 1e-12, 0]
    assert np.ptp(at_kink) == pytest.approx(2.5) and at_kink.min() == pytest.approx(
        1.5 * np.tan(np.radians(35.0)))
    X = mesh.nodes[mesh.elements]
    area = 0.5 * np.abs(np.sum(X[:, :, 0] * np.roll(X[:, :, 1], -1, 1)
                               - np.roll(X[:, :, 0], -1, 1) * X[:, :, 1], axis=1))
    assert area.sum() == pytest.approx(0.5 * 1.5 * (4.0 + 2.5) + 0.5 * 3.5 * (2.5 + 1.0))
    centre_y = X[:, :, 1].mean(axis=1) / 5.0
    names = np.array(mesh.region_names)[mesh.region]
    assert np.all(names[centre_y < 0.45] == "root") and np.all(names[centre_y > 0.6] == "tip")
    assert set(names[(centre_y > 0.45) & (centre_y < 0.6)]) == {"pylon"}


def test_store_on_ground_springs_is_a_rigid_body():
    """A store point alone (plate fully clamped), CG on the point or offset by r: its
    6x6 mass is m [1, -[r]x]^T [1, -[r]x] + blockdiag(0, I_cg) (the rigid body's kinetic
    energy) and its stiffness diag(k) of the ground spring."""
    from casflutter.structure.connections import skew

    mesh = rectangle_mesh(1.0, 1.0, 1, 1)
    k = np.array([1e6, 2e6, 3e6, 4e5, 5e5, 6e5])
    inertia = np.array([[10.0, 0.0, 1.0], [0.0, 20.0, 0.0], [1.0, 0.0, 30.0]])
    for offset in ((0.0, 0.0, 0.0), (0.3, -0.2, 0.5)):
        model = PlateModel(mesh, (PlateRegion("plate", ALU, 0.01),),
                           points=(PlatePoint("s", (0.5, 0.5, -1.0)),),
                           masses=(LumpedMass("s", "s", 100.0, offset, inertia),),
                           springs=(Spring6("g", "s", None, tuple(k)),),
                           clamped=tuple(range(mesh.n_nodes)))
        K, M = model.structure().matrices()
        R = np.hstack([np.eye(3), -skew(offset)])
        M_exact = 100.0 * R.T @ R
        M_exact[3:, 3:] += inertia
        np.testing.assert_allclose(M, M_exact, atol=1e-12 * np.abs(M_exact).max())
        np.testing.assert_allclose(K, np.diag(k), atol=1e-6)


def test_material_axes_rotate_the_moduli():
    """An isotropic lamina is the same at any angle; an orthotropic one at 90 deg is the
    lamina with E1 and E2 (and G13, G23) swapped; at 30 deg it keeps the strain energy of
    a strain given in its own axes."""
    iso = Material.isotropic(70e9, 0.3, 2700.0)
    turned = Material(E1=70e9, nu12=0.3, density=2700.0, angle_deg=37.0)
    np.testing.assert_allclose(turned.plane_stress(), iso.plane_stress(), atol=1e-14)
    np.testing.assert_allclose(turned.transverse_shear(), iso.transverse_shear(), atol=1e-14)
    o = ORTHO
    at90 = Material(E1=o.E1, E2=o.E2, nu12=o.nu12, G12=o.G12, G13=o.G13, G23=o.G23,
                    density=o.density, angle_deg=90.0)
    swapped = Material(E1=o.E2, E2=o.E1, nu12=o.nu12 * o.E2 / o.E1, G12=o.G12, G13=o.G23,
                       G23=o.G13, density=o.density)
    np.testing.assert_allclose(at90.plane_stress() * o.E1, swapped.plane_stress() * o.E2,
                               atol=1e-6 * o.E1)
    np.testing.assert_allclose(at90.transverse_shear() * o.E1,
                               swapped.transverse_shear() * o.E2, atol=1e-6 * o.E1)
    at30 = Material(E1=o.E1, E2=o.E2, nu12=o.nu12, G12=o.G12, G13=o.G13, G23=o.G23,
                    density=o.density, angle_deg=30.0)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    e1 = np.array([1e-3, 0.0, 0.0])              # pure strain along the fibre direction
    plate = np.array([c * c, s * s, 2 * c * s]) * 1e-3
    assert plate @ at30.plane_stress() @ plate == pytest.approx(e1 @ o.plane_stress() @ e1)


# -- plate against beam on the same doublet lattice -------------------------------------------
def _equivalent_cases():
    """A rectangular orthotropic plate wing (span direction stiff, E2 = E1, nu = 0) and a
    beam with its EI, mass and pitch inertia about mid-chord, GJ tuned to the plate's
    first torsion frequency (the clamped plate's root restrains warping); same DLM."""
    c, s, t, m = 1.8288, 6.096, 0.1, 35.71
    EI, GJ_plate = 9.77e6, 0.987e6
    aero = {"model": "dlm", "chordwise": 4, "spanwise": 12, "lags": 4}
    flight = {"speed": 150.0, "density": 1.225,
              "sweep": {"parameter": "speed", "start": 150.0, "stop": 240.0, "steps": 10}}
    E = 12 * EI / (t**3 * c)
    plate = {"name": "plate", "aero": aero, "flight": flight, "structure": {
        "model": "plate", "modes": 4,
        "planform": {"root_chord": c, "tip_chord": c, "semispan": s},
        "mesh": {"chordwise": 4, "spanwise": 12},
        "regions": {"wing": {"end": 1.0, "E": E, "E2": E, "nu": 0.0,
                             "G12": 3 * GJ_plate / (t**3 * c), "G13": E / 2.6,
                             "G23": E / 2.6, "angle_deg": 90.0, "density": m / (t * c),
                             "thickness": t}}}}
    beam = {"name": "beam", "aero": aero, "flight": flight, "structure": {
        "model": "beam", "semispan": s, "chord": c, "elastic_axis": 0.5,
        "centre_of_gravity": 0.5, "mass_per_length": m, "I_alpha": m * c**2 / 12,
        "EI": EI, "GJ": GJ_plate, "elements": 12, "modes": 4}}
    return plate, beam


def test_plate_and_equivalent_beam_flutter_alike_on_the_dlm():
    """An independent check of the plate's interface transfer (heave w, pitch theta_y at
    the strip points) and its signs: with matched bending and torsion frequencies the
    plate and the beam reach flutter at the same speed on the same doublet lattice
    (measured 0.02 % apart on 6 x 20 panels; here 4 x 12, 1 %)."""
    from casflutter.api import build_model, track_case
    from casflutter.case import parse_case

    plate_case, beam_case = _equivalent_cases()
    plate = build_model(parse_case(plate_case))
    f_plate = plate.basis.omega[:2]
    beam_case["structure"]["GJ"] *= (f_plate[1] / build_model(
        parse_case(beam_case)).basis.omega[1]) ** 2
    beam = build_model(parse_case(beam_case))
    np.testing.assert_allclose(beam.basis.omega[:2], f_plate, rtol=2e-3)
    onsets = []
    for model in (plate, beam):
        tracked = track_case(model)
        onsets.append([c.value for c in tracked.crossings if c.kind == "onset"][0])
    assert onsets[0] == pytest.approx(onsets[1], rel=1e-2)


def test_fighter_cases_differ_only_in_their_symmetry():
    """cases/fighter.yaml (antisymmetric) and fighter_symmetric.yaml are one wing: the same
    keys but for the two symmetry keys, the name, description and output directory."""
    import yaml

    from casflutter.case import _Loader, load_case

    anti, sym = (yaml.load(open(f"cases/{name}.yaml"), Loader=_Loader)  # noqa: S506
                 for name in ("fighter", "fighter_symmetric"))
    for data, symmetry in ((anti, "antisymmetric"), (sym, "symmetric")):
        assert data["structure"].pop("symmetry") == data["aero"].pop("symmetry") == symmetry
        for key in ("name", "description"):
            data.pop(key)
        data["analyses"].pop("output")
    assert anti == sym
    assert load_case("cases/fighter.yaml").structure.symmetry == "antisymmetric"


def test_fighter_antisymmetric_flutter_altitude():
    """`casflutter flutter cases/fighter.yaml`: the antisymmetric half model on the DLM with
    the anti-mirrored image flutters at 3.654 km in mode 2 (store pitch with the first wing
    torsion; representative structure, docs/validation.md). Regression, +-20 m."""
    from casflutter.api import build_model, flutter_case, track_case

    model = build_model("cases/fighter.yaml")
    assert model.aero.symmetry == model.structural.symmetry == "antisymmetric"
    points = [p for p in flutter_case(model, track_case(model)) if p.success]
    assert len(points) == 1
    assert points[0].mode == 2 and points[0].value == pytest.approx(3.6544, abs=0.02)
    assert points[0].frequency / (2 * np.pi) == pytest.approx(5.2415, rel=1e-3)
