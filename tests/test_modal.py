"""Modal data import (structure/modal.py, io/modal.py): exact frequencies, the RBF
interface mapping, route 1 only, and OP2 eigenvectors through pyNastran."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from casflutter.aero.base import Interface, InterfaceDof
from casflutter.aero.strip import StripTheory
from casflutter.api import build_model, flutter_case, modal_data, track_case
from casflutter.case import MODAL_ROUTE_LIMIT, parse_case
from casflutter.cli import main
from casflutter.errors import CaseError
from casflutter.io.modal import ModalData, read_modal, write_csv, write_npz
from casflutter.stability.routes import RouteNotAvailableError, get_route
from casflutter.structure.modal import ModalModel
from casflutter.structure.modes import normal_modes

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "nastran"


@pytest.fixture(scope="module")
def goland():
    return build_model(ROOT / "cases" / "goland.yaml")


def test_modal_frequencies_are_the_data(goland):
    data = modal_data(goland)
    model = ModalModel(data, n_modes=4, chord=1.8288, reference_axis=0.33)
    basis = normal_modes(model.structure(), None, 4)
    assert np.allclose(basis.omega, goland.basis.omega[:4], rtol=1e-13)
    # generalised masses other than 1 scale the shapes: T phi is unchanged
    scaled = ModalData(data.frequency_hz, np.full(6, 4.0), data.points, 2.0 * data.shapes)
    model2 = ModalModel(scaled, n_modes=4, chord=1.8288, reference_axis=0.33)
    strip = StripTheory.uniform_wing(6.096, 1.8288, 0.33 * 1.8288, 7)
    T1 = model.transfer(strip.interface) @ basis.phi
    T2 = model2.transfer(strip.interface) @ normal_modes(model2.structure(), None, 4).phi
    assert np.allclose(np.abs(T1), np.abs(T2), rtol=1e-10, atol=1e-14)


def test_line_rbf_is_exact_at_the_points_and_close_between(goland):
    """Interface heave/pitch of the spanwise TPS against the beam's own Hermite shapes:
    exact at the nodes; at the strip centres within 0.15 % of each mode's largest value
    for the two flutter modes, 3.5 % for the 6th (4th torsion: 21 points for its waves)."""
    data = modal_data(goland)
    model = ModalModel(data, n_modes=6, chord=1.8288, reference_axis=0.33)
    phi = normal_modes(model.structure(), None, 6).phi
    beam = goland.structural
    at_nodes = Interface.sections(beam.nodes[1:], 0.1)
    strips = StripTheory.uniform_wing(beam.semispan, beam.chord, 0.5, 20).interface
    for interface, tol in ((at_nodes, [1e-9] * 6),
                           (strips, [1.5e-3, 1.5e-3, 7e-3, 1e-2, 2e-2, 3.5e-2])):
        ours = model.transfer(interface) @ phi
        ref = beam.transfer(interface) @ goland.basis.phi
        assert np.all(np.max(np.abs(ours - ref), axis=0)
                      <= np.array(tol) * np.max(np.abs(ref), axis=0))


def test_planar_rbf_reproduces_linear_fields():
    """Thin-plate spline with a linear polynomial: a plane w = a + b x + c y is exact,
    so heave at any chord point and the pitch -dw/dx = -b are too."""
    x, y = np.meshgrid(np.linspace(0, 2, 5), np.linspace(0, 6, 7))
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    shapes = np.zeros((2, x.size, 6))
    shapes[0, :, 2] = 0.1 + 0.3 * points[:, 0] - 0.05 * points[:, 1]
    shapes[1, :, 2] = np.sin(points[:, 1] / 6) - 0.2 * points[:, 0]
    model = ModalModel(ModalData(np.array([2.0, 5.0]), np.ones(2), points, shapes),
                       n_modes=2, chord=2.0, leading_edge_x=0.0)
    interface = Interface((InterfaceDof("heave", 2.2, 0.7), InterfaceDof("pitch", 3.1, 1.3)))
    T = model.transfer(interface).toarray()
    assert T[0, 0] == pytest.approx(0.1 + 0.3 * 0.7 - 0.05 * 2.2, rel=1e-9)
    assert T[1, 0] == pytest.approx(-0.3, rel=1e-7)
    # mode 2 is not linear in y: its x-slope is the plane's up to interpolation error
    assert T[1, 1] == pytest.approx(0.2, rel=1e-3)


def test_csv_and_npz_round_trip(tmp_path, goland):
    data = modal_data(goland)
    for path in (write_csv(tmp_path / "m.csv", data), write_npz(tmp_path / "m.npz", data)):
        back = read_modal(path)
        assert np.array_equal(back.frequency_hz, data.frequency_hz)
        assert np.array_equal(back.shapes, data.shapes)
        assert np.array_equal(back.points, data.points)
    (tmp_path / "bad.csv").write_text("mode,frequency_hz,x,y,z\n1,2.0,0,0,0\n")
    with pytest.raises(CaseError, match="missing column 'T3'"):
        read_modal(tmp_path / "bad.csv")
    (tmp_path / "m.txt").write_text("x")
    with pytest.raises(CaseError, match="unknown modal data format '.txt'"):
        read_modal(tmp_path / "m.txt")


def test_modal_case_flutter_route_1_only(goland):
    """cases/goland_modal.yaml: flutter within 0.05 % of the FE case (interpolation of 21
    nodal values); route 2, uncertain parameters and uq are refused with the reason."""
    model = build_model(ROOT / "cases" / "goland_modal.yaml")
    values = np.linspace(130.0, 145.0, 4)
    (point,) = flutter_case(model, track_case(model, values=values, parameter="speed"))
    (ref,) = flutter_case(goland, track_case(goland, values=values, parameter="speed"))
    assert point.speed == pytest.approx(ref.speed, rel=5e-4)
    assert point.frequency == pytest.approx(ref.frequency, rel=5e-4)
    with pytest.raises(CaseError, match="route 2 is refused: modal data have no structural"):
        flutter_case(model, route="2")
    with pytest.raises(RouteNotAvailableError, match="route 2: modal data"):
        get_route("2", model)
    get_route("1", model)
    case = {"name": "m", "structure": {"model": "modal", "file": "x.csv", "chord": 1.0},
            "aero": {"model": "strip"}, "flight": {"speed": 10.0, "density": 1.0},
            "uncertain": [{"parameter": "x", "distribution": "normal", "cov": 0.1}]}
    with pytest.raises(CaseError) as err:
        parse_case(case)
    assert str(err.value) == f"<string>: uncertain: {MODAL_ROUTE_LIMIT}"


def test_modal_uq_is_refused_by_the_cli(capsys):
    assert main(["uq", str(ROOT / "cases" / "goland_modal.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "uq: modal data have no structural parameters" in err[0]


def test_op2_modes_are_nastrans():
    """OP2 eigenvectors of pyNastran's beam_modes run: the frequencies and generalised
    masses of its eigenvalue table; the frame model of the same BDF gives the same
    frequencies (1e-6) and the modal model rebuilt from the OP2 keeps them exactly."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf
    from casflutter.structure.frame import FrameModel

    data = read_modal(DATA / "beam_modes_m1.op2")
    assert data.shapes.shape == (10, 12, 6)
    frame = FrameModel(read_bdf(DATA / "beam_modes.dat"), n_modes=10)
    ours = normal_modes(frame.structure(), None, 10).frequency_hz
    assert np.allclose(ours, data.frequency_hz, rtol=1e-6)
    model = ModalModel(data, n_modes=10)
    assert np.allclose(normal_modes(model.structure(), None, 10).frequency_hz,
                       np.sort(data.frequency_hz), rtol=1e-13)
    # the OP2 shapes: mode 5 is the torsion mode, tip R1 = 1 (MAX normalisation)
    assert np.argmax(np.abs(data.shapes[4, 10])) == 3


