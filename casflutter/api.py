"""The Python API on top of the layers: build a model from a case and run its analyses.

Sits just below the CLI: it joins structure, aerodynamics and stability for a
:class:`casflutter.case.Case`. Everything here returns result objects; nothing prints.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from casflutter.aero.base import Interface, InterfaceDof
from casflutter.aero.strip import StripTheory, wagner_lags
from casflutter.case import (BeamSpec, Case, ModalSpec, NastranSpec, PlateSpec,
                             TypicalSectionSpec, WingboxSpec, load_case)
from casflutter.errors import CaseError, ConvergenceError, NonPhysicalError
from casflutter.flight import isa
from casflutter.stability.divergence import solve_divergence
from casflutter.stability.flutter import solve_flutter, start_from_track
from casflutter.stability.residual import SchurResidual
from casflutter.stability.system import CoupledSystem
from casflutter.stability.tracking import track
from casflutter.structure.beam import BeamModel
from casflutter.structure.modes import ModalBasis, normal_modes
from casflutter.structure.plate import PlateModel
from casflutter.structure.section import TypicalSection
from casflutter.structure.wingbox import WingboxBeam

__all__ = ["Model", "build_model", "build_modes", "build_structural", "build_aero", "steady_case",
           "wing_planform", "default_route", "export_bdf", "modal_data",
           "check_route",
           "track_case", "flutter_case", "divergence_case", "matching_note", "nondimensional",
           "tracked_start", "follow_mode",
           "surface_displacements", "export_vtk", "load_case"]


def build_structural(spec, source: str | None = None):
    """Structural model (BeamModel, TypicalSection, WingboxBeam, PlateModel, FrameModel from
    a BDF or ModalModel from modal data) from its case section. ``source`` (the case file) prefixes the
    errors of reading an imported structure's file."""
    if isinstance(spec, BeamSpec):
        return BeamModel.from_spec(spec)
    if isinstance(spec, WingboxSpec):
        return WingboxBeam.from_spec(spec)
    if isinstance(spec, PlateSpec):
        return PlateModel.from_spec(spec)
    if isinstance(spec, TypicalSectionSpec):
        return TypicalSection.from_spec(spec)
    if isinstance(spec, (NastranSpec, ModalSpec)):
        from casflutter.structure.frame import FrameModel
        from casflutter.structure.modal import ModalModel

        cls, key = (FrameModel, "bdf") if isinstance(spec, NastranSpec) else (ModalModel, "file")
        try:
            return cls.from_spec(spec)
        except CaseError as exc:
            if source is None or str(exc).startswith(f"{source}:"):
                raise
            text = str(exc)
            where = "" if text.startswith("structure") else f"structure.{key}: "
            raise type(exc)(f"{source}: {where}{text}") from None
    raise CaseError(f"structure: unsupported model {type(spec).__name__}")


def _euler_wing_geometry(spec, structural) -> dict:
    """Keyword arguments of :class:`~casflutter.aero.euler.wing.EulerWing` for the wing of
    an ``euler3d`` case: semispan, root chord and elastic axis from the structure; taper
    and sweep from the aero section of a beam or from the wing box itself."""
    from casflutter.aero.euler.wing_grid import read_section

    section = spec.section if spec.section_file is None else read_section(spec.section_file)
    twist = dict(dihedral_deg=spec.dihedral_deg, twist_root_deg=spec.twist_root_deg,
                 twist_tip_deg=spec.twist_tip_deg)
    if isinstance(structural, WingboxBeam):
        # streamwise grid sections at the wing box's stations, pitching about its elastic
        # axis: the interface its streamwise transfer serves
        return dict(semispan=structural.semispan, root_chord=structural.root_chord,
                    ea_fraction=structural.elastic_axis, section=section,
                    taper=structural.taper,
                    sweep_le_deg=structural.leading_edge_sweep_deg, **twist)
    return dict(semispan=structural.semispan, root_chord=structural.chord,
                ea_fraction=structural.x_elastic_axis / structural.chord, section=section,
                taper=spec.taper, sweep_le_deg=spec.sweep_deg, **twist)


def wing_grid_of(spec, structural):
    """The 3D Euler wing grid of an ``euler3d`` case section (built and checked for folded
    cells; no flow solve)."""
    from casflutter.aero.euler.wing import planform_in_root_chords
    from casflutter.aero.euler.wing_grid import make_wing_grid

    args = _euler_wing_geometry(spec, structural)
    section = args.pop("section")
    plan = planform_in_root_chords(args.pop("semispan"), args.pop("root_chord"),
                                   args.pop("ea_fraction"), **args)
    return make_wing_grid(plan, section, spec.level, farfield_chords=spec.farfield_chords)


def euler_wing(spec, structural, *, level=None):
    """The :class:`~casflutter.aero.euler.wing.EulerWing` of an ``euler3d`` aero section on
    ``structural``'s planform; ``level`` overrides the section's grid level (a name or a
    tuple of cell counts, :func:`~casflutter.aero.euler.wing_grid.make_wing_grid`)."""
    from casflutter.aero.euler.flux import SchemeOptions
    from casflutter.aero.euler.wing import EulerWing

    scheme = SchemeOptions(farfield_blend=spec.farfield_blend) if spec.farfield_blend else None
    return EulerWing(level=spec.level if level is None else level, alpha_deg=spec.alpha_deg,
                     farfield_chords=spec.farfield_chords, backend=spec.backend,
                     symmetry=spec.symmetry, scheme=scheme,
                     cache_dir=None if spec.cache_dir is None else str(spec.cache_dir),
                     **_euler_wing_geometry(spec, structural))


