"""Wing-box beam: section properties, frequencies, sweep, transfer and derivatives."""

from math import cos, radians, sin

import numpy as np
import pytest
import scipy.linalg as sla

from casflutter.aero.base import Interface, InterfaceDof
from casflutter.structure.modes import ModeMap, normal_modes
from casflutter.structure.wingbox import LumpedMass, DistributedMass, WingboxBeam, box_section

#: a uniform unswept box: 4 m chord, spars at 20 / 60 % (1.6 m wide), 0.4 m deep
UNIFORM = dict(semispan=12.0, root_chord=4.0, taper=1.0, sweep_deg=0.0, elastic_axis=0.4,
               front_spar=0.2, rear_spar=0.6, front_height=0.1, rear_height=0.1,
               skin_thickness=0.006, spar_thickness=0.01, rho=2700.0, E=70e9, G=27e9)


def families(beam, n):
    """Lowest n frequencies (rad/s) of each DOF family of an uncoupled beam."""
    K, M = beam.structure().matrices()
    out = {}
    for name, local in (("flap", (0, 1)), ("chord", (2, 3)), ("torsion", (4,))):
        sel = np.zeros(beam.ndof, bool)
        for j in local:
            sel[j::5] = True
        out[name] = np.sqrt(sla.eigh(K[np.ix_(sel, sel)], M[np.ix_(sel, sel)],
                                     eigvals_only=True, subset_by_index=[0, n - 1]))
    return out


def test_rectangular_box_matches_hand_formulas():
    W, H, ts, tw = 1.6, 0.4, 0.006, 0.01
    box = box_section(-0.8, 0.8, H, H, ts, tw)
    assert box.area == pytest.approx(2 * W * ts + 2 * H * tw, rel=1e-14)
    assert box.centroid == pytest.approx(0.0, abs=1e-15)
    assert box.I_flap == pytest.approx(W * ts * H**2 / 2 + tw * H**3 / 6, rel=1e-13)
    assert box.I_chord == pytest.approx(ts * W**3 / 6 + tw * H * W**2 / 2, rel=1e-13)
    assert box.J == pytest.approx(4 * (W * H) ** 2 / (2 * H / tw + 2 * W / ts), rel=1e-13)
    assert box.polar == pytest.approx(box.I_flap + box.I_chord, rel=1e-13)
    # moving the reference point moves the centroid and the polar moment (parallel axes),
    # not I_chord or J
    moved = box_section(-0.3, 1.3, H, H, ts, tw)
    assert moved.centroid == pytest.approx(0.5, rel=1e-13)
    assert moved.I_chord == pytest.approx(box.I_chord, rel=1e-12)
    assert moved.polar == pytest.approx(box.polar + box.area * 0.25, rel=1e-12)
    # smeared stringers (area r times the skin's) thicken the skins for A and I, not for J
    r = 1.5
    stiff = box_section(-0.8, 0.8, H, H, ts, tw, stringers=r)
    assert stiff.I_flap == pytest.approx(W * ts * (1 + r) * H**2 / 2 + tw * H**3 / 6)
    assert stiff.area == pytest.approx(2 * W * ts * (1 + r) + 2 * H * tw)
    assert stiff.J == pytest.approx(box.J, rel=1e-14)


def test_trapezoidal_box_centroid_and_bredt():
    # unequal spars: centroid toward the deeper (front) spar; J by Bredt-Batho by hand
    hf, hr, nf, nr, ts, tw = 0.5, 0.3, 0.0, 2.0, 0.004, 0.008
    box = box_section(nf, nr, hf, hr, ts, tw)
    skin = np.hypot(2.0, 0.1)
    area = tw * (hf + hr) + 2 * ts * skin
    assert box.area == pytest.approx(area, rel=1e-14)
    assert box.centroid == pytest.approx((tw * hr * 2.0 + 2 * ts * skin * 1.0) / area,
                                         rel=1e-13)
    assert box.centroid < 1.0
    enclosed = 2.0 * (hf + hr) / 2
    assert box.J == pytest.approx(4 * enclosed**2 / ((hf + hr) / tw + 2 * skin / ts),
                                  rel=1e-13)


