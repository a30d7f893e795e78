"""HDF5 result files (io/hdf5.py, h5py extra): Track and Monte Carlo results round-trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from casflutter.api import build_model, track_case
from casflutter.cli import main
from casflutter.io.hdf5 import read_result
from casflutter.uq.adapt import uncertain_set
from casflutter.uq.montecarlo import monte_carlo

ROOT = Path(__file__).resolve().parents[1]
h5py = pytest.importorskip("h5py")


def test_track_and_monte_carlo_round_trip(tmp_path):
    model = build_model(ROOT / "cases" / "goland_store.yaml")
    tracked = track_case(model, values=np.linspace(200.0, 230.0, 4), parameter="speed")
    back = read_result(tracked.write_hdf5(tmp_path / "track.h5"))
    assert back["casflutter_type"] == "Track"
    assert back["eigenvalues"].dtype == complex
    assert np.array_equal(back["eigenvalues"], tracked.eigenvalues)
    assert np.array_equal(back["values"], tracked.values)
    assert back["modes"] == tracked.modes and back["parameter"] == "speed"
    assert [c["mode"] for c in back["crossings"]] == [c.mode for c in tracked.crossings]

    flight = model.flight.with_parameter("speed", 220.0)
    result = monte_carlo(model, uncertain_set(model.case), 3, route="1", flight=flight,
                         mode=2, seed=3)
    back = read_result(result.write_hdf5(tmp_path / "mc.h5"))
    for name in ("theta", "values", "frequency", "converged"):
        assert np.array_equal(back[name], getattr(result, name))
    assert back["names"] == result.names and back["mean"] == result.mean
    assert back["seed"] == 3 and back["route"] == "1"


def test_cli_track_writes_hdf5_next_to_json(tmp_path, capsys):
    text = (ROOT / "cases" / "goland_modal.yaml").read_text()
    text = text.replace("file: goland_modes.csv", f"file: {ROOT / 'cases' / 'goland_modes.csv'}")
    case = tmp_path / "short.yaml"
    case.write_text(text.replace("steps: 41", "steps: 5"))
    assert main(["track", str(case), "--hdf5", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "track.h5").is_file() and (tmp_path / "track.json").is_file()
    assert read_result(tmp_path / "track.h5")["values"].size == 5