def wing_planform(structural) -> tuple[float, float, float, float]:
    """``(y_root, y_tip, chord, x_ref)`` (m; x_ref aft of the leading edge) of the wing a
    beam, NASTRAN frame or modal structure stands for: the strip/DLM planform."""
    if isinstance(structural, BeamModel):
        return 0.0, structural.semispan, structural.chord, structural.x_elastic_axis
    chord = structural.chord
    if chord is None:
        raise CaseError("structure.chord: is required with aero strip/dlm")
    if hasattr(structural, "span_range"):                      # FrameModel
        y0, y1 = structural.span_range
        return y0, y1, chord, structural.x_reference
    return 0.0, structural.semispan, chord, structural.x_reference


def build_aero(spec, structural):
    """Aerodynamic model for a structural model from the case's aero section."""
    if isinstance(structural, WingboxBeam):
        return _wingbox_aero(spec, structural)
    if spec.model == "strip":
        options = dict(lift_slope=spec.lift_slope, compressibility=spec.compressibility,
                       tip_loss=spec.tip_loss, wagner=wagner_lags(spec.wagner))
        if isinstance(structural, TypicalSection):
            return StripTheory.section(structural.semichord, structural.x_elastic_axis,
                                       **options)
        y0, y1, chord, x_ref = wing_planform(structural)
        edges = np.linspace(y0, y1, spec.strips + 1)
        return StripTheory(y=0.5 * (edges[1:] + edges[:-1]), width=np.diff(edges),
                           semichord=0.5 * chord, x_ref=x_ref, **options)
    if spec.model == "euler":
        if not isinstance(structural, TypicalSection):
            raise CaseError("aero.model: euler is available for typical_section structures only")
        from casflutter.aero.euler import EulerAero

        return EulerAero(airfoil=spec.airfoil, level=spec.level,
                         semichord=structural.semichord, x_ea=structural.x_elastic_axis,
                         alpha_deg=spec.alpha_deg, farfield_chords=spec.farfield_chords,
                         farfield_vortex=spec.farfield_vortex, backend=spec.backend,
                         cache_dir=None if spec.cache_dir is None else str(spec.cache_dir))
    if spec.model == "euler3d":
        if not isinstance(structural, BeamModel):
            raise CaseError("aero.model: euler3d needs a beam structure (a wing planform)")
        return euler_wing(spec, structural)
    if spec.model == "dlm":
        if isinstance(structural, TypicalSection):
            raise CaseError("aero.model: dlm needs a beam structure (a wing planform)")
        from casflutter.aero.dlm import DoubletLattice, reduced_frequency_grid

        k = reduced_frequency_grid(spec.k_max, spec.frequencies)
        constrain = (None if spec.constrain_k is None else
                     min(k[1:], key=lambda kk: abs(kk - spec.constrain_k)))
        if isinstance(structural, PlateModel):
            # the lattice takes the plate's outline (case.py checks it is a trapezoid);
            # strip reference points at the quarter chord (any chord point is exact for
            # the rigid strip sections of the spline)
            pf = structural.mesh.planform
            geometry = dict(semispan=pf.semispan, root_chord=pf.root_chord, x_ref=0.25,
                            taper=pf.tip_chord / pf.root_chord, sweep_deg=pf.sweep_deg)
        else:
            y0, y1, chord, x_ref = wing_planform(structural)
            if abs(y0) > 1e-9 * max(1.0, abs(y1)):
                raise CaseError(f"structure.reference_grids: the doublet-lattice wing starts "
                                f"at y = 0, the reference line at y = {y0:.4g}")
            geometry = dict(semispan=y1, root_chord=chord, x_ref=x_ref / chord,
                            taper=spec.taper, sweep_deg=spec.sweep_deg)
        return DoubletLattice(**geometry, dihedral_deg=spec.dihedral_deg,
                              chordwise=spec.chordwise, spanwise=spec.spanwise,
                              reduced_frequencies=k, lags=spec.lags, constrain=constrain,
                              rfa=spec.rfa, symmetry=spec.symmetry)
    raise CaseError(f"aero.model: unsupported model {spec.model!r}")


