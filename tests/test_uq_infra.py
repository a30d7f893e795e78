"""UQ infrastructure: parameters, sampling, result store, parallel runs, linearised bounds."""

from __future__ import annotations

import io
import logging
import itertools
import json
import math
import os

import numpy as np
import pytest

from casflutter.uq.linearised import (
    ellipsoid_radius,
    first_order_moments,
    gaussian_pdf,
    worst_case_box,
    worst_case_ellipsoid,
    worst_case_polytope,
)
from casflutter.uq.parallel import WorkerSetupError, run_samples
from casflutter.uq.parameters import (
    Interval,
    Normal,
    TriangularFuzzy,
    UncertainSet,
    Uniform,
    parameter_from_dict,
)
from casflutter.uq.progress import ProgressReporter
from casflutter.uq.sampling import design_hash, random_box_points, sample, vertices
from casflutter.uq.store import SampleStore, StoreMismatchError, read_store


# -- picklable task factories (module level, so spawned workers can import them) -----------
class QuadraticFactory:
    """Factory of a trivial task; a class instance so it carries parameters when pickled."""

    def __init__(self, fail_above: float = math.inf):
        self.fail_above = fail_above

    def __call__(self):
        fail_above = self.fail_above

        def task(theta):
            if theta[0] > fail_above:
                raise RuntimeError(f"diverged at {theta[0]:.3f}")
            y = float(np.sum(theta ** 2))
            return {"values": {"y": y, "pid_is_int": isinstance(os.getpid(), int)},
                    "converged": y < 5.0, "residual": 1e-12 * y}

        return task


def broken_factory():
    raise RuntimeError("cannot build the solver")


def env_factory():
    built_in = os.getpid()

    def task(theta):
        return {"values": {"blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
                           "omp_threads": os.environ.get("OMP_NUM_THREADS"),
                           "built_in_this_process": built_in == os.getpid()}}

    return task


# -- fixtures ---------------------------------------------------------------------------------
def mixed_set():
    return UncertainSet(
        (Normal("x_store", 0.5, 0.014), Uniform("rho", 2700.0, 2900.0),
         Normal.from_cov("EI", 9.77e6, 0.05)),
        correlation=[[1.0, 0.6], [0.6, 1.0]])


def header(uset, n, seed=0, method="random"):
    th = sample(uset, n, method=method, seed=seed)
    return {"case": "test", "method": method, "seed": seed, "n": n,
            "parameters": list(uset.names), "route": "1+2", "design_hash": design_hash(th)}


# -- parameters -------------------------------------------------------------------------------
def test_parameters_views_pack_unpack():
    s = UncertainSet((Normal.from_cov("a", 2.0, 0.1), Uniform("b", 1.0, 3.0),
                      Interval("c", -1.0, 1.0), TriangularFuzzy("d", 0.0, 1.0, 4.0)))
    assert s.names == ("a", "b", "c", "d")
    np.testing.assert_allclose(s.mean, [2.0, 2.0, 0.0, 1.0])
    assert s.std[0] == pytest.approx(0.2) and s.std[1] == pytest.approx(2 / math.sqrt(12))
    assert np.isnan(s.std[2]) and np.isnan(s.std[3])
    lo, hi = s.bounds(k_sigma=2.0)
    np.testing.assert_allclose(lo, [1.6, 1.0, -1.0, 0.0])
    np.testing.assert_allclose(hi, [2.4, 3.0, 1.0, 4.0])
    assert s["d"].alpha_cut(0.5) == (0.5, 2.5)
    assert s["d"].alpha_cut(1.0) == (1.0, 1.0)
    np.testing.assert_allclose(s["d"].membership([0.5, 1.0, 2.5, 5.0]), [0.5, 1, 0.5, 0])
    v = {"d": 1.5, "b": 2.5, "a": 1.0, "c": 0.25}
    np.testing.assert_array_equal(s.pack(v), [1.0, 2.5, 0.25, 1.5])
    assert s.unpack(s.pack(v)) == v
    with pytest.raises(ValueError, match=r"missing \['c'\].*unknown \['e'\]"):
        s.pack({"a": 1, "b": 2, "d": 3, "e": 4})
    with pytest.raises(ValueError, match="interval/fuzzy"):
        s.covariance()
    assert UncertainSet.from_dict(s.to_dict()) == s
    assert parameter_from_dict(s["a"].to_dict()) == s["a"]
    assert "fuzzy" in s.summary()


