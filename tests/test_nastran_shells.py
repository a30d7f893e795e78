"""NASTRAN shells: CQUAD4/CTRIA3 with PSHELL (MAT1, MAT8) on the MITC4 element
(structure/frame.py), our plates written as a BDF (plate_to_spec), NX Nastran's frequencies
of pyNastran's plate_py model, and a beam-and-plate case (cases/goland_plate.yaml).

In-memory tests run everywhere; those that read a BDF or an OP2 need pyNastran.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from casflutter.errors import CaseError
from casflutter.io.nastran import (Bar, Mat8, Material, NastranSpec, Section, Shell,
                                   ShellProperty, write_bdf)
from casflutter.structure.connections import LumpedMass, RigidLink, Spring6
from casflutter.structure.frame import FrameModel, plate_to_spec
from casflutter.structure.modes import normal_modes
from casflutter.structure.plate import (Planform, PlateMesh, PlateModel, PlatePoint,
                                        PlateRegion, mesh_planform)
from casflutter.structure.shell import Material as ShellMaterial

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "nastran"


def _frequencies(structure, k=10, *, dense=False):
    """The k lowest frequencies (Hz): shift-invert Lanczos (the thin plates' M, with its
    rho t^3/12 rotary terms, is too ill-conditioned for a dense Cholesky), or dense eigh
    (a free plate: a singular K and six rigid modes)."""
    named = structure.unpack(structure.pack())
    K = sum(float(t.coefficient(named)) * t.matrix for t in structure.stiffness_terms)
    M = sum(float(t.coefficient(named)) * t.matrix for t in structure.mass_terms)
    if dense:
        w = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True, subset_by_index=[0, k - 1])
    else:
        # a fixed start vector: ARPACK's own random start depends on its earlier calls in
        # the process, and the 1e-10 comparisons below failed in one test order
        w = np.sort(spla.eigsh(K.tocsc(), k, M.tocsc(), sigma=-1.0, which="LM",
                               v0=np.ones(K.shape[0]), tol=1e-14,
                               return_eigenvectors=False))
    return np.sqrt(np.abs(w)) / (2 * np.pi)


def _with_triangles(mesh: PlateMesh, count: int) -> PlateMesh:
    """The first ``count`` quads split into two collapsed quads (triangles) each."""
    el = mesh.elements
    a, b, c, d = el[:count].T
    tri = np.concatenate([np.column_stack([a, b, c, c]), np.column_stack([a, c, d, d])])
    return replace(mesh, elements=np.vstack([tri, el[count:]]),
                   region=np.concatenate([np.repeat(mesh.region[:count], 2),
                                          mesh.region[count:]]))


def _plate(orthotropic=True):
    """A swept two-region plate (skewed quads, triangles), MAT8 at 30 deg in one region,
    clamped root, a point on a rigid link with a lumped mass and a grounded spring."""
    planform = Planform(1.2, 0.6, 25.0, 2.0)
    mesh = _with_triangles(mesh_planform(planform, (("inner", 0.5), ("outer", 1.0)),
                                         chordwise=4, spanwise=8), 3)
    iso = ShellMaterial.isotropic(7.0e10, 0.33, 2700.0)
    ortho = (ShellMaterial(E1=1.3e11, nu12=0.3, density=1600.0, E2=9e9, G12=5e9, G13=4e9,
                           G23=3e9, angle_deg=30.0) if orthotropic else iso)
    regions = (PlateRegion("inner", iso, 0.004), PlateRegion("outer", ortho, 0.003))
    clamped = tuple(np.flatnonzero(np.abs(mesh.nodes[:, 1]) <= 1e-12))
    return PlateModel(mesh, regions, points=(PlatePoint("store", (1.2, 1.5, -0.2)),),
                      masses=(LumpedMass("pod", "store", 20.0, (0.05, 0.0, 0.02),
                                         ((0.4, 0.01, 0.0), (0.01, 0.6, 0.02),
                                          (0.0, 0.02, 0.5))),),
                      links=(RigidLink("pylon", (1.2, 1.5), ("store",)),),
                      springs=(Spring6("tip", (1.0, 2.0), None,
                                       (0, 0, 5e4, 0, 300.0, 0)),),
                      clamped=clamped)


def test_plate_as_nastran_spec_has_the_plates_frequencies():
    """plate_to_spec -> FrameModel (local element frames, THETA for MAT8 on skewed
    quads, CTRIA3, CONM2 with inertia, RBE2, CELAS2, SPC1): the same 10 frequencies."""
    plate = _plate()
    frame = FrameModel(plate_to_spec(plate))
    a, b = _frequencies(plate.structure()), _frequencies(frame.structure())
    assert np.allclose(a, b, rtol=1e-10, atol=0)
    cards = {e.card for e in frame.spec.shells}
    assert cards == {"CQUAD4", "CTRIA3"}
    assert any(isinstance(m, Mat8) for m in frame.spec.materials.values())


def test_shells_in_a_rotated_plane_keep_their_frequencies():
    """The same clamped plate turned to an arbitrary orientation in 3D (grids rotated,
    clamp on all six components): element frames make the frequencies invariant."""
    plate = PlateModel(*(lambda p: (p.mesh, p.regions))(_plate(orthotropic=True)),
                       clamped=_plate().clamped)
    spec = plate_to_spec(plate)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.array([[c, 0, s], [0, 1, 0],
                                                                  [-s, 0, c]])
    turned = replace(spec, xyz=spec.xyz @ R.T)
    a = _frequencies(FrameModel(spec).structure())
    b = _frequencies(FrameModel(turned).structure())
    assert np.allclose(a, b, rtol=1e-8, atol=0)


def test_shell_parameters_against_finite_differences(check_frequency_derivatives):
    """d omega / d theta of E, rho (MAT1), E1, rho (MAT8), T, nsm (PSHELL) on the mixed
    bar-and-shell model: the mode map's derivatives against central differences."""
    plate = _plate()
    spec = plate_to_spec(plate)
    # a bar between two mid-chord grids of the first span stations, sharing shell grids
    station, xi = plate.mesh.station, plate.mesh.chord_fraction
    ends = [int(np.flatnonzero((station == j) & np.isclose(xi, 0.5))[0]) + 1 for j in (1, 2)]
    bars = (Bar(901, "CBAR", 901, ends[0], ends[1], (0.0, 0.0, 1.0)),)
    props = dict(spec.shell_properties)
    props[1] = replace(props[1], nsm=0.5)
    materials = dict(spec.materials)
    materials[9] = Material(9, 7e10, 2.7e10, 2700.0)
    spec = replace(spec, bars=bars, shell_properties=props, materials=materials,
                   sections={901: Section(901, "PBAR", 9, A=1e-4, I1=1e-9, I2=1e-9,
                                          J=2e-9)})
    names = ["E of MAT1 1", "rho of MAT1 1", "E1 of MAT8 2", "rho of MAT8 2",
             "T of PSHELL 1", "T of PSHELL 2", "nsm of PSHELL 1", "E of MAT1 9"]
    model = FrameModel(spec, parameters_wanted=dict.fromkeys(names))
    check_frequency_derivatives(model.structure(), names)