def test_uniform_wingbox_matches_cantilever_and_torsion_closed_forms():
    beam = WingboxBeam(**UNIFORM, elements=40)
    box = beam.section(0.0)
    L = beam.axis_length
    m = UNIFORM["rho"] * box.area
    f = families(beam, 3)
    beta = np.array([1.8751040687, 4.6940911330, 7.8547574382])
    flap = beta**2 * np.sqrt(UNIFORM["E"] * box.I_flap / (m * L**4))
    chord = beta**2 * np.sqrt(UNIFORM["E"] * box.I_chord / (m * L**4))
    torsion = (2 * np.arange(1, 4) - 1) * np.pi / (2 * L) * np.sqrt(
        UNIFORM["G"] * box.J / (UNIFORM["rho"] * box.polar))
    np.testing.assert_allclose(f["flap"], flap, rtol=2e-6)
    np.testing.assert_allclose(f["chord"], chord, rtol=2e-6)
    # linear torsion elements converge from above at O(h^2): 40 elements, 3rd mode 0.35 %
    np.testing.assert_allclose(f["torsion"], torsion, rtol=4e-3)
    assert np.all(f["torsion"] >= torsion)
    # the box's CG is on the elastic axis: K and M decouple, the full spectrum is the union
    full = normal_modes(beam.structure(), None, 6).omega      # refined eigenpairs
    union = np.sort(np.concatenate(list(f.values())))[:6]
    np.testing.assert_allclose(full, union, rtol=1e-6)     # eigh on the blocks: ~1e-7


def test_swept_beam_has_the_frequencies_of_the_unswept_beam_along_its_axis():
    sweep = 30.0
    lam = cos(radians(sweep))
    swept = WingboxBeam(**{**UNIFORM, "sweep_deg": sweep}, elements=16,
                        masses=(LumpedMass("engine", 3000.0, 4.0, -1.5, -1.0, 400.0, 200, 300),))
    # the same normal sections: the normal cut is the streamwise one with chordwise
    # lengths x cos L, so the unswept twin has chord c cos L and height fractions / cos L
    twin = WingboxBeam(**{**UNIFORM, "semispan": UNIFORM["semispan"] / lam,
                          "root_chord": UNIFORM["root_chord"] * lam,
                          "front_height": UNIFORM["front_height"] / lam,
                          "rear_height": UNIFORM["rear_height"] / lam}, elements=16)
    assert swept.axis_length == pytest.approx(twin.axis_length, rel=1e-14)
    K1, M1 = swept.structure().matrices()
    K2, M2 = twin.structure().matrices()
    np.testing.assert_allclose(K1, K2, rtol=1e-12, atol=1e-9 * np.abs(K2).max())
    # without lumped masses the mass matrices agree too
    bare = WingboxBeam(**{**UNIFORM, "sweep_deg": sweep}, elements=16)
    _, M0 = bare.structure().matrices()
    np.testing.assert_allclose(M0, M2, rtol=1e-12, atol=1e-12 * np.abs(M2).max())
    f0 = sla.eigh(K1, M0, eigvals_only=True, subset_by_index=[0, 7])
    f2 = sla.eigh(K2, M2, eigvals_only=True, subset_by_index=[0, 7])
    np.testing.assert_allclose(f0, f2, rtol=1e-10)


def test_streamwise_transfer_is_a_small_rigid_rotation():
    from scipy.spatial.transform import Rotation

    beam = WingboxBeam(**{**UNIFORM, "sweep_deg": 28.0, "taper": 0.4}, elements=10)
    L = radians(beam.axis_sweep_deg)
    e_s, e_n = np.array([sin(L), cos(L), 0.0]), np.array([cos(L), -sin(L), 0.0])
    y0 = 7.3
    u = np.random.default_rng(1).normal(size=beam.ndof) * 1e-7
    w, slope, theta = (float((beam.point_matrix([y0], q) @ u)[0])
                       for q in ("heave", "slope", "twist"))
    # the section turned as a rigid body by the finite rotation of vector w' e_n + theta e_s
    # (flap slope about the in-plane normal, twist about the axis), translated by w
    rotation = Rotation.from_rotvec(slope * e_n + theta * e_s)
    x_ea = beam.x_elastic_axis(y0)
    for x in (0.0, 0.7, 2.5):
        arm = np.array([x - x_ea, 0.0, 0.0])                 # streamwise, in the wing plane
        dz_rigid = w + (rotation.apply(arm) - arm)[2]
        iface = Interface((InterfaceDof("heave", y0, x),))
        dz = float((beam.transfer(iface) @ u)[0])
        assert dz == pytest.approx(dz_rigid, rel=1e-6, abs=1e-6 * abs(w))
    # the streamwise pitch is the nose-up rotation about +y, theta cos L - w' sin L
    pitch = float((beam.transfer(Interface((InterfaceDof("pitch", y0, 1.0),))) @ u)[0])
    assert pitch == pytest.approx(rotation.as_rotvec()[1], rel=1e-12)
    assert pitch == pytest.approx(theta * cos(L) - slope * sin(L), rel=1e-12)
    # aft sweep: an upward bending slope alone pitches the streamwise section nose down
    bend = np.zeros(beam.ndof)
    bend[1::5] = 1e-3
    assert float((beam.point_matrix([y0], "pitch") @ bend)[0]) < 0