def test_parameter_validation_messages():
    with pytest.raises(ValueError, match="std must be positive"):
        Normal("a", 1.0, 0.0)
    with pytest.raises(ValueError, match="nonzero mean"):
        Normal.from_cov("a", 0.0, 0.1)
    with pytest.raises(ValueError, match="lower .* below upper"):
        Uniform("a", 2.0, 1.0)
    with pytest.raises(ValueError, match="lower <= mode <= upper"):
        TriangularFuzzy("a", 0.0, 5.0, 4.0)
    with pytest.raises(ValueError, match="duplicate"):
        UncertainSet((Normal("a", 1, 1), Uniform("a", 0, 1)))
    two = (Normal("a", 1, 1), Normal("b", 1, 1))
    with pytest.raises(ValueError, match="not symmetric"):
        UncertainSet(two, correlation=[[1, 0.5], [0.4, 1]])
    with pytest.raises(ValueError, match="diagonal must be 1"):
        UncertainSet(two, correlation=[[2, 0.5], [0.5, 1]])
    with pytest.raises(ValueError, match="shape"):
        UncertainSet(two, correlation=np.eye(3))
    three = two + (Normal("c", 1, 1),)
    R = [[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]]
    with pytest.raises(ValueError, match="positive semi-definite"):
        UncertainSet(three, correlation=R)


def test_covariance_and_from_covariance():
    s = mixed_set()
    C = s.covariance()
    assert C[0, 2] == pytest.approx(0.6 * 0.014 * 9.77e6 * 0.05)
    assert C[0, 1] == 0.0 and C[1, 1] == pytest.approx(200.0 ** 2 / 12)
    t = UncertainSet.from_covariance(["p", "q"], [1.0, 2.0], [[4.0, 1.0], [1.0, 1.0]])
    np.testing.assert_allclose(t.covariance(), [[4.0, 1.0], [1.0, 1.0]])
    assert t.correlation[0, 1] == pytest.approx(0.5)


# -- sampling ---------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["random", "lhs"])
def test_sampling_reproducible_and_indexable(method):
    s = mixed_set()
    a = sample(s, 50, method=method, seed=3)
    np.testing.assert_array_equal(a, sample(s, 50, method=method, seed=3))
    assert not np.array_equal(a, sample(s, 50, method=method, seed=4))
    # resume property: rows asked for by index equal the same rows of the full design
    idx = [49, 7, 30, 31]
    np.testing.assert_array_equal(sample(s, 50, method=method, seed=3, indices=idx), a[idx])
    assert design_hash(a) == design_hash(a.copy())
    assert design_hash(a) != design_hash(sample(s, 50, method=method, seed=4))


def test_random_design_is_prefix_of_longer_design():
    s = mixed_set()
    np.testing.assert_array_equal(sample(s, 10, seed=1), sample(s, 1000, seed=1)[:10])


def test_lhs_stratified_per_dimension():
    n = 40
    s = UncertainSet((Uniform("a", 0.0, 1.0), Uniform("b", -2.0, 2.0), Normal("c", 0, 1)))
    x = sample(s, n, method="lhs", seed=0)
    from scipy.special import ndtr

    u = np.column_stack([x[:, 0], (x[:, 1] + 2.0) / 4.0, ndtr(x[:, 2])])
    for j in range(3):
        np.testing.assert_array_equal(np.sort(np.floor(u[:, j] * n).astype(int)),
                                      np.arange(n))


def test_correlation_recovered():
    s = UncertainSet((Normal("a", 1.0, 0.1), Uniform("u", 0.0, 1.0), Normal("b", -3.0, 2.0),
                      Normal("c", 10.0, 0.5)),
                     correlation=[[1.0, 0.7, -0.3], [0.7, 1.0, 0.2], [-0.3, 0.2, 1.0]])
    x = sample(s, 20000, method="lhs", seed=11)
    R = np.corrcoef(x.T)
    # sampling error of a correlation coefficient ~ (1 - r^2)/sqrt(n) <= 0.007
    np.testing.assert_allclose(R, s.correlation_matrix(), atol=0.02)
    assert np.all(np.abs(x.mean(axis=0) - s.mean) <= 4 * s.std / math.sqrt(20000))
    np.testing.assert_allclose(x.std(axis=0), s.std, rtol=0.03)


