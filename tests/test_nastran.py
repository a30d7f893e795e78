"""NASTRAN models: the frame assembly (structure/frame.py), BDF export and import
(io/nastran.py), and NASTRAN's own frequencies of a pyNastran test model.

Tests that read a BDF need pyNastran (extra ``nastran``, which pins numpy < 2); the
assembly and export tests build specs in memory and run everywhere.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from casflutter.aero.dlm import DoubletLattice
from casflutter.aero.strip import StripTheory
from casflutter.api import build_structural, load_case
from casflutter.case import parse_case
from casflutter.errors import CaseError
from casflutter.io.nastran import (Bar, Bush, Conm2, Material, NastranSpec, Rbe2, Section,
                                   Shell, ShellProperty, Spring, section_properties, write_bdf)
from casflutter.structure.frame import FrameModel, beam_to_spec
from casflutter.structure.modes import ModeMap, normal_modes

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "nastran"


def _beam(case="goland.yaml"):
    return build_structural(load_case(ROOT / "cases" / case).structure)


def _frame(beam, **kw):
    spec = beam_to_spec(beam)
    return FrameModel(spec, reference_grids=tuple(spec.grids), **kw)


# -- frame assembly against our beam (exact, no file) -----------------------------------

@pytest.mark.parametrize("case", ["goland.yaml", "goland_store.yaml"])
def test_beam_as_frame_has_the_beams_matrices(case):
    beam = _beam(case)
    frame = _frame(beam)
    Kb, Mb = beam.structure().matrices()
    Kf, Mf = frame.structure().matrices()
    # SPC 126 leaves T3, R1, R2 per grid: the beam's (w, slope, twist) in the same order
    assert frame.structure().dof_labels[:3] == ("T3@2", "R1@2", "R2@2")
    assert np.abs(Kf - Kb).max() <= 1e-9 * np.abs(Kb).max()
    assert np.abs(Mf - Mb).max() <= 1e-12 * np.abs(Mb).max()


def test_beam_as_frame_has_the_beams_interface_transfer():
    beam = _beam()
    frame = _frame(beam)
    strip = StripTheory.uniform_wing(beam.semispan, beam.chord, beam.x_elastic_axis, 13)
    dlm_interface = DoubletLattice(semispan=beam.semispan, root_chord=beam.chord,
                                   x_ref=beam.elastic_axis, chordwise=4,
                                   spanwise=7).interface
    for interface in (strip.interface, dlm_interface):
        Tb, Tf = beam.transfer(interface), frame.transfer(interface)
        assert abs(Tb - Tf).max() <= 1e-12 * abs(Tb).max()


def test_frame_parameters_are_affine_and_differentiable():
    """ModeMap derivatives of frame parameters against central differences, including a
    product (E A), a quadratic (CONM2 offsets) and a spring."""
    beam = _beam("goland_store.yaml")
    spec = beam_to_spec(beam)
    names = {"E of MAT1 1": None, "G of MAT1 1": None, "nsm of PBEAM 1": None,
             "X1 of CONM2 1001": None, "mass of CONM2 1001": None}
    frame = FrameModel(spec, parameters_wanted=names, reference_grids=tuple(spec.grids))
    structure = frame.structure()
    assert structure.names == tuple(names)
    theta = structure.pack()
    assert theta[structure.index("X1 of CONM2 1001")] == pytest.approx(
        beam.store.x - beam.x_elastic_axis)
    basis = normal_modes(structure, theta, 4)
    fn = ModeMap(structure, basis).function()
    jac = np.asarray(__import__("casadi").Function(
        "j", [fn.mx_in(0)], [__import__("casadi").jacobian(fn(fn.mx_in(0))[0],
                                                            fn.mx_in(0))])(theta))
    for i, name in enumerate(structure.names):
        # normalised d omega / d ln theta; a step of 1e-4 keeps eigen-solve round-off out
        h = 1e-4 * abs(theta[i])
        up, dn = theta.copy(), theta.copy()
        up[i] += h
        dn[i] -= h
        fd = (normal_modes(structure, up, 4, reference=basis).omega
              - normal_modes(structure, dn, 4, reference=basis).omega) / (2 * h)
        assert np.allclose(jac[:, i] * theta[i], fd * theta[i], rtol=1e-5,
                           atol=1e-8 * basis.omega.max()), name
    # the same derivative as the beam's own store.x (exact chain rule: X1 = x - x_ea)
    beam_basis = normal_modes(beam.structure(), None, 4)
    beam_fn = ModeMap(beam.structure(), beam_basis).function()
    ca = __import__("casadi")
    x = beam_fn.mx_in(0)
    beam_jac = np.asarray(ca.Function("j", [x], [ca.jacobian(beam_fn(x)[0], x)])(
        beam.structure().pack()))
    assert np.allclose(jac[:, structure.index("X1 of CONM2 1001")],
                       beam_jac[:, beam.structure().index("store.x")], rtol=1e-7, atol=1e-10)


def _cantilever_spec(n=4, length=2.0, **extra):
    """Steel-ish cantilever along x (CBAR, PBAR), clamped at grid 1."""
    xs = np.linspace(0.0, length, n + 1)
    grids = np.arange(1, n + 2)
    xyz = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
    bars = tuple(Bar(i + 1, "CBAR", 1, int(grids[i]), int(grids[i + 1]), (0.0, 1.0, 0.0))
                 for i in range(n))
    sec = Section(1, "PBAR", 1, A=1e-3, I1=2e-7, I2=1e-7, J=3e-7)
    base = dict(grids=grids, xyz=xyz, bars=bars, sections={1: sec},
                materials={1: Material(1, 2.0e11, 8.0e10, 7800.0)}, spc={1: "123456"},
                coupled_mass=True)
    base.update(extra)
    return NastranSpec(**base)


def test_cantilever_frequencies_converge_to_euler_bernoulli():
    """First bending frequency of a clamped beam, (1.8751)^2 sqrt(EI/(m L^4)) / 2 pi, in
    both planes (I1 bends in the x-v plane, here x-y), torsion (pi/2) sqrt(GJ/(rho Ip))/L."""
    L, n = 2.0, 16
    f = normal_modes(FrameModel(_cantilever_spec(n, L)).structure(), None, 12).frequency_hz
    m = 7800.0 * 1e-3
    bend = lambda inertia: 1.8751040687**2 * np.sqrt(2e11 * inertia / (m * L**4)) / (2 * np.pi)
    for target in (bend(2e-7), bend(1e-7)):
        assert np.min(np.abs(f / target - 1)) < 1e-5
    # torsion mode with rho (I1 + I2) polar inertia: consistent linear elements converge
    torsion = 0.25 / L * np.sqrt(8e10 * 3e-7 / (7800.0 * 3e-7))
    assert np.min(np.abs(f / torsion - 1)) < 3e-3


def test_rbe2_is_eliminated_exactly():
    """Splitting a bar's node into two grids joined by an RBE2 123456 changes nothing."""
    n = 4
    joined = _cantilever_spec(n)
    xyz = np.vstack([joined.xyz, joined.xyz[2]])
    bars = list(joined.bars)
    bars[2] = Bar(3, "CBAR", 1, 6, 4, (0.0, 1.0, 0.0))          # starts at the copy of 3
    split = _cantilever_spec(n, grids=np.arange(1, n + 3), xyz=xyz, bars=tuple(bars),
                             rbe2=(Rbe2(99, 3, "123456", (6,)),))
    f1 = normal_modes(FrameModel(joined).structure(), None, 6).omega
    f2 = normal_modes(FrameModel(split).structure(), None, 6).omega
    assert np.allclose(f1, f2, rtol=1e-12)


