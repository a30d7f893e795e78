import numpy as np
import pytest

from casflutter.aero.euler.grid import (
    LEVELS,
    airfoil_thickness,
    make_ogrid,
    read_plot3d,
    write_plot3d,
)


@pytest.mark.parametrize("name", ["naca0012", "naca64a010", "naca65a004", "parabolic4"])
@pytest.mark.parametrize("level", ["tiny", "coarse", "medium"])
def test_grid_quality(name, level):
    g = make_ogrid(name, level)
    q = g.quality()
    assert (g.ni, g.nj - 1) == LEVELS[level]
    assert q.min_area > 0
    assert q.farfield_radius >= 50.0 - 1e-9
    assert q.max_wall_skew_deg < 1.0          # orthogonal at the wall
    # the 4 % thick 65A004 has a sharper nose, hence flatter wall cells there
    assert q.max_aspect_ratio < (400 if name == "naca65a004" else 200)


def test_thickness_values():
    assert airfoil_thickness("naca0012")(np.array([0.3]))[0] == pytest.approx(0.06, abs=2e-4)
    assert airfoil_thickness("naca64a010")(np.array([0.4]))[0] == pytest.approx(0.04995 - 0.00021 * 0.4, abs=1e-8)
    assert airfoil_thickness("parabolic4")(np.array([0.5]))[0] == pytest.approx(0.02)
    for n in ("naca0012", "naca64a010", "naca65a004", "parabolic4"):
        assert airfoil_thickness(n)(np.array([1.0]))[0] == pytest.approx(0.0, abs=1e-12)


def test_area_sums_to_annulus():
    g = make_ogrid("naca0012", "coarse")
    R = 50.0
    # polygonal far field with ni sides minus the aerofoil area (NACA 0012: 0.0822 c^2)
    ring = 0.5 * g.ni * R**2 * np.sin(2 * np.pi / g.ni)
    assert g.cell_areas().sum() == pytest.approx(ring - 0.0822, abs=2e-3)


def test_plot3d_roundtrip(tmp_path):
    g = make_ogrid("parabolic4", "tiny")
    write_plot3d(g, tmp_path / "g.x")
    h = read_plot3d(tmp_path / "g.x")
    np.testing.assert_array_equal(h.x, g.x)
    np.testing.assert_array_equal(h.y, g.y)


# Independent checks of the tabulated sections, percent chord: 64A010 against Carmichael's
# recomputation of Abbott & von Doenhoff's Appendix I (PDAS naca456 "profiles"); 65A004
# (tabulated from NACA TN 3047) against AGARD Report 765's table of the AGARD 445.6 section.
_PDAS_X = np.array([2.5, 5, 10, 20, 30, 40, 50, 60, 70, 80, 90])
_PDAS_64A010 = np.array([1.6938, 2.3307, 3.2010, 4.2731, 4.8361, 4.9946, 4.6822, 4.0198,
                         3.1228, 2.1010, 1.0620])
_AGARD765_65A004 = np.array([0.647, 0.875, 1.213, 1.645, 1.892, 1.997, 1.954, 1.743, 1.402,
                             0.967, 0.490])


def test_six_series_against_an_independent_recomputation():
    x = _PDAS_X / 100
    y64 = airfoil_thickness("naca64a010")(x) * 100
    np.testing.assert_allclose(y64, _PDAS_64A010, atol=0.02)      # TE closure: 0.021 x
    y65 = airfoil_thickness("naca65a004")(x) * 100
    np.testing.assert_allclose(y65, _AGARD765_65A004, atol=0.012)
    xs = np.linspace(0, 1, 2001)
    assert xs[np.argmax(airfoil_thickness("naca65a004")(xs))] == pytest.approx(0.42, abs=0.03)
    assert airfoil_thickness("naca65a004")(xs).max() == pytest.approx(0.02, abs=5e-5)


def test_trailing_edge_closures():
    """NACA 4-digit closures: "closed" is the default grid bit for bit; "open" keeps the
    original -0.1015 (yt(1) = 0.00126 for 12 %); "linear" closes it by subtracting x yt(1)."""
    x = np.linspace(0.0, 1.0, 11)
    closed, opened, linear = (airfoil_thickness("naca0012", c)
                              for c in ("closed", "open", "linear"))
    assert closed(1.0) == pytest.approx(0.0, abs=1e-15)
    assert opened(1.0) == pytest.approx(0.00126, abs=1e-12)
    np.testing.assert_allclose(linear(x), opened(x) - 0.00126 * x, atol=1e-15)
    g = make_ogrid("naca0012", "tiny")
    assert g.digest() == make_ogrid("naca0012", "tiny", te_closure="closed").digest()
    go = make_ogrid("naca0012", "tiny", te_closure="open")
    assert go.name.endswith("-teopen") and go.quality().min_area > 0
    assert go.y[0, 0] == 0.0 and abs(go.y[1, 0]) > abs(g.y[1, 0])
    with pytest.raises(ValueError, match="te_closure"):
        make_ogrid("naca0012", "tiny", te_closure="blunt")
    with pytest.raises(ValueError, match="NACA 4-digit"):
        airfoil_thickness("naca64a010", "open")