def _square(**shell):
    xyz = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    base = dict(eid=1, card="CQUAD4", pid=1, grids=(1, 2, 3, 4))
    base.update(shell)
    return NastranSpec(grids=np.arange(1, 5), xyz=xyz, shells=(Shell(**base),),
                       materials={1: Material(1, 7e10, 2.6e10, 2700.0)},
                       shell_properties={1: ShellProperty(1, 1, 1, 1, t=0.01)},
                       spc={1: "123456", 2: "123456"})


def test_shell_refusals_are_one_line_case_errors():
    warped = _square()
    warped = replace(warped, xyz=warped.xyz + [[0, 0, 0], [0, 0, 0], [0, 0, 0.05], [0, 0, 0]])
    with pytest.raises(CaseError, match=r"CQUAD4 1: warped by"):
        FrameModel(warped).structure()
    flat = replace(_square(), xyz=_square().xyz * [1, 0, 1])
    with pytest.raises(CaseError, match=r"CQUAD4 1: degenerate element"):
        FrameModel(flat).structure()
    with pytest.raises(CaseError, match=r"MAT1 1 is used by shells"):
        FrameModel(_square(), parameters_wanted={"G of MAT1 1": None}).structure()
    assert FrameModel(_square(), parameters_wanted={"T of PSHELL 1": None}).parameters() \
        == {"T of PSHELL 1": 0.01}