def test_rbe2_offset_mass_is_a_rigid_arm():
    """A CONM2 on an RBE2-dependent grid at an offset equals the CONM2 with that offset."""
    offset = np.array([0.0, 0.3, -0.2])
    spec = _cantilever_spec(4)
    tip = spec.xyz[-1]
    direct = _cantilever_spec(4, masses=(Conm2(7, 5, 3.0, tuple(offset)),))
    linked = _cantilever_spec(4, grids=np.arange(1, 7), xyz=np.vstack([spec.xyz, tip + offset]),
                              masses=(Conm2(7, 6, 3.0),), rbe2=(Rbe2(8, 5, "123456", (6,)),))
    f1 = normal_modes(FrameModel(direct).structure(), None, 6).omega
    f2 = normal_modes(FrameModel(linked).structure(), None, 6).omega
    assert np.allclose(f1, f2, rtol=1e-12)


def test_spring_mass_oscillators_and_autospc():
    """CONM2 on grounded CELAS2 / CBUSH springs: omega = sqrt(k/m) per DOF; the DOFs no
    stiffness reaches are removed (NASTRAN's AUTOSPC)."""
    spec = NastranSpec(grids=np.array([1, 2]), xyz=np.zeros((2, 3)),
                       masses=(Conm2(1, 1, 2.0), Conm2(2, 2, 5.0)),
                       springs=(Spring(3, "CELAS2", 800.0, 1, 3),),
                       bushes=(Bush(4, 4, 2, 0, (0.0, 4500.0, 0.0, 0.0, 0.0, 0.0)),))
    model = FrameModel(spec, parameters_wanted={"K2 of CBUSH 4": None, "K of CELAS2 3": None},
                       n_modes=2)
    structure = model.structure()
    assert structure.dof_labels == ("T3@1", "T2@2")
    basis = normal_modes(structure, None, 2)
    assert np.allclose(np.sort(basis.omega), np.sort([np.sqrt(800 / 2.0), np.sqrt(4500 / 5.0)]))
    K, _ = structure.matrices(structure.pack({"K2 of CBUSH 4": 900.0}))
    assert np.allclose(np.diag(K), [800.0, 900.0])


