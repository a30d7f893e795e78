"""Flow-field VTK (api.flow_grid / flow_fields / export_flow_vtk): the Euler grid as quads
(2D) or hexahedra (3D) with the steady cell fields and the flutter fluid perturbation,
read back by meshio."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from casflutter.aero.base import SteadyState
from casflutter.api import (build_aero, build_model, build_structural, export_flow_vtk,
                            flow_fields, flow_grid, flutter_case, hexahedron_orientation,
                            load_case, track_case)
from casflutter.cli import main
from casflutter.errors import CaseError

meshio = pytest.importorskip("meshio")
CASES = Path(__file__).resolve().parents[1] / "cases"
GAMMA = 1.4


def _tiny(tmp_path, name, **aero):
    data = yaml.safe_load((CASES / name).read_text())
    data["aero"].update(level="tiny", **aero)
    data.get("analyses", {}).pop("output", None)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _primitive_field(centres, mach):
    """A smooth made-up state (rho, velocity, p) of the cell centres (c, d)."""
    x = centres
    rho = 1.0 + 0.1 * np.sin(x[:, 0]) * np.cos(x[:, 1])
    vel = np.column_stack([mach + 0.05 * x[:, 1], -0.03 * x[:, 0]]
                          + ([0.02 * np.sin(x[:, 2])] if x.shape[1] == 3 else []))
    p = 1.0 / GAMMA * (1.0 + 0.2 * np.cos(x[:, 0] + x[:, -1]))
    return rho, vel, p


def _conserved(rho, vel, p):
    energy = p / (GAMMA - 1.0) + 0.5 * rho * np.sum(vel**2, axis=1)
    return np.column_stack([rho, rho[:, None] * vel, energy])


def _check(path, points, cells, mach, dim):
    """The file holds the grid, and every field is the made-up function at the centres
    of its cells as the file's own points and connectivity place them."""
    mesh = meshio.read(path)
    block = mesh.cells[0]
    assert block.type == ("quad" if dim == 2 else "hexahedron")
    assert block.data.shape == cells.shape
    centres = mesh.points[block.data].mean(axis=1)[:, :dim]
    rho, vel, p = _primitive_field(centres, mach)
    data = {k: v[0] for k, v in mesh.cell_data.items()}
    np.testing.assert_allclose(data["rho"], rho, rtol=1e-12)
    np.testing.assert_allclose(data["velocity"][:, :dim], vel, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(data["p"], p, rtol=1e-12)
    np.testing.assert_allclose(data["Mach"], np.linalg.norm(vel, axis=1)
                               / np.sqrt(GAMMA * p / rho), rtol=1e-12)
    np.testing.assert_allclose(data["Cp"], (p - 1 / GAMMA) / (0.5 * mach**2), rtol=1e-10,
                               atol=1e-12)
    return mesh


def _synthetic_model(case_path):
    """The case's Euler aero model with a made-up steady state (no solve)."""
    case = load_case(case_path)
    aero = build_aero(case.aero, build_structural(case.structure))
    fv = aero.fv
    mach = case.flight.condition().mach
    points, cells = flow_grid(SimpleNamespace(aero=aero, case=case))
    centres = points[cells].mean(axis=1)[:, :fv.nv - 2]
    w0 = _conserved(*_primitive_field(centres, mach)).ravel()
    return SimpleNamespace(aero=aero, case=case,
                           steady=SteadyState(mach=mach, x_if0=np.zeros(0), w0=w0)), mach


def test_2d_grid_cells_and_fields(tmp_path):
    """2D O-grid (tiny NACA 0012, i periodic): 4-node quads in the state's cell order
    (shoelace areas equal the solver's cell areas), fields the made-up state's."""
    model, mach = _synthetic_model(_tiny(tmp_path, "naca0012_steady.yaml"))
    points, cells = flow_grid(model)
    assert cells.shape == (model.aero.fv.n_cells, 4)
    x, y = points[cells, 0], points[cells, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    np.testing.assert_allclose(area, model.aero.fv.volumes(), rtol=1e-12)
    path = export_flow_vtk(model, tmp_path / "vtk")
    _check(path, points, cells, mach, 2)


def test_3d_grid_cells_and_fields(tmp_path):
    """3D O-H wing block (tiny Goland grid): hexahedra in the state's cell order (node
    means equal the grid's cell centres), positive VTK orientation, fields as made up."""
    model, mach = _synthetic_model(_tiny(tmp_path, "goland_euler.yaml", cache_dir=None))
    points, cells = flow_grid(model)
    grid = model.aero.grid
    assert cells.shape == (grid.n_cells, 8) == (model.aero.fv.n_cells, 8)
    np.testing.assert_allclose(points[cells].mean(axis=1),
                               grid.cell_centres().reshape(-1, 3, order="F"), atol=1e-13)
    assert np.all(hexahedron_orientation(points, cells) > 0)
    path = export_flow_vtk(model, tmp_path / "vtk")
    _check(path, points, cells, mach, 3)


def test_isogai_export_has_the_flutter_fluid_perturbation(tmp_path, capsys):
    """Isogai case A on the tiny grid: `casflutter export` writes flow.vtu with the
    steady fields and the flutter point's fluid perturbation, which satisfies the
    linearised fluid equations (sigma I - A_ff) w = (B0 + sigma B1) x_if."""
    path = _tiny(tmp_path, "isogai_a.yaml")
    data = yaml.safe_load(path.read_text())
    data["flight"]["sweep"].update(start=500.0, stop=620.0, steps=4)
    path.write_text(yaml.safe_dump(data))
    assert main(["export", str(path), "--phases", "4", "--out", str(tmp_path / "o")]) == 0
    assert "flow.vtu" in capsys.readouterr().out
    mesh = meshio.read(tmp_path / "o" / "vtk" / "flow.vtu")
    model = build_model(path)
    (point,) = [p for p in flutter_case(model, track_case(model)) if p.success]
    fields = flow_fields(model, [point])
    data = {k: v[0] for k, v in mesh.cell_data.items()}
    assert mesh.cells[0].data.shape == (model.aero.fv.n_cells, 4)
    for key in ("rho", "Cp", "flutter_1_rho_re", "flutter_1_p_im"):
        np.testing.assert_allclose(data[key], fields[key], rtol=1e-6, atol=1e-9)
    w0 = model.steady.w0.reshape(-1, 4)
    assert data["rho"][7] == pytest.approx(w0[7, 0], rel=1e-12)
    # the perturbation solves the linearised fluid equations at the flutter eigenvalue
    ops, m = model.system.operators, model.basis.n_modes
    x_if = model.system.transfer @ (model.basis.phi @ point.eigenvector[:m])
    x_if = x_if / np.abs(x_if).max()
    sigma = 1j * point.frequency * ops.ref_length / point.speed
    d_rho = fields["flutter_1_rho_re"] + 1j * fields["flutter_1_rho_im"]
    X = model.system.resolvent.solver.solve(sigma, np.column_stack([ops.B0 @ x_if,
                                                                     ops.B1 @ x_if]))
    w = -(X[:, 0] + sigma * X[:, 1])
    residual = sigma * w - ops.A_ff @ w - (ops.B0 @ x_if + sigma * (ops.B1 @ x_if))
    assert np.linalg.norm(residual) <= 1e-8 * np.linalg.norm(ops.B0 @ x_if)
    np.testing.assert_allclose(d_rho, w.reshape(-1, 4)[:, 0], rtol=1e-12, atol=1e-14)
    assert np.abs(d_rho).max() > 0


def test_flow_fields_need_an_euler_model():
    model = build_model(CASES / "goland.yaml")
    with pytest.raises(CaseError, match="flow fields need an Euler model"):
        flow_grid(model)


@pytest.mark.slow
def test_goland_euler_tiny_export_from_a_steady_solve(tmp_path):
    """The real 3D steady state (tiny Goland grid, 4 % arc, M 0.5): the free stream in
    most cells (median Mach 0.5, median |Cp| small), compression at the leading edge and
    suction over the section (measured: Cp in [-0.125, 0.221] at the cell centres)."""
    model = build_model(_tiny(tmp_path, "goland_euler.yaml",
                              cache_dir=str(tmp_path / "cache")))
    path = export_flow_vtk(model, tmp_path / "vtk")
    mesh = meshio.read(path)
    cp = mesh.cell_data["Cp"][0]
    mach = mesh.cell_data["Mach"][0]
    assert mesh.cells[0].data.shape == (model.aero.fv.n_cells, 8)
    assert np.median(np.abs(mach - 0.5)) < 0.005 and np.median(np.abs(cp)) < 0.01
    assert 0.15 < cp.max() < 0.3 and -0.2 < cp.min() < -0.08
