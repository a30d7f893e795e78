"""ONERA M6 data files, the normal-to-streamwise section cut, and the surface Cp / station
cuts of casflutter.aero.euler.surface on the tiny wing grid against hand values."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from casflutter.aero.euler.fv3d import EulerFV3D
from casflutter.aero.euler.surface import body_pressure, pressure_coefficient, station_cuts
from casflutter.aero.euler.wing_grid import WingPlanform, make_wing_grid, read_section
from casflutter.errors import CaseError

ROOT = Path(__file__).resolve().parents[2]
GAMMA, MACH, ALPHA = 1.4, 0.8395, 3.06


def _study():
    spec = importlib.util.spec_from_file_location("onera_m6_study",
                                                  ROOT / "studies" / "onera_m6.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def study():
    return _study()


@pytest.fixture(scope="module")
def fv(study):
    pf = WingPlanform(semi_span=study.SEMISPAN / study.ROOT_CHORD, taper=study.TAPER,
                      sweep_le_deg=study.SWEEP_LE)
    return EulerFV3D(make_wing_grid(pf, read_section(study.SECTION_FILE), "tiny"))


def _rest_state(n, rho, p):
    """Conserved state of fluid at rest: (rho, 0, 0, 0, p / (gamma - 1)) per cell."""
    w = np.zeros((n, 5))
    w[:, 0] = rho
    w[:, 4] = p / (GAMMA - 1.0)
    return w


def test_streamwise_section_of_an_untapered_wing_is_the_profile_thinned_by_cos_sweep(study):
    # no taper: every normal plane has the same chord, so x/c is kept and z/c scales by
    # cos(sweep); the generator line is parallel to the leading edge
    xi = np.linspace(0.0, 1.0, 11)
    zeta = 0.05 * np.sin(np.pi * xi)
    x, z, lam = study.streamwise_section(xi, zeta, taper=1.0, sweep_le_deg=30.0)
    assert lam == pytest.approx(30.0, abs=1e-12)
    np.testing.assert_allclose(x, xi, atol=1e-14)
    np.testing.assert_allclose(z, zeta * np.cos(np.radians(30.0)), atol=1e-14)


def test_streamwise_section_matches_the_measured_tap_ordinates(study):
    # the wind-tunnel model's tap coordinates (z/c of the experiment file) against the
    # section cut from the normal-plane profile: within 1 % of z between 3 % and 80 %
    # chord (measured 0.2-0.7 %; aft of 80 % the taps sit up to 2-4 % lower)
    raw = np.loadtxt(study.SECTION_FILE, comments="#")
    d = np.loadtxt(study.EXPERIMENT_FILE, comments="#")
    assert d.shape == (271, 5)
    assert [int((d[:, 0] == k).sum()) for k in range(1, 8)] == [34] * 4 + [45] * 3
    up, lo = raw[raw[:, 1] >= 0], raw[raw[:, 1] <= 0]
    up, lo = up[np.argsort(up[:, 0])], lo[np.argsort(lo[:, 0])]
    pick = (d[:, 2] > 0.03) & (d[:, 2] < 0.8)
    z_tap, x_tap = d[pick, 3], d[pick, 2]
    z_ours = np.where(z_tap > 0, np.interp(x_tap, *up.T), np.interp(x_tap, *lo.T))
    np.testing.assert_allclose(z_ours, z_tap, rtol=0.01)
    assert float(raw[:, 1].max() - raw[:, 1].min()) == pytest.approx(0.0978, abs=1e-4)
    # read_section closes the blunt trailing edge (half-thickness z_te) by a linear
    # correction z - x z_te on each surface
    sec = read_section(study.SECTION_FILE)
    z_te = raw[0, 1]
    zu, _ = sec.surfaces()
    np.testing.assert_allclose(zu(up[:, 0]), up[:, 1] + up[:, 0] * z_te, atol=1e-12)


def test_experiment_reader_splits_the_surfaces(study):
    exp = study.read_experiment()
    assert sorted(exp) == list(study.ETAS)
    xu, cu, xl, cl = exp[0.44]
    assert np.all(np.diff(xu) > 0) and np.all(np.diff(xl) > 0)
    assert xu.size + xl.size == 34
    # near-stagnation tap at the leading edge, suction peak on the upper surface
    assert cu[0] > 0.5 and cu.min() < -1.0


def test_rest_state_wall_pressure_is_the_cell_pressure(fv):
    # at rest the mirror ghost equals the cell, so the wall flux is exactly p S
    p0 = 1.0 / GAMMA
    assert np.allclose(body_pressure(fv, _rest_state(fv.n_cells, 1.0, p0), MACH, ALPHA), p0,
                       rtol=1e-13)
    cp = pressure_coefficient(fv, _rest_state(fv.n_cells, 1.0, p0), MACH, ALPHA)
    np.testing.assert_allclose(cp, 0.0, atol=1e-12)


def test_stagnation_state_gives_the_stagnation_cp_at_every_station(fv):
    # fluid at rest at the free-stream total conditions: Cp = Cp_0 = 2/(gamma M^2)
    # ((1 + (gamma-1)/2 M^2)^(gamma/(gamma-1)) - 1) = 1.1888 at M 0.8395
    ratio = 1.0 + 0.5 * (GAMMA - 1.0) * MACH**2
    p0, rho0 = ratio ** (GAMMA / (GAMMA - 1.0)) / GAMMA, ratio ** (1.0 / (GAMMA - 1.0))
    cp0 = 2.0 / (GAMMA * MACH**2) * (ratio ** (GAMMA / (GAMMA - 1.0)) - 1.0)
    assert cp0 == pytest.approx(1.1888, abs=1e-4)
    cuts = station_cuts(fv, _rest_state(fv.n_cells, rho0, p0), MACH, ALPHA,
                        [0.2, 0.44, 0.65, 0.8, 0.9, 0.96, 0.99])
    for c in cuts:
        np.testing.assert_allclose(np.r_[c.cp_upper, c.cp_lower], cp0, rtol=1e-12)
        assert c.x_upper.size == c.x_lower.size == fv.cell_shape[0] // 2


def test_station_cut_interpolates_linearly_between_the_bracketing_planes(fv):
    # pressure constant on each cell plane k (so the wall reconstruction along j returns it)
    # and linear in k: the cut at y between plane centres m and m+1 is the linear
    # interpolant in y, and x/c spans the chord from near 0 to near 1 on both surfaces
    k = np.unravel_index(np.arange(fv.n_cells), fv.cell_shape, order="F")[2]
    p = (1.0 + 0.05 * k) / GAMMA
    w = _rest_state(fv.n_cells, 1.0, p)
    b = fv.grid.planform.semi_span
    cuts = station_cuts(fv, w, MACH, ALPHA, [0.44, 0.8])
    for c in cuts:
        m, t = c.k_planes[0], c.weight
        assert 0.0 < t < 1.0
        cp_hand = ((1.0 + 0.05 * (m + t)) / GAMMA - 1.0 / GAMMA) / (0.5 * MACH**2)
        np.testing.assert_allclose(np.r_[c.cp_upper, c.cp_lower], cp_hand, rtol=1e-12)
        assert c.y == pytest.approx(c.eta * b)
        for x in (c.x_upper, c.x_lower):
            assert np.all(np.diff(x) > 0) and 0.0 < x[0] < 0.02 and 0.98 < x[-1] < 1.0


def test_station_cuts_reject_bad_eta(fv):
    with pytest.raises(CaseError, match="etas"):
        station_cuts(fv, fv.uniform_state(MACH, ALPHA), MACH, ALPHA, [1.2])