def test_conm2_inertia_and_offset_kinetic_energy():
    """Rigid motion u + theta x r of an offset CONM2 with an inertia tensor about its CG:
    the 6x6 mass gives 2 T = m |u + theta x r|^2 + theta . I theta."""
    r = np.array([0.4, -0.1, 0.25])
    inertia = (2.0, 0.1, 3.0, -0.2, 0.05, 4.0)       # I11 I21 I22 I31 I32 I33
    spec = NastranSpec(grids=np.array([1]), xyz=np.zeros((1, 3)),
                       masses=(Conm2(1, 1, 5.0, tuple(r), inertia),),
                       bushes=(Bush(2, 2, 1, 0, (1.0,) * 6),))
    _, M = FrameModel(spec).structure().matrices()
    i11, i21, i22, i31, i32, i33 = inertia
    tensor = np.array([[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]])
    rng = np.random.default_rng(1)
    for _ in range(3):
        u, th = rng.normal(size=3), rng.normal(size=3)
        q = np.concatenate([u, th])
        expected = 5.0 * np.sum((u + np.cross(th, r)) ** 2) + th @ tensor @ th
        assert q @ M @ q == pytest.approx(expected, rel=1e-12)


def test_lumped_mass_with_massless_rotations():
    """NASTRAN's lumped bar mass leaves rotations massless; the modes come from the
    inverse problem and match a condensed reference."""
    model = FrameModel(_cantilever_spec(6, coupled_mass=False), n_modes=4)
    structure = model.structure()
    K, M = structure.matrices()
    basis = normal_modes(structure, None, 4)
    mass = np.diag(M) > 0
    a, o = np.flatnonzero(mass), np.flatnonzero(~mass)
    Kc = K[np.ix_(a, a)] - K[np.ix_(a, o)] @ np.linalg.solve(K[np.ix_(o, o)], K[np.ix_(o, a)])
    ref = np.sqrt(sla.eigh(Kc, M[np.ix_(a, a)], eigvals_only=True)[:4])
    assert np.allclose(basis.omega, ref, rtol=1e-10)
    assert np.allclose(basis.phi.T @ M @ basis.phi, np.eye(4), atol=1e-10)


