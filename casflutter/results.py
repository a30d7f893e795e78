"""Result dataclasses: frozen, with ``summary()``, ``to_dict()`` and ``save()``.

They read like scipy's OptimizeResult: ``success``, ``message``, iteration and solve
counts, the physical quantities, a residual history. Solvers return them; only the CLI
prints.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

__all__ = ["Result", "EigenSolution", "Track", "Crossing", "FlutterPoint", "DivergencePoint",
           "to_jsonable", "format_number"]

#: units of the flight parameters (kept in step with casflutter.flight.FLIGHT_PARAMETER_UNITS;
#: results sit below flight in the layers, so the names are repeated, and a test checks them)
PARAMETER_UNITS = {"altitude": "km", "speed": "m/s", "density": "kg/m^3",
                   "dynamic_pressure": "Pa"}


def format_number(value, spec: str = ".6g") -> str:
    """``value`` formatted with ``spec``; "n/a" for anything non-finite, so that a NaN or
    an infinity is never printed as if it were a result."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return "n/a"
    return format(x, spec) if np.isfinite(x) else "n/a"


def _unit(parameter: str) -> str:
    return PARAMETER_UNITS.get(parameter, "")


def to_jsonable(value):
    """numpy/complex-aware conversion for json."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return {"re": value.real.tolist(), "im": value.imag.tolist()}
        return value.tolist()
    if isinstance(value, (complex, np.complexfloating)):
        return {"re": float(np.real(value)), "im": float(np.imag(value))}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Result):
        return value.to_dict()
    return value


def from_jsonable(value):
    """The inverse of :func:`to_jsonable` for complex data: a {"re", "im"} mapping becomes a
    complex number (an ndarray where the parts are lists); other mappings and lists are
    converted item by item."""
    if isinstance(value, dict):
        if set(value) == {"re", "im"}:
            re, im = value["re"], value["im"]
            if isinstance(re, list):
                return np.asarray(re, float) + 1j * np.asarray(im, float)
            return complex(re, im)
        return {k: from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    return value


class Result:
    """Mixin: generic to_dict / save for frozen dataclasses."""

    def to_dict(self) -> dict:
        return {f.name: to_jsonable(getattr(self, f.name)) for f in fields(self)
                if not f.name.startswith("_")}

    def save(self, path) -> Path:
        """Write ``path`` as JSON (parents created)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path


@dataclass(frozen=True)
class EigenSolution(Result):
    """One aeroelastic eigenvalue by Newton on the Schur residual.

    ``eigenvalue`` is lam in convective time (1/tau); ``eigenvalue_physical`` = lam U/L
    (1/s). ``eigenvector`` p_s = [eta; eta'] (2m,), normalised s^H p_s = 1.
    """

    success: bool
    message: str
    eigenvalue: complex
    eigenvector: np.ndarray
    time_scale: float
    iterations: int
    residual_history: tuple
    method: str
    factorizations: int = 0
    solves: int = 0
    series_ratio: float = float("nan")
    fluid_vector: np.ndarray | None = None
    _series: object = None      # the modal series of method "modal", for the next solve

    @property
    def eigenvalue_physical(self) -> complex:
        return self.eigenvalue / self.time_scale

    @property
    def frequency(self) -> float:
        """|Im lam| U/L (rad/s)."""
        return abs(self.eigenvalue_physical.imag)

    @property
    def damping_g(self) -> float:
        """V-g structural damping g = 2 Re / |Im|."""
        lam = self.eigenvalue
        return 2 * lam.real / abs(lam.imag) if lam.imag else float("nan")

    def summary(self) -> str:
        lam = self.eigenvalue_physical
        state = "converged" if self.success else "NOT converged"
        return (f"eigenvalue {lam.real:+.6e} {lam.imag:+.6e}i 1/s ({state}, "
                f"{self.iterations} iterations, residual {self.residual_history[-1]:.1e}, "
                f"method {self.method}, {self.factorizations} LU, {self.solves} solves)")


