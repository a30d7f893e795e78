"""HDF5 files of result dataclasses (h5py, optional extra ``casflutter[hdf5]``).

One file per result: every array field is a dataset (complex arrays stay complex), every
number, string, bool or tuple of plain values is an attribute of the root group, and any
other field (e.g. a Track's crossings) is stored as its JSON text in the attribute
``json:<field>``. ``None`` fields are left out. The attribute ``casflutter_type`` names the
class. Results are duck-typed dataclasses: this module imports no result types.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from casflutter.errors import CaseError

__all__ = ["write_result", "read_result"]


def _h5py():
    try:
        import h5py
    except ImportError:
        raise CaseError("HDF5 output needs h5py (pip install 'casflutter[hdf5]')") from None
    return h5py


def _plain(value) -> bool:
    if isinstance(value, (bool, int, float, str, np.integer, np.floating, np.bool_)):
        return True
    return isinstance(value, tuple) and all(
        isinstance(v, (int, float, str, np.integer, np.floating)) for v in value)


def _jsonable(value):
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if dataclasses.is_dataclass(value):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


def write_result(path, result) -> Path:
    """Write a result dataclass to ``path`` (.h5). Private fields (``_...``) are skipped."""
    h5py = _h5py()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.attrs["casflutter_type"] = type(result).__name__
        for fld in dataclasses.fields(result):
            name, value = fld.name, getattr(result, fld.name)
            if name.startswith("_") or value is None:
                continue
            if isinstance(value, np.ndarray):
                f.create_dataset(name, data=value)
            elif isinstance(value, tuple) and value and all(isinstance(v, str) for v in value):
                f.attrs.create(name, data=list(value), dtype=h5py.string_dtype())
            elif _plain(value):
                f.attrs[name] = np.asarray(value) if isinstance(value, tuple) else value
            else:
                f.attrs[f"json:{name}"] = json.dumps(_jsonable(value))
    return path


def read_result(path) -> dict:
    """Read a file of :func:`write_result`: field name -> value (arrays, plain values; the
    JSON fields parsed), plus ``casflutter_type``."""
    h5py = _h5py()
    out = {}
    with h5py.File(Path(path), "r") as f:
        for name, ds in f.items():
            out[name] = ds[()]
        for name, value in f.attrs.items():
            if name.startswith("json:"):
                out[name[5:]] = json.loads(value)
            else:
                value = value.item() if isinstance(value, np.generic) else value
                out[name] = (tuple(v.item() if isinstance(v, np.generic) else
                                   v.decode() if isinstance(v, bytes) else v for v in value)
                             if isinstance(value, np.ndarray) else value)
    return out