def test_section_formulas():
    A, I1, I2, J = section_properties("ROD", [0.5])
    assert (A, I1, J) == pytest.approx((np.pi * 0.25, np.pi * 0.5**4 / 4, np.pi * 0.5**4 / 2))
    A, I1, I2, J = section_properties("TUBE", [1.0, 0.8])
    assert J == pytest.approx(2 * I1) and A == pytest.approx(np.pi * 0.36)
    # square: St-Venant J = 0.1406 a^4 (Timoshenko & Goodier); Roark's formula 0.1408 a^4
    assert section_properties("BAR", [2.0, 2.0])[3] == pytest.approx(0.1406 * 16, rel=2e-3)
    # BAR: DIM2 is the height along element y, so I1 = DIM1 DIM2^3 / 12
    assert section_properties("BAR", [0.1, 0.3])[1:3] == pytest.approx((0.1 * 0.027 / 12,
                                                                        0.3 * 0.001 / 12))
    # thin square box, b = h = 1, t = 0.01: Bredt J = 4 A_m^2 t / perimeter = (0.99)^3 t
    J = section_properties("BOX", [1.0, 1.0, 0.01, 0.01])[3]
    assert J == pytest.approx(0.99**3 * 0.01, rel=1e-12)
    with pytest.raises(ValueError, match="not supported"):
        section_properties("HAT", [1, 2, 3, 4])


def test_unknown_parameter_names_are_one_line_errors():
    spec = _cantilever_spec(2)
    with pytest.raises(CaseError, match=r"named_parameters\['E of MAT1 9'\]: no such card"):
        FrameModel(spec, parameters_wanted={"E of MAT1 9": None}).structure()
    base = {"name": "x", "aero": {"model": "strip"}, "flight": {"speed": 10.0, "density": 1.0}}
    bad = [({"named_parameters": {"Young of MAT1 1": 1.0}}, "MAT1 has no parameter 'Young'"),
           ({"named_parameters": {"E of MAT1": 1.0}}, "must read '<field> of <CARD> <id>'"),
           ({"named_parameters": {"E of MAT1 1": -1.0}}, "must be > 0"),
           ({"chord": None}, "structure.chord: is required with aero.model strip"),
           ({"reference_grids": None}, "structure.reference_grids: is required")]
    for extra, message in bad:
        structure = {"model": "nastran", "bdf": "x.bdf", "chord": 1.0,
                     "reference_grids": [1, 2], **extra}
        with pytest.raises(CaseError) as err:
            parse_case({**base, "structure": structure})
        assert message in str(err.value) and "\n" not in str(err.value)
    structure = {"model": "nastran", "bdf": "x.bdf", "chord": 1.0, "reference_grids": [1, 2],
                 "named_parameters": {"E of MAT1 1": None}}
    with pytest.raises(CaseError, match=r"uncertain\[0\]\.parameter: give the nominal value"):
        parse_case({**base, "structure": structure,
                    "uncertain": [{"parameter": "E of MAT1 1", "distribution": "normal",
                                   "cov": 0.1}]})


def test_bdf_export_is_large_field_text(tmp_path):
    path = write_bdf(beam_to_spec(_beam("goland_store.yaml")), tmp_path / "g.bdf")
    text = path.read_text()
    assert "PARAM   COUPMASS       1" in text and text.rstrip().endswith("ENDDATA")
    assert len(re.findall(r"^CBEAM\*", text, re.M)) == 20
    assert "CONM2*" in text and "SPC1*" in text
    assert all(len(line) <= 72 for line in text.splitlines())


# -- through pyNastran --------------------------------------------------------------------