def _wingbox_aero(spec, wing: WingboxBeam):
    """Aerodynamics on the wing box's planform: streamwise strips (unswept wings only) or
    the doublet lattice with the structure's root chord, taper and leading-edge sweep."""
    if spec.model == "strip":
        if wing.sweep_deg != 0.0:
            raise CaseError(f"aero.model: strip theory has no sweep model (structure."
                            f"sweep_deg = {wing.sweep_deg:g}); use aero.model: dlm")
        edges = np.linspace(0.0, wing.semispan, spec.strips + 1)
        y = 0.5 * (edges[1:] + edges[:-1])
        return StripTheory(y=y, width=np.diff(edges), semichord=0.5 * wing.chord(y),
                           x_ref=wing.x_elastic_axis(y), lift_slope=spec.lift_slope,
                           compressibility=spec.compressibility, tip_loss=spec.tip_loss,
                           wagner=wagner_lags(spec.wagner))
    if spec.model == "euler3d":
        return euler_wing(spec, wing)
    if spec.model != "dlm":
        raise CaseError(f"aero.model: {spec.model} is not available for wingbox structures "
                        f"(use dlm or euler3d, or strip for an unswept wing)")
    from casflutter.aero.dlm import DoubletLattice, reduced_frequency_grid

    k = reduced_frequency_grid(spec.k_max, spec.frequencies)
    constrain = (None if spec.constrain_k is None else
                 min(k[1:], key=lambda kk: abs(kk - spec.constrain_k)))
    return DoubletLattice(semispan=wing.semispan, root_chord=wing.root_chord,
                          x_ref=wing.elastic_axis, taper=wing.taper,
                          sweep_deg=wing.leading_edge_sweep_deg,
                          dihedral_deg=spec.dihedral_deg, chordwise=spec.chordwise,
                          spanwise=spec.spanwise, reduced_frequencies=k, lags=spec.lags,
                          constrain=constrain, rfa=spec.rfa, symmetry=spec.symmetry)


@dataclass
class Model:
    """Everything built from one case: structure, modes, aerodynamics, coupled system."""

    case: Case
    structural: object
    basis: ModalBasis
    aero: object
    system: CoupledSystem
    flight: object
    #: the steady aerodynamic state the operators were linearised about
    steady: object = None

    @property
    def structure(self):
        return self.structural.structure()

    @property
    def load_factor(self) -> float:
        """n of the structure's weight in the static aeroelastic equilibrium (case
        ``flight.load_factor``)."""
        return float(self.case.flight.load_factor)

    def residual(self, route: str = "2", series=None) -> SchurResidual:
        return SchurResidual(self.system, self.structure, self.basis, route=route,
                             series=series)


def _source(case: Case) -> str:
    return str(case.source_path) if case.source_path is not None else "<case>"


def build_modes(case: Case, structural) -> ModalBasis:
    """The case's retained normal modes of a structural model built from it."""
    n_modes = getattr(case.structure, "modes", 2)
    if isinstance(structural, PlateModel):
        try:
            structural.structure()
        except ValueError as exc:  # what only the mesh shows: e.g. two link ends on one node
            raise CaseError(f"{_source(case)}: structure: {exc}") from None
    ndof = structural.structure().ndof
    if n_modes > ndof:
        raise CaseError(f"{_source(case)}: structure.modes: must be <= the free DOFs "
                        f"({ndof}), got {n_modes}")
    try:
        return normal_modes(structural.structure(), None, n_modes,
                            damping=case.structure.damping, describe=structural.describe_modes)
    except NonPhysicalError as exc:  # name the file and section like every input error
        raise NonPhysicalError(f"{_source(case)}: structure: {exc}") from None


#: largest 3D Euler fluid operator (unknowns) whose shifted resolvent is factored directly
#: under ``aero.backend: auto`` (the tiny wing grid: 25 600)
EULER3D_DIRECT_MAX = 60_000


#: largest 3D Euler fluid operator (unknowns) whose Krylov resolvent is preconditioned by
#: "lu1s" under ``aero.preconditioner: auto``; "ilu0" beyond. Measured on the coarse wing
#: grid (204 800 unknowns, benchmarks/README.md, krylov_block.py): the single-precision
#: first-order LU keeps FGMRES at 48-57 iterations per right-hand side against block
#: ILU(0)'s 170-253 (44-52 against 60-79 on tiny: grid-independent), its block solves take
#: 0.6-0.8x the ILU(0) time, and one factor (3.4 GB, 5 min) serves a whole Hopf solve, whose
#: shifts stay within ``reuse``: the M 0.5 coarse Hopf point took 12 min against 28 min
#: (benchmarks/euler3d_hopf.py); the peak is 8.9 GB against 5.6-5.9 GB. The factor grows
#: like n^(4/3), so beyond this size the peak would pass ~11 GB of a shared 24 GB machine
EULER3D_LU1_MAX = 250_000


def resolvent_preconditioner(choice: str, n_fluid: int) -> str:
    """The preconditioner of a 3D Euler Krylov resolvent: ``choice`` unless "auto".

    "auto" is "lu1s" (PARDISO's single-precision LU of the shifted first-order operator, one
    per shift region of radius ``reuse``) up to :data:`EULER3D_LU1_MAX` unknowns when
    PARDISO is installed, and "ilu0" (block ILU(0) of the exact shifted operator) otherwise:
    SuperLU has no single precision and is 2-33x slower to factor.
    """
    from casflutter.linalg import has_pardiso

    if choice != "auto":
        return choice
    return "lu1s" if n_fluid <= EULER3D_LU1_MAX and has_pardiso() else "ilu0"


#: platforms with MKL wheels, where ``pip install "casflutter[fast]"`` gives PARDISO (the
#: markers of the ``fast``/``test`` extras in pyproject.toml)
MKL_PLATFORMS = (("linux", "x86_64"), ("win32", "AMD64"))
_SUPERLU_HINT = {"given": False}