# -- punch (.pch) eigenvectors ------------------------------------------------------------

def test_punch_parser_reads_nastrans_punch_as_its_op2():
    """pyNastran's models/fsi: MSC Nastran punched 10 complex eigenvectors (REAL-IMAGINARY,
    9 grids, 27 scalar points skipped) and wrote the same run's OP2: our parser's vectors
    equal the OP2's to the punch's 7 digits, the eigenvalues to its 8 (1e-7)."""
    from casflutter.io.nastran import read_punch

    modes, value, grids, shapes = read_punch(DATA / "fsi.pch")
    assert modes.tolist() == list(range(1, 11)) and grids.tolist() == list(range(1, 10))
    assert shapes.shape == (10, 9, 6) and np.iscomplexobj(shapes)
    assert value[1] == pytest.approx(245.78596j)
    pytest.importorskip("pyNastran")
    from pyNastran.op2.op2 import read_op2

    op2 = read_op2(str(DATA / "fsi.op2"), debug=None, build_dataframe=False)
    vec = op2.eigenvectors[1]
    keep = vec.node_gridtype[:, 1] == 1
    assert vec.node_gridtype[keep, 0].tolist() == grids.tolist()
    assert np.abs(np.asarray(vec.data)[:, keep, :] - shapes).max() <= 5e-7 * np.abs(shapes).max()
    assert np.allclose(value.imag, vec.eigis, rtol=1e-7, atol=0)   # 8 printed digits


