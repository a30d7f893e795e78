"""VTK output for ParaView through meshio: a surface with vector fields, a flutter mode as
a phase series (one .vtu per phase and a .pvd collection that ParaView plays), and a
volume grid (quads in 2D, hexahedra in 3D) with cell fields (flow fields).

Plain arrays in, files out (bottom layer): the caller computes points, quadrilaterals and
the displacement fields. meshio is an optional dependency (extra ``vtk``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from casflutter.errors import CaseError

__all__ = ["write_surface", "write_phase_series", "write_cells", "CELL_TYPES"]

#: meshio cell type per number of nodes of a cell
CELL_TYPES = {4: "quad", 8: "hexahedron"}


def _meshio():
    try:
        import meshio
    except ImportError:
        raise CaseError('VTK export needs meshio: pip install "casflutter[vtk]"') from None
    return meshio


def write_surface(path, points, quads, fields: dict) -> Path:
    """A quadrilateral surface with point fields as one .vtu file.

    points (n, 3) m; quads (q, 4) node indices; fields: name -> (n,) or (n, 3) arrays.
    """
    meshio = _meshio()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = meshio.Mesh(np.asarray(points, float), [("quad", np.asarray(quads, int))],
                       point_data={k: np.asarray(v, float) for k, v in fields.items()})
    meshio.write(path, mesh, file_format="vtu")
    return path


def write_cells(path, points, cells, fields: dict) -> Path:
    """A grid of quadrilaterals (cells (c, 4)) or hexahedra (cells (c, 8), VTK node order:
    the bottom face counter-clockwise, then the top face) with cell fields as one .vtu.

    points (n, 3); fields: name -> (c,) or (c, k) arrays (k = 3: a vector).
    """
    meshio = _meshio()
    cells = np.asarray(cells, int)
    kind = CELL_TYPES.get(cells.shape[1] if cells.ndim == 2 else 0)
    if kind is None:
        raise ValueError(f"cells must be (c, 4) or (c, 8), got {cells.shape}")
    for name, value in fields.items():
        if np.shape(value)[0] != cells.shape[0]:
            raise ValueError(f"cell field {name!r} has {np.shape(value)[0]} rows for "
                             f"{cells.shape[0]} cells")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = meshio.Mesh(np.asarray(points, float), [(kind, cells)],
                       cell_data={k: [np.asarray(v, float)] for k, v in fields.items()})
    meshio.write(path, mesh, file_format="vtu")
    return path


def write_phase_series(stem, points, quads, displacement, *, phases: int = 16,
                       scale: float = 1.0) -> Path:
    """The oscillation Re(u exp(i phi)) of a complex displacement u (n, 3) over one period.

    Writes ``<stem>_<k>.vtu`` for phi = 2 pi k / phases with the deformed points and the
    field "displacement", and ``<stem>.pvd`` listing them with time = phi / (2 pi), so
    ParaView animates the mode. ``scale`` multiplies the displacement of the points only.
    """
    stem = Path(stem)
    u = np.asarray(displacement, complex)
    points = np.asarray(points, float)
    collection = ET.Element("VTKFile", type="Collection", version="0.1")
    datasets = ET.SubElement(collection, "Collection")
    for k in range(phases):
        shape = np.real(u * np.exp(2j * np.pi * k / phases))
        name = f"{stem.name}_{k:03d}.vtu"
        write_surface(stem.parent / name, points + scale * shape, quads,
                      {"displacement": shape})
        ET.SubElement(datasets, "DataSet", timestep=f"{k / phases:.6g}", part="0", file=name)
    pvd = stem.with_suffix(".pvd")
    ET.ElementTree(collection).write(pvd, xml_declaration=True)
    return pvd