def superlu_hint(case: Case) -> str | None:
    """The one-line hint that an Euler case runs on SuperLU because pypardiso is missing,
    logged once per process (logger "casflutter", level INFO); None when it does not
    apply (not Euler, a backend chosen in the case, PARDISO present, no MKL wheels)."""
    import platform
    import sys

    from casflutter.linalg import has_pardiso

    if case.aero.model not in ("euler", "euler3d") or getattr(case.aero, "backend",
                                                             "auto") != "auto":
        return None
    if has_pardiso() or (sys.platform, platform.machine()) not in MKL_PLATFORMS:
        return None
    text = ('the Euler operators are factored by SciPy\'s SuperLU: pip install '
            '"casflutter[fast]" (pypardiso, MKL PARDISO) factors them 2-33x faster '
            '(README, install)')
    if not _SUPERLU_HINT["given"]:
        _SUPERLU_HINT["given"] = True
        logging.getLogger("casflutter").info(text)
    return text


def build_model(case: Case | str, *, aero=None) -> Model:
    """Build the model of a case (a :class:`Case` or the path of a YAML file); ``aero`` a
    prebuilt aerodynamic model (callable ``aero(structural)``) instead of the case's, e.g.
    a 3D Euler wing on a grid other than the named levels."""
    if not isinstance(case, Case):
        case = load_case(case)
    superlu_hint(case)
    structural = build_structural(case.structure, _source(case))
    basis = build_modes(case, structural)
    aero = build_aero(case.aero, structural) if aero is None else aero(structural)
    flight = case.flight.condition()
    steady = aero.steady(flight)
    if not steady.converged:
        raise ConvergenceError(f"{case.name}: steady aerodynamic solve did not converge "
                               f"(residual {steady.residual_history[-1]:.1e}; "
                               f"{steady.info.get('message', '')})")
    operators = aero.operators(steady)
    # the Krylov backend carries over to the resolvent solves; every other Euler backend
    # name only concerns the steady solve (the resolvent keeps "auto": dense when small)
    backend = "krylov" if getattr(case.aero, "backend", "auto") == "krylov" else "auto"
    krylov = None
    if case.aero.model == "euler3d":
        if backend == "auto" and operators.n_fluid > EULER3D_DIRECT_MAX:
            # a complex LU of the 3D operator takes ~1 GB at 26k unknowns (tiny) and grows
            # as n^(4/3): beyond this size the resolvent solves are FGMRES
            backend = "krylov"
        if backend == "krylov":
            krylov = {"precond": resolvent_preconditioner(case.aero.preconditioner,
                                                          operators.n_fluid)}
    system = CoupledSystem(operators, structural.transfer(operators.interface), backend=backend,
                           krylov=krylov)
    return Model(case=case, structural=structural, basis=basis, aero=aero, system=system,
                 flight=flight, steady=steady)


def steady_case(case: Case | str):
    """The steady aerodynamic state of a case (CFD models: lift, drag, moment in .info)."""
    if not isinstance(case, Case):
        case = load_case(case)
    superlu_hint(case)
    aero = build_aero(case.aero, build_structural(case.structure, _source(case)))
    return aero.steady(case.flight.condition())


def matching_note(model: Model, parameter: str, values) -> str:
    """A note when the sweep is not Mach-matched: the aerodynamics are frozen at the case
    Mach while the speed of the sweep varies (empty when matched or Mach-independent)."""
    spec = model.case.aero
    uses_mach = (spec.model in ("euler", "euler3d") or getattr(spec, "compressibility", "none") != "none"
                 or (spec.model == "dlm" and model.flight.mach > 0))
    if not uses_mach or parameter not in ("speed", "dynamic_pressure"):
        return ""
    speeds = [model.flight.with_parameter(parameter, v).speed for v in (values[0], values[-1])]
    a = model.flight.speed_of_sound
    text = (f"unmatched analysis: the aerodynamics are frozen at Mach {model.flight.mach:g} "
            f"while the speed varies {speeds[0]:.4g} .. {speeds[1]:.4g} m/s")
    if a:
        text += f" (Mach {speeds[0] / a:.3g} .. {speeds[1] / a:.3g} at a = {a:.4g} m/s)"
    return text + "; an altitude sweep at fixed Mach is matched"


def track_case(model: Model, *, values=None, parameter=None, modes=None,
               method: str | None = None):
    """Track the case's modes over its sweep (or the given values of ``parameter``) by
    ``method`` (default the case's ``analyses.track.method``).

    Ascending or descending sweeps; tracking starts on the low-dynamic-pressure side.
    The Track's ``notes`` say when the analysis is not Mach-matched.
    """
    sweep = model.case.flight.sweep
    if values is None:
        if sweep is None:
            raise CaseError("flight.sweep: is required for tracking (or pass values)")
        values, parameter = sweep.values(), sweep.parameter
    if parameter is None:
        if sweep is None:
            raise CaseError("track_case: give parameter= with values= (the case has no sweep)")
        parameter = sweep.parameter
    if modes is None and model.case.analyses.track.modes is not None:
        modes = [j - 1 for j in model.case.analyses.track.modes]
    eigen = model.case.analyses.eigen
    method = model.case.analyses.track.method if method is None else method
    tracked = track(model.system, model.basis, model.flight, parameter, values, modes=modes,
                    method=method, tol=eigen.tol, maxiter=eigen.maxiter,
                    max_step=model.case.analyses.track.max_step, terms=eigen.series_terms,
                    refresh_ratio=eigen.refresh_ratio)
    note = matching_note(model, parameter, np.asarray(values, float))
    if note:
        tracked = dataclasses.replace(tracked, notes=tracked.notes + (note,))
    return tracked


