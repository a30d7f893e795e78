"""Answers a user can trust: sweeps in either direction, flutter altitude at fixed Mach from
a case file, static divergence, and exit codes that say what happened."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from casflutter import flight as flight_module
from casflutter import results
from casflutter.api import build_model, divergence_case, flutter_case, track_case
from casflutter.case import load_case
from casflutter.cli import main
from casflutter.flight import FlightCondition, isa, parameter_at_dynamic_pressure
from casflutter.stability.divergence import static_divergence
from casflutter.stability.flutter import solve_flutter

CASES = Path(__file__).resolve().parents[1] / "cases"


def _with_structure(path, **changes):
    case = load_case(path)
    return dataclasses.replace(case, structure=dataclasses.replace(case.structure, **changes))


@pytest.fixture(scope="module")
def section():
    return build_model(CASES / "typical_section.yaml")


def test_parameter_units_agree_between_layers():
    assert results.PARAMETER_UNITS == flight_module.FLIGHT_PARAMETER_UNITS


@pytest.mark.parametrize("name", flight_module.FLIGHT_PARAMETERS)
def test_parameter_at_dynamic_pressure_inverts_with_parameter(name):
    base = FlightCondition.from_mach_altitude(0.6, 4.0)
    q = 0.7 * base.dynamic_pressure
    value = parameter_at_dynamic_pressure(base, name, q)
    assert base.with_parameter(name, value).dynamic_pressure == pytest.approx(q, rel=1e-10)
    # beyond the atmosphere's range there is no altitude with that q
    assert parameter_at_dynamic_pressure(base, "altitude", 1e9) is None


def test_descending_sweep_equals_ascending(section):
    up = track_case(section, values=np.linspace(100, 300, 21), parameter="speed")
    down = track_case(section, values=np.linspace(300, 100, 21), parameter="speed")
    assert up.success and down.success
    np.testing.assert_allclose(down.eigenvalues[::-1], up.eigenvalues, rtol=1e-9)
    # both start on the low-dynamic-pressure side, and the crossing reads the same
    assert "speed = 100" in up.start and "speed = 100" in down.start
    (c_up,), (c_down,) = up.crossings, down.crossings
    assert (c_up.kind, c_up.unstable_side) == (c_down.kind, c_down.unstable_side) == (
        "onset", "above")
    assert c_down.value == pytest.approx(c_up.value, rel=1e-12)
    # and both lead to the same Hopf point
    (p_up,), (p_down,) = flutter_case(section, up), flutter_case(section, down)
    assert p_up.value == pytest.approx(p_down.value, rel=1e-10)


def test_typical_section_flutter_reports_nondimensional_values(section):
    # Hodges & Pierce (2011), R.T. Jones two-lag Wagner: U/(b omega_theta) = 2.170,
    # omega/omega_theta = 0.644
    (point,) = flutter_case(section, track_case(section))
    assert point.nondimensional["U/(b omega_alpha)"] == pytest.approx(2.170, rel=5e-3)
    assert point.nondimensional["omega/omega_alpha"] == pytest.approx(0.644, rel=5e-3)
    k = point.frequency * 1.0 / point.speed
    assert point.nondimensional["k = omega b/U"] == pytest.approx(k, rel=1e-12)
    text = point.summary()
    assert "U/(b omega_alpha)" in text and "speed " not in text.split("\n", 1)[1]


def test_typical_section_divergence_closed_form(section):
    # steady thin-aerofoil lift at the quarter chord against the pitch spring:
    # U_D / (b omega_alpha) = sqrt(mu r^2 / (1 + 2a)) (Hodges & Pierce 2011, static aeroelasticity)
    tracked = track_case(section)
    (crossing,) = tracked.divergence
    mu, r2, a = 20.0, 0.24, -0.2
    closed = 100.0 * math.sqrt(mu * r2 / (1 + 2 * a))
    assert crossing.value == pytest.approx(closed, rel=1e-9)
    assert crossing.kind == "divergence" and crossing.unstable_side == "above"
    (point,) = divergence_case(section, tracked)
    assert point.success and point.value == pytest.approx(closed, rel=1e-10)
    # U_D ~ sqrt(r2 mu) omega_alpha: exact logarithmic derivatives
    assert point.sensitivities["r2"] == pytest.approx(closed / (2 * r2), rel=1e-7)
    assert point.sensitivities["mu"] == pytest.approx(closed / (2 * mu), rel=1e-7)
    assert point.sensitivities["omega_alpha"] == pytest.approx(closed / 100.0, rel=1e-7)
    assert abs(point.sensitivities["sigma"]) < 1e-8
    # the assembled coupled matrix has an eigenvalue at zero there
    b = section.basis
    flight = section.flight.with_parameter("speed", point.value)
    full = np.linalg.eigvals(section.system.full_matrix(b.omega, b.phi, b.damping, flight))
    assert np.min(np.abs(full)) < 1e-9 * np.max(np.abs(full))


def test_goland_divergence_with_cg_on_elastic_axis():
    # strip theory, uniform cantilever: q_D = pi^2 GJ / (4 l^2 c e a0), e = (x_ea - 1/4) c
    # (closed form for a uniform clamped wing, torsion alone): 252.28 m/s;
    # the 20-element, 6-mode beam gives 252.41 m/s (the modal truncation of the lift)
    case = _with_structure(CASES / "goland.yaml", centre_of_gravity=0.33)
    model = build_model(case)
    GJ, span, chord = 0.987e6, 6.096, 1.8288
    q_closed = math.pi**2 * GJ / (4 * span**2 * chord * 0.08 * chord * 2 * math.pi)
    closed = math.sqrt(2 * q_closed / 1.225)
    tracked = track_case(model, values=np.linspace(200.0, 300.0, 6), parameter="speed")
    (crossing,) = tracked.divergence
    assert crossing.value == pytest.approx(closed, rel=1e-3)
    (point,) = divergence_case(model, tracked)
    assert point.success and point.value == pytest.approx(crossing.value, rel=1e-10)
    # U_D ~ sqrt(GJ): d U_D / d GJ = U_D / (2 GJ), to the modal truncation
    assert point.sensitivities["GJ"] == pytest.approx(point.value / (2 * GJ), rel=1e-3)
    # derivative against a finite difference of the direct solve itself
    i = model.structure.index("GJ")
    theta = model.structure.pack()
    h = 1e-4 * theta[i]
    found = static_divergence(model.system, model.basis, model.flight)
    from casflutter.stability.divergence import solve_divergence

    res = model.residual("2")
    vals = []
    for sign in (1, -1):
        t = theta.copy()
        t[i] += sign * h
        vals.append(solve_divergence(res, model.flight, "speed", point.value, found.shapes[0],
                                     theta=t, sensitivities=False).value)
    assert point.sensitivities["GJ"] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-6)


def test_flutter_altitude_from_a_case_file(tmp_path, capsys):
    assert main(["flutter", str(CASES / "goland_altitude.yaml"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "started at altitude = 12" in out
    line = [s for s in out.splitlines() if s.startswith("flutter onset")][0]
    assert "unstable below" in line and "altitude = 5.6" in line
    altitude = float(line.split("altitude = ")[1].split()[0])
    # the same point seen as a speed flutter point at that altitude's density and Mach
    model = build_model(CASES / "goland_altitude.yaml")
    _, _, rho, a = isa(altitude)
    at = FlightCondition.from_speed_density(0.5 * a, rho, mach=0.5)
    tracked = track_case(dataclasses.replace(model, flight=at),
                         values=np.linspace(120.0, 200.0, 17), parameter="speed")
    (point,) = flutter_case(dataclasses.replace(model, flight=at), tracked)
    assert point.value == pytest.approx(0.5 * a, rel=1e-6)


def test_sweep_started_beyond_flutter_says_so():
    # Goland flutters at 137.4 m/s: a sweep from 140 m/s has no crossing, and says that
    # the mode is unstable over all of it rather than "no flutter"
    model = build_model(CASES / "goland.yaml")
    tracked = track_case(model, values=np.linspace(180.0, 140.0, 9), parameter="speed")
    assert tracked.success and not tracked.crossings
    assert any("mode 2 is unstable over the whole sweep" in n for n in tracked.notes)


def test_unmatched_sweep_is_noted():
    case = load_case(CASES / "goland.yaml")
    aero = dataclasses.replace(case.aero, compressibility="prandtl_glauert")
    fl = dataclasses.replace(case.flight, mach=0.4)
    model = build_model(dataclasses.replace(case, aero=aero, flight=fl))
    tracked = track_case(model, values=np.linspace(100, 120, 3), parameter="speed")
    assert any(n.startswith("unmatched analysis") for n in tracked.notes)
    assert not track_case(build_model(CASES / "goland_altitude.yaml"),
                          values=np.linspace(10, 12, 3), parameter="altitude").notes


def test_failed_tracking_is_not_reported_as_no_flutter(tmp_path, capsys):
    text = (CASES / "goland.yaml").read_text().replace(
        "  output: {directory: out/goland}",
        "  eigen: {maxiter: 1}\n  output: {directory: out/goland}")
    bad = tmp_path / "goland_maxiter.yaml"
    bad.write_text(text)
    assert main(["flutter", str(bad), "--out", str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert "no flutter" not in captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "tracking" in err[0] and "residual" in err[0]


def test_flutter_route_1_equals_route_2_at_the_mean(section):
    tracked = track_case(section)
    (p2,) = flutter_case(section, tracked, route="2")
    (p1,) = flutter_case(section, tracked, route="1")
    assert p1.success and p1.value == pytest.approx(p2.value, rel=1e-8)
    assert p1.frequency == pytest.approx(p2.frequency, rel=1e-8)


@pytest.mark.parametrize("reverse", [False, True])
def test_crossing_kind_and_side_follow_the_dynamic_pressure(reverse):
    from casflutter.stability.tracking import find_crossings

    # a hump mode: unstable between 2 and 4 along a parameter whose q rises with it
    values = np.linspace(0.0, 6.0, 7)
    lam = (-(values - 2.0) * (values - 4.0) + 10j)[:, None]
    pressures = values + 1.0
    if reverse:
        values, lam, pressures = values[::-1], lam[::-1], pressures[::-1]
    onset, offset = find_crossings("speed", values, lam, [1], pressures=pressures)
    assert (onset.value, onset.kind, onset.unstable_side) == (2.0, "onset", "above")
    assert (offset.value, offset.kind, offset.unstable_side) == (4.0, "offset", "below")
    # an altitude-like parameter: q falls as the value rises, so the same sign pattern
    # reads as flutter below 4 (onset) that restabilises below 2 (offset)
    upper, lower = sorted(find_crossings("altitude", values, lam, [1], pressures=-pressures),
                          key=lambda c: -c.value)
    assert (upper.value, upper.kind, upper.unstable_side) == (4.0, "onset", "below")
    assert (lower.value, lower.kind, lower.unstable_side) == (2.0, "offset", "above")
    assert upper.on_unstable_side(0.5) == 2.0 and onset.on_unstable_side(0.5) == 3.0


def test_a_sample_on_the_axis_is_one_crossing_and_a_touch_is_none():
    from casflutter.stability.tracking import find_crossings

    values = np.arange(5.0)
    through = np.array([-2.0, -1.0, 0.0, 1.0, 2.0]) + 5j
    touch = np.array([-2.0, -1.0, 0.0, -1.0, -2.0]) + 5j
    gap = np.array([-2.0, np.nan, 1.0, 1.0, 1.0]) + 5j
    (c,) = find_crossings("speed", values, through[:, None], [1])
    assert c.value == 2.0 and c.kind == "onset" and c.frequency == 5.0
    assert find_crossings("speed", values, touch[:, None], [1]) == []
    assert find_crossings("speed", values, gap[:, None], [1]) == []


def test_a_sweep_beyond_divergence_says_so():
    case = load_case(CASES / "goland_altitude.yaml")
    fast = dataclasses.replace(case, flight=dataclasses.replace(case.flight, mach=0.9))
    tracked = track_case(build_model(fast), values=np.linspace(0.0, 2.0, 5),
                         parameter="altitude")
    (note,) = [n for n in tracked.notes if "divergen" in n]
    assert note.startswith("statically divergent over the whole sweep")
    assert "unstable below" in note
    assert "outside the sweep" in [n for n in track_case(
        build_model(CASES / "goland.yaml")).notes if "divergence" in n][0]


def test_flutter_parameter_other_than_the_sweep():
    # speed sweep, Hopf in density at the crossing's speed: the same flutter boundary
    case = load_case(CASES / "typical_section.yaml")
    analyses = dataclasses.replace(
        case.analyses, flutter=dataclasses.replace(case.analyses.flutter, parameter="density"))
    model = build_model(dataclasses.replace(case, analyses=analyses))
    tracked = track_case(model)
    (point,) = flutter_case(model, tracked)
    assert point.success and point.parameter == "density" and point.unstable_side == ""
    # at that density, the speed Hopf lands on the speed the density solve held fixed
    at = FlightCondition.from_speed_density(point.speed, point.value)
    speed_model = dataclasses.replace(build_model(CASES / "typical_section.yaml"), flight=at)
    (check,) = flutter_case(speed_model, track_case(speed_model))
    assert check.value == pytest.approx(point.speed, rel=1e-8)
    # an altitude flutter parameter needs ISA conditions along the sweep: refused clearly
    analyses = dataclasses.replace(
        case.analyses, flutter=dataclasses.replace(case.analyses.flutter, parameter="altitude"))
    from casflutter.errors import CaseError

    with pytest.raises(CaseError, match="analyses.flutter.parameter"):
        m = build_model(dataclasses.replace(case, analyses=analyses))
        flutter_case(m, track_case(m))


def test_tracking_identity_rejects_conjugates_and_branch_jumps():
    from casflutter.stability.tracking import _identity_kept

    class Sol:
        def __init__(self, lam, p):
            self.eigenvalue, self.eigenvector = lam, np.asarray(p, complex)

    p1, p2 = [1.0, 0.0, 1j, 0.0], [0.0, 1.0, 0.0, 5j]
    predicted = [(1j, np.array(p1, complex)), (5j, np.array(p2, complex))]
    assert _identity_kept(predicted, [Sol(-0.01 + 1.01j, p1), Sol(-0.02 + 5.02j, p2)], 0.3)
    # mode 2 landing on the conjugate of mode 1 is not a second mode (the Isogai M 0.9
    # coarse track did this before the check, and missed the pitch-mode onset)
    assert not _identity_kept(predicted, [Sol(-0.01 + 1.0j, p1), Sol(-0.01 - 1.0j, p2)])
    # a jump to another branch is refused in continuation
    jumped = [Sol(1j, p1), Sol(-2.0 + 0.2j, p2)]
    assert not _identity_kept(predicted, jumped, 0.3)


def test_hopf_point_outside_the_envelope_is_no_flutter_point():
    """From a start on the stable side, the Goland wing's Hopf Newton in altitude heads
    for the trivial root of an undamped structure (every mode neutral at zero density:
    ~156 km of the ISA expressions' extension, where the exact Newton converged) rather
    than the onset at 5.64 km: refused with a message, not reported as a flutter
    altitude. From next to the crossing it is the onset. The exact Newton (route 1's
    series residual) converging out there is refused too."""
    from casflutter.stability.eigen import initial_guess, solve_eigen

    model = build_model(CASES / "goland_altitude.yaml")
    far = model.flight.with_parameter("altitude", 12.0)
    blocks = model.system.blocks(model.basis.omega, model.basis.phi, model.basis.damping, far)
    sol = solve_eigen(model.system, blocks, *initial_guess(blocks, 1))
    point = solve_flutter(model.residual("2"), far, "altitude", 12.0, sol.eigenvalue,
                          sol.eigenvector, mode=1, sensitivities=False)
    # the series Newton stops at the envelope's edge, and the exact Newton (an LU a step
    # on a CFD model) is not sent after it
    assert not point.success and not point.sensitivities
    assert point.message.startswith("no flutter point near the start: the Hopf solve was "
                                    "leaving the flight envelope at altitude = 19.9")
    assert point.method == "hopf-series"
    exact = solve_flutter(model.residual("2"), far, "altitude", 12.0, sol.eigenvalue,
                          sol.eigenvector, mode=1, sensitivities=False, method="newton")
    assert not exact.success and exact.value > 20.0
    assert "converged outside the flight envelope" in exact.message
    onset = flutter_case(model)[0]
    assert onset.success and abs(onset.value - 5.64076) < 1e-4


def test_hopf_point_at_zero_dynamic_pressure_is_no_flutter_point():
    from casflutter.stability.flutter import _outside_envelope

    base = FlightCondition(speed=100.0, density=1.0, mach=0.3)
    assert _outside_envelope(base, "speed", 80.0, 80.0, 1.0) == ""
    assert "zero dynamic pressure" in _outside_envelope(base, "speed", 1e-3, 1e-3, 1.0)
    assert "outside the flight envelope" in _outside_envelope(base, "speed", -5.0, -5.0, 1.0)
