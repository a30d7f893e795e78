"""The study checkpoint: a finished part is read back, not recomputed; another run's
header starts afresh."""

from __future__ import annotations

import json

import numpy as np

from casflutter.io.checkpoint import Checkpoint


def test_parts_are_computed_once_and_survive_a_restart(tmp_path):
    path = tmp_path / "study.json"
    calls = []

    def onset():
        calls.append("onset")
        return {"altitude_km": np.float64(1.5), "modes": [1, 2]}

    ck = Checkpoint(path, {"case": "wing", "level": "tiny", "cells": (16, 6)})
    assert ck.part("onset", onset) == {"altitude_km": 1.5, "modes": [1, 2]}
    stored = json.loads(path.read_text())
    assert stored["onset"]["altitude_km"] == 1.5 and "onset" in stored["timing_s"]
    # a new process with the same header (a tuple stored as a list) reads it back
    again = Checkpoint(path, {"case": "wing", "level": "tiny", "cells": (16, 6)})
    assert again.part("onset", onset)["modes"] == [1, 2]
    assert calls == ["onset"]
    assert not list(tmp_path.glob("*.tmp"))         # replaced, no temporary left


def test_another_header_starts_afresh(tmp_path):
    path = tmp_path / "study.json"
    Checkpoint(path, {"level": "tiny"}).part("onset", lambda: 1)
    ck = Checkpoint(path, {"level": "coarse"})
    assert "onset" not in ck.data
    assert ck.part("onset", lambda: 2) == 2
    assert json.loads(path.read_text())["header"] == {"level": "coarse"}


def test_complex_values_come_back_from_the_record(tmp_path):
    """from_jsonable inverts to_jsonable for what the studies store (an eigenpair)."""
    from casflutter.results import from_jsonable, to_jsonable

    pair = (0.25 - 3.5j, np.array([1 + 2j, -0.5j, 3.0]))
    stored = json.loads(json.dumps(to_jsonable(pair)))
    lam, p = from_jsonable(stored)
    assert lam == pair[0] and np.array_equal(p, pair[1])
    grid = {"eigenvalues": to_jsonable(np.array([[1 + 1j, 2 - 1j]])), "modes": [1, 2]}
    back = from_jsonable(json.loads(json.dumps(grid)))
    assert back["modes"] == [1, 2] and back["eigenvalues"].shape == (1, 2)