def tracked_start(model: Model, tracked, mode: int, flight):
    """(lam convective at ``flight``, p (2m,)) of tracked ``mode`` (1-based) at the
    converged sweep point nearest to ``flight``'s value of the track's parameter: the start
    of an analysis at ``flight`` on the branch the track follows under that number (past a
    frequency veering, the mode's in-vacuo guess there can reach another branch)."""
    if mode not in tracked.modes:
        raise CaseError(f"mode {mode} was not tracked (tracked: {list(tracked.modes)})")
    j = list(tracked.modes).index(mode)
    ok = np.flatnonzero(tracked.converged[:, j])
    if ok.size == 0:
        raise ConvergenceError(f"mode {mode}: no converged point in the track")
    value = flight.parameter(tracked.parameter)
    k = int(ok[np.argmin(np.abs(tracked.values[ok] - value))])
    lam = tracked.eigenvalues[k, j] * model.system.ref_length / flight.speed
    return complex(lam), np.asarray(tracked._eigenvectors[k][:, j])


def follow_mode(model: Model, mode: int, value: float):
    """Track ``mode`` (1-based) alone to ``value`` of the case's sweep parameter: the
    sweep's points on the low-dynamic-pressure side of ``value``, then ``value`` itself
    (the path a track of the whole sweep takes to it, one mode instead of all). The Track's
    last point is the mode at ``value``; :func:`tracked_start` takes it from there."""
    sweep = model.case.flight.sweep
    if sweep is None:
        raise CaseError("flight.sweep: is required to follow a mode (or give a track)")
    q_at = model.flight.with_parameter(sweep.parameter, value).dynamic_pressure
    before = [float(v) for v in sweep.values()
              if model.flight.with_parameter(sweep.parameter, float(v)).dynamic_pressure
              < q_at]
    return track_case(model, values=np.asarray(before + [float(value)]),
                      parameter=sweep.parameter, modes=[mode - 1])


def nondimensional(model: Model, speed: float, frequency: float) -> dict:
    """Typical sections: speed index, reduced frequency and omega/omega_alpha (empty for
    other structures). ``speed`` m/s, ``frequency`` rad/s."""
    section = model.structural
    if not isinstance(section, TypicalSection):
        return {}
    b, w_alpha = section.semichord, section.omega_alpha
    out = {"U/(b omega_alpha)": speed / (b * w_alpha),
           "U/(b omega_alpha sqrt(mu))": speed / (b * w_alpha * np.sqrt(section.mu))}
    if frequency > 0:
        out["omega/omega_alpha"] = frequency / w_alpha
        out["k = omega b/U"] = frequency * b / speed
    return out


def _hopf_parameter(model: Model, crossing, flight_k):
    """(parameter, start value, base flight) of the Hopf solve for a tracked crossing:
    the case's ``analyses.flutter.parameter`` when it names another family of flight
    conditions through the crossing's condition, else the tracked parameter. The case's
    setting applies to its own sweep only (values tracked in another parameter through
    the API are solved in that parameter)."""
    sweep = model.case.flight.sweep
    wanted = getattr(model.case.analyses.flutter, "parameter", None)
    if wanted is None or sweep is None or sweep.parameter != crossing.parameter:
        wanted = crossing.parameter
    if wanted == crossing.parameter:
        return wanted, crossing.value, model.flight
    if wanted == "altitude":
        a_isa = (isa(flight_k.altitude_km)[3] if flight_k.altitude_km is not None else None)
        if a_isa is None or not np.isclose(flight_k.mach * a_isa, flight_k.speed, rtol=1e-9):
            raise CaseError("analyses.flutter.parameter: altitude needs a sweep through ISA "
                            "conditions at the case Mach (sweep the altitude)")
    return wanted, flight_k.parameter(wanted), flight_k


def default_route(model: Model) -> str:
    """The flutter/divergence solves' default route: "2", or "1" for modal data."""
    return "1" if getattr(model.structural, "route_limit", None) else "2"


def check_route(model: Model, route: str):
    """CaseError when the structure cannot run ``route`` (modal data: route 1 only)."""
    limit = getattr(model.structural, "route_limit", None)
    if limit and route != "1":
        raise CaseError(f"route: route {route} is refused: {limit}")


def flutter_case(model: Model, tracked=None, *, route: str | None = None,
                 kinds=("onset", "offset")):
    """Hopf solves started next to every tracked change of sign of the damping.

    ``route`` "2" (shapes vary: exact resolvent) or "1" (frequencies only: mean shapes
    and the shifted series about the route-2 flutter eigenvalue, so that both routes
    give the same point at the mean parameters and differ in their sensitivities).
    Each FlutterPoint carries the crossing's kind and unstable side.
    """
    route = default_route(model) if route is None else route
    if route not in ("1", "2"):
        raise CaseError(f"route: the flutter solve takes route 1 or 2, not {route!r}")
    check_route(model, route)
    tracked = track_case(model) if tracked is None else tracked
    exact = model.residual("2")
    points = []
    for crossing in tracked.crossings:
        if crossing.kind not in kinds:
            continue
        v0, p0, j, k = start_from_track(tracked, crossing)
        flight_k = model.flight.with_parameter(tracked.parameter, v0)
        lam0 = tracked.eigenvalues[k, j] * model.system.ref_length / flight_k.speed
        parameter, mu0, base = _hopf_parameter(model, crossing, flight_k)
        point = solve_flutter(exact, base, parameter, mu0, lam0, p0, mode=crossing.mode - 1)
        if route == "1" and point.success:
            kappa = point.frequency * model.system.ref_length / point.speed
            series = model.system.resolvent.series(1j * kappa,
                                                   model.case.analyses.eigen.series_terms)
            point = solve_flutter(model.residual("1", series=series), base, parameter,
                                  point.value, 1j * kappa, point.eigenvector,
                                  mode=crossing.mode - 1)
        unstable = crossing.unstable_side
        if parameter != tracked.parameter:
            unstable = ""  # the side is stated in the sweep parameter only
        points.append(dataclasses.replace(
            point, kind=crossing.kind, unstable_side=unstable,
            nondimensional=nondimensional(model, point.speed, point.frequency)))
    return points


