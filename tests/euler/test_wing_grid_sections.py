"""Wing grids around concave and cambered sections (the NASA SC(2)-0714 of the transport
wing), the exact slit beyond a twisted tip, and the guarantee that the symmetric-section
grids (on which the 3D validation numbers rest) did not move."""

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

# A fingerprint of the nodes of the tiny and coarse grids at farfield_chords 20 (the 3D
# case default) and 25 (make_wing_grid's default), in that order: sum_k cos(1.2345 k) x_k
# over the flattened nodes, made by the generator before concave sections were handled
# (commit 685f3ae; the present one differs by <= 4e-18 in a few wall nodes beyond the tip,
# where the wall row is now the wall nodes themselves). Compared to 1e-8 (root chords): the last-bit differences of another numpy or
# libm move it by ~1e-12, any real change of the grid by far more.
# test_symmetric_sections_keep_their_normals checks the same guarantee another way.
FINGERPRINTS = {
    ('goland', 'naca0012'): (89.4586363222, 0.7928035452, 107.6067115336, 0.9989115589),
    ('goland', 'naca64a010'): (88.7093486925, 0.7972281082, 106.6745957909, 1.004222971),
    ('goland', 'naca65a004'): (87.4894940405, 0.8252283828, 105.1586091125, 1.0389670462),
    ('goland', 'onera_d'): (88.0143842286, 0.7935779939, 105.8090158515, 0.9996610555),
    ('goland', 'parabolic4'): (87.5905828351, 0.8624899964, 105.2846432244, 1.0853158717),
    ('onera_m6', 'naca0012'): (78.4300627524, 1.0023887168, 96.5709682166, 1.2085965455),
    ('onera_m6', 'naca64a010'): (77.6739715784, 1.0065414362, 95.6334916585, 1.2136961964),
    ('onera_m6', 'naca65a004'): (76.4493730187, 1.034888223, 94.118720873, 1.2490007058),
    ('onera_m6', 'onera_d'): (76.9712437773, 1.0028193772, 94.7605195436, 1.2090721586),
    ('onera_m6', 'parabolic4'): (76.5514568046, 1.0725305983, 94.2456369204, 1.2957292126),
    ('swept', 'naca0012'): (83.5968059425, 1.0517151912, 101.9265462367, 1.2584033131),
    ('swept', 'naca64a010'): (82.765416857, 1.0556953849, 100.8997296943, 1.2634264283),
    ('swept', 'naca65a004'): (81.6508624666, 1.0846952152, 99.5220506074, 1.2998056128),
    ('swept', 'onera_d'): (82.4270208449, 1.0513787067, 100.4812655522, 1.2581394804),
    ('swept', 'parabolic4'): (81.6941153603, 1.1270111292, 99.5760636204, 1.3520117827),
}


def _fingerprint(nodes) -> float:
    x = np.asarray(nodes, float).ravel()
    return float(np.cos(np.arange(x.size) * 1.2345) @ x)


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


@pytest.mark.parametrize("planform, section", sorted(FINGERPRINTS))
def test_symmetric_section_grids_unchanged(planform, section):
    got = [_fingerprint(make_wing_grid(PLANFORMS[planform], _section(section), lev,
                                       farfield_chords=ff).nodes)
           for ff in (20.0, 25.0) for lev in ("tiny", "coarse")]
    np.testing.assert_allclose(got, FINGERPRINTS[(planform, section)], rtol=0, atol=1e-8)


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