def test_point_matrix_interpolates_hermite_exactly():
    beam = WingboxBeam(**{**UNIFORM, "sweep_deg": 25.0}, elements=6)
    lam = cos(radians(beam.axis_sweep_deg))
    s_nodes = beam.nodes[1:] / lam
    # w(s) = s^3 on the nodes (value and slope) is reproduced between them by the cubics
    u = np.zeros(beam.ndof)
    u[0::5], u[1::5] = s_nodes**3, 3 * s_nodes**2
    y = np.linspace(0.0, beam.semispan, 37)
    np.testing.assert_allclose(beam.point_matrix(y, "heave") @ u, (y / lam) ** 3,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(beam.point_matrix(y, "slope") @ u, 3 * (y / lam) ** 2,
                               rtol=1e-12, atol=1e-12)


def test_scaling_identities_when_only_the_box_carries_mass():
    beam = WingboxBeam(**{**UNIFORM, "sweep_deg": 27.0, "taper": 0.3, "wall_taper": 0.5,
                          "front_height": 0.12, "rear_height": 0.08,
                          "elastic_axis": 0.35}, elements=12)
    s = beam.structure()
    base = normal_modes(s, None, 6).omega
    scaled = normal_modes(s, s.pack({"E": 1.21 * 70e9, "G": 1.21 * 27e9}), 6).omega
    np.testing.assert_allclose(scaled, 1.1 * base, rtol=1e-10)
    heavy = normal_modes(s, s.pack({"rho": 4 * 2700.0}), 6).omega
    np.testing.assert_allclose(heavy, 0.5 * base, rtol=1e-10)
    # with a non-structural mass the density scaling breaks
    fuel = WingboxBeam(**{**UNIFORM, "sweep_deg": 27.0}, elements=12,
                       distributed=(DistributedMass("fuel", 400.0, 100.0, 0.0, 0.7, 0.4),))
    sf = fuel.structure()
    w0 = normal_modes(sf, None, 4).omega
    w1 = normal_modes(sf, sf.pack({"rho": 4 * 2700.0}), 4).omega
    assert np.all(w1 > 0.5 * w0 * 1.01)


def _fuel_and_engine_beam():
    """(beam, u, engine, integral): a swept tapered box with fuel and an engine, the unit
    heave u of every free node (w = 1 beyond the root element, the Hermite shape
    3 xi^2 - 2 xi^3 inside it) and ``integral(power)``: int mu shape^power ds over the
    axis by Gauss quadrature, independently of the FE matrices."""
    dm = DistributedMass("fuel", 500.0, 200.0, 0.0, 1.0, 0.45)
    engine = LumpedMass("engine", 4000.0, 6.0, -2.0, -1.2)
    beam = WingboxBeam(**{**UNIFORM, "taper": 0.5, "sweep_deg": 20.0}, elements=30,
                       distributed=(dm,), masses=(engine,))
    u = np.zeros(beam.ndof)
    u[0::5] = 1.0
    lam = cos(radians(beam.axis_sweep_deg))
    l1 = beam.element_length

    def mu(s):             # mass per unit axis length: box walls + fuel (per span x cos L)
        y = s * lam
        return (UNIFORM["rho"] * beam.section(y).area
                + (500.0 + (200.0 - 500.0) * y / beam.semispan) * lam)

    xg, wg = np.polynomial.legendre.leggauss(40)
    s_out = 0.5 * (xg + 1) * (beam.axis_length - l1) + l1
    s_in, xi = 0.5 * (xg + 1) * l1, 0.5 * (xg + 1)

    def integral(power):
        outer = 0.5 * (beam.axis_length - l1) * np.sum(wg * mu(s_out))
        return outer + 0.5 * l1 * np.sum(wg * mu(s_in) * (3 * xi**2 - 2 * xi**3) ** power)

    return beam, u, engine, integral


def test_mass_matrix_integrates_the_box_and_non_structural_masses():
    beam, u, engine, integral = _fuel_and_engine_beam()
    _, M = beam.structure().matrices()
    # the engine moves with the axis (no slope or twist): its whole mass
    assert u @ M @ u == pytest.approx(integral(2) + engine.mass, rel=1e-12)


def test_weight_load_integrates_every_mass_against_a_virtual_heave():
    """W . u = int mu u_z ds + m_engine for the free-node unit heave u (W is the
    consistent load of the clamped root's rigid translation too, so the root element's
    shape enters linearly, not squared as in u^T M u)."""
    beam, u, engine, integral = _fuel_and_engine_beam()
    st = beam.structure()
    W = np.asarray(st.weight_function()(st.pack())).ravel()
    assert W @ u == pytest.approx(integral(1) + engine.mass, rel=1e-12)


def test_cantilever_under_its_own_weight_is_nodally_exact():
    """Hermite elements with consistent loads give the exact nodal deflection of a
    uniformly loaded cantilever: tip w = -mu g L^4/(8 EI), slope -mu g L^3/(6 EI)."""
    beam = WingboxBeam(**UNIFORM, elements=12)
    st = beam.structure()
    K, _ = st.matrices()
    g = 9.80665
    u = np.linalg.solve(K, -g * np.asarray(st.weight_function()(st.pack())).ravel())
    box = beam.section(0.0)
    mu, L, EI = UNIFORM["rho"] * box.area, beam.axis_length, UNIFORM["E"] * box.I_flap
    assert u[-5] == pytest.approx(-mu * g * L**4 / (8 * EI), rel=1e-10)
    assert u[-4] == pytest.approx(-mu * g * L**3 / (6 * EI), rel=1e-10)


def test_derivatives_of_modes_in_rho_E_G_match_finite_differences():
    beam = WingboxBeam(**{**UNIFORM, "sweep_deg": 27.0, "taper": 0.3, "wall_taper": 0.5,
                          "front_height": 0.12, "rear_height": 0.08, "elastic_axis": 0.37},
                       elements=8, distributed=(DistributedMass("fuel", 800.0, 200.0, 0.0,
                                                                0.7, 0.42, 0.1),),
                       masses=(LumpedMass("engine", 5000.0, 4.0, -2.5, -1.5, 800.0, 300.0,
                                          900.0),))
    s = beam.structure()
    reference = normal_modes(s, None, 5)
    fn = ModeMap(s, reference).function()
    theta = s.pack()
    import casadi as ca

    x = ca.MX.sym("x", theta.size)
    omega, phi = fn(x)
    jac = ca.Function("j", [x], [ca.jacobian(omega, x), ca.jacobian(ca.vec(phi), x)])
    jw, jp = (np.asarray(a) for a in jac(theta))
    for name in ("rho", "E", "G", "masses.engine.x", "distributed.fuel.factor"):
        i = s.index(name)
        h = 1e-4 * abs(theta[i])
        plus, minus = theta.copy(), theta.copy()
        plus[i] += h
        minus[i] -= h
        bp, bm = (normal_modes(s, t, 5, reference=reference) for t in (plus, minus))
        fd_w = (bp.omega - bm.omega) / (2 * h)
        fd_p = ((bp.phi - bm.phi) / (2 * h)).T.ravel()
        assert np.max(np.abs(jw[:, i] - fd_w)) <= 1e-6 * np.max(np.abs(fd_w)), name
        assert np.max(np.abs(jp[:, i] - fd_p)) <= 1e-5 * np.max(np.abs(fd_p)), name


def test_mode_names_and_energy_fractions():
    beam = WingboxBeam(**UNIFORM, elements=20)
    basis = normal_modes(beam.structure(), None, 6)
    frac = beam.energy_fractions(basis.phi)
    np.testing.assert_allclose(sum(frac.values()), 1.0, rtol=1e-12)
    names = beam.describe_modes(basis.phi)
    assert names[0] == "1st bending"
    assert sum("torsion" in n for n in names) >= 1


def test_lumped_mass_moves_as_a_point_on_a_rigid_arm():
    engine = LumpedMass("engine", 3500.0, 5.2, -2.1, -1.3, 700.0, 250.0, 800.0)
    beam = WingboxBeam(**{**UNIFORM, "sweep_deg": 31.0, "taper": 0.35}, elements=9,
                       masses=(engine,))
    bare = WingboxBeam(**{**UNIFORM, "sweep_deg": 31.0, "taper": 0.35}, elements=9)
    M_engine = beam.structure().matrices()[1] - bare.structure().matrices()[1]
    L = radians(beam.axis_sweep_deg)
    e_s, e_n, e_z = (np.array([sin(L), cos(L), 0.0]), np.array([cos(L), -sin(L), 0.0]),
                     np.array([0.0, 0.0, 1.0]))
    u = np.random.default_rng(3).normal(size=beam.ndof)
    q = {k: float((beam.point_matrix([engine.y], k) @ u)[0])
         for k in ("heave", "slope", "chord", "chord_slope", "twist")}
    omega = q["slope"] * e_n + q["twist"] * e_s - q["chord_slope"] * e_z
    arm = engine.x * np.array([1.0, 0.0, 0.0]) + engine.z * e_z      # streamwise x, up z
    velocity = q["chord"] * e_n + q["heave"] * e_z + np.cross(omega, arm)
    spin = (engine.pitch_inertia * (omega @ e_s) ** 2 + engine.roll_inertia * (omega @ e_n) ** 2
            + engine.yaw_inertia * (omega @ e_z) ** 2)
    assert u @ M_engine @ u == pytest.approx(engine.mass * velocity @ velocity + spin,
                                             rel=1e-12)


# -- case file, API and aerodynamic models ------------------------------------------------

from pathlib import Path  # noqa: E402

import yaml  # noqa: E402

from casflutter.case import load_case, parse_case  # noqa: E402
from casflutter.errors import CaseError  # noqa: E402

CASE = Path(__file__).resolve().parents[1] / "cases" / "transport_wing_dlm.yaml"


def _data():
    """The case file as a mapping, read with the case loader's YAML 1.2 rules."""
    from casflutter.case import _Loader

    return yaml.load(CASE.read_text(), Loader=_Loader)  # noqa: S506 - SafeLoader subclass


def _coarse(data=None):
    """The transport wing on a coarse lattice and mesh (fast)."""
    data = _data() if data is None else data
    data["structure"].update(elements=10, modes=5)
    data["aero"].update(chordwise=4, spanwise=12, frequencies=8, lags=4)
    return data


@pytest.mark.parametrize("where, value, field", [
    (("structure", "rear_spar"), 0.1, "structure.rear_spar"),
    (("structure", "elastic_axis"), 0.7, "structure.elastic_axis"),
    (("structure", "modes"), 200, "structure.modes"),
    (("structure", "rho"), -5.0, "structure.rho"),
    (("structure", "masses", "engine", "y"), 30.0, "structure.masses.engine.y"),
    (("structure", "masses", "engine", "x"), -15.0, "structure.masses.engine.x"),
    (("structure", "masses", "engine", "massa"), 1.0, "structure.masses.engine.massa"),
    (("structure", "distributed", "fuel", "end"), 0.0, "structure.distributed.fuel.end"),
    (("aero", "taper"), 0.5, "aero.taper"),
    (("aero", "sweep_deg"), 20.0, "aero.sweep_deg"),
])
def test_wingbox_case_errors_name_the_field(where, value, field):
    data = _data()
    node = data
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    with pytest.raises(CaseError) as err:
        parse_case(data, "w.yaml")
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"w.yaml: {field}"), message