def divergence_case(model: Model, tracked=None, *, route: str | None = None):
    """Direct divergence solves (S(0) singular) at every divergence the track found,
    with d(value)/d(theta). Route "1" keeps the mean mode shapes (frequencies vary)."""
    route = default_route(model) if route is None else route
    if route not in ("1", "2"):
        raise CaseError(f"route: the divergence solve takes route 1 or 2, not {route!r}")
    check_route(model, route)
    tracked = track_case(model) if tracked is None else tracked
    if not tracked.divergence:
        return []
    residual = model.residual("2" if route == "2" else "exact-mean")
    points = []
    for crossing, shape in zip(tracked.divergence, tracked._divergence_shapes):
        point = solve_divergence(residual, model.flight, tracked.parameter, crossing.value,
                                 shape, unstable_side=crossing.unstable_side)
        points.append(dataclasses.replace(
            point, nondimensional=nondimensional(model, point.speed, 0.0)))
    return points


def surface_displacements(model: Model, *, chordwise: int = 9):
    """The wing (or section) surface and the displacement of each mode on it.

    ``(points (n, 3), quads (q, 4), modes (m, n))``: a flat planform with x aft of the
    leading edge, y along the span (beam nodes; a unit span for a typical section), z up;
    mode j moves point (x, y) up by w_j(y) - (x - x_ea) theta_j(y) (heave at a chord point,
    as the aerodynamic interface sees it).
    """
    structural = model.structural
    if isinstance(structural, WingboxBeam):
        return _wingbox_surface(model, chordwise)
    if isinstance(structural, PlateModel):
        # the plate's own mesh; heave w at its nodes
        n = structural.mesh.n_nodes
        points = np.column_stack([structural.mesh.nodes, np.zeros(n)])
        heave = structural.transformation()[2: 6 * n: 6]
        return points, structural.mesh.elements, np.asarray(heave @ model.basis.phi).T
    if isinstance(structural, BeamModel):
        y = np.linspace(0.0, structural.semispan, structural.elements + 1)   # the nodes
        chord = structural.chord
    elif isinstance(structural, TypicalSection):
        y, chord = np.array([0.0, 1.0]), 2.0 * structural.semichord
    else:
        y0, y1, chord, _ = wing_planform(structural)
        y = np.linspace(y0, y1, 21)
    x = np.linspace(0.0, chord, chordwise)
    X, Y = np.meshgrid(x, y, indexing="ij")                                # (nx, ny)
    points = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    nx, ny = X.shape
    node = np.arange(X.size).reshape(nx, ny)
    quads = np.column_stack([node[:-1, :-1].ravel(), node[1:, :-1].ravel(),
                             node[1:, 1:].ravel(), node[:-1, 1:].ravel()])
    # heave at every surface point through the structure's own interface transfer
    surface = Interface(tuple(InterfaceDof("heave", float(yy), float(xx))
                              for xx, yy in zip(X.ravel(), Y.ravel())))
    return points, quads, np.asarray(structural.transfer(surface) @ model.basis.phi).T


def _wingbox_surface(model: Model, chordwise: int):
    """surface_displacements of a wing box: its trapezoidal swept planform (global x) at
    the node stations, points moving as the streamwise interface sections do."""
    wing = model.structural
    y = wing.nodes
    frac = np.linspace(0.0, 1.0, chordwise)
    F, Y = np.meshgrid(frac, y, indexing="ij")                             # (nx, ny)
    local = F * wing.chord(Y)                                              # aft of local LE
    x_le = Y * np.tan(np.radians(wing.leading_edge_sweep_deg))
    points = np.column_stack([(x_le + local).ravel(), Y.ravel(), np.zeros(Y.size)])
    node = np.arange(Y.size).reshape(Y.shape)
    quads = np.column_stack([node[:-1, :-1].ravel(), node[1:, :-1].ravel(),
                             node[1:, 1:].ravel(), node[:-1, 1:].ravel()])
    surface = Interface(tuple(InterfaceDof("heave", float(yy), float(xx))
                              for xx, yy in zip(local.ravel(), Y.ravel())))
    return points, quads, np.asarray(wing.transfer(surface) @ model.basis.phi).T


