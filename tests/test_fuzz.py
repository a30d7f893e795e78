"""Fuzz harness: every malformed input ends in a valid run or ONE error line, exit code 2.

Hypothesis mutates every case file in cases/ (delete a key, replace a value by a value of a
random type / huge / tiny / negative / NaN / string / list / mapping, add an unknown key,
respell a number, nest deeply, duplicate a key, truncate the text) and runs
``casflutter check`` on it in-process; and it draws command lines from the CLI grammar
(random subcommand, flags and values). The outcome must be exit code 0 or exit code 2 with
exactly one stderr line ``casflutter: error: <file or flag>: <problem>``: never a
traceback, never a hang (each input runs under a SIGALRM time limit).

Commands that would start a solve (modes, steady, track, flutter, uq) stop at the point
where the model would be built: everything up to there is validation, which is what is
fuzzed; ``check`` and ``schema`` run for real, and (slow set) ``modes --parameter --range``
runs for real on the strip-theory cases.
"""

from __future__ import annotations

import contextlib
import copy
import io
import re
import signal
import tempfile
from pathlib import Path
from unittest import mock

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from casflutter.case import _Loader
from casflutter.cli import main

CASES = Path(__file__).resolve().parents[1] / "cases"
CASE_FILES = sorted(CASES.glob("*.yaml"))
TEXTS = {p.name: p.read_text() for p in CASE_FILES}
# parsed as the case loader parses them (YAML 1.2 numbers: 9.77e6 is a float)
DATA = {name: yaml.load(text, Loader=_Loader) for name, text in TEXTS.items()}  # noqa: S506
WORK = Path(tempfile.mkdtemp(prefix="casflutter-fuzz-"))
TIME_LIMIT_S = 20

DEFAULT = settings(max_examples=100, derandomize=True, deadline=None, database=None,
                   suppress_health_check=list(HealthCheck))
SLOW = settings(DEFAULT, max_examples=600)


class _Reached(Exception):
    """The command passed validation and would now build the model (and solve)."""


def _stop(*_args, **_kwargs):
    raise _Reached


def _alarm(_signum, _frame):
    raise TimeoutError(f"input not finished within {TIME_LIMIT_S} s (a hang)")


def run(argv) -> tuple[int, str, str]:
    """``main(argv)`` in-process with captured output, a time limit and no solves."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIME_LIMIT_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                mock.patch("casflutter.api.build_model", _stop), \
                mock.patch("casflutter.api.steady_case", _stop):
            try:
                rc = main([str(a) for a in argv])
            except _Reached:
                rc = 0
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, out.getvalue(), err.getvalue()


def assert_clean(rc, err, prefix):
    """Exit 0, or exit 2 with one stderr line starting ``casflutter: error: <prefix>``."""
    assert "Traceback" not in err, err
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        lines = err.splitlines()
        assert len(lines) == 1, err
        assert re.match(prefix, lines[0]), lines[0]
        assert len(lines[0]) < 600, lines[0]


# -- case-file mutations -----------------------------------------------------------------


def _paths(node, prefix=()):
    """Every key path into a parsed case (mapping keys and list indices)."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield prefix + (key,)
        if isinstance(value, (dict, list)):
            yield from _paths(value, prefix + (key,))


def _parent(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


HUGE_AND_TINY = st.sampled_from([1e300, -1e300, 1e-300, -1e-300, 10**23, -(10**23), 0, -1,
                                 0.0, -0.0, 1e12, 1e6, 500, 501, 1000, 1001, 2, 1, 0.5, 1.0,
                                 1.5, 100.0, float("nan"), float("inf"), float("-inf")])
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True), HUGE_AND_TINY,
    st.text(max_size=12), st.sampled_from(["", "beam", "euler", "strip", "speed", "naca0012",
                                           "naca2412", "naca64a010", "parabolic4", "pardiso",
                                           "gmres", "1:20", "0x10", "1_000", "yes", "no"]))
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3),
                   st.dictionaries(st.text(max_size=6), SCALARS, max_size=3))

# number spellings YAML 1.1 and 1.2 read differently, and tags with bad literals
SPELLINGS = ["1:20", "010", "0o17", "0x1F", "1_000", "1e400", "-1e400", ".inf", "-.inf",
             ".nan", ".NaN", "1.", ".5", "+5", "1e3", "!!float abc", "!!int 1.5", "!!int abc",
             "!!float 1e999", "!!str 5", "!!binary xyz", "!!timestamp nope", "2001-12-14",
             "!!set {a, b}", "~", "''", "[1, 2]", "{a: 1}", "? [a, b]\n  : 1", "*undefined",
             "&a [*a]", "1" + "0" * 400, "1" + "0" * 5000, "\"\\x00\"", "\t5"]