def test_semidefinite_correlation_samples():
    s = UncertainSet((Normal("a", 0, 1), Normal("b", 0, 2)), correlation=np.ones((2, 2)))
    x = sample(s, 200, seed=0)
    np.testing.assert_allclose(x[:, 1], 2 * x[:, 0], atol=1e-12)


def test_sampling_refuses_nonprobabilistic():
    s = UncertainSet((Normal("a", 0, 1), Interval("b", 0, 1)))
    with pytest.raises(ValueError, match="random_box_points"):
        sample(s, 5)


def test_vertices_and_box_points():
    v = vertices([0, 10, 100], [1, 11, 101])
    assert v.shape == (8, 3)
    assert len({tuple(r) for r in v}) == 8
    np.testing.assert_array_equal(v[0], [0, 10, 100])
    np.testing.assert_array_equal(v[-1], [1, 11, 101])
    with pytest.raises(ValueError, match="refused above p = 16"):
        vertices(np.zeros(17), np.ones(17))
    pts = random_box_points([0, -1], [1, 1], 500, seed=2)
    assert pts.shape == (500, 2)
    assert pts.min(axis=0)[1] >= -1 and pts.max(axis=0)[0] <= 1
    np.testing.assert_array_equal(pts[:5], random_box_points([0, -1], [1, 1], 5, seed=2))


# -- store ------------------------------------------------------------------------------------
def _fill(store, thetas, indices):
    task = QuadraticFactory()()
    for i in indices:
        store.add(i, thetas[i], task(thetas[i]))


