"""Doublet-lattice aerodynamics (PanelAero) on the strip interface: AICs, spline, Roger fit,
Hopf on the fitted state space against p-k on Q(k) itself. PanelAero comes with the test
extra (``pip install ".[test]"``), so these run in CI."""

import copy
import sys

import numpy as np
import pytest

from casflutter.aero.dlm import DoubletLattice
from casflutter.aero.rfa import state_space_response
from casflutter.aero.strip import StripTheory
from casflutter.api import build_model, flutter_case, track_case
from casflutter.case import load_case, parse_case
from casflutter.errors import CaseError
from casflutter.stability.pk import pk_model

GOLAND = dict(semispan=6.096, root_chord=1.8288, x_ref=0.33)


def _yaml(path):
    """The case file as a mapping, read with the case loader's YAML 1.2 rules."""
    import yaml

    from casflutter.case import _Loader

    return yaml.load(open(path), Loader=_Loader)  # noqa: S506 - SafeLoader subclass


def small_goland_case(**aero):
    """cases/goland_dlm.yaml on a coarse lattice (fast)."""
    data = _yaml("cases/goland_dlm.yaml")
    data["aero"].update({"chordwise": 4, "spanwise": 12, **aero})
    data["flight"]["sweep"].update({"start": 120.0, "stop": 220.0, "steps": 21})
    return parse_case(data, "cases/goland_dlm.yaml")


@pytest.fixture(scope="module")
def small_model():
    model = build_model(small_goland_case())
    return model, track_case(model)


def test_dlm_tends_to_the_vlm_as_k_goes_to_zero():
    from panelaero import VLM

    d = DoubletLattice(**GOLAND, chordwise=4, spanwise=8, symmetry="none")
    Q0 = d.frequency_response([0.0])[0]
    # k = 0 is PanelAero's VLM: the same interface matrix from its own Q_jj
    W0, _, S, area = d._spline()
    Q_vlm = S.T @ (area[:, None] * (VLM.calc_Qjj(copy.deepcopy(d.aerogrid()), 0.0)[0] @ W0))
    np.testing.assert_allclose(Q0, Q_vlm / d.ref_length**2, rtol=1e-10, atol=1e-12)
    # the DLM increment vanishes linearly: |Q(k) - Q(0)| / k bounded and converging
    ratios = [np.linalg.norm(d.frequency_response([k])[0] - Q0) / (k * np.linalg.norm(Q0))
              for k in (1e-3, 1e-4, 1e-5)]
    assert ratios[0] < 10 and ratios[2] == pytest.approx(ratios[1], rel=1e-2)


def test_steady_lift_up_for_nose_up_pitch_and_symmetric_image_raises_it():
    lift = {}
    for symmetric in (False, True):
        d = DoubletLattice(**GOLAND, chordwise=6, spanwise=20,
                           symmetry="symmetric" if symmetric else "none")
        Q = d.frequency_response([0.0])[0]
        x = np.zeros(Q.shape[0])
        x[1::2] = 1.0                                  # unit pitch of every strip
        lift[symmetric] = float((Q @ x)[0::2].sum().real * d.ref_length**2
                                / (GOLAND["semispan"] * GOLAND["root_chord"]))
    # lift-curve slope per rad on the half-wing area; Helmbold: 3.56 (AR 3.33), 4.67 (AR 6.67)
    assert 3.2 < lift[False] < 3.6 and 4.2 < lift[True] < 4.7


def test_high_aspect_ratio_wing_centre_matches_two_dimensional_theodorsen():
    # centre strip of a mirrored wing of aspect ratio 60 in harmonic heave and pitch
    d = DoubletLattice(semispan=30.0, root_chord=1.0, x_ref=0.25, chordwise=8, spanwise=30)
    strip = StripTheory.section(0.5, 0.25)
    for k in (0.1, 0.5):
        Q = d.frequency_response([k])[0]
        two_d = strip.frequency_response([k])[0]
        for dof in (0, 1):
            x = np.zeros(Q.shape[0])
            x[dof::2] = 1.0
            lift = (Q @ x)[0]                          # root strip, 1 m wide
            assert abs(lift - two_d[0, dof]) <= 0.06 * abs(two_d[0, dof])


def test_roger_fit_on_the_interface(small_model):
    model, _ = small_model
    aero = model.aero
    fit = aero.fit(0.0)
    k = np.asarray(aero.reduced_frequencies)
    Q = aero.frequency_response(k)
    # exact at k = 0, within 1 % of the DLM at every tabulated k
    np.testing.assert_array_equal(fit.A0, Q[0].real)
    assert fit.errors[0] == 0.0 and fit.max_error < 1e-2
    np.testing.assert_allclose(fit.errors, np.linalg.norm(fit.evaluate(k) - Q, axis=(1, 2))
                               / np.linalg.norm(Q, axis=(1, 2)), rtol=1e-12)
    # the operators the coupled system uses are that fit
    ops = model.system.operators
    assert ops.n_fluid == aero.lag_roots().size * ops.n_interface
    np.testing.assert_allclose(state_space_response(ops, k), fit.evaluate(k),
                               rtol=1e-10, atol=1e-12)