def test_strip_theory_refuses_a_swept_wingbox_and_euler_any():
    data = _data()
    data["aero"] = {"model": "strip", "strips": 10}
    with pytest.raises(CaseError, match="aero.model: strip theory has no sweep model"):
        parse_case(data, "w.yaml")
    data["aero"] = {"model": "euler", "airfoil": "naca0012"}
    with pytest.raises(CaseError, match="aero.model: euler is not available for wingbox"):
        parse_case(data, "w.yaml")


def test_with_parameters_reaches_grouped_parameters():
    case = load_case(CASE)
    assert {"rho", "E", "G", "masses.engine.mass", "distributed.fuel.factor"} <= set(
        case.parameters())
    new = case.with_parameters({"rho": 2700.0, "masses.engine.x": -2.0,
                                "distributed.fuel.factor": 0.5})
    assert new.structure.rho == 2700.0
    assert new.structure.masses[0].x == -2.0 and new.structure.distributed[0].factor == 0.5
    with pytest.raises(CaseError, match=r"structure.masses.engine.x: must be within 2 local"):
        case.with_parameters({"masses.engine.x": -50.0})
    with pytest.raises(CaseError, match=r"structure.Rho: unknown parameter; did you mean"):
        case.with_parameters({"Rho": 2700.0})


