"""Modal data files: frequencies, generalised masses and mode shapes at points.

Formats (docs/modal_data.md):

- **NPZ** (``numpy.savez``): ``frequency_hz`` (m,), ``shapes`` (m, p, 6) with the point
  components T1, T2, T3, R1, R2, R3 (or (m, p, 3): translations only), ``points`` (p, 3)
  x, y, z; optional ``generalised_mass`` (m,) (default 1: mass-normalised shapes) and
  ``labels`` (m,) strings.
- **CSV**: one row per mode and point, a header line naming the columns ``mode,
  frequency_hz, x, y, z, T3`` (required) and ``generalised_mass, T1, T2, R1, R2, R3``
  (optional; missing ones are 0, a missing generalised mass is 1). Every mode lists the
  same points in the same order; ``frequency_hz`` and ``generalised_mass`` repeat per row.
- **OP2** through pyNastran (:func:`casflutter.io.nastran.read_op2_modes`).
- **Punch** (.pch, SORT1 eigenvector blocks, :func:`casflutter.io.nastran.read_punch_modes`)
  with the grid positions from a BDF (``geometry``; pyNastran); generalised masses 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from casflutter.errors import CaseError

__all__ = ["ModalData", "read_modal", "write_npz", "write_csv"]

_COLUMNS = ("T1", "T2", "T3", "R1", "R2", "R3")


@dataclass(frozen=True)
class ModalData:
    """frequency_hz (m,), generalised_mass (m,), points (p, 3), shapes (m, p, 6), labels."""

    frequency_hz: np.ndarray
    generalised_mass: np.ndarray
    points: np.ndarray
    shapes: np.ndarray
    labels: tuple = ()

    def __post_init__(self):
        m, p = self.frequency_hz.size, self.points.shape[0]
        if self.shapes.shape != (m, p, 6):
            raise CaseError(f"mode shapes have shape {self.shapes.shape}, expected "
                            f"(modes, points, 6) = ({m}, {p}, 6)")
        if self.generalised_mass.shape != (m,):
            raise CaseError(f"generalised_mass has shape {self.generalised_mass.shape}, "
                            f"expected ({m},)")
        for name, a in (("frequency_hz", self.frequency_hz), ("shapes", self.shapes),
                        ("points", self.points),
                        ("generalised_mass", self.generalised_mass)):
            if not np.all(np.isfinite(a)):
                raise CaseError(f"{name}: contains non-finite values")
        if np.any(self.frequency_hz <= 0):
            raise CaseError("frequency_hz: must be > 0 (no rigid-body modes: the aeroelastic "
                            "model is restrained)")
        if np.any(self.generalised_mass <= 0):
            raise CaseError("generalised_mass: must be > 0")


def _fail(path, problem):
    raise CaseError(f"{path}: {problem}")


def _read_npz(path) -> ModalData:
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises several kinds for a bad archive
        _fail(path, f"cannot read as NPZ: {type(exc).__name__}: {exc}")
    for key in ("frequency_hz", "shapes", "points"):
        if key not in data:
            _fail(path, f"missing array {key!r} (arrays: {', '.join(data.files)})")
    freq = np.asarray(data["frequency_hz"], float).ravel()
    shapes = np.asarray(data["shapes"], float)
    if shapes.ndim == 3 and shapes.shape[2] == 3:
        shapes = np.concatenate([shapes, np.zeros_like(shapes)], axis=2)
    mass = (np.asarray(data["generalised_mass"], float).ravel() if "generalised_mass" in data
            else np.ones_like(freq))
    labels = tuple(str(x) for x in data["labels"]) if "labels" in data else ()
    try:
        return ModalData(freq, mass, np.asarray(data["points"], float), shapes, labels)
    except CaseError as exc:
        _fail(path, str(exc))


def _read_csv(path) -> ModalData:
    try:
        table = np.genfromtxt(path, delimiter=",", names=True, dtype=float,
                              autostrip=True, ndmin=1)
    except Exception as exc:
        _fail(path, f"cannot read as CSV: {type(exc).__name__}: {exc}")
    names = table.dtype.names or ()
    for key in ("mode", "frequency_hz", "x", "y", "z", "T3"):
        if key not in names:
            _fail(path, f"missing column {key!r} (columns: {', '.join(names)})")
    if any(np.isnan(table[n]).any() for n in names):
        _fail(path, "has empty or non-numeric entries")
    modes, first = np.unique(table["mode"], return_index=True)
    order = np.argsort(first)
    modes = modes[order]
    rows = [np.flatnonzero(table["mode"] == k) for k in modes]
    p = rows[0].size
    if any(r.size != p for r in rows):
        _fail(path, "every mode must list the same points")
    pts = np.column_stack([table[c][rows[0]] for c in ("x", "y", "z")])
    for r in rows[1:]:
        if not np.allclose(np.column_stack([table[c][r] for c in ("x", "y", "z")]), pts):
            _fail(path, "every mode must list the same points in the same order")
    shapes = np.zeros((modes.size, p, 6))
    for j, c in enumerate(_COLUMNS):
        if c in names:
            shapes[:, :, j] = np.array([table[c][r] for r in rows])
    freq = np.array([table["frequency_hz"][r[0]] for r in rows])
    mass = (np.array([table["generalised_mass"][r[0]] for r in rows])
            if "generalised_mass" in names else np.ones(modes.size))
    try:
        return ModalData(freq, mass, pts, shapes, tuple(f"mode {int(k)}" for k in modes))
    except CaseError as exc:
        _fail(path, str(exc))


def read_modal(path, *, geometry=None) -> ModalData:
    """Read a .npz, .csv, .op2 or .pch modal data file (format from the suffix);
    ``geometry`` is the BDF with the GRIDs of a punch file (required for .pch)."""
    path = Path(path)
    if not path.is_file():
        _fail(path, "no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _read_npz(path)
    if suffix == ".csv":
        return _read_csv(path)
    if suffix == ".op2":
        from casflutter.io.nastran import read_op2_modes

        freq, mass, points, shapes = read_op2_modes(path)
        try:
            return ModalData(freq, mass, points, shapes)
        except CaseError as exc:
            _fail(path, str(exc))
    if suffix == ".pch":
        if geometry is None:
            _fail(path, "a punch file has no geometry: give the BDF with its GRIDs as "
                        "structure.geometry")
        from casflutter.io.nastran import read_punch_modes
        freq, mass, points, shapes = read_punch_modes(path, geometry)
        try:
            return ModalData(freq, mass, points, shapes)
        except CaseError as exc:
            _fail(path, str(exc))
    _fail(path, f"unknown modal data format {suffix!r} (.npz, .csv, .op2, .pch)")


def write_npz(path, data: ModalData) -> Path:
    """Write modal data in the NPZ format above."""
    path = Path(path)
    np.savez(path, frequency_hz=data.frequency_hz, generalised_mass=data.generalised_mass,
             points=data.points, shapes=data.shapes, labels=np.array(data.labels, dtype=str))
    return path


def write_csv(path, data: ModalData) -> Path:
    """Write modal data in the CSV format above (full precision)."""
    path = Path(path)
    m, p = data.frequency_hz.size, data.points.shape[0]
    cols = [np.repeat(np.arange(1, m + 1), p), np.repeat(data.frequency_hz, p),
            np.repeat(data.generalised_mass, p), *np.tile(data.points, (m, 1)).T,
            *data.shapes.reshape(m * p, 6).T]
    header = "mode,frequency_hz,generalised_mass,x,y,z," + ",".join(_COLUMNS)
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="",
               fmt=["%d"] + ["%.17g"] * 11)
    return path
