"""Wing grids around other sections: the guarantee that the symmetric-section grids (on
which the 3D validation numbers rest) do not move."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from casflutter.aero.euler.wing_grid import WingPlanform, make_wing_grid, read_section

ROOT = Path(__file__).resolve().parents[2]
ONERA_D = ROOT / "cases" / "data" / "onera_m6" / "onera_d_streamwise.dat"
PLANFORMS = {
    "goland": WingPlanform.goland(),
    # studies/onera_m6.py in root chords (EulerWing twists about the quarter chord)
    "onera_m6": WingPlanform(semi_span=1.1963 / 0.8059, taper=0.562, sweep_le_deg=30.0),
    "swept": WingPlanform(semi_span=3.0, taper=0.4, sweep_le_deg=35.0, twist_root_deg=2.0,
                          twist_tip_deg=-6.0, twist_axis=0.25, dihedral_deg=5.0),
}

# sha256 (first 32 hex digits) of the little-endian float64 nodes of the tiny and coarse
# grids at farfield_chords 20 (the 3D case default) and 25 (make_wing_grid's default),
# in that order, made by the generator of commit 685f3ae. They pin the last bit, so
# another numpy or libm could change them without a real change of the grid.
DIGESTS = {
    ("goland", "parabolic4"): "e56402e4631a0bb4f249486e83f60f88",
    ("goland", "naca0012"): "3fbac2af8985741de6e9e66b98476242",
    ("goland", "naca64a010"): "b2ff96778e36fb5f5d2b4be7e9e9d386",
    ("goland", "naca65a004"): "6f3d1212e530375b4aba20f4efcce4c2",
    ("goland", "onera_d"): "1aee8b74f7bca2ee86bba7bfad6397a5",
    ("onera_m6", "parabolic4"): "56594234ce9b874f4ba138211a708227",
    ("onera_m6", "naca0012"): "d126bf8ec95f1751039e2d91f0df5b8f",
    ("onera_m6", "naca64a010"): "632ee5543ae30c3231b2f3cb4e5e9ede",
    ("onera_m6", "naca65a004"): "e1f1837575bc00ae32b743542360bb15",
    ("onera_m6", "onera_d"): "25d04f6186081b77c11074b894c018f3",
    ("swept", "parabolic4"): "3f82ac19aef3bc539a8631feae371a8e",
    ("swept", "naca0012"): "8b4fc5d0ec39533bee0fc83efa026f96",
    ("swept", "naca64a010"): "35cb1c8e392373f043535363270fc403",
    ("swept", "naca65a004"): "efdbfaed4fad0bdc3a2842e0d628d793",
    ("swept", "onera_d"): "3086684888282b5cb1fbfc2aeb401461",
}


def _section(name):
    return read_section(ONERA_D) if name == "onera_d" else name


@pytest.mark.parametrize("planform, section", sorted(DIGESTS))
def test_symmetric_section_grids_unchanged(planform, section):
    h = hashlib.sha256()
    for ff in (20.0, 25.0):
        for lev in ("tiny", "coarse"):
            g = make_wing_grid(PLANFORMS[planform], _section(section), lev,
                               farfield_chords=ff)
            h.update(np.ascontiguousarray(g.nodes, dtype="<f8").tobytes())
    assert h.hexdigest()[:32] == DIGESTS[(planform, section)]