# -- through pyNastran --------------------------------------------------------------------

def test_plate_bdf_round_trip(tmp_path):
    """Our plate written with write_bdf and read back by pyNastran: frequencies to 1e-8
    (10 written digits)."""
    pytest.importorskip("pyNastran")
    from casflutter.io.nastran import read_bdf

    plate = _plate()
    path = write_bdf(plate_to_spec(plate), tmp_path / "plate.bdf")
    back = FrameModel(read_bdf(path))
    assert np.allclose(_frequencies(back.structure()), _frequencies(plate.structure()),
                       rtol=1e-8, atol=0)


def test_plate_py_against_nx_nastran():
    """pyNastran's models/plate_py (free 2 x 1 x 0.125 in steel plate, 20 x 10 CQUAD4,
    PSHELL MID1 = MID2 = MID3, NX Nastran SOL SEMODES): the four elastic frequencies of
    NX Nastran's OP2 (6333, 7495, 16238, 17162 Hz) within 1.5 %. Ours are 0.4-1.1 % higher:
    NASTRAN's lumped mass against our consistent mass on the same mesh (docs/validation.md)."""
    pytest.importorskip("pyNastran")
    from pyNastran.op2.op2 import read_op2

    from casflutter.io.nastran import read_bdf

    spec = read_bdf(DATA / "plate_py.dat")
    assert len(spec.shells) == 200 and spec.shell_properties[1].t == 0.125
    # PARAM OGEOM NO: the OP2 has no geometry, so read its eigenvector table directly
    op2 = read_op2(str(DATA / "plate_py.op2"), debug=None, build_dataframe=False)
    nastran = np.asarray(next(iter(op2.eigenvectors.values())).mode_cycles, float)
    ours = _frequencies(FrameModel(spec).structure(), 10, dense=True)
    assert np.all(ours[:6] < 1e-3 * ours[6]) and np.all(nastran[:6] < 1e-2)  # rigid modes
    err = ours[6:] / nastran[6:] - 1
    assert np.all(err > 0) and np.all(err < 0.015), err


def test_goland_plate_case_flutter_and_perturbation(tmp_path, capsys):
    """cases/goland_plate.yaml (CBEAM line + CQUAD4 panel, parameters by MAT1/PSHELL ID):
    `casflutter flutter` finds the onset, `casflutter uq --method perturbation --route 2`
    gives the same flutter speed and derivative in T of PSHELL 10 as the flutter command,
    and that derivative matches a finite difference of two flutter solves."""
    pytest.importorskip("pyNastran")
    import re

    from casflutter.api import build_model, flutter_case, load_case
    from casflutter.cli import main

    case = load_case(ROOT / "cases" / "goland_plate.yaml")
    assert main(["flutter", str(ROOT / "cases" / "goland_plate.yaml"), "--out",
                 str(tmp_path)]) == 0
    out = capsys.readouterr().out
    speed = float(re.search(r"flutter onset.*speed = ([0-9.]+) m/s", out).group(1))
    assert 150.0 < speed < 170.0
    dT = float(re.search(r"T of PSHELL 10\s+([-+0-9.e]+)", out).group(1))
    assert main(["uq", str(ROOT / "cases" / "goland_plate.yaml"), "--method",
                 "perturbation", "--route", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    block = out[out.index("flutter of mode"):]
    assert float(re.search(r": ([0-9.]+) m/s", block).group(1)) == pytest.approx(speed,
                                                                                  rel=1e-4)
    assert float(re.search(r"T of PSHELL 10\s+([-+0-9.e]+)", block).group(1)) == \
        pytest.approx(dT, rel=1e-4)
    h = 2e-4
    speeds = []
    for t in (0.02 + h, 0.02 - h):
        params = dict(case.structure.named_parameters, **{"T of PSHELL 10": t})
        moved = replace(case, structure=replace(case.structure, named_parameters=params))
        speeds.append(flutter_case(build_model(moved))[0].value)
    assert (speeds[0] - speeds[1]) / (2 * h) == pytest.approx(dT, rel=2e-3)