def export_vtk(model: Model, out, points_flutter=(), *, phases: int = 16) -> list:
    """ParaView files: ``modes.vtu`` (every retained mode as a displacement field),
    per flutter point ``flutter_<k>.pvd`` with its mode over one period (phase series),
    and for an Euler model ``flow.vtu`` (grid, steady fields, flutter fluid
    perturbations: :func:`export_flow_vtk`). Returns the paths written."""
    from pathlib import Path

    from casflutter.io.vtk import write_phase_series, write_surface

    out = Path(out)
    points, quads, modes = surface_displacements(model)
    lift = lambda z: np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    fields = {f"mode_{j + 1}": lift(z) for j, z in enumerate(modes)}
    written = [write_surface(out / "modes.vtu", points, quads, fields)]
    span = float(np.ptp(points[:, 0]))
    for k, point in enumerate(points_flutter):
        m = model.basis.n_modes
        u = np.asarray(point.eigenvector[:m]) @ modes                      # complex (n,)
        u = u / np.max(np.abs(u))
        written.append(write_phase_series(out / f"flutter_{k + 1}", points, quads, lift(u),
                                          phases=phases, scale=0.1 * span))
    if hasattr(model.aero, "fv") and model.steady is not None:
        written.append(export_flow_vtk(model, out, points_flutter))
    return written


def flow_grid(model: Model):
    """The Euler model's grid as VTK cells: ``(points (n, 3), cells (c, 4) quads in 2D or
    (c, 8) hexahedra in 3D)`` in the solver's units (chords in 2D, root chords in 3D),
    row c of cells = fluid cell c of the state (CaseError for a model without a grid)."""
    grid = getattr(model.aero, "grid", None)
    if grid is None or not hasattr(model.aero, "fv"):
        raise CaseError(f"aero: flow fields need an Euler model (aero.model euler or "
                        f"euler3d), not {model.case.aero.model}")
    if hasattr(grid, "x") and not hasattr(grid, "nodes"):        # 2D O-grid, i periodic
        ni, nj = grid.ni, grid.nj
        points = np.column_stack([grid.x.ravel(order="F"), grid.y.ravel(order="F"),
                                  np.zeros(ni * nj)])
        i, j = np.meshgrid(np.arange(ni), np.arange(nj - 1), indexing="ij")
        i, j = i.ravel(order="F"), j.ravel(order="F")       # cell c = j ni + i
        ip = (i + 1) % ni
        node = lambda a, b: a + ni * b
        cells = np.column_stack([node(i, j), node(ip, j), node(ip, j + 1), node(i, j + 1)])
        return points, cells
    shape = grid.nodes.shape[:-1]                                # 3D block, cells F order
    points = grid.nodes.reshape(-1, 3, order="F")
    cell_shape = tuple(n - 1 for n in shape)
    i, j, k = (a.ravel(order="F") for a in np.meshgrid(*map(np.arange, cell_shape),
                                                           indexing="ij"))
    node = lambda a, b, c: a + shape[0] * (b + shape[1] * c)
    cells = np.column_stack([node(i, j, k), node(i + 1, j, k), node(i + 1, j + 1, k),
                             node(i, j + 1, k), node(i, j, k + 1), node(i + 1, j, k + 1),
                             node(i + 1, j + 1, k + 1), node(i, j + 1, k + 1)])
    # VTK wants the bottom face counter-clockwise seen from the top: a left-handed block
    # (negative volume) takes its faces the other way round
    flip = hexahedron_orientation(points, cells) < 0
    cells[flip] = cells[flip][:, [0, 3, 2, 1, 4, 7, 6, 5]]
    return points, cells


def hexahedron_orientation(points, cells) -> np.ndarray:
    """Sum over the 8 corners of the corner triple products of VTK hexahedra (c,): > 0
    for right-handed cells (a corner on a collapsed edge contributes 0)."""
    P = points[cells]                                            # (c, 8, 3)
    k = np.arange(4)
    out = np.zeros(len(cells))
    for base, sign in ((0, 1.0), (4, -1.0)):       # bottom corners, top corners
        c, nxt, prv = P[:, base + k], P[:, base + (k + 1) % 4], P[:, base + (k + 3) % 4]
        other = P[:, (base + 4) % 8 + k]
        out += sign * np.einsum("cki,cki->c", np.cross(nxt - c, prv - c), other - c)
    return out