def test_minimum_state_fit_of_the_dlm_and_its_flutter_point():
    model = build_model(small_goland_case(rfa="minimum_state", lags=8))
    aero, ops = model.aero, model.system.operators
    fit = aero.fit(0.0)
    k = np.asarray(aero.reduced_frequencies)
    Q = aero.frequency_response(k)
    assert ops.n_fluid == 8                       # 8 shared lag states (Roger: 8 x 24)
    np.testing.assert_array_equal(fit.A0, Q[0].real)
    assert fit.errors[0] == 0.0 and fit.max_error < 2.5e-2     # 1.7 % on this lattice
    np.testing.assert_allclose(state_space_response(ops, k), fit.evaluate(k),
                               rtol=1e-10, atol=1e-12)
    tr = track_case(model)
    onsets = [p for p in flutter_case(model, tr) if p.kind == "onset"]
    pk = pk_model(aero, model.basis, model.system.transfer, model.flight, tr.values)
    # on this coarse lattice the 8-state fit is 1.7 % off and the Hopf point +0.67 % from
    # p-k (10 x 40: 0.69 % and -0.14 %, slow test)
    assert onsets and onsets[0].value == pytest.approx(pk.speed, rel=1e-2)
    with pytest.raises(CaseError, match="constrain_k"):
        small_goland_case(rfa="minimum_state", constrain_k=0.4)


def test_constrained_second_frequency_is_exact():
    model = build_model(small_goland_case(constrain_k=0.4))
    aero = model.aero
    fit = aero.fit(0.0)
    kc = aero.constrain
    assert kc in aero.reduced_frequencies and fit.constrained == (0.0, kc)
    np.testing.assert_allclose(fit.evaluate([kc])[0], aero.frequency_response([kc])[0],
                               rtol=0, atol=1e-12)


def test_dlm_hopf_equals_pk_on_the_dlm(small_model):
    model, tr = small_model
    onsets = [p for p in flutter_case(model, tr) if p.kind == "onset"]
    assert onsets and onsets[0].success
    fp = onsets[0]
    pk = pk_model(model.aero, model.basis, model.system.transfer, model.flight, tr.values)
    assert pk.success
    assert fp.value == pytest.approx(pk.speed, rel=5e-3)
    assert fp.frequency == pytest.approx(pk.frequency, rel=5e-3)
    # the Hopf point lies on the imaginary axis of the assembled RFA system
    flight = model.flight.with_parameter("speed", fp.value)
    b = model.basis
    full = np.linalg.eigvals(model.system.full_matrix(b.omega, b.phi, b.damping, flight))
    kappa = fp.frequency * model.system.ref_length / fp.value
    assert np.min(np.abs(full - 1j * kappa)) <= 1e-7


def test_compressible_dlm_at_mach_0_7():
    # at M 0.7 the AICs vary faster with k: 4 lags fit to 2.1 %, 6 lags to 1.0 %
    case = small_goland_case(lags=6)
    import dataclasses

    flight = dataclasses.replace(case.flight, mach=0.7)
    model = build_model(dataclasses.replace(case, flight=flight))
    assert model.system.operators.mach == 0.7
    fit = model.aero.fit(0.7)
    assert fit.max_error < 1.5e-2
    # compressibility raises the steady lift slope (Prandtl–Glauert-like)
    Q0, Q7 = model.aero.frequency_response([0.0], 0.0)[0], model.aero.frequency_response([0.0], 0.7)[0]
    x = np.zeros(Q0.shape[0])
    x[1::2] = 1.0
    ratio = (Q7 @ x)[0::2].sum().real / (Q0 @ x)[0::2].sum().real
    assert 1.1 < ratio < 1.0 / np.sqrt(1 - 0.49)
    tr = track_case(model, values=np.linspace(100.0, 200.0, 21), parameter="speed")
    onsets = [p for p in flutter_case(model, tr) if p.kind == "onset"]
    assert onsets and onsets[0].success
    pk = pk_model(model.aero, model.basis, model.system.transfer, model.flight, tr.values)
    assert onsets[0].value == pytest.approx(pk.speed, rel=5e-3)


def test_missing_panelaero_is_one_line_case_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "panelaero", None)
    with pytest.raises(CaseError) as err:
        build_model(small_goland_case())
    message = str(err.value)
    assert "\n" not in message and 'pip install "casflutter[dlm]"' in message