def _f06_eigenvalues(path):
    """(cycles, generalised mass) of the REAL EIGENVALUES table of an f06."""
    lines = Path(path).read_text().splitlines()
    start = next(i for i, l in enumerate(lines) if "R E A L   E I G E N V A L U E S" in l)
    rows = []
    for line in lines[start + 3:]:
        parts = line.split()
        if len(parts) != 7 or not parts[0].isdigit():
            break
        rows.append([float(x) for x in parts[4:6]])
    return np.array(rows).T


def test_beam_modes_against_nastran_f06():
    """pyNastran's models/beam_modes (9 CBAR + 1 CBEAM, PBARL/PBEAML ROD, CONM2, lumped
    mass, AUTOSPC of an unconnected grid): all 10 frequencies of Simcenter Nastran's f06
    (7 digits printed) within 1e-6 (docs/validation.md)."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf

    spec = read_bdf(DATA / "beam_modes.dat")
    assert not spec.coupled_mass and spec.spc == {1: "123456"}
    model = FrameModel(spec, n_modes=10)
    basis = normal_modes(model.structure(), None, 10, describe=model.describe_modes)
    cycles, _ = _f06_eigenvalues(DATA / "beam_modes.f06")
    assert np.allclose(basis.frequency_hz, cycles, rtol=1e-6, atol=0)
    assert basis.labels[4] == "1st torsion" and basis.labels[5] == "1st axial"


def test_goland_bdf_round_trip(tmp_path):
    """Our Goland beams written as a BDF and read back: frequencies equal to 1e-8."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf

    for case in ("goland.yaml", "goland_store.yaml"):
        beam = _beam(case)
        path = write_bdf(beam_to_spec(beam), tmp_path / "g.bdf")
        back = read_bdf(path)
        frame = FrameModel(back, reference_grids=tuple(back.grids))
        f_beam = normal_modes(beam.structure(), None, 6).frequency_hz
        f_bdf = normal_modes(frame.structure(), None, 6).frequency_hz
        assert np.allclose(f_bdf, f_beam, rtol=1e-8, atol=0)


def test_goland_nastran_case_matches_the_beam_case():
    """cases/goland_nastran.yaml (the committed cases/goland.bdf): same flutter point as
    cases/goland.yaml, and dU/dE of MAT1 = dU/dEI * I1 (chain rule through the BDF)."""
    pytest.importorskip("pyNastran")
    from casflutter.api import build_model, flutter_case, track_case

    points = {}
    for case in ("goland.yaml", "goland_nastran.yaml"):
        model = build_model(ROOT / "cases" / case)
        tracked = track_case(model, values=np.linspace(130.0, 145.0, 4), parameter="speed")
        (points[case],) = flutter_case(model, tracked)
    beam, bdf = points["goland.yaml"], points["goland_nastran.yaml"]
    assert bdf.speed == pytest.approx(beam.speed, rel=1e-8)
    assert bdf.frequency == pytest.approx(beam.frequency, rel=1e-8)
    I1 = 9.77e6 / 7.0e10
    # sensitivities: name -> (d value, d omega)
    assert np.allclose(bdf.sensitivities["E of MAT1 1"],
                       np.asarray(beam.sensitivities["EI"]) * I1, rtol=1e-6)