@dataclass(frozen=True)
class Crossing(Result):
    """An eigenvalue crossing the imaginary axis between two sweep points.

    ``kind`` is "onset" (the mode becomes unstable as the dynamic pressure rises),
    "offset" (it restabilises as the dynamic pressure rises: the upper end of a hump) or
    "divergence" (a real eigenvalue crosses zero: static divergence, ``frequency`` 0).
    ``unstable_side`` says on which side of ``value`` the mode is unstable: "above" or
    "below" (e.g. flutter at fixed Mach is "below" a flutter altitude). ``value`` in the
    unit of ``parameter``; ``frequency`` rad/s. ``mode`` is the 1-based structural mode
    (for divergence, the mode with the largest amplitude in the static shape).
    """

    mode: int
    parameter: str
    value: float
    frequency: float
    kind: str
    unstable_side: str = ""

    def describe(self) -> str:
        unit = _unit(self.parameter)
        what = {"onset": "flutter onset", "offset": "flutter offset (restabilises)",
                "divergence": "static divergence"}.get(self.kind, self.kind)
        text = (f"mode {self.mode}: {what} at {self.parameter} = "
                f"{format_number(self.value)} {unit}".rstrip())
        if self.kind != "divergence":
            text += f", frequency {format_number(self.frequency, '.5g')} rad/s"
        if self.unstable_side:
            text += f" (unstable {self.unstable_side})"
        return text

    def on_unstable_side(self, fraction: float) -> float:
        """The parameter value ``fraction`` (relative) beyond ``value`` on the unstable side."""
        sign = -1.0 if self.unstable_side == "below" else 1.0
        return self.value * (1.0 + sign * fraction)


@dataclass(frozen=True)
class Track(Result):
    """Aeroelastic eigenvalues of tracked modes along a flight-parameter sweep.

    values : (k,) sweep values; eigenvalues : (k, n) physical lam (1/s), complex;
    converged : (k, n) bool; modes : (n,) 1-based structural mode numbers; residuals :
    (k, n) final Newton residual; series_only : (k, n) bool, points of a "series" track
    that were not checked by the exact residual (None for other methods); divergence :
    the static divergence crossings; start : how the continuation started; notes :
    what the user should know (unmatched Mach, a mode unstable over the whole sweep).
    """

    success: bool
    message: str
    parameter: str
    values: np.ndarray
    eigenvalues: np.ndarray
    converged: np.ndarray
    modes: tuple
    crossings: tuple
    iterations: int
    factorizations: int
    solves: int
    divergence: tuple = ()
    residuals: np.ndarray | None = None
    start: str = ""
    notes: tuple = ()
    series_only: np.ndarray | None = None
    _eigenvectors: tuple = ()
    _divergence_shapes: tuple = ()   # modal static shape of each divergence crossing

    @property
    def frequency(self) -> np.ndarray:
        return np.abs(self.eigenvalues.imag)

    @property
    def damping_g(self) -> np.ndarray:
        lam = self.eigenvalues
        with np.errstate(divide="ignore", invalid="ignore"):
            return 2 * lam.real / np.abs(lam.imag)

    @property
    def completed(self) -> int:
        """Number of sweep points (in sweep order) where every tracked mode converged."""
        ok = np.all(self.converged, axis=1)
        return int(np.argmin(ok)) if not np.all(ok) else len(ok)

    def summary(self, crossings: bool = True) -> str:
        """The sweep, how it started, notes and (with ``crossings``) every crossing."""
        unit = _unit(self.parameter)
        state = "all points converged" if self.success else f"FAILED: {self.message}"
        lines = [f"tracked modes {list(self.modes)} over {self.parameter} "
                 f"{self.values[0]:g} .. {self.values[-1]:g} {unit} ({len(self.values)} "
                 f"points; {state})"]
        if self.start:
            lines.append(f"  {self.start}")
        if self.series_only is not None:
            only = np.any(self.series_only, axis=1)
            lines.append(f"  modal-series track: {int(only.sum())} of {len(only)} points rest "
                         f"on the series alone; the exact residual was checked at the ends "
                         f"and next to every crossing")
        lines += [f"  note: {n}" for n in self.notes]
        if not crossings:
            return "\n".join(lines)
        for c in sorted(self.crossings + self.divergence, key=lambda c: c.value):
            lines.append("  " + c.describe())
        if not self.crossings and not self.divergence:
            where = "in the sweep" if self.success else "in the converged part of the sweep"
            lines.append(f"  no change of sign of the damping and no divergence {where}")
        return "\n".join(lines)

    def write_hdf5(self, path):
        """The track as HDF5 (h5py, extra ``casflutter[hdf5]``): arrays as datasets,
        crossings as JSON (``casflutter.io.hdf5``). Returns the path."""
        from casflutter.io.hdf5 import write_result

        return write_result(path, self)

    def write_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            unit = _unit(self.parameter).replace("/", "_per_").replace("^3", "3")
            head = [f"{self.parameter}_{unit}" if unit else self.parameter]
            for m in self.modes:
                head += [f"re_{m}_per_s", f"im_{m}_rad_per_s", f"g_{m}", f"converged_{m}"]
            writer.writerow(head)
            g = self.damping_g
            for i, v in enumerate(self.values):
                row = [v]
                for j in range(len(self.modes)):
                    lam = self.eigenvalues[i, j]
                    row += [lam.real, lam.imag, g[i, j], bool(self.converged[i, j])]
                writer.writerow(row)
        return path