def test_unswept_wingbox_on_tapered_strips():
    from casflutter.api import build_model

    data = _coarse()
    data["structure"]["sweep_deg"] = 0.0
    data["aero"] = {"model": "strip", "strips": 12, "compressibility": "prandtl_glauert"}
    model = build_model(parse_case(data, "w.yaml"))
    wing, strips = model.structural, model.aero
    np.testing.assert_allclose(2 * strips.semichord, wing.chord(strips.y), rtol=1e-14)
    np.testing.assert_allclose(strips.x_ref, wing.x_elastic_axis(strips.y), rtol=1e-14)
    # at the interface points (on the elastic axis) heave is w and pitch is theta cos L -
    # w' sin L, L the (small, taper-induced) sweep of the elastic axis
    L = radians(wing.axis_sweep_deg)
    T = wing.transfer(strips.interface)
    expect_h = wing.point_matrix(strips.y, "heave")
    expect_a = cos(L) * wing.point_matrix(strips.y, "twist") - sin(L) * wing.point_matrix(
        strips.y, "slope")
    np.testing.assert_allclose(T[0::2].toarray(), expect_h.toarray(), atol=1e-15)
    np.testing.assert_allclose(T[1::2].toarray(), expect_a.toarray(), atol=1e-15)


def test_transport_wing_on_a_coarse_lattice_tracks():
    from casflutter.api import build_model, track_case

    model = build_model(parse_case(_coarse(), "w.yaml"))
    wing, dlm = model.structural, model.aero
    # the lattice is the structure's planform; its interface points lie on the elastic axis
    assert (dlm.root_chord, dlm.taper) == (wing.root_chord, wing.taper)
    assert dlm.sweep_deg == pytest.approx(wing.leading_edge_sweep_deg, rel=1e-14)
    np.testing.assert_allclose(dlm._point(dlm.strip_span, dlm.x_ref)[:, 0],
                               dlm.strip_span * np.tan(radians(dlm.sweep_deg))
                               + wing.x_elastic_axis(dlm.strip_span), rtol=1e-14)
    tracked = track_case(model, parameter="altitude", values=np.array([12.0, 9.0, 6.0]))
    assert tracked.success and np.all(tracked.converged)
    # the exported surface is the swept planform, moving as the interface sections do
    from casflutter.api import surface_displacements

    points, quads, modes = surface_displacements(model, chordwise=5)
    tip = points[:, 1] == wing.semispan
    assert points[tip, 0].min() == pytest.approx(dlm._point(wing.semispan, 0.0)[0])
    assert np.ptp(points[tip, 0]) == pytest.approx(wing.chord(wing.semispan))
    assert modes.shape == (model.basis.n_modes, points.shape[0]) and quads.shape[1] == 4


