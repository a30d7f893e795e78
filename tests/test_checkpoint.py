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
