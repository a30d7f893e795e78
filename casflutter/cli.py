"""Command line: ``casflutter check|schema|modes|steady|track|flutter|uq CASE``.

Thin: parses arguments, calls :mod:`casflutter.api`, prints tables, writes figures and
results (JSON + CSV) to the case's output folder. Bad input -- in the case file or on the
command line -- is one line on stderr with exit code 2, reported before any work starts;
solver failures are reported and give exit code 1.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import json
import math
import os
import re
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from casflutter.errors import CaseError, ConvergenceError, NonPhysicalError

__all__ = ["main"]


def _case_of(case_or_path):
    from casflutter.case import Case, load_case

    return case_or_path if isinstance(case_or_path, Case) else load_case(case_or_path)


def _check_output_dir(case_or_path, override):
    """Refuse an output folder that is a file or cannot be created/written, before any
    model is built (a failed write after a long solve loses the run).

    ``case_or_path`` is a loaded Case or the case file (loaded here, which also validates
    it); ``override`` is the ``--out`` value or None (the case's analyses.output.directory).
    """
    case = _case_of(case_or_path)
    path = _out_path(case, override)
    label = ("--out" if override else
             f"{case.source_path or '<case>'}: analyses.output.directory")
    existing = path
    while not existing.exists() and existing != existing.parent:
        if existing.is_symlink():  # a dangling link
            raise CaseError(f"{label}: {existing} is a broken symbolic link")
        existing = existing.parent
    if not existing.is_dir():
        what = "is" if existing == path else f"is inside {existing}, which is"
        raise CaseError(f"{label}: {path} {what} a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CaseError(f"{label}: {existing} is not writable")
    return case


def _out_path(case, override) -> Path:
    """The output folder: ``--out`` or the case's analyses.output.directory."""
    return Path(override) if override else Path(case.analyses.output.directory)


def _output_dir(model, override):
    path = _out_path(model.case, override)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _save_json(result, path):
    from casflutter.results import to_jsonable

    path.write_text(json.dumps(to_jsonable(result.to_dict()), indent=1))
    return path


def _save(fig, path):
    fig.savefig(path, dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def cmd_modes(args):
    from casflutter import plotting
    from casflutter.api import build_model
    from casflutter.structure.modes import mode_variation

    case = _check_output_dir(args.case, args.out)
    if args.parameter:
        _check_parameter_range(case, args.parameter, args.range)
    model = build_model(case)
    out = _output_dir(model, args.out)
    print(f"case {model.case.name}: {model.structure.ndof} structural DOFs, "
          f"{model.basis.n_modes} retained modes")
    print(model.basis.summary())
    written = [model.basis.save(out / "modes.json")]
    structural = model.structural
    if hasattr(structural, "point_matrix"):
        y = np.linspace(0.0, structural.semispan, 101)
        bending = structural.point_matrix(y, "heave") @ model.basis.phi
        torsion = structural.point_matrix(y, "twist") @ model.basis.phi
        fig = plotting.mode_shapes(y, bending, torsion, model.basis.labels,
                                   model.basis.frequency_hz)
        written.append(_save(fig, out / "mode_shapes.png"))
    if args.parameter:
        lo, hi = args.range
        try:
            variation = mode_variation(structural, args.parameter,
                                       np.linspace(lo, hi, args.steps), model.basis.n_modes)
        except NonPhysicalError as exc:  # e.g. a row where an eigenvalue is not positive
            raise CaseError(f"--range: {args.parameter} {lo:g} .. {hi:g}: {exc}") from None
        print()
        print(variation.summary())
        written.append(_save(plotting.mode_variation(variation), out / "mode_variation.png"))
        (out / "mode_variation.json").write_text(json.dumps(variation.to_dict(), indent=1))
        written.append(out / "mode_variation.json")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _check_parameter_range(case, name, value_range):
    """``--parameter``/``--range`` against the schema: a known structural PARAMETER, and
    both ends valid values of it (its declared bounds and the cross-field rules, e.g.
    EI > 0 or a store within a chord of the section), so no row is computed at EI = 0."""
    params = case.parameters()
    if name not in params:
        raise CaseError(f"--parameter: unknown structural parameter {name!r}; "
                        f"known: {', '.join(params)}")
    lo, hi = value_range
    if not lo < hi:
        raise CaseError(f"--range: lower {lo:g} must be below upper {hi:g}")
    for end, value in (("lower", lo), ("upper", hi)):
        try:
            case.structure.with_parameters({name: value}, source="--range")
        except CaseError as exc:
            problem = str(exc).split(": ", 1)[1]
            raise CaseError(f"--range: {end} end outside the valid values: {problem}") from None


def cmd_check(args):
    """Load the case, build the structure and its modes, check the aero spec: everything
    but an aerodynamic solve (seconds, so bad input is found before a long run)."""
    from casflutter.api import build_modes, build_structural

    case = _check_output_dir(args.case, None)
    structural = build_structural(case.structure, str(case.source_path or args.case))
    basis = build_modes(case, structural)
    aero = case.aero
    if aero.model == "strip":
        from casflutter.api import build_aero

        build_aero(aero, structural)  # cheap: strip geometry and coefficients, no solve
        aero_text = f"strip theory, {aero.strips} strips, compressibility {aero.compressibility}"
    elif aero.model == "dlm":
        aero_text = (f"doublet lattice, {aero.chordwise} x {aero.spanwise} panels, "
                     f"{aero.rfa} fit with {aero.lags} lags over {aero.frequencies} reduced "
                     f"frequencies (Q(k) not built)")
    elif aero.model == "euler3d":
        from casflutter.api import wing_grid_of

        grid = wing_grid_of(aero, structural)  # cheap: parses the section, checks folds
        aero_text = (f"euler3d, {grid.section} section on the {aero.level} grid "
                     f"({grid.n_cells} cells, smallest volume {grid.cell_volumes().min():.3g} "
                     f"root chords^3), backend {aero.backend} (steady state not built)")
    else:
        aero_text = (f"euler, {aero.airfoil} on the {aero.level} grid, backend {aero.backend} "
                     "(grid and steady state not built)")
    cond = case.flight.condition()
    sweep = case.flight.sweep
    print(f"{case.source_path}: valid case {case.name!r}")
    print(f"  structure: {case.structure.model}, {basis.n_modes} modes, "
          + ", ".join(f"{f:.4g}" for f in basis.frequency_hz) + " Hz")
    print(f"  aero: {aero_text}")
    print(f"  flight: speed {cond.speed:.6g} m/s, density {cond.density:.6g} kg/m^3, "
          f"Mach {cond.mach:.4g}"
          + (f"; sweep {sweep.parameter} {sweep.start:g} .. {sweep.stop:g} "
             f"({sweep.steps} values)" if sweep is not None else ""))
    print(f"  uncertain: {', '.join(u.parameter for u in case.uncertain) or 'none'}")
    return 0


def cmd_schema(args):
    from casflutter.case import describe_schema, schema_markdown, schema_sections

    if args.section is not None and args.section not in schema_sections():
        from difflib import get_close_matches

        close = get_close_matches(args.section, schema_sections(), n=1)
        # the section list is long (one per structure and aero model): name the groups
        groups = sorted({name.split(".")[0] for name in schema_sections()})
        hint = f"; did you mean {close[0]!r}?" if close else (
            f"; sections are {', '.join(groups)} and their subsections "
            f"('casflutter schema' lists them)")
        raise CaseError(f"section: unknown schema section {args.section!r}{hint}")
    print(schema_markdown() if args.markdown else describe_schema(args.section))
    return 0


def cmd_steady(args):
    from casflutter.api import steady_case

    case = _check_output_dir(args.case, args.out)
    if case.aero.model not in ("euler", "euler3d"):
        raise CaseError(f"{case.source_path}: aero.model: steady is for CFD models (euler, "
                        f"euler3d); "
                        f"this case uses {case.aero.model!r}, which has no steady flow solve")
    steady = steady_case(case)
    info = steady.info
    state = "converged" if steady.converged else "NOT converged"
    history = steady.residual_history
    print(f"{case.name}: steady solve {state} at Mach {steady.mach:g}"
          + (f", |R|/|R0| = {history[-1] / history[0]:.1e}" if len(history) > 1 else ""))
    for key in ("cl", "cd", "cm_ea", "circulation", "n_steps", "cells", "wall_time", "grid"):
        if key in info and not (key == "circulation" and info[key] == 0.0):
            print(f"  {key:>10s} = {info[key]}")
    out = _out_path(case, args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "steady.json").write_text(json.dumps(
        {"mach": steady.mach, "converged": steady.converged,
         "residual_history": list(map(float, history)), "info": info}, indent=1, default=str))
    print(f"wrote {out / 'steady.json'}")
    return 0 if steady.converged else 1


def _track(model, method=None):
    """Track the case's sweep by ``method`` (default the case's analyses.track.method)."""
    from casflutter.api import track_case

    return track_case(model, method=method)


def cmd_track(args):
    from casflutter import plotting
    from casflutter.api import build_model

    model = build_model(_check_output_dir(args.case, args.out))
    out = _output_dir(model, args.out)
    tracked = _track(model, args.method)
    print(tracked.summary())
    print(f"{tracked.iterations} Newton iterations, {tracked.factorizations} LU, "
          f"{tracked.solves} solves")
    written = [tracked.save(out / "track.json"), tracked.write_csv(out / "track.csv"),
               _save(plotting.damping_frequency(tracked), out / "damping_frequency.png"),
               _save(plotting.root_locus(tracked), out / "root_locus.png"),
               _save(plotting.vg_plot(tracked), out / "vg.png")]
    if args.hdf5:
        written.append(tracked.write_hdf5(out / "track.h5"))
    print("wrote " + ", ".join(str(p) for p in written))
    if not tracked.success:
        print(f"casflutter: solver failed: tracking: {tracked.message}", file=sys.stderr)
        return 1
    return 0


def _write_flutter_csv(path, points, divergences):
    from casflutter.results import PARAMETER_UNITS

    with path.open("w") as handle:
        handle.write("kind,parameter,value,value_unit,unstable_side,frequency_rad_per_s,"
                     "speed_m_per_s,density_kg_per_m3,dynamic_pressure_Pa,mode,converged\n")
        rows = [(p.kind, p, p.frequency, 0.5 * p.density * p.speed ** 2) for p in points]
        rows += [("divergence", d, 0.0, d.dynamic_pressure) for d in divergences]
        for kind, p, frequency, q in rows:
            handle.write(f"{kind},{p.parameter},{p.value:.10g},{PARAMETER_UNITS[p.parameter]},"
                         f"{p.unstable_side},{frequency:.10g},{p.speed:.10g},"
                         f"{p.density:.10g},{q:.10g},{p.mode},{p.success}\n")


def cmd_export(args):
    from casflutter.api import build_model, export_vtk, flutter_case

    model = build_model(_check_output_dir(args.case, args.out))
    out = _output_dir(model, args.out)
    tracked = _track(model)
    points = [p for p in flutter_case(model, tracked) if p.success]
    written = export_vtk(model, out / "vtk", points, phases=args.phases)
    flow = " and the flow fields (flow.vtu: cell data)" if hasattr(model.aero, "fv") else ""
    print(f"{model.basis.n_modes} mode shapes and {len(points)} flutter mode(s){flow} for "
          f"ParaView (open the .pvd to animate a flutter mode)")
    print("wrote " + ", ".join(str(p) for p in written))
    if not tracked.success:
        print(f"casflutter: solver failed: tracking: {tracked.message}; flutter modes of the "
              f"converged part of the sweep only", file=sys.stderr)
        return 1
    return 0


def cmd_bdf(args):
    from casflutter.api import export_bdf
    from casflutter.case import load_case

    case = load_case(args.case)
    path = Path(args.output) if args.output else (
        case.analyses.output.directory / f"{case.name}.bdf")
    written = export_bdf(case, path)
    print(f"wrote {written}")
    return 0


def cmd_flutter(args):
    from casflutter.api import build_model, check_route, divergence_case, flutter_case

    model = build_model(_check_output_dir(args.case, args.out))
    if args.route is not None:
        check_route(model, args.route)
    out = _output_dir(model, args.out)
    tracked = _track(model)
    print(tracked.summary(crossings=False))
    points = flutter_case(model, tracked, route=args.route)
    divergences = divergence_case(model, tracked, route=args.route)
    status = 0
    for k, point in enumerate(points):
        print(point.summary())
        point.save(out / f"flutter_{k + 1}.json")
        if not point.success:
            print(f"casflutter: solver failed: flutter solve {k + 1} (mode {point.mode}, "
                  f"{point.kind} near {tracked.parameter} = "
                  f"{[c for c in tracked.crossings if c.mode == point.mode][0].value:.6g}): "
                  f"{point.message}", file=sys.stderr)
            status = 1
    for k, point in enumerate(divergences):
        print(point.summary())
        point.save(out / f"divergence_{k + 1}.json")
        if not point.success:
            print(f"casflutter: solver failed: divergence solve {k + 1}: {point.message}",
                  file=sys.stderr)
            status = 1
    _write_flutter_csv(out / "flutter.csv", points, divergences)
    status = max(status, _rfa_and_pk_cross_check(model, tracked, points, out))
    unit = {"altitude": "km"}.get(tracked.parameter, "")
    if not tracked.success:
        print(f"casflutter: solver failed: tracking: {tracked.message}; results cover the "
              f"converged part of the sweep only", file=sys.stderr)
        return 1
    if not points and not divergences:
        print(f"no flutter and no divergence in the sweep ({tracked.parameter} "
              f"{tracked.values[0]:g} .. {tracked.values[-1]:g}{' ' + unit if unit else ''}; "
              f"every point converged)")
    print(f"wrote {out / 'flutter.csv'}"
          + (" and flutter_*.json" if points else "")
          + (" and divergence_*.json" if divergences else ""))
    return status


# -- rational-function aerodynamics: fit error and p-k cross-check (issue 10) -----------


def _rfa_and_pk_cross_check(model, tracked, points, out) -> int:
    """For models whose state space is a fit of frequency-domain aerodynamics (doublet
    lattice; strip theory with ``wagner: theodorsen``): print the fit error per reduced
    frequency and the p-k flutter point on Q(k) itself, with the difference to each Hopf
    point. Returns 1 when the p-k solve fails, else 0."""
    spec = model.case.aero
    fitted = spec.model == "dlm" or getattr(spec, "wagner", "") == "theodorsen"
    if not fitted:
        return 0
    from casflutter.stability.pk import pk_model

    if hasattr(model.aero, "fit"):
        print(model.aero.fit(model.system.operators.mach).summary())
    if tracked.parameter != "speed":
        print(f"p-k cross-check: needs a speed sweep (this sweep is in {tracked.parameter})")
        return 0
    pk = pk_model(model.aero, model.basis, model.system.transfer, model.flight,
                  tracked.values)
    print(pk.summary())
    pk.save(out / "pk.json")
    if not pk.success:
        print(f"casflutter: solver failed: p-k cross-check: {pk.message}", file=sys.stderr)
        return 1
    by_mode = {mode: (speed, frequency) for speed, frequency, mode in pk.onsets}
    k_max = max(getattr(model.aero, "reduced_frequencies", (np.inf,)))
    for k, point in enumerate(points):
        if not (point.success and point.kind == "onset"):
            continue
        if point.mode not in by_mode:
            print(f"  Hopf point {k + 1} (mode {point.mode}): no p-k onset of that mode")
            continue
        du = point.speed / by_mode[point.mode][0] - 1.0
        dw = point.frequency / by_mode[point.mode][1] - 1.0
        print(f"  Hopf point {k + 1} (fitted state space, mode {point.mode}) vs p-k: speed "
              f"{du:+.3%}, frequency {dw:+.3%}")
        k_f = point.frequency * model.system.ref_length / point.speed
        if k_f > k_max:
            print(f"  note: Hopf point {k + 1} has k = {k_f:.3g} beyond the largest fitted "
                  f"reduced frequency {k_max:.3g} (raise aero.k_max)")
    return 0


def cmd_uq(args):
    case = _check_output_dir(args.case, args.out)
    if getattr(case.structure, "model", "") == "modal":
        from casflutter.case import MODAL_ROUTE_LIMIT

        raise CaseError(f"{case.source_path or args.case}: uq: {MODAL_ROUTE_LIMIT}; nothing "
                        f"to propagate (use track or flutter)")
    settings = case.analyses.uq
    method = args.method or settings.method
    route_arg = args.route or settings.route
    quantity = getattr(args, "quantity", None) or "damping"
    if quantity != "damping" and method not in ("interval", "fuzzy"):
        raise CaseError("--quantity: applies to --method interval and fuzzy only")
    for flag, given in (("--samples", args.samples is not None), ("--resume", args.resume),
                        ("--workers", args.workers is not None),
                        ("--scheduler", args.scheduler is not None)):
        if given and method not in ("montecarlo", "sobol"):
            raise CaseError(f"{flag}: applies to --method montecarlo and sobol only "
                            f"(method is {method!r})")
    if args.hdf5 and method != "montecarlo":
        raise CaseError(f"--hdf5: applies to --method montecarlo only (method is {method!r})")
    if args.degree is not None and method != "pce":
        raise CaseError(f"--degree: applies to --method pce only (method is {method!r})")
    if (args.at is None) != (args.mode is None):
        raise CaseError("--at and --mode: give both (the flight value to analyse at and the "
                        "structural mode to follow) or neither (the track finds the onset)")
    if not case.uncertain:
        raise CaseError(f"{case.source_path}: uncertain: the case declares no uncertain "
                        "parameters")
    if method in ("montecarlo", "sobol"):
        for i, u in enumerate(case.uncertain):
            if u.distribution not in ("normal", "uniform"):
                raise CaseError(f"{case.source_path}: uncertain[{i}].distribution: Monte "
                                f"Carlo samples normal and uniform parameters, not "
                                f"{u.distribution!r} (use --method interval or fuzzy)")
        n = args.samples or settings.samples
        if method == "sobol":
            n = _sobol_samples(args, settings)
            if case.correlation is not None and not np.allclose(
                    case.correlation, np.eye(len(case.correlation))):
                raise CaseError(f"{case.source_path}: correlation: Sobol' indices need "
                                "independent parameters")
            if len(case.uncertain) < 2:
                raise CaseError(f"{case.source_path}: uncertain: Sobol' indices need at "
                                "least two parameters (one carries all the variance)")
            n *= len(case.uncertain) + 2     # Saltelli's design: n (p + 2) rows
        _check_sample_stores(case, args, route_arg, n, prefix=method)
    if method == "pce":
        for i, u in enumerate(case.uncertain):
            if u.distribution != "normal":
                raise CaseError(f"{case.source_path}: uncertain[{i}].distribution: the "
                                f"polynomial chaos is in Hermite polynomials of normal "
                                f"parameters, not {u.distribution!r}")
        if case.correlation is not None and not np.allclose(
                case.correlation, np.eye(len(case.correlation))):
            raise CaseError(f"{case.source_path}: correlation: the polynomial chaos needs "
                            "independent parameters")
    with _dask_scheduler(args) as client:
        return _uq_run(args, case, method, route_arg, client)


@contextlib.contextmanager
def _dask_scheduler(args):
    """The Dask client of ``--scheduler``, connected before any work (or None)."""
    if args.scheduler is None:
        yield None
        return
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise CaseError("--scheduler: needs Dask distributed, which is not installed "
                        "(pip install 'casflutter[distributed]')") from None
    from casflutter.uq.parallel import dask_client

    stack = contextlib.ExitStack()
    try:
        client = stack.enter_context(dask_client(args.scheduler,
                                                 args.workers or os.cpu_count() or 1))
    except OSError as exc:
        raise CaseError(f"--scheduler: cannot connect to {args.scheduler}: "
                        f"{' '.join(str(exc).split())}") from None
    with stack:
        yield client


def _uq_run(args, case, method, route_arg, client):
    from casflutter.api import build_model, follow_mode, track_case, tracked_start
    from casflutter.uq.adapt import uncertain_set
    from casflutter.uq.interval import interval
    from casflutter.uq.montecarlo import monte_carlo
    from casflutter.uq.perturbation import context, perturbation
    from casflutter.uq.progress import ProgressReporter

    settings = case.analyses.uq
    quantity = getattr(args, "quantity", None) or "damping"
    model = build_model(case)
    uset = uncertain_set(model.case)
    out = _output_dir(model, args.out)
    if args.at is not None:
        # the analysis point given: one mode followed instead of the case's track (on 3D
        # Euler the track is most of the cost)
        parameter = model.case.flight.sweep.parameter
        if not 1 <= args.mode <= model.basis.n_modes:
            raise CaseError(f"--mode: {args.mode} is not a mode of the model "
                            f"(1..{model.basis.n_modes})")
        try:
            flight = model.flight.with_parameter(parameter, args.at)
        except ValueError as exc:
            raise CaseError(f"--at: {parameter} = {args.at:g}: {exc}") from None
        onset = SimpleNamespace(mode=args.mode)
        # the mode alone along the sweep up to the point: the branch a full track calls
        # mode N (its in-vacuo guess at the point may reach another past a veering)
        followed = follow_mode(model, args.mode, args.at)
        if not followed.converged[np.argmin(np.abs(followed.values - args.at)), 0]:
            print(f"casflutter: solver failed: mode {args.mode} could not be followed to "
                  f"{parameter} = {args.at:g}: {followed.message}", file=sys.stderr)
            return 1
        start = tracked_start(model, followed, args.mode, flight)
        print(f"damping of mode {args.mode} evaluated at {parameter} = {args.at:.6g} (given; "
              f"the mode followed alone over {followed.values.size} sweep points)")
    else:
        tracked = track_case(model)
        onsets = [c for c in tracked.crossings if c.kind == "onset"]
        if not onsets:
            why = ("" if tracked.success else
                   f" (tracking failed: {tracked.message}; the onset may lie beyond it)")
            print(f"casflutter: solver failed: no flutter onset within the converged sweep: "
                  f"nothing to propagate{why}", file=sys.stderr)
            return 1
        onset = onsets[0]
        # damping is evaluated just beyond the mean flutter point, on its unstable side,
        # where it is the margin
        evaluated_at = onset.on_unstable_side(0.02)
        flight = model.flight.with_parameter(tracked.parameter, evaluated_at)
        start = tracked_start(model, tracked, onset.mode, flight)
        print(f"mean flutter onset: mode {onset.mode} at {tracked.parameter} = "
              f"{onset.value:.6g}; damping evaluated at {tracked.parameter} = "
              f"{evaluated_at:.6g}")
    from casflutter.stability.routes import RouteNotAvailableError, get_route

    routes = ["1", "2", "3"] if route_arg == "all" else [route_arg]
    status = 0
    # one mean solve for routes 1 and 1+2 (the jig shape) and one for 1+2+3 (the
    # equilibrium), each shared by the damping and flutter analyses
    means = {}
    for route in routes:
        if route == "3":
            try:
                get_route("3", model)
                if method in ("interval", "fuzzy"):
                    raise RouteNotAvailableError(
                        f"the {method} method needs the route's CasADi residual, which "
                        f"route 1+2+3 does not have (use perturbation or montecarlo)")
            except RouteNotAvailableError as exc:
                print(f"route 1+2+3: not available: {exc}")
                if route_arg != "all":
                    status = 1
                continue
        label = {"1": "1", "2": "1+2", "3": "1+2+3"}[route]
        print(f"--- route {label} ---")
        if method == "perturbation":
            for quantity in ("damping", "flutter"):
                kind = "3" if route == "3" else "1, 2"
                try:
                    ctx = context(model, uset, route=route, quantity=quantity, flight=flight,
                                  mode=onset.mode, start=start, mean=means.get(kind))
                    means[kind] = ctx.mean
                    result = perturbation(model, uset, quantity=quantity, route=route,
                                          ctx=ctx)
                except RouteNotAvailableError as exc:
                    print(f"route 1+2+3 {quantity}: not available: {exc}")
                    continue
                except ConvergenceError as exc:
                    # one quantity's mean solve failing (e.g. no flutter point near the
                    # analysis point) leaves the others to report
                    print(f"route {label} {quantity}: solver failed: {exc}")
                    status = 1
                    continue
                print(result.summary())
                _save_json(result, out / f"perturbation_{quantity}_route{route}.json")
        elif method == "montecarlo":
            n = args.samples or settings.samples
            result = monte_carlo(model, uset, n, route=route, quantity="damping",
                                 seed=settings.seed, method=settings.sampling, flight=flight,
                                 mode=onset.mode, start=start,
                                 path=out / f"montecarlo_route{route}.jsonl",
                                 resume=args.resume, workers=args.workers or 1,
                                 scheduler=client, progress=ProgressReporter(sys.stderr),
                                 builder=build_model)
            print(result.summary())
            if args.hdf5:
                print(f"wrote {result.write_hdf5(out / f'montecarlo_route{route}.h5')}")
            if result.n_failed:
                status = 1
        elif method == "sobol":
            from casflutter.uq.sobol import sobol

            result = sobol(model, uset, _sobol_samples(args, settings), route=route,
                           quantity="damping", seed=settings.seed, method=settings.sampling,
                           flight=flight, mode=onset.mode, start=start,
                           path=out / f"sobol_route{route}.jsonl", resume=args.resume,
                           workers=args.workers or 1, scheduler=client,
                           progress=ProgressReporter(sys.stderr), builder=build_model)
            print(result.summary())
            _save_json(result, out / f"sobol_route{route}.json")
        elif method == "pce":
            from casflutter.uq.pce import polynomial_chaos

            result = polynomial_chaos(model, uset, args.degree or settings.degree,
                                      route=route, quantity="damping", seed=settings.seed,
                                      flight=flight, mode=onset.mode, start=start)
            print(result.summary())
            _save_json(result, out / f"pce_route{route}.json")
            if not result.success or result.n_failed:
                status = 1
        elif method == "fuzzy":
            from casflutter.uq.fuzzy import fuzzy

            if not any(p.kind == "fuzzy" for p in uset.parameters):
                print("the case has no fuzzy parameters: its parameters are treated as "
                      "triangular fuzzy numbers (normal: support mean +- 3 std)")
            result = fuzzy(model, uset, quantity=quantity, route=route, flight=flight,
                           mode=onset.mode, start=start, k_sigma=3.0)
            print(result.summary())
            _save_json(result, out / f"fuzzy_{quantity}_route{route}.json")
            if not result.success:
                status = 1
        else:
            result = interval(model, uset, quantity=quantity, route=route, flight=flight,
                              mode=onset.mode, start=start, k_sigma=3.0)
            print(result.summary())
            suffix = "" if quantity == "damping" else f"_{quantity}"
            _save_json(result, out / f"interval{suffix}_route{route}.json")
            if not result.success:
                status = 1
    print(f"wrote results to {out}")
    return status


def _sobol_samples(args, settings) -> int:
    """Base samples of a Sobol' run: --samples (a power of 2, as SciPy's estimator needs),
    or the case's analyses.uq.samples rounded up to one."""
    if args.samples is not None:
        if args.samples < 2 or args.samples & (args.samples - 1):
            raise CaseError(f"--samples: Sobol' indices need a power of 2 base samples, got "
                            f"{args.samples} (e.g. {1 << max(1, args.samples.bit_length())})")
        return args.samples
    return 1 << max(1, (settings.samples - 1).bit_length())


def _check_sample_stores(case, args, route_arg, n, prefix="montecarlo"):
    """The Monte Carlo result files of this run, before anything is computed: an existing
    file needs --resume, must be a readable store and hold a run of the same size (a
    stored design cannot be extended: more samples are a different seeded design)."""
    from casflutter.uq.store import read_store

    out = _out_path(case, args.out)
    for route in (["1", "2", "3"] if route_arg == "all" else [route_arg]):
        path = out / f"{prefix}_route{route}.jsonl"
        if not path.exists() or (path.is_file() and path.stat().st_size == 0):
            continue
        if not args.resume:
            raise CaseError(f"--resume: {path} holds an earlier run; pass --resume to "
                            "continue it, or choose another --out")
        if not path.is_file():
            raise CaseError(f"--resume: {path} is not a file")
        try:
            header, _records = read_store(path)
        except (ValueError, TypeError, KeyError, OSError, UnicodeDecodeError) as exc:
            problem = " ".join(str(exc).splitlines())
            raise CaseError(f"--resume: {path}: not a readable sample store ({problem})"
                            ) from None
        stored = header.get("n") if isinstance(header, dict) else None
        if stored != n:
            raise CaseError(f"--resume: {path} holds a run of {stored} samples, this run "
                            f"asks for {n}; a seeded design cannot be extended (use "
                            f"--samples {stored} or another --out)")


def _check_sweep(args):
    """track, flutter, uq and export follow the case's flight sweep: refuse a case without
    one before the model (for Euler: a steady CFD solve) is built."""
    if args.command in ("track", "flutter", "uq", "export"):
        case = args.case = _case_of(args.case)   # loaded once: the command reuses it
        if case.flight.sweep is None:
            raise CaseError(f"{case.source_path}: flight.sweep: is required by the "
                            f"{args.command} command (it follows the sweep)")


class _ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line usage errors that name the flag (``--steps: ...``), raised
    as CaseError so that ``main`` reports them like every other input error (exit 2)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        # "-1e7" is a value, not an option: argparse's own pattern misses exponents
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):
        message = re.sub(r"^argument ([^:]+): ", r"\1: ", " ".join(message.splitlines()))
        raise CaseError(message)


_NEGATIVE_NUMBER = re.compile(r"^-(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$")


def _number(text):
    """A finite float (``--range``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _integer(lo, hi):
    """An integer in [lo, hi] (argparse type)."""
    def parse(text):
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be within [{lo}, {hi}], got {value}")
        return value
    parse.__name__ = "integer"
    return parse


_SCHEDULER = re.compile(r"(?:(?:tcp|tls|ucx|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[\w.-]+):\d{1,5}")


def _scheduler_address(text):
    """'local' or a Dask scheduler address [tcp|tls|ucx|ws|wss://]HOST:PORT (argparse type)."""
    if text == "local" or _SCHEDULER.fullmatch(text):
        return text
    raise argparse.ArgumentTypeError(f"must be 'local' or a Dask scheduler address "
                                     f"tcp://HOST:PORT, got {text!r}")


def build_parser() -> argparse.ArgumentParser:
    from casflutter.case import SweepSpec, UQSpec

    # the CLI's counts obey the same bounds as the case fields of the same meaning
    steps = SweepSpec.__dataclass_fields__["steps"].metadata["decl"]
    samples = UQSpec.__dataclass_fields__["samples"].metadata["decl"]
    parser = _ArgumentParser(prog="casflutter", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate a case: load it, build the structure and its "
                                     "modes, check the aero spec (no aerodynamic solve)")
    p.add_argument("case")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("schema", help="the case-file schema: every key, type, unit, bound "
                                      "and default")
    p.add_argument("section", nargs="?", help="one section, e.g. structure.store")
    p.add_argument("--markdown", action="store_true",
                   help="all sections as the Markdown of docs/cases.md")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("modes", help="natural frequencies, mode shapes, mode variation")
    p.add_argument("case")
    p.add_argument("--parameter", help="structural parameter to vary")
    p.add_argument("--range", nargs=2, type=_number, metavar=("LO", "HI"))
    p.add_argument("--steps", type=_integer(int(steps.ge), int(steps.le)), default=21)
    p.add_argument("--out", help="output folder (default: the case's analyses.output)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("steady", help="steady aerodynamic solve (CFD models): lift, drag")
    p.add_argument("case")
    p.add_argument("--out")
    p.set_defaults(func=cmd_steady)

    p = sub.add_parser("track", help="damping and frequency along the flight sweep")
    p.add_argument("case")
    p.add_argument("--method", choices=("exact", "chord", "series"), default=None,
                   help="Schur Newton method (default: the case's analyses.track.method)")
    p.add_argument("--hdf5", action="store_true",
                   help="also write track.h5 (h5py) next to the JSON/CSV")
    p.add_argument("--out")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("flutter", help="direct (Hopf) flutter solve with sensitivities")
    p.add_argument("case")
    p.add_argument("--route", choices=("1", "2"),
                   help="1: frequencies vary (mean shapes, series); 2: shapes vary too "
                        "(the default; modal data: 1)")
    p.add_argument("--out")
    p.set_defaults(func=cmd_flutter)

    p = sub.add_parser("export", help="mode shapes and flutter modes as VTK files (ParaView)")
    p.add_argument("case")
    p.add_argument("--phases", type=_integer(4, 360), default=16,
                   help="frames per period of a flutter mode (4..360)")
    p.add_argument("--out")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("bdf", help="the structure as a NASTRAN bulk data file (beam, plate, nastran)")
    p.add_argument("case")
    p.add_argument("--output", help="file to write (default: <output folder>/<name>.bdf)")
    p.set_defaults(func=cmd_bdf)

    p = sub.add_parser("uq", help="uncertainty propagation")
    p.add_argument("case")
    p.add_argument("--method", choices=("perturbation", "montecarlo", "interval", "fuzzy",
                                        "sobol", "pce"))
    p.add_argument("--route", choices=("1", "2", "3", "all"))
    p.add_argument("--degree", type=_integer(1, 10),
                   help="pce: total degree of the polynomial chaos (default "
                        "analyses.uq.degree); 2P Sobol' evaluations rounded up to a power "
                        "of 2, P = C(p + degree, degree) terms")
    p.add_argument("--quantity", choices=("damping", "flutter"),
                   help="interval/fuzzy: damping at the flight condition (default) or the "
                        "flutter value of the case's flutter parameter")
    p.add_argument("--samples", type=_integer(int(samples.ge), int(samples.le)),
                   help="montecarlo: number of samples; sobol: base samples n, n (p + 2) "
                        "evaluations (default analyses.uq.samples)")
    p.add_argument("--resume", action="store_true",
                   help="montecarlo: continue the stored run of the same design")
    p.add_argument("--workers", type=_integer(1, 256),
                   help="montecarlo/sobol: worker processes (default 1; with --scheduler "
                        "local, the cluster's workers, default the CPU count)")
    p.add_argument("--scheduler", type=_scheduler_address,
                   help="montecarlo/sobol: evaluate on Dask distributed, 'local' (a local "
                        "cluster of processes) or a scheduler address tcp://HOST:PORT")
    p.add_argument("--hdf5", action="store_true",
                   help="montecarlo: also write montecarlo_route<r>.h5 (h5py)")
    p.add_argument("--at", type=float, metavar="VALUE",
                   help="analyse at this value of the sweep parameter (with --mode) instead "
                        "of just beyond the tracked onset: only that mode is followed along "
                        "the sweep to it")
    p.add_argument("--mode", type=_integer(1, 1000),
                   help="with --at: the structural mode followed (1-based)")
    p.add_argument("--out")
    p.set_defaults(func=cmd_uq)
    return parser


def _configure_logging():
    """Progress of long runs off a terminal goes to stderr as log lines (one per tenth
    of a run, see casflutter.uq.progress), and the one-line SuperLU hint of an Euler case
    without pypardiso (casflutter.api.superlu_hint); nothing else of ours logs below
    WARNING."""
    logger = logging.getLogger("casflutter")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("casflutter: %(message)s"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)


def main(argv=None) -> int:
    from casflutter.uq.store import StoreMismatchError

    _configure_logging()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "parameter", None) and not getattr(args, "range", None):
            raise CaseError("--parameter: needs --range LO HI")
        if getattr(args, "range", None) and not getattr(args, "parameter", None):
            raise CaseError("--range: needs --parameter NAME")
        _check_sweep(args)
        return args.func(args)
    except CaseError as exc:
        print(f"casflutter: error: {exc}", file=sys.stderr)
        return 2
    except StoreMismatchError as exc:
        print(f"casflutter: error: --resume: {' '.join(str(exc).splitlines())}",
              file=sys.stderr)
        return 2
    except ConvergenceError as exc:
        print(f"casflutter: solver failed: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # output piped into `head` and closed early: not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