@st.composite
def mutated_case(draw):
    name = draw(st.sampled_from(sorted(TEXTS)))
    kind = draw(st.sampled_from(["delete", "replace", "unknown", "spelling", "nest",
                                 "duplicate", "truncate", "scale"]))
    text, data = TEXTS[name], copy.deepcopy(DATA[name])
    paths = list(_paths(data))
    path = draw(st.sampled_from(paths))
    parent = _parent(data, path)
    if kind == "delete":
        del parent[path[-1]]
        return name, kind, yaml.safe_dump(data, sort_keys=False)
    if kind == "replace":
        parent[path[-1]] = draw(VALUES)
        return name, kind, yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    if kind == "scale":  # the numbers of a real case times a power of ten, or negated
        value = parent[path[-1]]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            factor = draw(st.sampled_from([-1, 10**3, 10**6, 10**12, 10**300, 1e-300, 1e-6]))
            parent[path[-1]] = value * factor if factor != 10**300 else float(value) * 1e300
        return name, kind, yaml.safe_dump(data, sort_keys=False)
    if kind == "unknown":
        target = parent if isinstance(parent, dict) else data
        target[draw(st.text(min_size=1, max_size=8))] = draw(SCALARS)
        return name, kind, yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    lines = text.splitlines()
    valued = [i for i, line in enumerate(lines)
              if re.match(r"^\s*[A-Za-z_]\w*:\s*[^\s#{]", line)]
    i = draw(st.sampled_from(valued))
    key = lines[i].split(":", 1)[0]
    if kind == "spelling":
        lines[i] = f"{key}: {draw(st.sampled_from(SPELLINGS))}"
    elif kind == "nest":
        depth = draw(st.sampled_from([5, 31, 33, 100, 2000]))
        opener, closer = draw(st.sampled_from([("[", "]"), ("{a: ", "}")]))
        lines[i] = f"{key}: {opener * depth}1{closer * depth}"
    elif kind == "duplicate":
        lines.insert(i + 1, lines[i])
    else:  # truncate
        # cut inside the YAML body (a cut in the header comments is just "empty file")
        body = re.search(r"^[A-Za-z]", text, re.M).start()
        cut = draw(st.integers(min_value=body, max_value=len(text)))
        return name, kind, text[:cut]
    return name, kind, "\n".join(lines) + "\n"


def _check_mutated_case(sample):
    name, kind, text = sample
    path = WORK / f"fuzz_{name}"
    path.write_text(text, encoding="utf-8")
    rc, _out, err = run(["check", path])
    assert_clean(rc, err, re.escape(f"casflutter: error: {path}: ") + r"\S")


@DEFAULT
@given(mutated_case())
def test_fuzz_case_files(sample):
    _check_mutated_case(sample)


@pytest.mark.slow
@SLOW
@given(mutated_case())
def test_fuzz_case_files_long(sample):
    _check_mutated_case(sample)


# -- command lines ---------------------------------------------------------------------

COMMANDS = ["check", "schema", "modes", "steady", "track", "flutter", "uq", "bogus"]
NUMBERS = st.one_of(st.sampled_from(["0", "1", "2", "-1", "-1e7", "1e7", "100000", "1000",
                                     "1001", "1e300", "nan", "inf", "-inf", "0.5", "x", "",
                                     "--", "-", "2.5", "0.075", "1.2", "-0.5"]),
                    st.integers(-(10**6), 10**6).map(str))
FLAG_VALUES = {
    "--parameter": st.sampled_from(["EI", "GJ", "store.x", "store.mass", "x_alpha", "mu",
                                    "springs.a.stiffness", "bogus", ""]),
    "--range": st.tuples(NUMBERS, NUMBERS),
    "--steps": NUMBERS, "--samples": NUMBERS, "--workers": NUMBERS,
    "--method": st.sampled_from(["exact", "chord", "series", "perturbation", "montecarlo",
                                 "interval", "fuzzy", "bogus"]),
    "--route": st.sampled_from(["1", "2", "3", "all", "4"]),
    "--quantity": st.sampled_from(["damping", "flutter", "mass"]),
    "--resume": st.none(), "--markdown": st.none(), "--scheduler": st.just("bogus://x"),
    "--out": st.sampled_from(["OUT_DIR", "OUT_FILE", "OUT_UNDER_FILE", "/proc/nope"]),
    "--bogus": st.none(),
}


