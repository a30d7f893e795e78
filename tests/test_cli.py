"""The command line: real cases end to end, and one-line errors for bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from casflutter.cli import main

CASES = Path(__file__).resolve().parents[1] / "cases"


def test_modes_with_variation(tmp_path, capsys):
    rc = main(["modes", str(CASES / "goland_store.yaml"), "--parameter", "store.x",
               "--range", "0.0", "1.2", "--steps", "5", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "1st bending" in out and "1st torsion" in out
    for name in ("modes.json", "mode_shapes.png", "mode_variation.png", "mode_variation.json"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "mode_variation.json").read_text())
    assert len(data["values"]) == 5


def test_track_and_flutter_goland(tmp_path, capsys):
    assert main(["track", str(CASES / "goland.yaml"), "--out", str(tmp_path)]) == 0
    assert "flutter onset at speed = 137" in capsys.readouterr().out
    for name in ("track.json", "track.csv", "damping_frequency.png", "root_locus.png", "vg.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert main(["flutter", str(CASES / "goland.yaml"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "flutter onset (converged, unstable above): speed = 137.4" in out
    assert "GJ" in out
    assert (tmp_path / "flutter.csv").read_text().count("\n") == 2


def test_case_error_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((CASES / "goland.yaml").read_text().replace("EI: 9.77e6", "EI: -1.0"))
    proc = subprocess.run([sys.executable, "-m", "casflutter.cli", "modes", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "structure.EI" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize("argv, key", [
    (["--parameter", "bogus", "--range", "0", "1"], "--parameter"),
    (["--parameter", "EI", "--range", "2", "1"], "--range"),
])
def test_bad_cli_arguments(argv, key, capsys, tmp_path):
    rc = main(["modes", str(CASES / "goland.yaml"), "--out", str(tmp_path)] + argv)
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]


def test_uq_perturbation_all_routes(tmp_path, capsys):
    rc = main(["uq", str(CASES / "goland_store.yaml"), "--method", "perturbation",
               "--route", "all", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "route 1+2+3: not available" in out
    assert (tmp_path / "perturbation_flutter_route2.json").exists()


def test_uq_perturbation_reports_a_failed_quantity_and_goes_on(tmp_path, capsys):
    """At 11 km the transport wing (DLM) is far above its onset (4.04 km): the Hopf solve
    from there has no flutter point near it (Newton heads for the in-vacuo root at
    ~137 km). Each route's flutter line says so, its damping is still printed and the
    next route still runs; the exit code says something failed."""
    rc = main(["uq", str(CASES / "transport_wing_dlm.yaml"), "--method", "perturbation",
               "--route", "all", "--at", "11", "--mode", "1", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 1
    for label, route in (("1", "1"), ("1+2", "2")):
        assert f"perturbation, route {route}, damping of mode 1" in out
        assert (f"route {label} flutter: solver failed: flutter solve for mode 1 (onset) "
                f"NOT converged: no flutter point near the start") in out
        assert (tmp_path / f"perturbation_damping_route{route}.json").exists()
        assert not (tmp_path / f"perturbation_flutter_route{route}.json").exists()
    assert "route 1+2+3: not available" in out


def test_uq_at_a_given_point_follows_one_mode(tmp_path, capsys):
    """--at/--mode: the damping analysed where the user says (the mode alone followed along
    the sweep to it, not the whole track), the same number as a direct analysis there;
    incomplete or bad values are one-line errors."""
    from casflutter.uq.perturbation import perturbation

    rc = main(["uq", str(CASES / "goland_store.yaml"), "--method", "perturbation",
               "--route", "2", "--at", "219.5", "--mode", "2", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "evaluated at speed = 219.5 (given; the mode followed alone over" in out
    stored = json.loads((tmp_path / "perturbation_damping_route2.json").read_text())
    from casflutter.api import build_model
    from casflutter.uq.adapt import uncertain_set

    model = build_model(CASES / "goland_store.yaml")
    direct = perturbation(model, uncertain_set(model.case), route="2", mode=2,
                          flight=model.flight.with_parameter("speed", 219.5))
    assert stored["value"] == pytest.approx(direct.value, rel=1e-9)     # Newton's tol
    for argv, key in ((["--at", "219.5"], "--at and --mode"),
                      (["--at", "219.5", "--mode", "9"], "--mode"),
                      (["--at", "-5", "--mode", "2"], "--at")):
        rc = main(["uq", str(CASES / "goland_store.yaml"), "--method", "perturbation",
                   "--route", "2", "--out", str(tmp_path)] + argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and key in err[0], (argv, err)


def test_uq_interval_worst_case(tmp_path, capsys):
    rc = main(["uq", str(CASES / "goland_store.yaml"), "--method", "interval", "--route", "2",
               "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "vertices" in out and "store.x" in out
    assert (tmp_path / "interval_route2.json").exists()


def test_steady_transonic_naca0012_coarse(tmp_path, capsys):
    case = tmp_path / "n12.yaml"
    case.write_text((CASES / "naca0012_steady.yaml").read_text()
                    .replace("level: medium", "level: coarse"))
    assert main(["steady", str(case), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "converged" in out and "cl = 0.32" in out
    assert json.loads((tmp_path / "steady.json").read_text())["converged"]


def test_steady_with_the_vortex_far_field_reports_the_circulation(tmp_path, capsys):
    case = tmp_path / "n12v.yaml"
    case.write_text((CASES / "naca0012_steady.yaml").read_text()
                    .replace("level: medium", "level: coarse")
                    .replace("farfield_chords: 50.0", "farfield_chords: 50.0\n  farfield_vortex: true"))
    assert main(["steady", str(case), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "cl = 0.328" in out and "circulation = 0.131" in out


# -- command-line validation: one line naming the flag, exit 2, before any work ------------


def _one_line_error(capsys, rc, *texts):
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("casflutter: error: "), err
    for text in texts:
        assert text in err[0], err[0]
    return err[0]


@pytest.mark.parametrize("argv, texts", [
    (["modes", "GOLAND", "--steps", "1"], ["--steps: must be within [2, 1000], got 1"]),
    (["modes", "GOLAND", "--steps", "100000"], ["--steps: must be within [2, 1000]"]),
    (["modes", "GOLAND", "--steps", "x"], ["--steps: must be an integer, got 'x'"]),
    (["modes", "GOLAND", "--parameter", "EI", "--range", "0", "1e7"],
     ["--range: lower end outside the valid values: structure.EI: must be >= 1, got 0.0"]),
    (["modes", "GOLAND", "--parameter", "EI", "--range", "nan", "1e7"],
     ["--range: must be finite"]),
    (["modes", "GOLAND", "--range", "0", "1"], ["--range: needs --parameter"]),
    (["modes", "GOLAND", "--bogus"], ["unrecognized arguments: --bogus"]),
    (["uq", "STORE", "--method", "montecarlo", "--samples", "0"],
     ["--samples: must be within [1, 1000000], got 0"]),
    (["uq", "STORE", "--method", "montecarlo", "--workers", "0"], ["--workers: must be"]),
    (["uq", "STORE", "--method", "perturbation", "--samples", "10"],
     ["--samples: applies to --method montecarlo and sobol only"]),
    (["uq", "STORE", "--method", "interval", "--resume"],
     ["--resume: applies to --method montecarlo and sobol only"]),
    (["uq", "STORE", "--scheduler", "bogus://x"],
     ["--scheduler: must be 'local' or a Dask scheduler address tcp://HOST:PORT, got "
      "'bogus://x'"]),
    (["uq", "STORE", "--method", "interval", "--scheduler", "local"],
     ["--scheduler: applies to --method montecarlo and sobol only"]),
    (["uq", "STORE", "--method", "mc"], ["--method: invalid choice: 'mc'"]),
    (["steady", "GOLAND"], ["goland.yaml: aero.model: steady is for CFD models"]),
    (["nonsense"], ["command: invalid choice: 'nonsense'"]),
])
def test_cli_arguments_one_line(argv, texts, capsys, tmp_path):
    names = {"GOLAND": str(CASES / "goland.yaml"), "STORE": str(CASES / "goland_store.yaml")}
    argv = [names.get(a, a) for a in argv] + (["--out", str(tmp_path)] if len(argv) > 1 else [])
    _one_line_error(capsys, main(argv), *texts)


def test_negative_exponent_values_parse_as_values():
    from casflutter.cli import build_parser

    args = build_parser().parse_args(["modes", "c.yaml", "--parameter", "EI",
                                      "--range", "-1e7", "1e7"])
    assert args.range == [-1e7, 1e7]
    args = build_parser().parse_args(["modes", "c.yaml", "--range", "-.5", "-2E-3"])
    assert args.range == [-0.5, -2e-3]


def test_track_needs_a_sweep_before_the_model_is_built(tmp_path, capsys):
    case = tmp_path / "n12.yaml"
    case.write_text((CASES / "naca0012_steady.yaml").read_text())
    _one_line_error(capsys, main(["track", str(case), "--out", str(tmp_path)]),
                    f"{case}: flight.sweep: is required by the track command")


def test_negative_range_values_are_values(tmp_path, capsys):
    rc = main(["modes", str(CASES / "goland_store.yaml"), "--parameter", "store.z",
               "--range", "-1e-1", "1e-1", "--steps", "3", "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads((tmp_path / "mode_variation.json").read_text())
    assert data["values"][0] == pytest.approx(-0.1)


def test_output_folder_checked_before_the_model_is_built(tmp_path, capsys, monkeypatch):
    import casflutter.api

    def fail(*_a, **_k):
        raise AssertionError("the model was built before the output folder was checked")

    monkeypatch.setattr(casflutter.api, "build_model", fail)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for command in ("modes", "track", "flutter", "uq"):
        rc = main([command, str(CASES / "goland_store.yaml"), "--out", str(blocker / "sub")])
        _one_line_error(capsys, rc, "--out:", "is inside", "a file, not a folder")
    case = tmp_path / "c.yaml"
    case.write_text((CASES / "goland.yaml").read_text()
                    .replace("directory: out/goland", "directory: file"))
    (tmp_path / "file").write_text("x")
    _one_line_error(capsys, main(["track", str(case)]),
                    f"{case}: analyses.output.directory:", "a file, not a folder")


def test_resume_checks_the_store_before_the_run(tmp_path, capsys, monkeypatch):
    import casflutter.api

    monkeypatch.setattr(casflutter.api, "build_model", lambda *a: (_ for _ in ()).throw(
        AssertionError("model built")))
    store = tmp_path / "montecarlo_route2.jsonl"
    base = ["uq", str(CASES / "goland_store.yaml"), "--method", "montecarlo", "--route", "2",
            "--out", str(tmp_path)]
    store.write_text('{"format": "casflutter-samples", "header": 3}\n{not json\n')
    _one_line_error(capsys, main(base), "--resume:", "pass --resume")
    _one_line_error(capsys, main(base + ["--resume"]), "--resume:", "not a readable sample store")
    from casflutter.uq.store import SampleStore

    store.unlink()
    header = {"case": "goland_store", "n": 10, "parameters": [{"name": "store.x"}],
              "design_hash": "x", "method": "random", "seed": 1, "route": "2"}
    SampleStore(store, header).close()
    _one_line_error(capsys, main(base + ["--resume", "--samples", "20"]),
                    "holds a run of 10 samples, this run asks for 20")


def test_check_command(capsys):
    assert main(["check", str(CASES / "goland_store.yaml")]) == 0
    out = capsys.readouterr().out
    assert "valid case 'goland_store'" in out and "6.638" in out and "store.x" in out
    assert main(["check", str(CASES / "isogai_a.yaml")]) == 0
    assert "naca64a010 on the coarse grid" in capsys.readouterr().out


def test_huge_inertia_is_refused_not_printed_as_0_hz(tmp_path, capsys):
    # inside the bounds, but a structure whose modes are not meaningful: one-line error
    from casflutter.structure.modes import normal_modes
    from casflutter.errors import NonPhysicalError
    from casflutter.api import build_structural
    from casflutter.case import load_case

    case = load_case(CASES / "goland_store.yaml")
    structural = build_structural(case.structure)
    theta = structural.structure().pack()
    theta[structural.structure().names.index("store.roll_inertia")] = 1e300
    with pytest.raises(NonPhysicalError, match="non-positive or non-finite eigenvalue|not finite"):
        normal_modes(structural.structure(), theta, 6)


def test_montecarlo_refuses_interval_parameters_before_the_run(tmp_path, capsys):
    case = tmp_path / "gsi.yaml"
    case.write_text((CASES / "goland_store.yaml").read_text().replace(
        "distribution: normal\n    cov: 0.028",
        "distribution: interval\n    lower: 0.07\n    upper: 0.08"))
    rc = main(["uq", str(case), "--method", "montecarlo", "--out", str(tmp_path)])
    _one_line_error(capsys, rc, f"{case}: uncertain[0].distribution: Monte Carlo samples")


@pytest.mark.parametrize("case", sorted(p.name for p in CASES.glob("*.yaml")))
def test_check_accepts_every_shipped_case(case, capsys):
    if "structure:\n  model: nastran" in (CASES / case).read_text():
        pytest.importorskip("pyNastran")      # the extra that reads BDF files
    assert main(["check", str(CASES / case)]) == 0
    assert "valid case" in capsys.readouterr().out


def test_uq_sobol_per_route(tmp_path, capsys):
    text = (CASES / "goland_store.yaml").read_text().replace(
        "uncertain:\n", "uncertain:\n  - parameter: GJ\n    distribution: normal\n    cov: 0.01\n")
    case = tmp_path / "two_parameters.yaml"
    case.write_text(text)
    assert main(["uq", str(case), "--method", "sobol", "--route", "2", "--samples", "16",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Sobol' indices, route 2" in out and "store.x" in out
    data = json.loads((tmp_path / "sobol_route2.json").read_text())
    assert data["evaluations"] == 16 * 4 and len(data["first_order"]) == 2
    # base samples must be a power of 2 (SciPy's estimator): a one-line refusal
    assert main(["uq", str(case), "--method", "sobol", "--samples", "20",
                 "--out", str(tmp_path / "p2")]) == 2
    assert "power of 2" in capsys.readouterr().err
    # one parameter only: a one-line refusal before any work
    assert main(["uq", str(CASES / "goland_store.yaml"), "--method", "sobol",
                 "--out", str(tmp_path / "one")]) == 2
    assert "at least two parameters" in capsys.readouterr().err


def test_scheduler_that_does_not_answer_is_refused_before_the_run(tmp_path, capsys,
                                                                  monkeypatch):
    dask = pytest.importorskip("dask")
    pytest.importorskip("dask.distributed")
    import socket

    import casflutter.api

    monkeypatch.setattr(casflutter.api, "build_model", lambda *a: (_ for _ in ()).throw(
        AssertionError("model built")))
    with socket.socket() as s:          # a free local port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["uq", str(CASES / "goland_store.yaml"), "--method", "montecarlo", "--route", "1",
            "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path)]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        _one_line_error(capsys, main(argv),
                        f"--scheduler: cannot connect to tcp://127.0.0.1:{port}")


def test_montecarlo_on_a_local_dask_cluster_from_the_command_line(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    from casflutter.uq.store import read_store

    base = ["uq", str(CASES / "goland_store.yaml"), "--method", "montecarlo", "--route", "1",
            "--samples", "4", "--out"]
    assert main(base + [str(tmp_path / "serial")]) == 0
    assert main(base + [str(tmp_path / "dask"), "--scheduler", "local", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count("4 converged, 0 failed") == 2
    serial, dask = (read_store(tmp_path / d / "montecarlo_route1.jsonl")[1]
                    for d in ("serial", "dask"))
    assert [r.to_dict() for r in serial] == [r.to_dict() for r in dask]
