"""Wing grids around concave and cambered sections (the NASA SC(2)-0714 of the transport
wing), the exact slit beyond a twisted tip, and the guarantee that the symmetric-section
grids (on which the 3D validation numbers rest) did not move."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

import casflutter.aero.euler.wing_grid as wg
from casflutter.aero.euler.wing_grid import (
    WingPlanform,
    make_wing_grid,
    read_section,
    structured_quality,
)
from casflutter.errors import CaseError

ROOT = Path(__file__).resolve().parents[2]
SC20714 = ROOT / "cases" / "data" / "sections" / "sc20714.dat"
ONERA_D = ROOT / "cases" / "data" / "onera_m6" / "onera_d_streamwise.dat"
TRANSPORT = WingPlanform(semi_span=3.0, taper=0.3, sweep_le_deg=29.6, twist_root_deg=1.0,
                         twist_tip_deg=-2.0, twist_axis=0.33)
PLANFORMS = {
    "goland": WingPlanform.goland(),
    # studies/onera_m6.py in root chords (EulerWing twists about the quarter chord)
    "onera_m6": WingPlanform(semi_span=1.1963 / 0.8059, taper=0.562, sweep_le_deg=30.0),
    "swept": WingPlanform(semi_span=3.0, taper=0.4, sweep_le_deg=35.0, twist_root_deg=2.0,
                          twist_tip_deg=-6.0, twist_axis=0.25, dihedral_deg=5.0),
}
SYMMETRIC = ("parabolic4", "naca0012", "naca64a010", "naca65a004", "onera_d")

# sha256 (first 32 hex digits) of the little-endian float64 nodes of the tiny and coarse
# grids at farfield_chords 20 (the 3D case default) and 25 (make_wing_grid's default),
# in that order, made by the generator before concave sections were handled (commit
# 685f3ae). They pin the last bit, so another numpy or libm could change them without a
# real change of the grid: test_symmetric_sections_keep_their_normals is the portable
# check of the same guarantee.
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


def _angles(nx, nz):
    """Normal angles around the section, continuous from the trailing edge (i = 0)."""
    return np.unwrap(np.arctan2(nz, nx))


@pytest.fixture(scope="module")
def sc20714():
    return read_section(SC20714)


@pytest.fixture(scope="module")
def transport(sc20714):
    return {lev: make_wing_grid(TRANSPORT, sc20714, lev, farfield_chords=20.0)
            for lev in ("tiny", "coarse")}


@pytest.mark.parametrize("planform, section", sorted(DIGESTS))
def test_symmetric_section_grids_unchanged(planform, section):
    h = hashlib.sha256()
    for ff in (20.0, 25.0):
        for lev in ("tiny", "coarse"):
            g = make_wing_grid(PLANFORMS[planform], _section(section), lev,
                               farfield_chords=ff)
            h.update(np.ascontiguousarray(g.nodes, dtype="<f8").tobytes())
    assert h.hexdigest()[:32] == DIGESTS[(planform, section)]


@pytest.mark.parametrize("section", SYMMETRIC)
def test_symmetric_sections_keep_their_normals(section):
    """Their normal angles drop by 0.06 deg at most (the ONERA D file's interpolation,
    the straight aft part of the 64A010), under the tolerance: the radial lines leave
    along the section normals exactly, as before."""
    zu, zl, _ = wg._section_functions(_section(section))
    for n in (32, 64, 128, 90):
        frac = np.arange(n) / n
        own = wg._unit_normals(zu, zl, frac)
        used = wg._wall_directions(zu, zl, frac)
        np.testing.assert_array_equal(used[0], own[0])
        np.testing.assert_array_equal(used[1], own[1])


def test_sc20714_wall_directions(sc20714):
    """The section's own normal angle drops by ~29.5 deg over the aft lower surface
    (lines along it converge: the cause of the folds); the wall directions never turn
    back, stay within 18 deg of the normals, and within 0.2 deg of them (the interpolation
    wiggles) on the upper surface and ahead of 30 % chord on the lower surface."""
    zu, zl, _ = wg._section_functions(sc20714)
    fd = np.arange(wg._ENVELOPE_SAMPLES) / wg._ENVELOPE_SAMPLES
    th = _angles(*wg._unit_normals(zu, zl, fd))
    drop = np.maximum.accumulate(th) - np.minimum.accumulate(th[::-1])[::-1]
    assert 28.0 < np.degrees(drop.max()) < 31.0
    for n in (32, 64, 128, 90, 4096, 3 * 4096):
        frac = np.arange(n) / n
        own = wg._unit_normals(zu, zl, frac)
        used = wg._wall_directions(zu, zl, frac)
        assert np.all(np.diff(_angles(*used)) >= 0.0)
        np.testing.assert_allclose(np.hypot(*used), 1.0, rtol=0, atol=1e-15)
        dev = np.degrees(np.arccos(np.clip(own[0] * used[0] + own[1] * used[1], -1, 1)))
        x, _ = wg._unit_section(zu, zl, frac)
        lower = frac > 0.5
        assert dev.max() < 18.0
        assert dev[~lower | (x < 0.3)].max() < 0.2


def _own_normals(zu, zl, frac):
    return wg._unit_normals(zu, zl, frac)


def _thickness_normals(zu, zl, frac):
    def zt(x):
        return 0.5 * (zu(x) - zl(x))

    return wg._unit_normals(zt, lambda x: -zt(x), frac)


@pytest.mark.parametrize("directions", [_own_normals, _thickness_normals])
def test_sc20714_transport_folds_along_normals(monkeypatch, sc20714, directions):
    """What the wall directions fix: along the section's own normals or the normals of
    its thickness form (camber removed) the transport grid folds."""
    monkeypatch.setattr(wg, "_wall_directions", directions)
    with pytest.raises(CaseError, match="folded cell"):
        make_wing_grid(TRANSPORT, sc20714, "tiny", farfield_chords=20.0)


@pytest.mark.parametrize("level", ["tiny", "coarse"])
def test_sc20714_transport_grid(transport, level):
    """No folded cell, and the quality of the same planform around the symmetric
    NACA 0014 (same thickness): the concave section costs no volume or skew."""
    g = transport[level]
    q = structured_quality(g)
    ref = structured_quality(make_wing_grid(TRANSPORT, "naca0014", level,
                                            farfield_chords=20.0))
    assert q.n_folded == 0 and q.min_volume > 0.0
    assert q.min_volume > 0.5 * ref.min_volume
    assert q.max_skew_deg < ref.max_skew_deg + 1.0
    walls, walls_ref = dict(q.wall_skew_by_patch), dict(ref.wall_skew_by_patch)
    assert walls["wing"] < TRANSPORT.sweep_le_deg + 0.5     # the sweep, as for NACA 0014
    assert walls["cap"] < walls_ref["cap"] + 1.0
    assert q.farfield_radius >= 19.5


def test_sc20714_slit_closes_and_levels_nest(transport):
    for g in transport.values():
        nic = g.cell_shape[0]
        i = np.arange(nic + 1)
        wall = g.nodes[:, 0]
        for k in range(g.k_cap, g.node_shape[2]):
            np.testing.assert_array_equal(wall[i, k], wall[nic - i, k])
        # the tip section itself is no slit
        gap = wall[1:nic // 2, g.k_tip] - wall[nic - 1:nic // 2:-1, g.k_tip]
        assert np.linalg.norm(gap, axis=-1).min() > 0
    np.testing.assert_array_equal(transport["tiny"].nodes,
                                  transport["coarse"].nodes[::2, ::2, ::2])


def test_slit_closes_on_a_twisted_tip_without_dihedral():
    """The round-off that kept the slit pairs of this planform apart (1e-18 in z) was the
    planform's, not the section's: a symmetric section closes exactly too."""
    g = make_wing_grid(TRANSPORT, "naca0012", "tiny", farfield_chords=20.0)
    nic = g.cell_shape[0]
    i = np.arange(nic + 1)
    for k in range(g.k_cap, g.node_shape[2]):
        np.testing.assert_array_equal(g.nodes[i, 0, k], g.nodes[nic - i, 0, k])