def test_store_resume_after_kill(tmp_path):
    s = mixed_set()
    n = 12
    th = sample(s, n, seed=0)
    h = header(s, n)
    ref = tmp_path / "ref.jsonl"
    with SampleStore(ref, h) as st:
        _fill(st, th, range(n))
        expected = st.records()

    path = tmp_path / "run.jsonl"
    with SampleStore.open(path, h) as st:
        _fill(st, th, [3, 0, 5, 1, 2])
    # the process is killed while writing sample 4: half a line at the end of the file
    line = json.dumps({"index": 4, "theta": list(th[4]), "converged": True,
                       "values": {"y": 1.0}, "residual": 0.0, "message": ""})
    with open(path, "ab") as f:
        f.write(line[: len(line) // 2].encode())
    with SampleStore.open(path, h, resume=True) as st:
        assert st.dropped_partial_line
        assert st.done_indices == {0, 1, 2, 3, 5}
        todo = st.pending()
        assert todo == [4, 6, 7, 8, 9, 10, 11]
        _fill(st, th, todo)
        got = st.records()
    assert got == expected
    assert [r.index for r in got] == list(range(n))
    # the file itself is clean: every line parses, and a reader sees the same
    lines = path.read_text().splitlines()
    assert len(lines) == n + 1 and all(json.loads(x) for x in lines)
    h2, recs = read_store(path)
    assert h2 == json.loads(json.dumps(h)) and recs == expected


def test_store_keeps_failed_samples(tmp_path):
    s = mixed_set()
    th = sample(s, 3, seed=0)
    h = header(s, 3)
    with SampleStore(tmp_path / "f.jsonl", h) as st:
        st.append(0, th[0], converged=False, values={"y": math.nan}, message="diverged")
        st.append(1, th[1], converged=True, values={"y": 1.0, "modes": [1.0, 2.0]},
                  residual=1e-11)
        with pytest.raises(ValueError, match="already stored"):
            st.append(1, th[1], converged=True)
        with pytest.raises(ValueError, match="outside"):
            st.append(3, th[0], converged=True)
    with SampleStore.open(tmp_path / "f.jsonl", h) as st:
        assert (len(st), st.n_converged, st.n_failed) == (2, 1, 1)
        r0 = st.records()[0]
        assert not r0.converged and math.isnan(r0.values["y"]) and r0.message == "diverged"
        assert "1 not converged" in st.summary()


def test_store_header_mismatch(tmp_path):
    s = mixed_set()
    path = tmp_path / "h.jsonl"
    SampleStore(path, header(s, 10, seed=0)).close()
    with pytest.raises(StoreMismatchError, match="seed: file has 0, run has 1"):
        SampleStore.open(path, header(s, 10, seed=1))
    with pytest.raises(StoreMismatchError, match="n: file has 10, run has 20"):
        SampleStore.open(path, header(s, 20, seed=0))
    with pytest.raises(FileExistsError):
        SampleStore(path, header(s, 10))
    with pytest.raises(FileExistsError):
        SampleStore.open(path, header(s, 10), resume=False)
    with pytest.raises(ValueError, match="lacks"):
        SampleStore(tmp_path / "x.jsonl", {"n": 3})


def test_store_corrupt_middle_line_is_an_error(tmp_path):
    s = mixed_set()
    th = sample(s, 4, seed=0)
    h = header(s, 4)
    path = tmp_path / "c.jsonl"
    with SampleStore(path, h) as st:
        _fill(st, th, range(3))
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = lines[2][:10] + "\n"
    path.write_text("".join(lines))
    with pytest.raises(ValueError, match="line 3 is corrupt"):
        SampleStore.open(path, h)


def test_store_killed_during_header(tmp_path):
    s = mixed_set()
    h = header(s, 4)
    path = tmp_path / "k.jsonl"
    path.write_text('{"format":"casflutter.samples","vers')
    with SampleStore.open(path, h) as st:
        assert len(st) == 0
    assert read_store(path)[0] == json.loads(json.dumps(h))
    other = tmp_path / "other.txt"
    other.write_text("some unrelated text")
    with pytest.raises(ValueError, match="not a casflutter sample-store header"):
        SampleStore.open(other, h)


# -- parallel ---------------------------------------------------------------------------------
def _collect(results):
    # stored as JSON text so that NaN residuals compare equal
    def on_result(index, theta, result):
        assert index not in results
        results[index] = json.dumps([list(theta), result], sort_keys=True)
    return on_result


def test_parallel_two_workers_equal_in_process():
    s = mixed_set()
    th = sample(s, 6, seed=5)
    th[:, 0] = np.linspace(-2.0, 2.0, 6)
    idx = [10, 11, 12, 13, 14, 15]
    serial, par = {}, {}
    fac = QuadraticFactory(fail_above=1.5)
    r1 = run_samples(fac, idx, th, workers=1, on_result=_collect(serial))
    r2 = run_samples(fac, idx, th, workers=2, on_result=_collect(par))
    assert serial == par
    assert r1.backend == "in-process" and r2.backend == "processes"
    assert (r2.n_done, r2.n_failed) == (6, r1.n_failed)
    # the task's exception became a non-converged record, the run went on
    failed = json.loads(serial[15])[1]
    assert failed["converged"] is False
    assert "RuntimeError: diverged at 2.000" in failed["message"]
    assert "6/6 samples" in r2.summary()


def test_parallel_results_go_to_store_incrementally(tmp_path):
    s = mixed_set()
    th = sample(s, 8, seed=0)
    h = header(s, 8)
    with SampleStore.open(tmp_path / "p.jsonl", h) as st:
        _fill(st, th, [0, 1, 2])
        todo = st.pending()
        calls = []
        run_samples(QuadraticFactory(), todo, th[todo], on_result=st.add,
                    progress=lambda d, t: calls.append((d, t)))
        assert len(st) == 8
        assert calls[-1] == (5, 5)


@pytest.mark.parametrize("workers", [1, 2])
def test_factory_failure_stops_the_run(workers):
    with pytest.raises(WorkerSetupError, match="cannot build the solver"):
        run_samples(broken_factory, [0, 1, 2], np.zeros((3, 1)), workers=workers)


def test_workers_single_threaded_and_parent_env_restored(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    out = {}
    run_samples(env_factory, range(4), np.zeros((4, 1)), workers=2,
                on_result=_collect(out))
    for text in out.values():
        values = json.loads(text)[1]["values"]
        assert values == {"blas_threads": "1", "omp_threads": "1",
                          "built_in_this_process": True}
    assert os.environ["OPENBLAS_NUM_THREADS"] == "7" and "OMP_NUM_THREADS" not in os.environ


def test_run_samples_argument_checks():
    with pytest.raises(ValueError, match="match the indices"):
        run_samples(QuadraticFactory(), [0, 1], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="unique"):
        run_samples(QuadraticFactory(), [0, 0], np.zeros((2, 1)))


def test_bad_task_result_is_a_failed_sample():
    class Fac:
        def __call__(self):
            return lambda theta: {"y": 1.0}

    out = {}
    run_samples(Fac(), [0], np.zeros((1, 1)), on_result=_collect(out))
    res = json.loads(out[0])[1]
    assert res["converged"] is False and "unknown keys" in res["message"]


def test_dask_local_matches_in_process():
    pytest.importorskip("dask.distributed")
    # cheap samples go out in chunks (a Dask task costs ~10 ms): fewer tasks than samples,
    # every sample delivered once, the same results as in process, a failure kept
    th = np.linspace(-1, 1, 120).reshape(60, 2)
    a, b = {}, {}
    run_samples(QuadraticFactory(fail_above=0.9), range(60), th, on_result=_collect(a))
    summary = run_samples(QuadraticFactory(fail_above=0.9), range(60), th, workers=2,
                          scheduler="local", on_result=_collect(b))
    assert a == b
    assert summary.n_done == 60 and summary.n_failed == 3
    assert summary.backend == "dask" and 60 > summary.tasks >= 8


def test_dask_chunk_size():
    from casflutter.uq.parallel import DASK_TASK_SECONDS, _chunk_size

    assert _chunk_size(None, 1000, 2) == 1                    # nothing timed yet
    assert _chunk_size(DASK_TASK_SECONDS / 10, 1000, 2) == 10
    assert _chunk_size(1e-9, 1000, 2) == 125                  # a quarter of a worker's share
    assert _chunk_size(1e-9, 5, 2) == 1
    assert _chunk_size(10.0, 1000, 2) == 1                    # expensive samples: one each


# -- progress ---------------------------------------------------------------------------------
def test_progress_reporter(caplog):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    bar = Terminal()
    rep = ProgressReporter(bar, initial=10, min_interval=0.0)
    rep(4, 20)
    rep(20, 20)
    text = bar.getvalue()
    assert "14/30" in text and "30/30" in text and rep._bar is None  # closed when done
    # not a terminal: nothing on the stream, a log line per tenth of the run
    plain = io.StringIO()
    quiet = ProgressReporter(plain, label="route 1+2")
    with caplog.at_level(logging.INFO, logger="casflutter.progress"):
        for k in range(1, 21):
            quiet(k, 20)
    assert plain.getvalue() == ""
    lines = [r.getMessage() for r in caplog.records if r.name == "casflutter.progress"]
    # the first sample (the run has started), then each tenth
    assert lines[0] == "route 1+2 1/20 (5 %)" and lines[-1] == "route 1+2 20/20 (100 %)"
    assert len(lines) == 11


# -- linearised -------------------------------------------------------------------------------
def test_linearised_box_equals_vertices():
    rng = np.random.default_rng(0)
    g = np.array([1.5, -0.5, 0.0, 2.0])
    t0 = rng.normal(size=4)
    lo, hi = t0 - rng.uniform(0.1, 1, 4), t0 + rng.uniform(0.1, 1, 4)
    wc = worst_case_box(3.0, g, t0, lo, hi, names=["a", "b", "c", "d"])
    y = 3.0 + (vertices(lo, hi) - t0) @ g
    assert wc.minimum == pytest.approx(y.min(), abs=1e-12)
    assert wc.maximum == pytest.approx(y.max(), abs=1e-12)
    assert wc.active_bounds_min == ("a:lower", "b:upper", "d:lower")
    assert wc.active_bounds_max == ("a:upper", "b:lower", "d:upper")
    assert wc.theta_min[2] == t0[2]
    assert "box" in wc.summary() and wc.to_dict()["set_kind"] == "box"


def test_linearised_ellipsoid_equals_dense_sampling():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(3, 3))
    S = M @ M.T + 0.1 * np.eye(3)
    g = rng.normal(size=3)
    t0 = np.array([1.0, 2.0, 3.0])
    wc = worst_case_ellipsoid(0.5, g, t0, S, confidence=0.95)
    r = ellipsoid_radius(0.95, 3)
    assert r == pytest.approx(math.sqrt(7.814727903251178), rel=1e-10)
    # the optimum lies on the boundary and no boundary point does better
    d = wc.theta_max - t0
    assert d @ np.linalg.solve(S, d) == pytest.approx(r * r, rel=1e-12)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = r * u @ np.linalg.cholesky(S).T
    y = 0.5 + pts @ g
    assert y.max() <= wc.maximum + 1e-12 and y.min() >= wc.minimum - 1e-12
    assert y.max() == pytest.approx(wc.maximum, rel=1e-3)
    assert y.min() == pytest.approx(wc.minimum, rel=1e-3)
    assert wc.maximum - 0.5 == pytest.approx(0.5 - wc.minimum)


def test_linearised_polytope_vs_brute_force():
    g = np.array([1.0, -2.0, 0.5])
    t0 = np.zeros(3)
    lo, hi = -np.ones(3), np.ones(3)
    A = np.array([[1.0, 1.0, 1.0], [-1.0, 2.0, 0.0]])
    b = np.array([0.5, 1.0])
    wc = worst_case_polytope(0.0, g, t0, A, b, lo, hi)
    assert wc.success
    # brute force 1: random feasible points never beat the LP
    pts = random_box_points(lo, hi, 100000, seed=3)
    y = pts[np.all(pts @ A.T <= b, axis=1)] @ g
    assert y.min() >= wc.minimum - 1e-9 and y.max() <= wc.maximum + 1e-9
    # brute force 2: the optimum of an LP is a vertex; enumerate every intersection of
    # 3 of the 8 constraint planes (box faces and rows of A) and keep the feasible ones
    G = np.vstack([A, np.eye(3), -np.eye(3)])
    h = np.concatenate([b, hi, -lo])
    verts = []
    for rows in itertools.combinations(range(len(h)), 3):
        Gi = G[list(rows)]
        if abs(np.linalg.det(Gi)) > 1e-12:
            v = np.linalg.solve(Gi, h[list(rows)])
            if np.all(G @ v <= h + 1e-12):
                verts.append(v)
    yv = np.array(verts) @ g
    assert wc.minimum == pytest.approx(yv.min(), abs=1e-9)
    assert wc.maximum == pytest.approx(yv.max(), abs=1e-9)
    assert "row 0" in wc.active_bounds_max
    assert np.all(A @ wc.theta_min <= b + 1e-9) and np.all(A @ wc.theta_max <= b + 1e-9)
    # with no active linear rows the polytope reduces to the box
    box = worst_case_box(0.0, g, t0, lo, hi)
    loose = worst_case_polytope(0.0, g, t0, A, b + 10.0, lo, hi)
    assert loose.minimum == pytest.approx(box.minimum) and loose.maximum == pytest.approx(
        box.maximum)
    assert set(loose.active_bounds_min) == set(box.active_bounds_min)
    # equality (fixed total) constraint, and the empty polytope
    eq = worst_case_polytope(0.0, g, t0, None, None, lo, hi, A_eq=[[1, 1, 1]], b_eq=[0.0])
    assert abs(eq.theta_max.sum()) < 1e-9 and "eq 0" in eq.active_bounds_max
    with pytest.raises(ValueError, match="empty"):
        worst_case_polytope(0.0, g, t0, [[1, 0, 0]], [-5.0], lo, hi)


def test_linearised_polytope_cvxpy_matches_highs():
    pytest.importorskip("cvxpy")
    g = np.array([1.0, -2.0, 0.5])
    A = np.array([[1.0, 1.0, 1.0], [-1.0, 2.0, 0.0]])
    b = np.array([0.5, 1.0])
    a = worst_case_polytope(0.0, g, None, A, b, -np.ones(3), np.ones(3))
    c = worst_case_polytope(0.0, g, None, A, b, -np.ones(3), np.ones(3), solver="cvxpy")
    assert c.minimum == pytest.approx(a.minimum, abs=1e-6)
    assert c.maximum == pytest.approx(a.maximum, abs=1e-6)


def test_first_order_moments_and_pdf():
    s = mixed_set()
    g = np.array([2.0, 1e-3, 1e-7])
    m = first_order_moments(g, s.covariance(), y0=1.0)
    assert m.std == pytest.approx(math.sqrt(g @ s.covariance() @ g))
    x = sample(s, 20000, method="lhs", seed=0)
    y = 1.0 + (x - s.mean) @ g
    assert y.std() == pytest.approx(m.std, rel=0.03)
    from scipy.integrate import quad

    assert quad(lambda v: m.pdf(v), -np.inf, np.inf)[0] == pytest.approx(1.0)
    assert gaussian_pdf(0.0, 0.0, 1.0) == pytest.approx(1 / math.sqrt(2 * math.pi))


def test_store_keeps_complete_record_missing_its_newline(tmp_path):
    s = mixed_set()
    th = sample(s, 3, seed=0)
    h = header(s, 3)
    path = tmp_path / "nl.jsonl"
    with SampleStore(path, h) as st:
        _fill(st, th, [0, 1])
    path.write_bytes(path.read_bytes()[:-1])  # killed just before the final newline
    with SampleStore.open(path, h) as st:
        assert st.done_indices == {0, 1} and not st.dropped_partial_line
        _fill(st, th, st.pending())
    assert [r.index for r in read_store(path)[1]] == [0, 1, 2]