def _all_cards_spec():
    """A small frame with every card the writer knows: PBAR with shear factors, PBEAM with
    an NSM offset, PBARL BOX/TUBE/BAR, CONM2 with inertia, CELAS2, CBUSH, RBE2, SPC1."""
    xs = np.linspace(0.0, 3.0, 7)
    grids = np.arange(1, 9)
    xyz = np.vstack([np.column_stack([xs, 0.1 * xs, 0.0 * xs]), [[3.0, 0.8, 0.2]]])
    bars = []
    pids = [1, 2, 3, 4, 5, 1]
    for i in range(6):
        bars.append(Bar(i + 1, "CBEAM" if pids[i] == 2 else "CBAR", pids[i], i + 1, i + 2,
                        (0.0, 0.3, 1.0)))
    sections = {
        1: Section(1, "PBAR", 1, A=2e-3, I1=3e-7, I2=2e-7, J=4e-7, nsm=0.5, shear=(0.8, 0.7)),
        2: Section(2, "PBEAM", 1, A=1.5e-3, I1=2e-7, I2=1e-7, J=2.5e-7, nsm=1.0,
                   nsm_offset=(0.01, -0.02), nsi=0.003),
        3: Section(3, "PBARL", 1, *section_properties("BOX", [0.06, 0.04, 0.004, 0.003]),
                   shape="BOX", dims=(0.06, 0.04, 0.004, 0.003)),
        4: Section(4, "PBARL", 1, *section_properties("TUBE", [0.03, 0.025]), shape="TUBE",
                   dims=(0.03, 0.025)),
        5: Section(5, "PBARL", 1, *section_properties("BAR", [0.05, 0.02]), shape="BAR",
                   dims=(0.05, 0.02)),
    }
    return NastranSpec(
        grids=grids, xyz=xyz, bars=tuple(bars), sections=sections,
        materials={1: Material(1, 7.0e10, 2.6e10, 2700.0)},
        masses=(Conm2(11, 8, 2.5, (0.05, 0.0, -0.1), (0.01, 0.001, 0.02, 0.0, 0.002, 0.03)),),
        springs=(Spring(21, "CELAS2", 5.0e4, 4, 3), Spring(22, "CELAS2", 2.0e3, 5, 5, 3, 5)),
        bushes=(Bush(31, 31, 7, 0, (1e6, 2e6, 3e6, 1e4, 2e4, 3e4)),),
        rbe2=(Rbe2(41, 7, "123456", (8,)),), spc={1: "123456"}, coupled_mass=True)