@dataclass(frozen=True)
class FlutterPoint(Result):
    """A Hopf point: eigenvalue i omega on the imaginary axis at flight parameter mu*.

    ``value`` is mu* in the parameter's unit (altitude km, speed m/s, density kg/m^3,
    dynamic pressure Pa); ``frequency`` omega* (rad/s). ``sensitivities`` maps each
    structural parameter name to (d mu*/d theta, d omega*/d theta).
    """

    success: bool
    message: str
    parameter: str
    value: float
    frequency: float
    mode: int
    eigenvector: np.ndarray
    iterations: int
    residual_history: tuple
    sensitivities: dict
    speed: float
    density: float
    method: str = "hopf"
    kind: str = "onset"
    unstable_side: str = ""
    nondimensional: dict = field(default_factory=dict)

    def summary(self) -> str:
        unit = _unit(self.parameter)
        if not self.success:
            return (f"flutter solve for mode {self.mode} ({self.kind}) NOT converged: "
                    f"{self.message}")
        side = f", unstable {self.unstable_side}" if self.unstable_side else ""
        lines = [f"flutter {self.kind} (converged{side}): {self.parameter} = "
                 f"{format_number(self.value)} {unit}, mode {self.mode}"]
        lines += _condition_lines(self, [("frequency", self.frequency, "rad/s"),
                                         ("frequency", self.frequency / (2 * np.pi), "Hz")])
        lines += _sensitivity_table(self.sensitivities, unit, "d omega/d theta [rad/s]")
        return "\n".join(lines)


def _condition_lines(point, first: list) -> list[str]:
    """Rows of ``first`` (name, value, unit), then speed, density and dynamic pressure
    except the point's own parameter (printed in its headline), then its nondimensional
    values (typical sections)."""
    q = 0.5 * point.density * point.speed ** 2
    rows = first + [(name, value, u) for name, value, u in
                    (("speed", point.speed, "m/s"), ("density", point.density, "kg/m^3"),
                     ("dynamic_pressure", q, "Pa")) if name != point.parameter]
    lines = [f"  {name:<18s} {format_number(value, '.6g'):>12s} {u}" for name, value, u in rows]
    return lines + [f"  {name:<28s} {format_number(value, '.5g'):>10s}"
                    for name, value in point.nondimensional.items()]


def _sensitivity_table(sensitivities: dict, unit: str, second: str | None) -> list[str]:
    """Rows 'name  d value/d theta  [d omega/d theta]' (per unit of each parameter)."""
    if not sensitivities:
        return []
    head = f"d value/d theta [{unit}]" if unit else "d value/d theta"
    lines = [f"  {'structural parameter':>22s} {head:>24s}"
             + (f" {second:>24s}" if second else "")]
    for name, values in sensitivities.items():
        values = values if isinstance(values, tuple) else (values,)
        lines.append(f"  {name:>22s} " + " ".join(f"{format_number(v, '.6e'):>24s}"
                                                  for v in values[: 2 if second else 1]))
    return lines


@dataclass(frozen=True)
class DivergencePoint(Result):
    """Static divergence: S(0) singular, a real aeroelastic eigenvalue at zero.

    ``value`` is the flight-parameter value (its unit), ``dynamic_pressure`` q_D [Pa];
    ``shape`` (m,) the modal amplitudes of the static divergence shape (s^T eta = 1);
    ``sensitivities`` maps each structural parameter to d value/d theta.
    """

    success: bool
    message: str
    parameter: str
    value: float
    dynamic_pressure: float
    speed: float
    density: float
    mode: int
    shape: np.ndarray
    iterations: int
    residual_history: tuple
    sensitivities: dict
    unstable_side: str = ""
    nondimensional: dict = field(default_factory=dict)

    def summary(self) -> str:
        unit = _unit(self.parameter)
        if not self.success:
            return f"divergence solve NOT converged: {self.message}"
        side = f", unstable {self.unstable_side}" if self.unstable_side else ""
        lines = [f"static divergence (converged{side}): {self.parameter} = "
                 f"{format_number(self.value)} {unit}, dominant mode {self.mode}"]
        lines += _condition_lines(self, [])
        lines += _sensitivity_table(self.sensitivities, unit, None)
        return "\n".join(lines)