def test_dlm_case_bounds():
    data = _yaml("cases/goland_dlm.yaml")
    assert load_case("cases/goland_dlm.yaml").aero.spanwise == 40
    for key, value in (("chordwise", 0), ("sweep_deg", 75.0), ("lags", 30), ("k_max", -1.0),
                       ("taper", 1.5)):
        bad = copy.deepcopy(data)
        bad["aero"][key] = value
        with pytest.raises(CaseError, match=f"aero.{key}"):
            parse_case(bad, "x.yaml")
    bad = copy.deepcopy(data)
    bad["structure"] = {"model": "typical_section", "semichord": 1.0, "a": -0.2,
                        "x_alpha": 0.1, "r2": 0.24, "sigma": 0.4, "mu": 20.0,
                        "omega_alpha": 100.0}
    with pytest.raises(CaseError, match="dlm needs a beam"):
        build_model(parse_case(bad, "x.yaml"))


def test_swept_tapered_dihedral_grid_is_consistent():
    d = DoubletLattice(**GOLAND, taper=0.5, sweep_deg=30.0, dihedral_deg=5.0, chordwise=3,
                       spanwise=6)
    g = d.aerogrid(mirrored=True)
    n = g["n"] // 2
    # the image is the mirror of the original, panel for panel, normals up
    np.testing.assert_allclose(g["offset_j"][n:, 1], -g["offset_j"][:n, 1])
    np.testing.assert_allclose(g["offset_j"][n:, [0, 2]], g["offset_j"][:n, [0, 2]])
    assert np.all(g["N"][:, 2] > 0.99)
    np.testing.assert_allclose(g["A"].sum() / 2, 6.096 * 1.8288 * 0.75,
                               rtol=1e-12)
    Q = d.frequency_response([0.0, 0.5])
    assert np.all(np.isfinite(Q))


def test_planar_image_by_half_and_cross_grids_equals_the_full_mirrored_wing():
    kw = dict(GOLAND, chordwise=4, spanwise=12, taper=0.6, sweep_deg=20.0)
    fast, full = DoubletLattice(**kw), DoubletLattice(**kw)
    assert len(fast._grids()) == 2
    object.__setattr__(full, "_grids", lambda: [full.aerogrid(mirrored=True)])
    k = [0.0, 0.5, 1.2]
    a, b = fast.frequency_response(k, 0.5), full.frequency_response(k, 0.5)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


def _mirrored_by_hand(half):
    """The full-span panel list of a half wing: the half's panels, then their images in the
    root plane, each built here from the half's own panels by R = diag(1, -1, 1) (left and
    right doublet-line ends swapped so every panel runs left to right, normal R n up)."""
    R = np.array([1.0, -1.0, 1.0])
    image = {"offset_P1": half["offset_P3"] * R, "offset_P3": half["offset_P1"] * R,
             "offset_j": half["offset_j"] * R, "offset_k": half["offset_k"] * R,
             "offset_l": half["offset_l"] * R, "N": half["N"] * R, "A": half["A"],
             "l": half["l"]}
    full = {key: np.concatenate([half[key], image[key]]) for key in image}
    full["n"] = 2 * half["n"]
    return full


def _full_span_q(d, k, mach):
    """Q(ik) (2 n_if, 2 n_if) of the full-span wing solved with no image: the half wing's
    strips, then the image strips in the same order, each with heave along its own (up)
    normal and nose-up pitch; PanelAero's AIC of the whole wing, one solve."""
    from panelaero import DLM, VLM

    grid = _mirrored_by_hand(d.aerogrid())
    L = d.ref_length
    A = VLM.calc_Ajj(aerogrid=copy.deepcopy(grid), Ma=mach)[0].astype(complex)
    if k:
        A += DLM.calc_Ajj(aerogrid=copy.deepcopy(grid), Ma=mach, k=k / L, method="parabolic")
    W0, W1, S, area = d._spline()
    block = lambda a: np.block([[a, np.zeros_like(a)], [np.zeros_like(a), a]])
    cp = -np.linalg.solve(A, block(W0 + 1j * k * W1))
    return block(S).T @ (np.concatenate([area, area])[:, None] * cp) / L**2