def test_every_card_round_trips_through_a_bdf(tmp_path):
    """write_bdf -> pyNastran -> read_bdf gives the same model: spec fields and the 8
    lowest frequencies (1e-9)."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf

    spec = _all_cards_spec()
    back = read_bdf(write_bdf(spec, tmp_path / "all.bdf"))
    assert back.sections[2].nsm_offset == pytest.approx((0.01, -0.02))
    assert back.sections[1].shear == pytest.approx((0.8, 0.7))
    assert back.sections[3].J == pytest.approx(spec.sections[3].J)
    assert back.bushes[0].k == pytest.approx(spec.bushes[0].k)
    assert back.rbe2 == spec.rbe2 and back.spc == spec.spc and back.coupled_mass
    f1 = normal_modes(FrameModel(spec).structure(), None, 8).omega
    f2 = normal_modes(FrameModel(back).structure(), None, 8).omega
    assert np.allclose(f1, f2, rtol=1e-9)


def _small(*fields):
    """One small-field card line: 8-character fields."""
    return f"{fields[0]:<8s}" + "".join(f"{'' if f is None else f:>8}" for f in fields[1:])


SMALL_FIELD = "\n".join([
    "SOL 103", "CEND", "SPC = 3", "BEGIN BULK",
    _small("GRID", 1, 0, "0.0", "0.0", "0.0"),
    _small("GRID", 2, 0, "1.0", "0.0", "0.0"),
    _small("GRID", 3, 0, "2.0", "0.0", "0.0", 0, 56),
    _small("GRID", 4, 0, "2.0", "0.0", "0.0"),
    _small("CBAR", 10, 20, 1, 2, "0.0", "0.0", "1.0"),
    _small("CBAR", 11, 21, 2, 3, "0.0", "0.0", "1.0"),
    _small("PBARL", 20, 30, None, "TUBE"),
    _small("", "0.05", "0.04"),
    _small("PBAR", 21, 30, "0.002", "1.0-6", "2.0-6", "3.0-6"),
    _small("MAT1", 30, "7.0+10", "2.6+10", None, "2700.0"),
    _small("CELAS1", 40, 41, 3, 3, 4, 3),
    _small("PELAS", 41, "1.0+5"),
    _small("CBUSH", 50, 51, 4),
    _small("PBUSH", 51, "K", "1.0+6", "1.0+6", "1.0+6", "1.0+4", "1.0+4", "1.0+4"),
    _small("CONM2", 60, 4, None, "3.0"),
    _small("SPCADD", 3, 1, 2),
    _small("SPC1", 1, 123456, 1),
    _small("SPC1", 2, 12, 3),
    _small("CQUAD4", 70, 80, 1, 2, 3, 4),
    _small("PSHELL", 80, 30, "0.01", 30),
    "ENDDATA", ""])


def test_small_field_cards_map_to_the_spec(tmp_path):
    """A hand-written small-field BDF: PBARL TUBE, PBAR, CELAS1/PELAS, CBUSH/PBUSH, SPCADD of
    SPC1s plus a GRID PS field, CQUAD4/PSHELL (read; this one, on collinear grids, refused at
    assembly; a PSHELL without MID2 refused at reading)."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf

    path = tmp_path / "small.bdf"
    path.write_text(SMALL_FIELD)
    spec = read_bdf(path)
    assert spec.spc == {1: "123456", 3: "1256"}
    assert spec.springs[0] == Spring(40, "CELAS1", 1e5, 3, 3, 4, 3, pid=41)
    assert spec.bushes[0].k == (1e6, 1e6, 1e6, 1e4, 1e4, 1e4) and spec.bushes[0].gb == 0
    A, I1, _, J = section_properties("TUBE", [0.05, 0.04])
    assert (spec.sections[20].A, spec.sections[20].J) == pytest.approx((A, J))
    assert spec.shells == (Shell(70, "CQUAD4", 80, (1, 2, 3, 4)),)
    assert spec.shell_properties[80] == ShellProperty(80, 30, 30, 0, t=0.01)
    with pytest.raises(CaseError, match="CQUAD4 70: degenerate element"):
        FrameModel(spec).structure()
    membrane_only = tmp_path / "membrane.bdf"
    membrane_only.write_text(SMALL_FIELD.replace(_small("PSHELL", 80, 30, "0.01", 30),
                                                 _small("PSHELL", 80, 30, "0.01")))
    with pytest.raises(CaseError, match="PSHELL 80: MID2 is blank"):
        read_bdf(membrane_only)
    # without the shell the model assembles; the CELAS1 couples grid 3 to the CBUSH grid
    import dataclasses

    model = FrameModel(dataclasses.replace(spec, shells=()),
                       parameters_wanted={"K of CELAS1 40": None, "K1 of CBUSH 50": 2e6})
    structure = model.structure()
    assert structure.parameters == {"K of CELAS1 40": 1e5, "K1 of CBUSH 50": 2e6}
    assert normal_modes(structure, None, 4).omega[0] > 0


def test_every_parameter_kind_against_finite_differences(check_frequency_derivatives):
    """d omega / d theta of the mode map for each kind of named field on the all-cards
    frame, including the Timoshenko coefficients E I/(1 + Phi(E, G, A, I)) of a sheared
    PBAR, against central differences of eigen-solves."""
    names = ["E of MAT1 1", "G of MAT1 1", "rho of MAT1 1", "A of PBAR 1", "I1 of PBAR 1",
             "J of PBAR 1", "nsm of PBEAM 2", "nsi of PBEAM 2", "nsm of PBARL 3",
             "mass of CONM2 11", "X2 of CONM2 11", "X3 of CONM2 11", "K of CELAS2 21",
             "K3 of CBUSH 31"]
    model = FrameModel(_all_cards_spec(), parameters_wanted=dict.fromkeys(names))
    check_frequency_derivatives(model.structure(), names)


def test_bdf_command_writes_the_beam(tmp_path, capsys):
    from casflutter.cli import main

    out = tmp_path / "g.bdf"
    assert main(["bdf", str(ROOT / "cases" / "goland_store.yaml"), "--output", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert out.read_text().count("CONM2*") == 1
    rc = main(["bdf", str(ROOT / "cases" / "typical_section.yaml"), "--output", str(out)])
    assert rc == 2
    assert "BDF export is available for beam, plate and nastran" in capsys.readouterr().err