def test_punch_round_trip_and_route_1_flutter(tmp_path, goland):
    """The Goland modes punched (write_punch_modes, 7 digits) with the grids of the beam's
    BDF as geometry: the parser gives the shapes back to 5e-7 of their size; the case
    read from the .pch flutters where the CSV modal case does (route 1)."""
    from casflutter.api import export_bdf
    from casflutter.io.nastran import read_punch, write_punch_modes

    data = modal_data(goland)
    grids = np.arange(1, data.points.shape[0] + 1)
    pch = write_punch_modes(tmp_path / "goland.pch", data.frequency_hz, grids, data.shapes)
    modes, value, back_grids, shapes = read_punch(pch)
    assert back_grids.tolist() == grids.tolist()
    assert np.abs(shapes - data.shapes).max() <= 5e-7 * np.abs(data.shapes).max()
    assert np.allclose(np.sqrt(value) / (2 * np.pi), data.frequency_hz, rtol=1e-7)
    with pytest.raises(CaseError, match="a punch file has no geometry"):
        read_modal(pch)
    pytest.importorskip("pyNastran")
    bdf = export_bdf(goland, tmp_path / "goland.bdf")
    case = parse_case({"name": "pch", "structure": {
        "model": "modal", "file": str(pch), "geometry": str(bdf), "modes": 6,
        "chord": 1.8288, "reference_axis": 0.33, "semispan": 6.096},
        "aero": {"model": "strip", "strips": 20, "lift_slope": 6.283185307,
                 "compressibility": "none", "wagner": "jones"},
        "flight": {"speed": 100.0, "density": 1.225}})
    model = build_model(case)
    values = np.linspace(130.0, 145.0, 4)
    (point,) = flutter_case(model, track_case(model, values=values, parameter="speed"))
    (ref,) = flutter_case(build_model(ROOT / "cases" / "goland_modal.yaml"),
                          track_case(build_model(ROOT / "cases" / "goland_modal.yaml"),
                                     values=values, parameter="speed"))
    assert point.speed == pytest.approx(ref.speed, rel=1e-5)


def test_punch_refusals(tmp_path):
    from casflutter.io.nastran import read_punch, read_punch_modes

    bad = tmp_path / "bad.pch"
    bad.write_text("$EIGENVECTOR\n$MAGNITUDE-PHASE OUTPUT\n$EIGENVALUE = ( 0.0, 1.0) MODE = 1\n"
                   "         1       G      1.0E+00 2.0 3.0\n-CONT- 1.0 2.0 3.0\n"
                   "-CONT- 1.0 2.0 3.0\n-CONT- 1.0 2.0 3.0\n")
    with pytest.raises(CaseError, match="MAGNITUDE-PHASE OUTPUT is not supported"):
        read_punch(bad)
    bad.write_text("$EIGENVECTOR\n$REAL OUTPUT\n$EIGENVALUE = 1.0 MODE = 1\n"
                   "         1       G      x 2.0 3.0\n")
    with pytest.raises(CaseError, match=r"line 4: cannot read"):
        read_punch(bad)
    bad.write_text("$DISPLACEMENTS\n$REAL OUTPUT\n         1       G  1.0 2.0 3.0\n")
    with pytest.raises(CaseError, match="has no \\$EIGENVECTOR blocks"):
        read_punch(bad)
    with pytest.raises(CaseError, match="complex modes with damping"):
        damped = tmp_path / "damped.pch"
        damped.write_text((DATA / "fsi.pch").read_text().replace(
            "(  0.0000000E+00,  2.4578596E+02)", "( -1.0000000E+00,  2.4578596E+02)"))
        read_punch_modes(damped, DATA / "missing.bdf")