@pytest.mark.slow
def test_transport_wing_flutter_altitude_regression():
    # regression of the value in docs/validation.md (no published reference: the wing is
    # representative, its walls tuned so that mode 1 flutters at a few km)
    from casflutter.api import build_model, flutter_case

    model = build_model(CASE)
    onsets = [p for p in flutter_case(model) if p.kind == "onset"]
    assert len(onsets) == 1 and onsets[0].success
    assert onsets[0].value == pytest.approx(4.038, abs=0.002)
    assert onsets[0].frequency == pytest.approx(19.878, abs=0.005)


def test_sweep_moves_static_divergence_the_classical_way():
    # the bending-slope term of the streamwise pitch: forward sweep (wash-in) diverges far
    # below the unswept wing, aft sweep (wash-out) does not diverge at all; a wrong sign
    # of w' sin L would swap the two
    from casflutter.api import build_model
    from casflutter.stability.divergence import static_divergence

    def divergence(sweep):
        data = {"name": "d", "flight": {"speed": 100.0, "density": 1.0},
                "structure": {**{k: v for k, v in UNIFORM.items()}, "model": "wingbox",
                              "root_chord": 3.0, "sweep_deg": sweep, "skin_thickness": 0.003,
                              "spar_thickness": 0.004, "elements": 10, "modes": 6},
                "aero": {"model": "dlm", "chordwise": 4, "spanwise": 12, "frequencies": 5,
                         "lags": 2}}
        model = build_model(parse_case(data, "d.yaml"))
        return static_divergence(model.system, model.basis, model.flight).dynamic_pressures

    forward, straight, aft = (divergence(s) for s in (-25.0, 0.0, 25.0))
    assert aft.size == 0
    assert 0 < forward[0] < 0.25 * straight[0]
