"""Bad 3D Euler input gives one-line errors naming the field (casflutter check)."""

from pathlib import Path

import pytest
import yaml

from casflutter.cli import main

CASE = Path(__file__).resolve().parents[2] / "cases" / "goland_euler.yaml"


def _case(tmp_path, edit):
    data = yaml.safe_load(CASE.read_text())
    edit(data, tmp_path)
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _bad_section(data, tmp):
    (tmp / "sec.dat").write_text("# x z\n1.0 0.0\n0.5 0.03\n0.5 oops\n0.0 0.0\n0.5 -0.03\n")
    data["aero"]["section_file"] = "sec.dat"


@pytest.mark.parametrize("edit, texts", [
    (lambda d, t: d["structure"].update(semispan=-6.0), ["structure.semispan", "must be >= 0.01, got -6.0"]),
    (lambda d, t: d["flight"].update(mach=1.05), ["flight.mach", "euler3d", "(0, 1)"]),
    (_bad_section, ["sec.dat: line 4", "two numbers"]),
    (lambda d, t: d["aero"].update(section_file="missing.dat"),
     ["aero.section_file", "no such file"]),
    (lambda d, t: d["aero"].update(section="naca2412"), ["aero.section"]),
    (lambda d, t: d["aero"].update(level="huge"), ["aero.level", "tiny, coarse, medium"]),
    (lambda d, t: d["aero"].update(preconditioner="amg"),
     ["aero.preconditioner", "auto, lu1, lu1s, ilu0"]),
])
def test_bad_3d_input_is_one_line(tmp_path, capsys, edit, texts):
    rc = main(["check", str(_case(tmp_path, edit))])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("casflutter: error: "), err
    for text in texts:
        assert text in err[0], err[0]


def test_check_builds_the_grid(tmp_path, capsys):
    rc = main(["check", str(_case(tmp_path, lambda d, t: d["aero"].update(level="tiny")))])
    assert rc == 0
    out = capsys.readouterr().out
    assert "euler3d, parabolic4 section on the tiny grid (5120 cells" in out