@pytest.mark.parametrize("dihedral", [0.0, 8.0])
def test_half_wing_images_equal_the_full_span_wing_in_symmetric_and_antisymmetric_motion(
        dihedral):
    """The half model with its image (planar: half + cross influence matrices; dihedral:
    the mirrored wing with the wash [w; s w]) = the full-span wing without image under the
    motion x_image = s x (s = +1 symmetric, -1 antisymmetric), k = 0, 0.3, 0.9, M 0.5."""
    kw = dict(GOLAND, chordwise=4, spanwise=8, taper=0.6, sweep_deg=25.0,
              dihedral_deg=dihedral)
    n = 2 * kw["spanwise"]
    for k in (0.0, 0.3, 0.9):
        Q = _full_span_q(DoubletLattice(**kw, symmetry="none"), k, 0.5)
        # the hand-mirrored wing is mirror-symmetric: the image rows repeat the half's
        np.testing.assert_allclose(Q[n:, n:], Q[:n, :n], rtol=0, atol=1e-12 * abs(Q).max())
        for symmetry, s in (("symmetric", 1.0), ("antisymmetric", -1.0)):
            d = DoubletLattice(**kw, symmetry=symmetry)
            assert len(d._grids()) == (2 if dihedral == 0.0 else 1)
            half = d.frequency_response([k], 0.5)[0]
            assert np.max(np.abs(half - (Q[:n, :n] + s * Q[:n, n:]))) <= 1e-12 * abs(Q).max()
    # the images differ: the antisymmetric one is no symmetric or missing image
    d = {s: DoubletLattice(**kw, symmetry=s).frequency_response([0.3], 0.5)[0]
         for s in ("none", "symmetric", "antisymmetric")}
    assert np.linalg.norm(d["antisymmetric"] - d["symmetric"]) > 0.1 * np.linalg.norm(d["none"])


def test_antisymmetric_image_lowers_the_steady_lift():
    """Unit pitch of every strip: the antisymmetric image doubles the root's trailing
    vorticity (the bound vortex changes sign across the root), so the half wing lifts less
    than alone, and alone less than with the symmetric image."""
    lift = {}
    for symmetry in ("antisymmetric", "none", "symmetric"):
        d = DoubletLattice(**GOLAND, chordwise=6, spanwise=20, symmetry=symmetry)
        Q = d.frequency_response([0.0])[0]
        lift[symmetry] = float((Q[0::2, 1::2]).sum().real)
    assert 0 < lift["antisymmetric"] < lift["none"] < lift["symmetric"]


def test_dlm_image_must_agree_with_the_plate_symmetry_and_old_key_is_refused():
    data = _yaml("cases/goland_dlm.yaml")
    data["aero"]["symmetric"] = True
    with pytest.raises(CaseError, match="aero.symmetric"):
        parse_case(data, "x.yaml")
    data["aero"].pop("symmetric")
    data["aero"]["symmetry"] = "mirror"
    with pytest.raises(CaseError, match="aero.symmetry"):
        parse_case(data, "x.yaml")
    with pytest.raises(ValueError, match="symmetry must be one of"):
        DoubletLattice(**GOLAND, symmetry="mirror")


@pytest.mark.slow
def test_goland_dlm_case_against_sharpy_uvlm(tmp_path, capsys):
    # SHARPy's linear-UVLM clean Goland test: 166 m/s at rho = 1.02 (second-hand, test code)
    from casflutter.cli import main

    assert main(["flutter", "cases/goland_dlm.yaml", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "Roger RFA" in text and "p-k flutter" in text
    model = build_model("cases/goland_dlm.yaml")
    tr = track_case(model)
    (fp,) = [p for p in flutter_case(model, tr) if p.kind == "onset"]
    assert fp.value == pytest.approx(166.0, rel=0.03)
    pk = pk_model(model.aero, model.basis, model.system.transfer, model.flight, tr.values)
    assert fp.value == pytest.approx(pk.speed, rel=5e-3)
    assert model.aero.fit(0.0).max_error < 1e-2
    # minimum-state, 8 lag states in all (Roger: 320), on the same AICs
    import dataclasses

    aero = dataclasses.replace(model.aero, rfa="minimum_state", lags=8)
    aero._cache["Q"].update(model.aero._cache["Q"])
    ops = aero.operators(aero.steady(model.flight))
    from casflutter.stability.system import CoupledSystem

    ms = dataclasses.replace(model, aero=aero,
                             system=CoupledSystem(ops, model.structural.transfer(ops.interface)))
    (fp_ms,) = [p for p in flutter_case(ms, track_case(ms)) if p.kind == "onset"]
    assert ops.n_fluid == 8 and aero.fit(0.0).max_error < 1e-2
    assert fp_ms.value == pytest.approx(pk.speed, rel=5e-3)


def test_dlm_refuses_route3(small_model):
    # a linear model has no structure-dependent steady state: one clear line, no traceback
    from casflutter.stability.routes import RouteNotAvailableError, get_route

    model, _ = small_model
    with pytest.raises(RouteNotAvailableError, match=r"^aero model DoubletLattice has no "
                                                     r"static aeroelastic equilibrium"):
        get_route("3", model)