COMMAND_FLAGS = {
    "check": ["--bogus"], "schema": ["--markdown"],
    "modes": ["--parameter", "--range", "--steps", "--out"], "steady": ["--out"],
    "track": ["--method", "--out"], "flutter": ["--route", "--out"],
    "uq": ["--method", "--route", "--quantity", "--samples", "--resume", "--workers",
           "--scheduler", "--out"],
}


def _out_value(token):
    folder = WORK / "out"
    folder.mkdir(exist_ok=True)
    blocker = WORK / "a_file"
    blocker.write_text("x")
    return {"OUT_DIR": folder, "OUT_FILE": blocker, "OUT_UNDER_FILE": blocker / "sub"}.get(
        token, token)


@st.composite
def command_line(draw):
    argv = []
    command = draw(st.sampled_from(COMMANDS))
    if draw(st.integers(0, 9)):  # mostly a command first
        argv.append(command)
    positional = draw(st.sampled_from([str(p) for p in CASE_FILES]
                                      + [str(WORK / "missing.yaml"), str(WORK), "/dev/null",
                                         "structure.store", "flight", "nope"]))
    if draw(st.integers(0, 9)):
        argv.append(positional)
    # mostly the command's own flags (deeper into the checks), sometimes any flag
    pool = st.one_of(st.sampled_from(COMMAND_FLAGS.get(command, ["--bogus"])),
                     st.sampled_from(sorted(FLAG_VALUES))) if draw(st.booleans()) else \
        st.sampled_from(COMMAND_FLAGS.get(command, ["--bogus"]))
    for flag in draw(st.lists(pool, max_size=4)):
        value = draw(FLAG_VALUES[flag])
        argv.append(flag)
        if isinstance(value, tuple):
            argv.extend(value)
        elif flag == "--out":
            argv.append(_out_value(value))
        elif value is not None:
            argv.append(value)
    return argv


def _check_command_line(argv):
    rc, _out, err = run(argv)
    # the line names a flag, the command/section/case argument, or the file it is about
    named = "|".join(re.escape(f"{a}: ") for a in map(str, argv) if a)
    assert_clean(rc, err, r"casflutter: error: (--\w|command|section|case|the following "
                          r"arguments|unrecognized arguments" + (f"|{named}" if named else "")
                          + ")")


@DEFAULT
@given(command_line())
def test_fuzz_command_lines(argv):
    _check_command_line(argv)


@pytest.mark.slow
@SLOW
@given(command_line())
def test_fuzz_command_lines_long(argv):
    _check_command_line(argv)


# -- mode variation, run for real -----------------------------------------------------------

def _runnable(text: str) -> bool:
    """Whether a case's optional dependency is installed (a NASTRAN model needs
    pyNastran, which CI installs only in its numpy-1.26 environment)."""
    if "model: nastran" in text:
        import importlib.util

        return importlib.util.find_spec("pyNastran") is not None
    return True


STRIP_CASES = [p for p in CASE_FILES
               if "aero:\n  model: strip" in TEXTS[p.name] and _runnable(TEXTS[p.name])]
RANGE_ENDS = st.sampled_from(["-1e7", "-100", "-1.8", "-1", "-0.1", "0", "1e-300", "1e-6",
                              "0.01", "0.075", "0.5", "1", "3.6", "10", "100", "1e5", "1e7",
                              "1e10", "1e12", "1e13"])


@st.composite
def mode_variation_line(draw):
    from casflutter.case import load_case

    case = draw(st.sampled_from(STRIP_CASES))
    name = draw(st.sampled_from(sorted(load_case(case).parameters()) + ["bogus"]))
    lo, hi = draw(RANGE_ENDS), draw(RANGE_ENDS)
    return ["modes", case, "--parameter", name, "--range", lo, hi, "--steps", "3",
            "--out", WORK / "modes"]


@pytest.mark.slow
@settings(DEFAULT, max_examples=150)
@given(mode_variation_line())
def test_fuzz_mode_variation_runs(argv):
    """No stub: the structure is built and the modes are followed over the range."""
    out, err = io.StringIO(), io.StringIO()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIME_LIMIT_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in argv])
    finally:
        signal.alarm(0)
    assert_clean(rc, err.getvalue(), r"casflutter: error: --(range|parameter): ")