def flow_fields(model: Model, points_flutter=()) -> dict:
    """Cell fields of the steady flow (nondimensional as the solver: rho_inf = a_inf = 1):
    ``rho``, ``velocity`` (c, 3), ``p``, ``Mach``, ``Cp`` = (p - p_inf)/(rho_inf |u_inf|^2/2);
    and per flutter point k the fluid perturbation w_f = (sigma I - A_ff)^-1 (B0 + sigma B1)
    x_if of its mode (sigma = i omega L/U, x_if scaled to a largest interface amplitude of
    1): ``flutter_<k>_rho_re``/``_im`` and ``flutter_<k>_p_re``/``_im``."""
    fv, steady = model.aero.fv, model.steady
    gamma = float(getattr(fv, "gamma", 1.4))
    mach = float(steady.mach)
    w = np.asarray(steady.w0, float).reshape(fv.n_cells, -1)
    dim = w.shape[1] - 2
    rho, mom, energy = w[:, 0], w[:, 1:1 + dim], w[:, -1]
    vel = mom / rho[:, None]
    kinetic = 0.5 * np.einsum("ci,ci->c", vel, vel)
    p = (gamma - 1.0) * (energy - rho * kinetic)
    inf = np.asarray(fv.freestream_primitives(mach, model.aero.alpha_deg), float)
    q_inf = 0.5 * inf[0] * float(np.sum(inf[1:1 + dim] ** 2))
    fields = {"rho": rho, "velocity": np.pad(vel, ((0, 0), (0, 3 - dim))), "p": p,
              "Mach": np.sqrt(2.0 * kinetic / (gamma * p / rho)),
              "Cp": (p - inf[-1]) / q_inf}
    if not points_flutter:
        return fields
    ops = model.system.operators
    m = model.basis.n_modes
    if getattr(ops, "fluid_mass", None) is not None:
        raise CaseError("flutter fluid perturbation: operators with a fluid mass matrix "
                        "are not supported")
    for k, point in enumerate(points_flutter):
        x_if = np.asarray(model.system.transfer @ (model.basis.phi @ point.eigenvector[:m]))
        x_if = x_if / np.abs(x_if).max()
        sigma = 1j * point.frequency * ops.ref_length / point.speed
        X = model.system.resolvent.solver.solve(sigma, np.column_stack(
            [ops.B0 @ x_if, ops.B1 @ x_if]))
        dw = -(X[:, 0] + sigma * X[:, 1]).reshape(fv.n_cells, -1)
        d_rho, d_mom, d_energy = dw[:, 0], dw[:, 1:1 + dim], dw[:, -1]
        d_p = (gamma - 1.0) * (d_energy - np.einsum("ci,ci->c", vel, d_mom)
                               + kinetic * d_rho)
        for name, value in (("rho", d_rho), ("p", d_p)):
            fields[f"flutter_{k + 1}_{name}_re"] = value.real
            fields[f"flutter_{k + 1}_{name}_im"] = value.imag
    return fields


def export_flow_vtk(model: Model, out, points_flutter=()) -> Path:
    """``flow.vtu``: the Euler grid (quads in 2D, hexahedra in 3D) with the steady cell
    fields and the flutter points' fluid perturbations (:func:`flow_fields`)."""
    from pathlib import Path

    from casflutter.io.vtk import write_cells

    points, cells = flow_grid(model)
    return write_cells(Path(out) / "flow.vtu", points, cells,
                       flow_fields(model, points_flutter))


def export_bdf(source, path, *, title: str | None = None):
    """Write the structure of a case, a Model or a structural model as a NASTRAN BDF.

    Beams are written as their equivalent frame (``structure.frame.beam_to_spec``: CBEAM,
    PBEAM with NSM offsets, CONM2, CELAS2, SPC1; COUPMASS 1), plates as CQUAD4/CTRIA3
    shells (``plate_to_spec``: PSHELL, MAT1/MAT8, CONM2, RBE2, CELAS2, SPC1), NASTRAN frame
    models as their spec. Reading the file back gives the same K and M (10 significant digits). Returns
    the path written."""
    from casflutter.io.nastran import write_bdf
    from casflutter.structure.frame import FrameModel, beam_to_spec, plate_to_spec

    if isinstance(source, Model):
        structural, name = source.structural, source.case.name
    elif isinstance(source, (Case, str)) or hasattr(source, "__fspath__"):
        case = source if isinstance(source, Case) else load_case(source)
        structural, name = build_structural(case.structure, _source(case)), case.name
    else:
        structural, name = source, type(source).__name__
    if isinstance(structural, BeamModel):
        spec = beam_to_spec(structural)
    elif isinstance(structural, FrameModel):
        spec = structural.spec
    elif isinstance(structural, PlateModel):
        spec = plate_to_spec(structural)
    else:
        raise CaseError(f"structure: BDF export is available for beam, plate and nastran "
                        f"structures, not {type(structural).__name__}")
    return write_bdf(spec, path, title=title or f"casflutter {name}")


def modal_data(model: Model):
    """The model's retained modes as modal data (``casflutter.io.modal.ModalData``):
    mass-normalised shapes (generalised mass 1) at the beam nodes on the elastic axis (x
    aft of the leading edge, y, z = 0; root included) or at every grid of a NASTRAN frame
    (basic), components T1..R3 (beam: T3 = heave, R1 = slope, R2 = nose-up twist)."""
    from casflutter.io.modal import ModalData
    from casflutter.structure.frame import FrameModel

    structural, basis = model.structural, model.basis
    m = basis.n_modes
    if isinstance(structural, BeamModel):
        y = structural.nodes
        points = np.column_stack([np.full(y.size, structural.x_elastic_axis), y,
                                  np.zeros(y.size)])
        shapes = np.zeros((m, y.size, 6))
        for col, quantity in ((2, "heave"), (3, "slope"), (4, "twist")):
            shapes[:, :, col] = np.asarray(structural.point_matrix(y, quantity)
                                           @ basis.phi).T
    elif isinstance(structural, FrameModel):
        points = structural.spec.xyz
        shapes = np.asarray(structural.P @ basis.phi).T.reshape(m, -1, 6)
    else:
        raise CaseError(f"structure: modal data export is available for beam and nastran "
                        f"structures, not {type(structural).__name__}")
    return ModalData(frequency_hz=basis.frequency_hz.copy(), generalised_mass=np.ones(m),
                     points=points, shapes=shapes, labels=tuple(basis.labels))
