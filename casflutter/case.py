"""YAML case schema -> typed frozen objects. All input validation lives here.

Every setting is a field of a frozen dataclass, declared with :func:`declare` (kind,
default or required, bounds, units, one-line description, and whether it is a named
structural PARAMETER that can be uncertain) -- the idea of OpenMDAO's
``OptionsDictionary.declare``, carried by ``dataclasses.field(metadata=...)``. One generic
reader (:func:`_read_fields`) turns a mapping into those fields; cross-field rules live in
each spec's ``_check``. Every problem raises ONE :class:`~casflutter.errors.CaseError`
whose message is a single line ``"<file>: <key.path>: <problem>"``.

Layering: this module imports only ``casflutter.errors`` and ``casflutter.flight``.

YAML is read with YAML 1.2 number and boolean rules (``9.77e6`` is a float, ``no`` is a
string, ``1:20`` is a string, not 80), duplicate keys are an error, and files that are not
regular, larger than 1 MB or nested deeper than 32 levels are refused before parsing.

Why not pydantic v2 (measured on a prototype of the beam/store/spring sections): it would
replace the ~250-line field system, but key paths of cross-field errors, "did you mean"
hints, units/PARAMETER metadata and one-line messages all need our own code on top, and it
adds ~230 ms to the import; the hand-written schema stays.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import stat
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
import yaml

from casflutter.errors import CaseError
from casflutter.flight import ALTITUDE_RANGE_KM, FLIGHT_PARAMETERS, FlightCondition

__all__ = [
    "load_case",
    "read_case_mapping",
    "parse_case",
    "describe_schema",
    "schema_markdown",
    "schema_sections",
    "airfoil_problem",
    "Case",
    "BeamSpec",
    "StoreSpec",
    "SpringSpec",
    "TypicalSectionSpec",
    "WingboxSpec",
    "DistributedMassSpec",
    "LumpedMassSpec",
    "NastranSpec",
    "ModalSpec",
    "MODAL_ROUTE_LIMIT",
    "NASTRAN_PARAMETER_FIELDS",
    "parse_nastran_parameter",
    "PlateSpec",
    "SectionSpec",
    "StripSpec",
    "Euler3DSpec",
    "EulerSpec",
    "DlmSpec",
    "FlightSpec",
    "SweepSpec",
    "UncertainSpec",
    "AnalysesSpec",
    "TrackSpec",
    "FlutterSpec",
    "EigenSpec",
    "UQSpec",
    "OutputSpec",
    "STRUCTURE_MODELS",
    "AERO_MODELS",
    "DISTRIBUTIONS",
]

# ---------------------------------------------------------------------------------------
# The field system
# ---------------------------------------------------------------------------------------


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()

_KINDS = ("float", "int", "bool", "str", "choice", "path", "int_list")


@dataclasses.dataclass(frozen=True)
class Decl:
    """Declaration of one case field (carried in ``dataclasses.field(metadata=...)``)."""

    kind: str
    default: Any = REQUIRED
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple | None = None
    units: str = ""
    desc: str = ""
    parameter: bool = False

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def bounds_text(self) -> str:
        parts = []
        if self.gt is not None:
            parts.append(f"> {self.gt:g}")
        if self.ge is not None:
            parts.append(f">= {self.ge:g}")
        if self.lt is not None:
            parts.append(f"< {self.lt:g}")
        if self.le is not None:
            parts.append(f"<= {self.le:g}")
        if self.choices:
            parts.append(" | ".join(str(c) for c in self.choices))
        return ", ".join(parts)


def declare(kind, *, default=REQUIRED, gt=None, ge=None, lt=None, le=None, choices=None,
            units="", desc="", parameter=False):
    """A dataclass field carrying a :class:`Decl`.

    ``default=REQUIRED`` makes the key required in YAML (the dataclass field then has no
    default; all specs are ``kw_only``). ``default=None`` makes the key optional and
    nullable.
    """
    if kind not in _KINDS:
        raise ValueError(f"unknown field kind {kind!r}")
    decl = Decl(kind, default, gt, ge, lt, le, tuple(choices) if choices else None,
                units, desc, parameter)
    if default is REQUIRED:
        return dataclasses.field(metadata={"decl": decl})
    return dataclasses.field(default=default, metadata={"decl": decl})


def nested(desc="", *, required=False):
    """A dataclass field that is read by a spec's own ``_read_nested`` hook."""
    return dataclasses.field(default=None, metadata={"nested": True, "desc": desc,
                                                      "required": required})


def _decls(cls) -> dict[str, Decl]:
    return {f.name: f.metadata["decl"] for f in dataclasses.fields(cls) if "decl" in f.metadata}


def _keys(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls)
                 if "decl" in f.metadata or "nested" in f.metadata)


class _Ctx:
    """Where we are: the file name shown in messages and the folder for relative paths."""

    def __init__(self, source: str, base_dir: Path | None):
        self.source = source
        self.base_dir = base_dir

    def fail(self, path: str, problem: str):
        msg = f"{self.source}: {path}: {problem}" if path else f"{self.source}: {problem}"
        raise CaseError(" ".join(msg.splitlines()))


_PLAIN_KEY = re.compile(r"[\w.+\-<>\[\]]+")


def _join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    if not _PLAIN_KEY.fullmatch(str(key)):  # blank or odd keys stay visible: a['  ']
        return f"{path}[{str(key)!r}]"
    return f"{path}.{key}" if path else str(key)


def _show(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"bool {str(value).lower()}"
    if isinstance(value, str):
        return f"str {value!r}"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return repr(value)


def _suggest(word: str, candidates) -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1, cutoff=0.6)
    if close:
        return f"; did you mean {close[0]!r}?"
    names = [str(c) for c in candidates]
    if len(names) > 16:  # e.g. a plate's parameters: keep the message one readable line
        return "; expected one of: " + ", ".join(names[:12]) + f", ... ({len(names) - 12} more)"
    return "; expected one of: " + ", ".join(names)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def _check_value(decl: Decl, value, path: str, ctx: _Ctx):
    """Type and bound check of one value; returns the converted value."""
    if value is None:
        if decl.required:
            ctx.fail(path, "is required (got null)")
        return decl.default
    kind = decl.kind
    if kind == "float":
        if not _is_number(value):
            ctx.fail(path, f"must be a number, got {_show(value)}")
        try:
            value = float(value)
        except OverflowError:  # an integer literal beyond the float range
            value = math.inf
        if not math.isfinite(value):
            ctx.fail(path, f"must be finite, got {value}")
    elif kind == "int":
        if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
            ctx.fail(path, f"must be an integer, got {_show(value)}")
        value = int(value)
    elif kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            ctx.fail(path, f"must be true or false, got {_show(value)}")
        return bool(value)
    elif kind in ("str", "path"):
        if not isinstance(value, str):
            ctx.fail(path, f"must be a string, got {_show(value)}")
        if not value.strip():
            ctx.fail(path, "must be a non-empty string")
        if kind == "path":
            p = Path(value).expanduser()
            if not p.is_absolute() and ctx.base_dir is not None:
                p = ctx.base_dir / p
            return p
    elif kind == "choice":
        if isinstance(value, int) and not isinstance(value, bool):
            value = str(value)  # e.g. route: 1
        if not isinstance(value, str):
            ctx.fail(path, f"must be one of {', '.join(map(str, decl.choices))}, got "
                           f"{_show(value)}")
        if value not in decl.choices:
            ctx.fail(path, f"unknown value {value!r}{_suggest(value, decl.choices)}")
        return value
    elif kind == "int_list":
        if not isinstance(value, (list, tuple)):
            ctx.fail(path, f"must be a list of integers, got {_show(value)}")
        inner = dataclasses.replace(decl, kind="int", default=REQUIRED)
        if not value:
            ctx.fail(path, "must not be empty (use null for all)")
        value = tuple(_check_value(inner, v, _join(path, i), ctx) for i, v in enumerate(value))
        if len(set(value)) != len(value):
            ctx.fail(path, f"has repeated entries {list(value)}")
        return value
    if kind in ("float", "int"):
        _check_bounds(decl, value, path, ctx)
    return value


def _check_bounds(decl: Decl, value, path, ctx, what=""):
    for op, bound, ok in (
        (">", decl.gt, lambda v, b: v > b),
        (">=", decl.ge, lambda v, b: v >= b),
        ("<", decl.lt, lambda v, b: v < b),
        ("<=", decl.le, lambda v, b: v <= b),
    ):
        if bound is not None and not ok(value, bound):
            ctx.fail(path, f"must be {op} {bound:g}{what}, got {value!r}")


def _require_mapping(value, path, ctx, allow_none=False):
    if value is None and allow_none:
        return {}
    if not isinstance(value, Mapping):
        ctx.fail(path, f"must be a mapping, got {_show(value)}")
    for k in value:
        if not isinstance(k, str):
            ctx.fail(_join(path, str(k)), f"keys must be strings, got {_show(k)}")
    return value


def _check_unknown(mapping, allowed, path, ctx, others: Mapping[str, tuple] | None = None):
    for key in mapping:
        if key in allowed:
            continue
        hint = ""
        for other, keys in (others or {}).items():
            if key in keys:
                hint = f" (it belongs to model {other!r})"
                break
        if hint:
            ctx.fail(_join(path, key), f"unknown key{hint}")
        ctx.fail(_join(path, key), f"unknown key{_suggest(key, sorted(allowed))}")


def _read_fields(cls, mapping, path, ctx, *, skip=(), others=None) -> dict:
    """Read and check every declared field of ``cls`` from ``mapping``."""
    mapping = _require_mapping(mapping, path, ctx, allow_none=True)
    _check_unknown(mapping, set(_keys(cls)) | set(skip), path, ctx, others)
    out = {}
    for name, decl in _decls(cls).items():
        value = mapping.get(name)
        if value is not None or decl.required:
            if name not in mapping:
                ctx.fail(_join(path, name), "is required")
            out[name] = _check_value(decl, value, _join(path, name), ctx)
        elif decl.kind == "path" and decl.default is not None:
            out[name] = _check_value(decl, decl.default, _join(path, name), ctx)
        else:
            out[name] = decl.default
    return out


class _Spec:
    """Mixin: documentation of the declared fields."""

    @classmethod
    def fields_doc(cls) -> list[tuple[str, str, str, str, str]]:
        """``(key, kind, default/required, bounds, units -- description)`` per field."""
        rows = []
        for f in dataclasses.fields(cls):
            if "decl" in f.metadata:
                d = f.metadata["decl"]
                default = "required" if d.required else f"default {d.default!r}"
                desc = d.desc + ("  [PARAMETER]" if d.parameter else "")
                rows.append((f.name, d.kind, default, d.bounds_text(), f"{d.units} -- {desc}"))
            elif "nested" in f.metadata:
                req = "required" if f.metadata.get("required") else "optional"
                rows.append((f.name, "section", req, "", f.metadata["desc"]))
        return rows


_spec = dataclasses.dataclass(frozen=True, kw_only=True)

# ---------------------------------------------------------------------------------------
# Structure
# ---------------------------------------------------------------------------------------

STRUCTURE_MODELS = ("beam", "typical_section", "wingbox", "plate", "nastran", "modal")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_WITH_PARAMETERS = "<with_parameters>"


class _ParametricSpec(_Spec):
    """Named PARAMETER fields: ``parameters()`` and validated ``with_parameters()``."""

    def _own_parameters(self, prefix="") -> dict[str, float]:
        return {prefix + n: float(getattr(self, n)) for n, d in _decls(type(self)).items()
                if d.parameter}

    def _replace_own(self, values: Mapping[str, float], path: str, ctx: _Ctx):
        decls = _decls(type(self))
        changes = {}
        for name, value in values.items():
            changes[name] = _check_value(decls[name], value, _join(path, name), ctx)
        return dataclasses.replace(self, **changes)


def _unknown_parameters(values, known, ctx, path="structure"):
    for name in values:
        if name not in known:
            ctx.fail(_join(path, name), f"unknown parameter{_suggest(name, sorted(known))}")


@_spec
class StoreSpec(_ParametricSpec):
    """A lumped store (mass with offsets and rotary inertia) on the beam."""

    mass: float = declare("float", ge=0, le=1e5, units="kg", desc="store mass", parameter=True)
    x: float = declare("float", ge=-100, le=100, units="m",
                       desc="chordwise CG position aft of the leading edge, within one chord "
                            "of the section: [-chord, 2 chord]", parameter=True)
    z: float = declare("float", default=0.0, ge=-100, le=100, units="m",
                       desc="CG height above the chord line, |z| <= chord", parameter=True)
    pitch_inertia: float = declare("float", default=0.0, ge=0, le=1e5, units="kg m^2",
                                   desc="pitch inertia about the store CG", parameter=True)
    roll_inertia: float = declare("float", default=0.0, ge=0, le=1e5, units="kg m^2",
                                  desc="roll inertia about the store CG", parameter=True)
    y: float | None = declare("float", default=None, gt=0, le=1000, units="m",
                              desc="spanwise station, in (0, semispan]; null = tip")


@_spec
class SpringSpec(_ParametricSpec):
    """A grounded spring on one beam DOF at a spanwise station."""

    name: str = declare("str", desc="spring name (the key in `springs`)")
    y: float = declare("float", ge=0, le=1000, units="m",
                       desc="spanwise station, in [0, semispan]")
    dof: str = declare("choice", choices=("heave", "slope", "twist"), desc="restrained DOF")
    stiffness: float = declare("float", ge=0, le=1e10, units="N/m or N m/rad",
                               desc="spring stiffness", parameter=True)


@_spec
class BeamSpec(_ParametricSpec):
    """Clamped Euler-Bernoulli bending-torsion beam (root y=0, tip y=semispan)."""

    model: ClassVar[str] = "beam"

    semispan: float = declare("float", ge=0.01, le=1000, units="m", desc="beam length")
    chord: float = declare("float", ge=0.01, le=100, units="m", desc="chord")
    elastic_axis: float = declare("float", gt=0, lt=1, units="chord fraction",
                                  desc="elastic axis aft of the leading edge")
    centre_of_gravity: float = declare("float", gt=0, lt=1, units="chord fraction",
                                       desc="section CG aft of the leading edge", parameter=True)
    mass_per_length: float = declare("float", ge=1e-3, le=1e5, units="kg/m",
                                     desc="mass per unit span", parameter=True)
    I_alpha: float = declare("float", ge=1e-6, le=1e5, units="kg m",
                             desc="pitch inertia per unit span about the elastic axis",
                             parameter=True)
    EI: float = declare("float", ge=1.0, le=1e12, units="N m^2", desc="bending stiffness",
                        parameter=True)
    GJ: float = declare("float", ge=1.0, le=1e12, units="N m^2", desc="torsional stiffness",
                        parameter=True)
    density_factor: float = declare("float", default=1.0, ge=0.01, le=100, units="-",
                                    desc="scales mass_per_length and I_alpha", parameter=True)
    E_factor: float = declare("float", default=1.0, ge=0.01, le=100, units="-",
                              desc="scales EI", parameter=True)
    G_factor: float = declare("float", default=1.0, ge=0.01, le=100, units="-",
                              desc="scales GJ", parameter=True)
    elements: int = declare("int", default=20, ge=1, le=500, desc="number of finite elements")
    modes: int = declare("int", default=6, ge=1, le=100,
                         desc="retained normal modes, <= the free DOFs (3 x elements)")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")
    store: StoreSpec | None = nested("optional lumped store")
    springs: tuple[SpringSpec, ...] = dataclasses.field(
        default=(), metadata={"nested": True, "desc": "optional mapping name -> spring"})

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        store = mapping.get("store")
        if store is not None:
            sv = _read_fields(StoreSpec, store, _join(path, "store"), ctx)
            if sv["y"] is None:
                sv["y"] = values["semispan"]
            values["store"] = StoreSpec(**sv)
        else:
            values["store"] = None
        springs = _require_mapping(mapping.get("springs"), _join(path, "springs"), ctx,
                                   allow_none=True)
        out = []
        for name, sp in springs.items():
            spath = _join(_join(path, "springs"), name)
            if not _NAME_RE.match(name):
                ctx.fail(spath, "spring names must be identifiers (letters, digits, _)")
            if isinstance(sp, Mapping) and "name" in sp:
                ctx.fail(_join(spath, "name"), "unknown key (the name is the mapping key)")
            sv = _read_fields(SpringSpec, {**_require_mapping(sp, spath, ctx), "name": name},
                              spath, ctx)
            out.append(SpringSpec(**sv))
        values["springs"] = tuple(out)

    def _check(self, path, ctx):
        # the root node is clamped: 3 free DOFs (heave, slope, twist) per element node
        if self.modes > 3 * self.elements:
            ctx.fail(_join(path, "modes"), f"must be <= the beam's free DOFs (3 x elements = "
                                           f"{3 * self.elements}), got {self.modes}")
        # radius of gyration about the CG must be real: I_cg = I_alpha - m d^2 >= 0
        d = (self.centre_of_gravity - self.elastic_axis) * self.chord
        i_cg = self.I_alpha - self.mass_per_length * d * d
        if i_cg < -1e-12 * self.I_alpha:
            ctx.fail(_join(path, "I_alpha"),
                     f"non-physical: must be >= mass_per_length*(CG-EA offset)^2 = "
                     f"{self.mass_per_length * d * d:.6g}, got {self.I_alpha!r}")
        if self.store is not None:
            y = self.store.y
            if not (0 < y <= self.semispan):
                ctx.fail(_join(path, "store.y"),
                         f"must be within (0, semispan={self.semispan:g}], got {y!r}")
            # a store hangs on a pylon: allowed up to one chord ahead of the leading edge
            # or behind the trailing edge, not further (100 m ahead is a typo, not a store)
            x, c = self.store.x, self.chord
            if not (-c <= x <= 2 * c):
                ctx.fail(_join(path, "store.x"), f"must be within [-chord, 2 chord] = "
                                                 f"[{-c:g}, {2 * c:g}], got {x!r}")
            if abs(self.store.z) > c:
                ctx.fail(_join(path, "store.z"), f"must be within [-chord, chord] = "
                                                 f"[{-c:g}, {c:g}], got {self.store.z!r}")
        for sp in self.springs:
            if not (0 <= sp.y <= self.semispan):
                ctx.fail(_join(path, f"springs.{sp.name}.y"),
                         f"must be within [0, semispan={self.semispan:g}], got {sp.y!r}")

    def parameters(self) -> dict[str, float]:
        """All named PARAMETERs: name -> nominal value (floats)."""
        out = self._own_parameters()
        if self.store is not None:
            out.update(self.store._own_parameters("store."))
        for sp in self.springs:
            out.update(sp._own_parameters(f"springs.{sp.name}."))
        return out

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> BeamSpec:
        """A new spec with the named PARAMETER values replaced.

        Raises CaseError (``"<source>: structure.<name>: <problem>"``) for unknown names
        or non-physical values.
        """
        ctx, _path = _Ctx(source, None), "structure"
        _unknown_parameters(values, self.parameters(), ctx, _path)
        own, store, springs = {}, {}, {}
        for name, v in values.items():
            if name.startswith("store."):
                store[name[6:]] = v
            elif name.startswith("springs."):
                _, sname, field = name.split(".")
                springs.setdefault(sname, {})[field] = v
            else:
                own[name] = v
        new = self._replace_own(own, _path, ctx)
        if store:
            new = dataclasses.replace(
                new, store=self.store._replace_own(store, _join(_path, "store"), ctx))
        if springs:
            new = dataclasses.replace(new, springs=tuple(
                sp._replace_own(springs[sp.name], _join(_path, f"springs.{sp.name}"), ctx)
                if sp.name in springs else sp for sp in self.springs))
        new._check(_path, ctx)
        return new


@_spec
class TypicalSectionSpec(_ParametricSpec):
    """Pitch-plunge typical section (Hodges & Pierce notation)."""

    model: ClassVar[str] = "typical_section"

    semichord: float = declare("float", ge=0.005, le=50, units="m", desc="semichord b")
    a: float = declare("float", ge=-3, le=3, units="semichords",
                       desc="elastic axis aft of midchord")
    x_alpha: float = declare("float", ge=-10, le=10, units="semichords", desc="CG aft of the elastic axis "
                             "(or give e = CG aft of midchord; x_alpha = e - a)", parameter=True)
    r2: float = declare("float", gt=0, le=100, units="-",
                        desc="r_alpha^2 about the elastic axis", parameter=True)
    sigma: float = declare("float", ge=1e-3, le=100, units="-", desc="omega_h / omega_alpha",
                           parameter=True)
    mu: float = declare("float", ge=0.1, le=1e5, units="-",
                        desc="mass ratio m / (pi rho_ref b^2)", parameter=True)
    omega_alpha: float = declare("float", ge=0.01, le=1e5, units="rad/s",
                                 desc="uncoupled pitch frequency", parameter=True)
    reference_density: float = declare("float", default=1.225, ge=1e-4, le=10, units="kg/m^3",
                                       desc="density that turns mu into a mass")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")

    #: number of structural DOFs (= retained modes)
    modes: ClassVar[int] = 2

    @property
    def e(self) -> float:
        """CG aft of midchord [semichords] = x_alpha + a."""
        return self.x_alpha + self.a

    @property
    def mass_per_length(self) -> float:
        """m = mu pi rho_ref b^2 [kg/m]."""
        return self.mu * math.pi * self.reference_density * self.semichord**2

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        pass

    @classmethod
    def _prepare(cls, mapping, path, ctx):
        """Turn ``e`` into ``x_alpha`` (exactly one of them)."""
        has_x, has_e = "x_alpha" in mapping, "e" in mapping
        if has_x and has_e:
            ctx.fail(_join(path, "e"), "give exactly one of x_alpha / e, not both")
        if not has_x and not has_e:
            ctx.fail(_join(path, "x_alpha"), "is required (or give e)")
        if has_e:
            e = _check_value(Decl("float", ge=-10, le=10), mapping["e"], _join(path, "e"), ctx)
            a = _check_value(_decls(cls)["a"], mapping.get("a"), _join(path, "a"), ctx)
            mapping = {k: v for k, v in mapping.items() if k != "e"}
            mapping["x_alpha"] = e - a
        return mapping

    def _check(self, path, ctx):
        if self.r2 < self.x_alpha**2 - 1e-12:
            ctx.fail(_join(path, "r2"), f"non-physical: must be >= x_alpha^2 = "
                                        f"{self.x_alpha**2:.6g}, got {self.r2!r}")

    def parameters(self) -> dict[str, float]:
        """All named PARAMETERs: name -> nominal value (floats)."""
        return self._own_parameters()

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> TypicalSectionSpec:
        """A new spec with the named PARAMETER values replaced.

        Raises CaseError (``"<source>: structure.<name>: <problem>"``) for unknown names
        or non-physical values.
        """
        ctx, _path = _Ctx(source, None), "structure"
        _unknown_parameters(values, self.parameters(), ctx, _path)
        new = self._replace_own(dict(values), _path, ctx)
        new._check(_path, ctx)
        return new


# -- wing box (casflutter.structure.wingbox) ---------------------------------------------


@_spec
class DistributedMassSpec(_ParametricSpec):
    """A distributed non-structural mass on the wing box (fuel, systems)."""

    name: str = declare("str", desc="mass name (the key in `distributed`)")
    inboard: float = declare("float", ge=0, le=1e5, units="kg/m",
                             desc="mass per unit span (y) at the inboard end")
    outboard: float = declare("float", ge=0, le=1e5, units="kg/m",
                              desc="mass per unit span (y) at the outboard end; linear between")
    start: float = declare("float", default=0.0, ge=0, lt=1, units="span fraction",
                           desc="inboard end")
    end: float = declare("float", default=1.0, gt=0, le=1, units="span fraction",
                         desc="outboard end, > start")
    x: float = declare("float", gt=0, lt=1, units="chord fraction",
                       desc="CG aft of the local leading edge")
    gyration: float = declare("float", default=0.0, ge=0, le=1, units="chord fraction",
                              desc="radius of gyration about its CG (pitch)")
    factor: float = declare("float", default=1.0, ge=0, le=100, units="-",
                            desc="scales the mass (e.g. fuel state)", parameter=True)


@_spec
class LumpedMassSpec(_ParametricSpec):
    """A point mass rigidly attached to the wing-box axis (an engine on its pylon)."""

    name: str = declare("str", desc="mass name (the key in `masses`)")
    mass: float = declare("float", ge=0, le=1e6, units="kg", desc="mass", parameter=True)
    y: float = declare("float", gt=0, le=1000, units="m",
                       desc="span station of the attachment on the elastic axis, in (0, semispan]")
    x: float = declare("float", default=0.0, ge=-200, le=200, units="m",
                       desc="CG streamwise aft of the elastic axis (negative: forward), "
                            "|x| <= 2 local chords", parameter=True)
    z: float = declare("float", default=0.0, ge=-100, le=100, units="m",
                       desc="CG above the axis (negative: below), |z| <= local chord",
                       parameter=True)
    pitch_inertia: float = declare("float", default=0.0, ge=0, le=1e7, units="kg m^2",
                                   desc="about its CG, axis parallel to the elastic axis",
                                   parameter=True)
    roll_inertia: float = declare("float", default=0.0, ge=0, le=1e7, units="kg m^2",
                                  desc="about its CG, axis in the wing plane normal to the "
                                       "elastic axis", parameter=True)
    yaw_inertia: float = declare("float", default=0.0, ge=0, le=1e7, units="kg m^2",
                                 desc="about its CG, vertical axis", parameter=True)


@_spec
class WingboxSpec(_ParametricSpec):
    """Swept, tapered wing-box beam (flap, in-plane bending, torsion) from a thin-walled
    single-cell box; material rho, E, G are named parameters."""

    model: ClassVar[str] = "wingbox"

    semispan: float = declare("float", ge=0.1, le=200, units="m",
                              desc="span y of the half wing (normal to the stream)")
    root_chord: float = declare("float", ge=0.01, le=100, units="m",
                                desc="streamwise root chord (also the DLM planform)")
    taper: float = declare("float", default=1.0, gt=0, le=1, units="-",
                           desc="tip chord / root chord")
    sweep_deg: float = declare("float", default=0.0, ge=-60, le=60, units="deg",
                               desc="quarter-chord sweep")
    elastic_axis: float = declare("float", gt=0, lt=1, units="chord fraction",
                                  desc="elastic axis (straight) aft of the leading edge, "
                                       "within the box")
    front_spar: float = declare("float", gt=0, lt=1, units="chord fraction",
                                desc="front spar")
    rear_spar: float = declare("float", gt=0, lt=1, units="chord fraction",
                               desc="rear spar, > front_spar")
    front_height: float = declare("float", gt=0, le=0.5, units="chord fraction",
                                  desc="front spar height (section thickness there)")
    rear_height: float = declare("float", gt=0, le=0.5, units="chord fraction",
                                 desc="rear spar height (section thickness there)")
    skin_thickness: float = declare("float", gt=0, le=0.5, units="m",
                                    desc="upper and lower skin thickness at the root")
    spar_thickness: float = declare("float", gt=0, le=0.5, units="m",
                                    desc="spar web thickness at the root")
    wall_taper: float = declare("float", default=1.0, gt=0, le=10, units="-",
                                desc="tip / root wall thickness (linear in y)")
    stringers: float = declare("float", default=0.0, ge=0, le=5, units="-",
                               desc="smeared skin-stringer area per unit skin area: adds to "
                                    "bending area and mass, not to the torsion (shear) path")
    rho: float = declare("float", ge=1, le=1e5, units="kg/m^3", desc="box material density",
                         parameter=True)
    E: float = declare("float", ge=1e6, le=1e13, units="Pa", desc="Young's modulus",
                       parameter=True)
    G: float = declare("float", ge=1e6, le=1e13, units="Pa", desc="shear modulus",
                       parameter=True)
    elements: int = declare("int", default=20, ge=1, le=500, desc="number of finite elements")
    modes: int = declare("int", default=6, ge=1, le=100,
                         desc="retained normal modes, <= the free DOFs (5 x elements)")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")
    distributed: tuple[DistributedMassSpec, ...] = dataclasses.field(
        default=(), metadata={"nested": True,
                              "desc": "optional mapping name -> distributed mass"})
    masses: tuple[LumpedMassSpec, ...] = dataclasses.field(
        default=(), metadata={"nested": True, "desc": "optional mapping name -> lumped mass"})

    _GROUPS: ClassVar[dict] = {"distributed": DistributedMassSpec, "masses": LumpedMassSpec}

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        for group, spec_cls in cls._GROUPS.items():
            gpath = _join(path, group)
            items = _require_mapping(mapping.get(group), gpath, ctx, allow_none=True)
            out = []
            for name, item in items.items():
                ipath = _join(gpath, name)
                if not _NAME_RE.match(name):
                    ctx.fail(ipath, "names must be identifiers (letters, digits, _)")
                if isinstance(item, Mapping) and "name" in item:
                    ctx.fail(_join(ipath, "name"), "unknown key (the name is the mapping key)")
                iv = _read_fields(spec_cls, {**_require_mapping(item, ipath, ctx),
                                             "name": name}, ipath, ctx)
                out.append(spec_cls(**iv))
            values[group] = tuple(out)

    def chord_at(self, y: float) -> float:
        return self.root_chord * (1.0 - (1.0 - self.taper) * y / self.semispan)

    def _check(self, path, ctx):
        if self.modes > 5 * self.elements:
            ctx.fail(_join(path, "modes"), f"must be <= the beam's free DOFs (5 x elements = "
                                           f"{5 * self.elements}), got {self.modes}")
        if not self.rear_spar > self.front_spar:
            ctx.fail(_join(path, "rear_spar"), f"must be > front_spar "
                                               f"({self.front_spar:g}), got {self.rear_spar!r}")
        if not self.front_spar <= self.elastic_axis <= self.rear_spar:
            ctx.fail(_join(path, "elastic_axis"),
                     f"must lie within the box [front_spar, rear_spar] = "
                     f"[{self.front_spar:g}, {self.rear_spar:g}], got {self.elastic_axis!r}")
        dc = self.root_chord * (1.0 - self.taper) / self.semispan
        axis = math.degrees(math.atan(math.tan(math.radians(self.sweep_deg))
                                      + (0.25 - self.elastic_axis) * dc))
        if abs(axis) > 70.0:
            ctx.fail(_join(path, "sweep_deg"), f"gives an elastic-axis sweep of {axis:.1f} "
                                               f"deg; at most 70 deg is accepted")
        for d in self.distributed:
            if not d.end > d.start:
                ctx.fail(_join(path, f"distributed.{d.name}.end"),
                         f"must be > start ({d.start:g}), got {d.end!r}")
        for m in self.masses:
            mpath = _join(path, f"masses.{m.name}")
            if not 0 < m.y <= self.semispan:
                ctx.fail(_join(mpath, "y"),
                         f"must be within (0, semispan={self.semispan:g}], got {m.y!r}")
            c = self.chord_at(m.y)
            if abs(m.x) > 2 * c:
                ctx.fail(_join(mpath, "x"), f"must be within 2 local chords of the axis "
                                            f"[{-2 * c:.4g}, {2 * c:.4g}], got {m.x!r}")
            if abs(m.z) > c:
                ctx.fail(_join(mpath, "z"), f"must be within one local chord of the axis "
                                            f"[{-c:.4g}, {c:.4g}], got {m.z!r}")

    def parameters(self) -> dict[str, float]:
        """All named PARAMETERs: name -> nominal value (floats)."""
        out = self._own_parameters()
        for group in self._GROUPS:
            for item in getattr(self, group):
                out.update(item._own_parameters(f"{group}.{item.name}."))
        return out

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> WingboxSpec:
        """A new spec with the named PARAMETER values replaced (CaseError naming the
        field for unknown names or non-physical values)."""
        ctx, _path = _Ctx(source, None), "structure"
        _unknown_parameters(values, self.parameters(), ctx, _path)
        own, grouped = {}, {g: {} for g in self._GROUPS}
        for name, v in values.items():
            head, _, rest = name.partition(".")
            if head in grouped:
                item, _, key = rest.partition(".")
                grouped[head].setdefault(item, {})[key] = v
            else:
                own[name] = v
        new = self._replace_own(own, _path, ctx)
        for group, changes in grouped.items():
            if changes:
                new = dataclasses.replace(new, **{group: tuple(
                    it._replace_own(changes[it.name], _join(_path, f"{group}.{it.name}"), ctx)
                    if it.name in changes else it for it in getattr(self, group))})
        new._check(_path, ctx)
        return new


# -- plate structures (issue 12): planform, regions, points, connections, symmetry ---------
# Kept in one block: PlateSpec reads its own nested sections by hand (endpoints are a point
# name or plate coordinates [x, y]; offsets and inertias are lists), everything else goes
# through the shared field system.

PLATE_SYMMETRY = ("none", "symmetric", "antisymmetric")
#: the doublet lattice's root-plane images (aero.dlm.IMAGE_SYMMETRIES; case.py imports no aero)
DLM_SYMMETRY = ("none", "symmetric", "antisymmetric")
_PLATE_MAX_NODES = 600


@_spec
class PlanformSpec(_Spec):
    """Wing outline of a plate: straight leading edge, optional trailing-edge kink."""

    root_chord: float = declare("float", ge=0.01, le=100, units="m", desc="chord at y = 0")
    tip_chord: float = declare("float", ge=0.01, le=100, units="m", desc="chord at the tip")
    sweep_deg: float = declare("float", default=0.0, ge=-60, le=70, units="deg",
                               desc="leading-edge sweep")
    semispan: float = declare("float", ge=0.01, le=1000, units="m",
                              desc="span of the plate from the centre plane y = 0")
    kink: float | None = declare("float", default=None, gt=0, lt=1, units="span fraction",
                                 desc="trailing-edge kink station (null: none)")
    kink_chord: float | None = declare("float", default=None, ge=0.01, le=100, units="m",
                                       desc="chord at the kink (with kink)")


@_spec
class PlateMeshSpec(_Spec):
    """Structured quadrilateral mesh of the planform."""

    chordwise: int = declare("int", default=8, ge=1, le=60, desc="elements along the chord")
    spanwise: int = declare("int", default=24, ge=1, le=400,
                            desc="elements along the span (shared by the segments between "
                                 "region boundaries and the kink, at least one each)")


@_spec
class PlateRegionSpec(_ParametricSpec):
    """A span region of the plate: material (isotropic, or orthotropic MAT8-like) and
    thickness; E, density and thickness are PARAMETERs ``regions.<name>.<field>``."""

    name: str = declare("str", desc="region name (the key in `regions`)")
    end: float = declare("float", gt=0, le=1, units="span fraction",
                         desc="where the region ends (it starts at the previous end; the last "
                              "ends at 1)")
    E: float = declare("float", ge=1e5, le=1e13, units="Pa",
                       desc="Young's modulus (E1 of an orthotropic material)", parameter=True)
    density: float = declare("float", ge=1, le=1e5, units="kg/m^3", desc="density",
                             parameter=True)
    thickness: float = declare("float", ge=1e-5, le=10, units="m", desc="plate thickness",
                               parameter=True)
    nu: float = declare("float", default=0.3, gt=-1, lt=1, units="-",
                        desc="Poisson ratio (nu12)")
    E2: float | None = declare("float", default=None, ge=1e5, le=1e13, units="Pa",
                               desc="transverse modulus (null: isotropic, E2 = E)")
    G12: float | None = declare("float", default=None, ge=1e4, le=1e13, units="Pa",
                                desc="in-plane shear modulus (null: E / (2 (1 + nu)))")
    G13: float | None = declare("float", default=None, ge=1e4, le=1e13, units="Pa",
                                desc="transverse shear modulus xz (null: as G12)")
    G23: float | None = declare("float", default=None, ge=1e4, le=1e13, units="Pa",
                                desc="transverse shear modulus yz (null: as G12)")
    angle_deg: float = declare("float", default=0.0, ge=-180, le=180, units="deg",
                               desc="material direction 1 from the x axis (aft) towards y")


@_spec
class PlatePointSpec(_Spec):
    """An extra six-DOF node off the plate (pylon, store)."""

    name: str = declare("str", desc="point name (the key in `points`)")
    x: float = declare("float", ge=-1000, le=1000, units="m", desc="x (aft)")
    y: float = declare("float", ge=-1000, le=1000, units="m", desc="y (outboard)")
    z: float = declare("float", default=0.0, ge=-1000, le=1000, units="m", desc="z (up)")


@_spec
class PlateMassSpec(_ParametricSpec):
    """A lumped mass with CG offset and inertia; ``mass`` is the PARAMETER
    ``masses.<name>.mass``."""

    name: str = declare("str", desc="mass name (the key in `masses`)")
    mass: float = declare("float", ge=0, le=1e6, units="kg", desc="mass", parameter=True)
    at: object = nested("a point name or plate coordinates [x, y] (nearest node)",
                        required=True)
    offset: tuple = nested("CG offset [dx, dy, dz] from the node (m), default [0, 0, 0]")
    inertia: tuple = nested("inertia about the CG (kg m^2): [Ixx, Iyy, Izz] or the "
                            "symmetric 3x3 tensor, default 0")


@_spec
class PlateLinkSpec(_Spec):
    """A rigid link (RBE2, all six components), eliminated by transformation."""

    name: str = declare("str", desc="link name (the key in `links`)")
    independent: str = declare("str", desc="the independent node: a point name")
    dependents: tuple = nested("list of plate coordinates [x, y] or point names that "
                               "follow it rigidly", required=True)


@_spec
class PlateSpringSpec(_ParametricSpec):
    """A six-component spring (global axes) between two coincident nodes, or to ground;
    every non-zero component is a PARAMETER ``springs.<name>.<component>``."""

    name: str = declare("str", desc="spring name (the key in `springs`)")
    a: object = nested("a point name or plate coordinates [x, y]", required=True)
    b: object = nested("the other end (as a); null or absent: ground")
    kx: float = declare("float", default=0.0, ge=0, le=1e13, units="N/m",
                        desc="x stiffness", parameter=True)
    ky: float = declare("float", default=0.0, ge=0, le=1e13, units="N/m",
                        desc="y stiffness", parameter=True)
    kz: float = declare("float", default=0.0, ge=0, le=1e13, units="N/m",
                        desc="z stiffness", parameter=True)
    krx: float = declare("float", default=0.0, ge=0, le=1e13, units="N m/rad",
                         desc="rotational stiffness about x", parameter=True)
    kry: float = declare("float", default=0.0, ge=0, le=1e13, units="N m/rad",
                         desc="rotational stiffness about y", parameter=True)
    krz: float = declare("float", default=0.0, ge=0, le=1e13, units="N m/rad",
                         desc="rotational stiffness about z", parameter=True)

    def _own_parameters(self, prefix="") -> dict[str, float]:
        # a zero component is no spring at all, not a parameter
        return {k: v for k, v in super()._own_parameters(prefix).items() if v != 0.0}


@_spec
class PlateSpec(_ParametricSpec):
    """Flat shell wing (MITC4 + membrane, 6 DOFs per node) on a planform, with span regions,
    extra points, lumped masses, rigid links, springs and centre-plane symmetry."""

    model: ClassVar[str] = "plate"

    planform: PlanformSpec = nested("wing outline", required=True)
    mesh: PlateMeshSpec = nested("mesh density")
    regions: tuple = nested("mapping name -> region (span order by `end`)", required=True)
    points: tuple = nested("optional mapping name -> extra node")
    masses: tuple = nested("optional mapping name -> lumped mass")
    links: tuple = nested("optional mapping name -> rigid link")
    springs: tuple = nested("optional mapping name -> six-component spring")
    clamped: str = declare("choice", default="root", choices=("root", "none"),
                           desc="root: all DOFs of the y = 0 node line fixed; none: held by "
                                "ground springs")
    symmetry: str = declare("choice", default="none", choices=PLATE_SYMMETRY,
                            desc="centre-plane conditions at y = 0: symmetric (v, theta_x, "
                                 "theta_z = 0) or antisymmetric (u, w, theta_y = 0)")
    drilling: float = declare("float", default=1.0, ge=1e-6, le=10, units="G12",
                              desc="drilling penalty of the shells")
    modes: int = declare("int", default=6, ge=1, le=100, desc="retained normal modes")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        values["planform"] = PlanformSpec(**_read_fields(
            PlanformSpec, mapping.get("planform"), _join(path, "planform"), ctx))
        values["mesh"] = PlateMeshSpec(**_read_fields(
            PlateMeshSpec, mapping.get("mesh"), _join(path, "mesh"), ctx))
        points = _plate_named(PlatePointSpec, mapping, "points", path, ctx)
        names = {p.name for p in points}
        values["points"] = points
        # regions in span order whatever the mapping order (YAML dumpers sort keys)
        values["regions"] = tuple(sorted(_plate_named(PlateRegionSpec, mapping, "regions",
                                                      path, ctx, required=True),
                                         key=lambda r: r.end))
        values["masses"] = _plate_named(
            PlateMassSpec, mapping, "masses", path, ctx, extra={
                "at": lambda v, p: _plate_endpoint(v, p, ctx, names),
                "offset": lambda v, p: _plate_vector(v, p, ctx, 3, (0.0, 0.0, 0.0)),
                "inertia": lambda v, p: _plate_inertia(v, p, ctx)})
        values["links"] = _plate_named(
            PlateLinkSpec, mapping, "links", path, ctx, extra={
                "dependents": lambda v, p: _plate_endpoints(v, p, ctx, names)})
        values["springs"] = _plate_named(
            PlateSpringSpec, mapping, "springs", path, ctx, extra={
                "a": lambda v, p: _plate_endpoint(v, p, ctx, names),
                "b": lambda v, p: None if v is None else _plate_endpoint(v, p, ctx, names)})

    def _check(self, path, ctx):
        pf = self.planform
        if (pf.kink is None) != (pf.kink_chord is None):
            ctx.fail(_join(path, "planform.kink_chord" if pf.kink is not None
                           else "planform.kink"), "give kink and kink_chord together")
        ends = [r.end for r in self.regions]
        for i, r in enumerate(self.regions):
            if i and r.end <= ends[i - 1]:
                ctx.fail(_join(path, f"regions.{r.name}.end"),
                         f"equals the end of region {self.regions[i - 1].name!r} "
                         f"({r.end:g}); regions need distinct ends")
        if abs(ends[-1] - 1.0) > 1e-12:
            ctx.fail(_join(path, f"regions.{self.regions[-1].name}.end"),
                     f"the last region must end at 1, got {ends[-1]:g}")
        for r in self.regions:
            e2 = r.E if r.E2 is None else r.E2
            if r.nu**2 * e2 / r.E >= 1.0:
                ctx.fail(_join(path, f"regions.{r.name}.nu"),
                         f"non-physical: nu^2 E2/E must be < 1, got {r.nu**2 * e2 / r.E:.4g}")
        for kind, items, keys in (("masses", self.masses, ("at",)),
                                  ("springs", self.springs, ("a", "b"))):
            for item in items:
                for key in keys:
                    self._check_on_plate(getattr(item, key), _join(path, f"{kind}.{item.name}."
                                                                        f"{key}"), ctx)
        for link in self.links:
            if link.independent not in {p.name for p in self.points}:
                ctx.fail(_join(path, f"links.{link.name}.independent"),
                         f"unknown point {link.independent!r} (give it in points)")
            for i, dep in enumerate(link.dependents):
                self._check_on_plate(dep, _join(path, f"links.{link.name}.dependents[{i}]"),
                                     ctx)
        for s in self.springs:
            if not s._own_parameters():
                ctx.fail(_join(path, f"springs.{s.name}"), "has no non-zero stiffness")
        carried = ({m.at for m in self.masses if isinstance(m.at, str)}
                   | {link.independent for link in self.links})
        for p in self.points:
            if p.name not in carried:
                ctx.fail(_join(path, f"points.{p.name}"),
                         "carries no mass: give a mass at it or make it a link's independent")
        # the modes are solved with dense matrices (structure/modes.py): cap the mesh
        n_nodes = (self.mesh.chordwise + 1) * (self.mesh.spanwise + len(self.regions) + 1)
        if n_nodes > _PLATE_MAX_NODES:
            ctx.fail(_join(path, "mesh"), f"about {n_nodes} nodes exceed {_PLATE_MAX_NODES} "
                                          f"(6 DOFs each; the normal modes are solved dense)")
        lines = max(self.mesh.spanwise, len(self.regions) + (pf.kink is not None)) + 1
        free = (self.mesh.chordwise + 1) * (lines - (self.clamped == "root"))
        if self.modes > 6 * (free + len(self.points)):
            ctx.fail(_join(path, "modes"), f"must be <= the plate's free DOFs "
                                           f"({6 * (free + len(self.points))}), got {self.modes}")
        if self.clamped == "none" and not any(s.b is None for s in self.springs):
            ctx.fail(_join(path, "clamped"), "none leaves the plate free: add ground springs "
                                             "(springs.<name> without b) or clamp the root")

    def _check_on_plate(self, at, path, ctx):
        if at is None or isinstance(at, str):
            return
        x, y = at
        pf = self.planform
        if not 0.0 <= y <= pf.semispan * (1 + 1e-9):
            ctx.fail(path, f"y = {y:g} m lies outside the plate's span [0, {pf.semispan:g}]")
        eta, c = [0.0, 1.0], [pf.root_chord, pf.tip_chord]
        if pf.kink is not None:
            eta.insert(1, pf.kink)
            c.insert(1, pf.kink_chord)
        x_le = y * math.tan(math.radians(pf.sweep_deg))
        chord = float(np.interp(y / pf.semispan, eta, c))
        if not x_le - 1e-9 <= x <= x_le + chord + 1e-9:
            ctx.fail(path, f"x = {x:g} m lies outside the chord [{x_le:.4g}, "
                           f"{x_le + chord:.4g}] at y = {y:g} m")

    def parameters(self) -> dict[str, float]:
        """All named PARAMETERs: name -> nominal value (floats)."""
        out = {}
        for r in self.regions:
            out.update(r._own_parameters(f"regions.{r.name}."))
        for m in self.masses:
            out.update(m._own_parameters(f"masses.{m.name}."))
        for s in self.springs:
            out.update(s._own_parameters(f"springs.{s.name}."))
        return out

    def parameter_decls(self) -> dict[str, Decl]:
        """name -> Decl of every PARAMETER (the bounds uncertain values must respect)."""
        out = {}
        for group, items in (("regions", self.regions), ("masses", self.masses),
                             ("springs", self.springs)):
            for item in items:
                decls = _decls(type(item))
                for name in item._own_parameters():
                    out[f"{group}.{item.name}.{name}"] = decls[name]
        return out

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> "PlateSpec":
        """A new spec with the named PARAMETER values replaced (CaseError for unknown
        names or non-physical values)."""
        ctx, _path = _Ctx(source, None), "structure"
        _unknown_parameters(values, self.parameters(), ctx, _path)
        changes = {}
        for name, v in values.items():
            group, item, field = name.split(".")
            changes.setdefault(group, {}).setdefault(item, {})[field] = v
        new = self
        for group, items in changes.items():
            new = dataclasses.replace(new, **{group: tuple(
                x._replace_own(items[x.name], _join(_path, f"{group}.{x.name}"), ctx)
                if x.name in items else x for x in getattr(new, group))})
        new._check(_path, ctx)
        return new


def _wingbox_parameter_decls(structure) -> dict[str, Decl]:
    """Declarations of the wing box's grouped PARAMETERs (distributed.<n>.*, masses.<n>.*)."""
    out = {}
    for group, spec_cls in WingboxSpec._GROUPS.items():
        decls = {n: d for n, d in _decls(spec_cls).items() if d.parameter}
        for item in getattr(structure, group):
            out.update({f"{group}.{item.name}.{n}": d for n, d in decls.items()})
    return out


def _check_wingbox_models(structure, aero, ctx):
    """The wing box with an aerodynamic model: DLM and 3D Euler take the planform from the
    structure; strip theory has no sweep model."""
    if isinstance(aero, (DlmSpec, Euler3DSpec)):
        for key, default in (("taper", 1.0), ("sweep_deg", 0.0)):
            if getattr(aero, key) != default:
                ctx.fail(_join("aero", key), f"the wingbox structure defines the planform "
                                             f"(structure.{key}); leave aero.{key} out")
    elif isinstance(aero, StripSpec):
        if structure.sweep_deg != 0.0:
            ctx.fail("aero.model", f"strip theory has no sweep model (structure.sweep_deg = "
                                   f"{structure.sweep_deg:g}); use aero.model: dlm")
    else:
        ctx.fail("aero.model", f"{aero.model} is not available for wingbox structures "
                               f"(use dlm or euler3d, or strip for an unswept wing)")


# -- imported structures: NASTRAN bulk data and modal data (structure/frame.py,
#    structure/modal.py); kept in this block ---------------------------------------------

#: card -> the fields of it that can be named parameters "<field> of <CARD> <id>"
NASTRAN_PARAMETER_FIELDS = {
    "MAT1": ("E", "G", "rho"),
    "MAT8": ("E1", "rho"),
    "PSHELL": ("T", "nsm"),
    "PBAR": ("A", "I1", "I2", "J", "nsm"),
    "PBEAM": ("A", "I1", "I2", "J", "nsm", "nsi"),
    "PBARL": ("nsm",),
    "PBEAML": ("nsm",),
    "CONM2": ("mass", "X1", "X2", "X3"),
    "CELAS1": ("K",),
    "CELAS2": ("K",),
    "CBUSH": ("K1", "K2", "K3", "K4", "K5", "K6"),
}
_NASTRAN_NAME = re.compile(r"^(\w+) of ([A-Z0-9]+) ([1-9][0-9]*)$")
# bounds of the named values (units are the BDF's): moduli, section constants and masses
# positive, densities, NSM and springs non-negative, CONM2 offsets a sanity range
_NASTRAN_BOUNDS = {"E": Decl("float", gt=0, le=1e15), "G": Decl("float", gt=0, le=1e15),
                   "E1": Decl("float", gt=0, le=1e15), "T": Decl("float", gt=0, le=1e6),
                   "rho": Decl("float", ge=0, le=1e6), "A": Decl("float", gt=0, le=1e12),
                   "I1": Decl("float", gt=0, le=1e12), "I2": Decl("float", gt=0, le=1e12),
                   "J": Decl("float", gt=0, le=1e12), "nsm": Decl("float", ge=0, le=1e9),
                   "nsi": Decl("float", ge=0, le=1e9), "mass": Decl("float", ge=0, le=1e9),
                   "X": Decl("float", ge=-1e6, le=1e6), "K": Decl("float", ge=0, le=1e15)}


def parse_nastran_parameter(name) -> tuple[str, str, int]:
    """``"E of MAT1 2"`` -> ("E", "MAT1", 2); ValueError with the reason otherwise."""
    m = _NASTRAN_NAME.match(str(name))
    if not m:
        raise ValueError("must read '<field> of <CARD> <id>', e.g. 'E of MAT1 2'")
    fld, card, ident = m.group(1), m.group(2), int(m.group(3))
    if card not in NASTRAN_PARAMETER_FIELDS:
        raise ValueError(f"card {card} has no parameters "
                         f"({', '.join(NASTRAN_PARAMETER_FIELDS)})")
    if fld not in NASTRAN_PARAMETER_FIELDS[card]:
        raise ValueError(f"{card} has no parameter {fld!r} "
                         f"({', '.join(NASTRAN_PARAMETER_FIELDS[card])})")
    return fld, card, ident


def _nastran_decl(name) -> Decl:
    fld = parse_nastran_parameter(name)[0]
    return _NASTRAN_BOUNDS["X" if fld.startswith("X") else "K" if fld.startswith("K")
                           else fld]


class _ImportedSpec(_ParametricSpec):
    """Shared planform fields and checks of the imported structures."""

    def _check(self, path, ctx):
        pass

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        pass


@_spec
class NastranSpec(_ImportedSpec):
    """A NASTRAN bulk data file: frame model of CBAR/CBEAM, CONM2, CELAS, CBUSH, RBE2, SPC."""

    model: ClassVar[str] = "nastran"

    bdf: Path = declare("path", desc="the BDF file (relative to the case file)")
    spc: int | None = declare("int", default=None, ge=1,
                              desc="SPC set ID; null = case control's SPC or the only set")
    mass_matrix: str = declare("choice", default="bdf", choices=("bdf", "lumped", "coupled"),
                               desc="bdf = PARAM COUPMASS decides (NASTRAN's default: lumped)")
    reference_grids: tuple[int, ...] | None = declare(
        "int_list", default=None, ge=1,
        desc="grid IDs of the beam-like reference line the aerodynamic interface follows "
             "(required with aero strip/dlm)")
    leading_edge_x: float = declare("float", default=0.0, ge=-1e6, le=1e6, units="BDF length",
                                    desc="basic x of the aerodynamic leading edge")
    chord: float | None = declare("float", default=None, gt=0, le=1e4, units="BDF length",
                                  desc="aerodynamic chord (required with aero strip/dlm)")
    modes: int = declare("int", default=6, ge=1, le=100,
                         desc="retained modes, <= the free DOFs (checked when built)")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")
    named_parameters: tuple = dataclasses.field(default=(), metadata={
        "nested": True, "desc": "mapping '<field> of <CARD> <id>' -> nominal value (null: "
                                "the BDF's), e.g. 'E of MAT1 2', 'K4 of CBUSH 501'"})

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        ppath = _join(path, "named_parameters")
        given = _require_mapping(mapping.get("named_parameters"), ppath, ctx, allow_none=True)
        out = []
        for name, value in given.items():
            key = _join(ppath, name)
            try:
                decl = _nastran_decl(name)
            except ValueError as exc:
                ctx.fail(key, str(exc))
            if value is not None:
                value = _check_value(decl, value, key, ctx)
            out.append((name, value))
        values["named_parameters"] = tuple(out)

    def parameters(self) -> dict[str, float]:
        """Named parameters: name -> nominal (NaN where the BDF holds it, read when built)."""
        return {n: (math.nan if v is None else float(v)) for n, v in self.named_parameters}

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> "NastranSpec":
        """A new spec with named parameter values replaced (CaseError for unknown names or
        values outside the bounds)."""
        ctx, _path = _Ctx(source, None), "structure"
        known = dict(self.named_parameters)
        _unknown_parameters(values, known, ctx, _path)
        for name, v in values.items():
            known[name] = _check_value(_nastran_decl(name), v,
                                       _join(_join(_path, "named_parameters"), name), ctx)
        return dataclasses.replace(self, named_parameters=tuple(known.items()))


@_spec
class ModalSpec(_ImportedSpec):
    """Modal data (frequencies, generalised masses, mode shapes at points): route 1 only."""

    model: ClassVar[str] = "modal"

    file: Path = declare("path", desc=".csv, .npz, .op2 or .pch (formats in docs/modal_data.md)")
    geometry: Path | None = declare("path", default=None,
                                    desc="BDF with the GRIDs of a .pch file (a punch has no "
                                         "geometry; read by pyNastran)")
    modes: int = declare("int", default=6, ge=1, le=100,
                         desc="retained modes, the lowest (<= the modes in the file)")
    damping: float = declare("float", default=0.0, ge=0, le=1, units="-",
                             desc="modal damping ratio")
    chord: float | None = declare("float", default=None, gt=0, le=1e4, units="m",
                                  desc="aerodynamic chord (required with aero strip/dlm)")
    reference_axis: float = declare("float", default=0.25, gt=0, lt=1, units="chord fraction",
                                    desc="interface reference line aft of the leading edge")
    leading_edge_x: float = declare("float", default=0.0, ge=-1e6, le=1e6, units="m",
                                    desc="x of the aerodynamic leading edge in the points' axes")
    semispan: float | None = declare("float", default=None, gt=0, le=1e4, units="m",
                                     desc="span of the aerodynamic surface from y = 0; null = "
                                          "the largest y of the points")
    def parameters(self) -> dict[str, float]:
        """None: modal data are fixed (route 1 only)."""
        return {}

    def with_parameters(self, values: Mapping[str, float], *,
                        source: str = _WITH_PARAMETERS) -> "ModalSpec":
        if values:
            _Ctx(source, None).fail("structure", MODAL_ROUTE_LIMIT)
        return self


#: why a modal structure runs route 1 only (the one-line reason every refusal gives)
MODAL_ROUTE_LIMIT = ("modal data have no structural parameters (frequencies and shapes are "
                     "fixed data): only route 1 without uncertain structural parameters is "
                     "available")


def _check_imported(structure, aero, uncertain_items, ctx):
    """Load-time rules of the imported structures (called from parse_case)."""
    if not isinstance(structure, (NastranSpec, ModalSpec)):
        return
    if isinstance(structure, ModalSpec) and uncertain_items:
        ctx.fail("uncertain", MODAL_ROUTE_LIMIT)
    if isinstance(structure, NastranSpec):
        nominal = dict(structure.named_parameters)
        for i, item in enumerate(uncertain_items or ()):
            name = item.get("parameter") if isinstance(item, Mapping) else None
            if name in nominal and nominal[name] is None:
                ctx.fail(_join(_join("uncertain", i), "parameter"),
                         f"give the nominal value of {name!r} in structure.named_parameters (null "
                         f"takes it from the BDF, which is read only when the model is built)")
    if isinstance(aero, (StripSpec, DlmSpec)):
        if structure.chord is None:
            ctx.fail("structure.chord", f"is required with aero.model {aero.model}")
        if isinstance(structure, NastranSpec) and structure.reference_grids is None:
            ctx.fail("structure.reference_grids", f"is required with aero.model {aero.model} "
                                                  f"(grid IDs of a beam-like reference line)")


def _plate_named(cls, mapping, key, path, ctx, *, required=False, extra=None):
    """A mapping name -> section of ``cls`` (the name is the key); ``extra`` key -> reader
    of the hand-read (nested) fields."""
    kpath = _join(path, key)
    if required and not mapping.get(key):
        ctx.fail(kpath, "is required (a mapping name -> section)")
    items = _require_mapping(mapping.get(key), kpath, ctx, allow_none=True)
    extra = extra or {}
    out = []
    for name, item in items.items():
        ipath = _join(kpath, name)
        if not _NAME_RE.match(name):
            ctx.fail(ipath, "names must be identifiers (letters, digits, _)")
        item = _require_mapping(item, ipath, ctx, allow_none=True)
        if "name" in item:
            ctx.fail(_join(ipath, "name"), "unknown key (the name is the mapping key)")
        values = _read_fields(cls, {**{k: v for k, v in item.items() if k not in extra},
                                    "name": name}, ipath, ctx, skip=tuple(extra))
        for k, reader in extra.items():
            f = next(f for f in dataclasses.fields(cls) if f.name == k)
            if f.metadata.get("required") and item.get(k) is None:
                ctx.fail(_join(ipath, k), "is required")
            values[k] = reader(item.get(k), _join(ipath, k))
        out.append(cls(**values))
    return tuple(out)


def _plate_vector(value, path, ctx, n, default):
    if value is None:
        return default
    if not isinstance(value, (list, tuple)) or len(value) != n:
        ctx.fail(path, f"must be a list of {n} numbers, got {_show(value)}")
    num = Decl("float", ge=-1e4, le=1e4)
    return tuple(_check_value(num, v, _join(path, i), ctx) for i, v in enumerate(value))


def _plate_endpoint(value, path, ctx, points):
    if isinstance(value, str):
        if value not in points:
            ctx.fail(path, f"unknown point {value!r}{_suggest(value, sorted(points))}"
                     if points else f"unknown point {value!r} (no points are given)")
        return value
    if value is None:
        ctx.fail(path, "is required")
    if not isinstance(value, (list, tuple)):
        ctx.fail(path, f"must be a point name or plate coordinates [x, y], got {_show(value)}")
    return _plate_vector(value, path, ctx, 2, None)


def _plate_endpoints(value, path, ctx, points):
    if not isinstance(value, (list, tuple)) or not value:
        ctx.fail(path, f"must be a non-empty list of [x, y] or point names, got {_show(value)}")
    return tuple(_plate_endpoint(v, _join(path, i), ctx, points) for i, v in enumerate(value))


def _plate_inertia(value, path, ctx):
    if value is None:
        return ((0.0,) * 3,) * 3
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            _is_number(v) for v in value):
        d = _plate_vector(value, path, ctx, 3, None)
        tensor = np.diag(d)
    elif isinstance(value, (list, tuple)) and len(value) == 3:
        tensor = np.array([_plate_vector(row, _join(path, i), ctx, 3, None)
                           for i, row in enumerate(value)])
        if np.max(np.abs(tensor - tensor.T)) > 1e-12 * max(1.0, np.abs(tensor).max()):
            ctx.fail(path, "the inertia tensor must be symmetric")
    else:
        ctx.fail(path, f"must be [Ixx, Iyy, Izz] or a 3x3 list, got {_show(value)}")
    if np.linalg.eigvalsh(tensor).min() < -1e-12 * max(1.0, np.abs(tensor).max()):
        ctx.fail(path, "the inertia tensor must be positive semidefinite")
    return tuple(tuple(float(x) for x in row) for row in tensor)


_STRUCTURE_CLASSES = {"beam": BeamSpec, "typical_section": TypicalSectionSpec,
                      "wingbox": WingboxSpec, "plate": PlateSpec, "nastran": NastranSpec,
                      "modal": ModalSpec}


def _read_structure(mapping, path, ctx):
    mapping = _require_mapping(mapping, path, ctx)
    if "model" not in mapping:
        ctx.fail(_join(path, "model"), f"is required ({' | '.join(STRUCTURE_MODELS)})")
    model = _check_value(Decl("choice", choices=STRUCTURE_MODELS), mapping["model"],
                         _join(path, "model"), ctx)
    cls = _STRUCTURE_CLASSES[model]
    others = {m: _keys(c) + (("e",) if m == "typical_section" else ())
              for m, c in _STRUCTURE_CLASSES.items() if c is not cls}
    if hasattr(cls, "_prepare"):
        _check_unknown(mapping, set(_keys(cls)) | {"model", "e"}, path, ctx, others)
        mapping = cls._prepare(mapping, path, ctx)
    values = _read_fields(cls, mapping, path, ctx, skip=("model",), others=others)
    cls._read_nested(mapping, values, path, ctx)
    spec = cls(**values)
    spec._check(path, ctx)
    return spec


# ---------------------------------------------------------------------------------------
# Aero
# ---------------------------------------------------------------------------------------

AERO_MODELS = ("strip", "euler", "euler3d", "dlm")

#: linear-solver backends of the Euler model (casflutter.aero.euler._backends.SparseLU;
#: "pardiso" falls back to SuperLU where pypardiso is not installed; "krylov" is FGMRES on the
#: exact operators, casflutter.krylov: in 2D preconditioned by the LU of the first-order
#: ones, in 3D as ``aero.preconditioner`` says)
EULER_BACKENDS = ("auto", "pardiso", "superlu", "krylov")
#: preconditioners of the 3D Euler Krylov resolvent (casflutter.krylov; "auto": api)
EULER3D_PRECONDITIONERS = ("auto", "lu1", "lu1s", "ilu0")
#: aerofoils with tabulated ordinates (casflutter.aero.euler.grid)
TABULATED_AIRFOILS = ("naca64a010", "naca65a004")
AIRFOIL_NAMES = "naca00tt (tt = 1..40), naca64a010, naca65a004, parabolicT (T = 0.1..40)"
# thickness bound in % chord: a sanity range for the O-grid generator (grids of 0.1-40 %
# sections were checked to build); docs/validation.md covers only the 4-12 % sections
_MAX_THICKNESS_PERCENT = 40.0


def airfoil_problem(name: str) -> str | None:
    """Why ``name`` is not an aerofoil the Euler model can grid, or None when it is.

    The one definition of the accepted names: the grid generator
    (:func:`casflutter.aero.euler.grid.airfoil_thickness`) calls it too, so case
    validation and the solver cannot disagree.
    """
    if not isinstance(name, str):
        return f"must be a string, got {_show(name)}"
    key = name.lower().replace("-", "").replace(" ", "")
    four = re.fullmatch(r"naca([0-9]{2})([0-9]{2})", key)
    if four:
        if four.group(1) != "00":
            return (f"only symmetric NACA 4-digit sections (naca00tt) are supported, "
                    f"got {name!r}")
        if not 1 <= int(four.group(2)) <= _MAX_THICKNESS_PERCENT:
            return f"thickness tt of naca00tt must be 01..40 % chord, got {name!r}"
        return None
    if key in TABULATED_AIRFOILS:
        return None
    parabolic = re.fullmatch(r"parabolic([0-9]+(?:\.[0-9]+)?)", key)
    if parabolic:
        if not 0.1 <= float(parabolic.group(1)) <= _MAX_THICKNESS_PERCENT:
            return f"thickness T of parabolicT must be 0.1..40 % chord, got {name!r}"
        return None
    return f"unknown aerofoil {name!r}; use {AIRFOIL_NAMES}"


@_spec
class SectionSpec(_Spec):
    """Aerofoil section of the strip model (thickness used by e.g. piston corrections)."""

    shape: str = declare("choice", choices=("parabolic", "naca", "flat"), desc="section shape")
    thickness: float = declare("float", default=0.0, ge=0, le=0.5, units="chord fraction",
                               desc="thickness ratio")


@_spec
class StripSpec(_Spec):
    """Unsteady strip theory with Wagner (R.T. Jones) lags."""

    model: ClassVar[str] = "strip"

    strips: int = declare("int", default=20, ge=1, le=500, desc="number of strips")
    lift_slope: float = declare("float", default=2 * math.pi, gt=0, le=20, units="1/rad",
                                desc="section lift-curve slope")
    compressibility: str = declare("choice", default="none",
                                   choices=("none", "prandtl_glauert"),
                                   desc="compressibility correction; prandtl_glauert needs "
                                        "0 < Mach < 1, none is accepted at any Mach < 1 "
                                        "(incompressible theory is the user's choice)")
    tip_loss: float = declare("float", default=1.0, gt=0, le=1, units="-",
                              desc="tip-loss factor on the lift")
    wagner: str = declare("choice", default="jones", choices=("jones", "theodorsen"),
                          desc="Wagner-function approximation: R.T. Jones' two lags or a "
                               "six-lag fit of the exact Theodorsen C(k)")
    section: SectionSpec | None = nested("optional section shape {shape, thickness}")

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        sec = mapping.get("section")
        values["section"] = None
        if sec is not None:
            spath = _join(path, "section")
            sv = _read_fields(SectionSpec, sec, spath, ctx)
            if sv["shape"] == "flat" and sv["thickness"] != 0:
                ctx.fail(_join(spath, "thickness"),
                         f"a flat section has thickness 0, got {sv['thickness']!r}")
            values["section"] = SectionSpec(**sv)


@_spec
class EulerSpec(_Spec):
    """Finite-volume Euler model settings (validated here, used by aero/euler)."""

    model: ClassVar[str] = "euler"

    airfoil: str = declare("str", desc="aerofoil name: " + AIRFOIL_NAMES)
    level: str = declare("choice", default="coarse",
                         choices=("tiny", "coarse", "medium", "fine", "xfine"),
                         desc="grid level")
    alpha_deg: float = declare("float", default=0.0, ge=-20, le=20, units="deg",
                               desc="mean angle of attack")
    farfield_chords: float = declare("float", default=50.0, ge=20, le=1000, units="chords",
                                     desc="far-field distance")
    farfield_vortex: bool = declare("bool", default=False,
                                    desc="point-vortex far-field correction")
    backend: str = declare("choice", default="auto", choices=EULER_BACKENDS,
                           desc="linear-solver backend")
    cache_dir: Path | None = declare("path", default=None,
                                     desc="cache folder (relative to the case file)")

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        problem = airfoil_problem(values["airfoil"])
        if problem:
            ctx.fail(_join(path, "airfoil"), problem)


@_spec
class Euler3DSpec(_Spec):
    """Finite-volume Euler half wing on an O-H grid (root on a symmetry plane), planform
    from the beam (semispan, root chord, elastic axis) and the fields below."""

    model: ClassVar[str] = "euler3d"

    section: str = declare("str", default="parabolic4",
                           desc="section name: " + AIRFOIL_NAMES + " (ignored with "
                                "section_file)")
    section_file: Path | None = declare("path", default=None,
                                        desc="tabulated section coordinates, one 'x z' pair "
                                             "per line around the section (relative to the "
                                             "case file)")
    level: str = declare("choice", default="coarse", choices=("tiny", "coarse", "medium"),
                         desc="wing grid level (tiny ~5k, coarse ~41k, medium ~330k cells)")
    alpha_deg: float = declare("float", default=0.0, ge=-20, le=20, units="deg",
                               desc="mean angle of attack")
    farfield_chords: float = declare("float", default=20.0, ge=20, le=200,
                                     units="root chords", desc="far-field distance")
    taper: float = declare("float", default=1.0, gt=0, le=1, units="-",
                           desc="tip chord / root chord (root chord = structure chord)")
    sweep_deg: float = declare("float", default=0.0, ge=-60, le=60, units="deg",
                               desc="leading-edge sweep")
    dihedral_deg: float = declare("float", default=0.0, ge=-30, le=30, units="deg",
                                  desc="dihedral")
    twist_root_deg: float = declare("float", default=0.0, ge=-20, le=20, units="deg",
                                    desc="root twist (nose up, about the elastic axis)")
    twist_tip_deg: float = declare("float", default=0.0, ge=-20, le=20, units="deg",
                                   desc="tip twist (linear in span)")
    backend: str = declare("choice", default="auto", choices=EULER_BACKENDS,
                           desc="auto: steady steps by FGMRES with block ILU(0), the "
                                "stability resolvent by sparse LU per shift up to 60k "
                                "unknowns (tiny grid), FGMRES beyond; krylov: both by "
                                "FGMRES; pardiso/superlu: both direct")
    preconditioner: str = declare("choice", default="auto",
                                  choices=EULER3D_PRECONDITIONERS,
                                  desc="preconditioner of the FGMRES resolvent solves "
                                       "(backend krylov, or auto beyond 60k unknowns): lu1 / "
                                       "lu1s = LU of the shifted first-order operator in "
                                       "double / single precision (PARDISO), ilu0 = block "
                                       "ILU(0) of the shifted exact one; auto: lu1s up to "
                                       "250k unknowns (coarse) with PARDISO, else ilu0")
    cache_dir: Path | None = declare("path", default=None,
                                     desc="cache folder (relative to the case file)")
    symmetry: str = declare("choice", default="symmetric",
                            choices=("symmetric", "antisymmetric"),
                            desc="motion of the full wing: perturbation mirrored or "
                                 "anti-mirrored at the root plane (steady flow symmetric)")
    farfield_blend: float = declare("float", default=0.0, ge=0, le=0.1, units="a_inf",
                                    desc="half-width of a C1 blend of the far field's "
                                         "inflow/outflow switch in the boundary-normal "
                                         "velocity (0: sharp; the sharp switch's jump on the "
                                         "spanwise side stalls the static-equilibrium "
                                         "Newton, route 1+2+3)")

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        if values["section_file"] is None:
            problem = airfoil_problem(values["section"])
            if problem:
                ctx.fail(_join(path, "section"), problem)
        elif not Path(values["section_file"]).is_file():
            ctx.fail(_join(path, "section_file"), f"no such file: {values['section_file']}")


@_spec
class DlmSpec(_Spec):
    """Doublet-lattice lifting surface (PanelAero) on the strip interface points, in state
    space by a Roger rational-function fit (``pip install "casflutter[dlm]"``)."""

    model: ClassVar[str] = "dlm"

    chordwise: int = declare("int", default=10, ge=1, le=60, desc="chordwise panels")
    spanwise: int = declare("int", default=40, ge=2, le=200,
                            desc="spanwise panels (= interface strips)")
    taper: float = declare("float", default=1.0, gt=0, le=1, units="-",
                           desc="tip chord / root chord (root chord = structure chord)")
    sweep_deg: float = declare("float", default=0.0, ge=-60, le=60, units="deg",
                               desc="leading-edge sweep")
    dihedral_deg: float = declare("float", default=0.0, ge=-30, le=30, units="deg",
                                  desc="dihedral of the wing plane")
    lags: int = declare("int", default=4, ge=1, le=24,
                        desc="lag roots (spread over the tabulated k): Roger, lags x "
                             "interface states; minimum_state, lags states in all")
    rfa: str = declare("choice", default="roger", choices=("roger", "minimum_state"),
                       desc="rational-function form: Roger or Karpel minimum-state")
    k_max: float = declare("float", default=1.3, gt=0, le=5, units="-",
                           desc="largest tabulated reduced frequency omega L / U "
                                "(L = mean semichord)")
    frequencies: int = declare("int", default=10, ge=4, le=40,
                               desc="tabulated reduced frequencies, k = 0 included")
    constrain_k: float | None = declare("float", default=None, gt=0, le=5, units="-",
                                        desc="a second reduced frequency fitted exactly "
                                             "(rounded to the nearest tabulated one)")
    symmetry: str = declare("choice", default="symmetric", choices=DLM_SYMMETRY,
                            desc="image in the root plane: none (the half wing alone), "
                                 "symmetric (half wing at a wall) or antisymmetric (image "
                                 "with the opposite wash and pressures); a plate's "
                                 "structure.symmetry must agree")

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        if values["rfa"] == "minimum_state" and values["constrain_k"] is not None:
            ctx.fail(_join(path, "constrain_k"), "is available with rfa: roger only")


_AERO_CLASSES = {"strip": StripSpec, "euler": EulerSpec, "euler3d": Euler3DSpec,
                 "dlm": DlmSpec}


def _read_aero(mapping, path, ctx):
    mapping = _require_mapping(mapping, path, ctx)
    if "model" not in mapping:
        ctx.fail(_join(path, "model"), f"is required ({' | '.join(AERO_MODELS)})")
    model = _check_value(Decl("choice", choices=AERO_MODELS), mapping["model"],
                         _join(path, "model"), ctx)
    cls = _AERO_CLASSES[model]
    others = {m: _keys(c) for m, c in _AERO_CLASSES.items() if c is not cls}
    values = _read_fields(cls, mapping, path, ctx, skip=("model",), others=others)
    cls._read_nested(mapping, values, path, ctx)
    return cls(**values)


# ---------------------------------------------------------------------------------------
# Flight
# ---------------------------------------------------------------------------------------


@_spec
class SweepSpec(_Spec):
    """A sweep of one flight parameter (tracking / flutter bracket)."""

    parameter: str = declare("choice", choices=FLIGHT_PARAMETERS,
                             desc="flight parameter (altitude in km)")
    start: float = declare("float", desc="first value (units of the parameter; bounds as "
                                         "the flight field of that name)")
    stop: float = declare("float", desc="last value, != start (a descending sweep is allowed)")
    steps: int = declare("int", default=40, ge=2, le=1000, desc="number of values")

    def values(self) -> np.ndarray:
        """The ``steps`` equally spaced values, shape (steps,)."""
        return np.linspace(self.start, self.stop, self.steps)


@_spec
class FlightSpec(_Spec):
    """Flight condition: mach+altitude_km, speed+density (mach optional) or
    speed+altitude_km (mach optional, computed U/a if absent)."""

    mach: float | None = declare("float", default=None, ge=0, le=10, units="-",
                                 desc="Mach number (euler: required, in (0, 1.5); strip: < 1)")
    altitude_km: float | None = declare("float", default=None, ge=ALTITUDE_RANGE_KM[0],
                                        le=ALTITUDE_RANGE_KM[1], units="km",
                                        desc="ISA altitude")
    speed: float | None = declare("float", default=None, ge=0.01, le=1e4, units="m/s",
                                  desc="free-stream speed")
    density: float | None = declare("float", default=None, ge=1e-5, le=100, units="kg/m^3",
                                    desc="free-stream density")
    load_factor: float = declare("float", default=0.0, ge=-3, le=9, units="-",
                                 desc="n: the structure's weight n g acts in the static "
                                      "aeroelastic equilibrium of route 1+2+3 (0: "
                                      "weightless; 1: level flight)")
    sweep: SweepSpec | None = nested("optional flight-parameter sweep")

    def condition(self) -> FlightCondition:
        """The nominal :class:`~casflutter.flight.FlightCondition`."""
        if self.speed is None:
            return FlightCondition.from_mach_altitude(self.mach, self.altitude_km)
        if self.density is not None:
            return FlightCondition.from_speed_density(self.speed, self.density, self.mach)
        return FlightCondition.from_speed_altitude(self.speed, self.altitude_km, self.mach)

    @classmethod
    def _read_nested(cls, mapping, values, path, ctx):
        given = tuple(k for k in ("mach", "altitude_km", "speed", "density")
                      if values[k] is not None)
        valid = ({"mach", "altitude_km"}, {"speed", "density"}, {"speed", "density", "mach"},
                 {"speed", "altitude_km"}, {"speed", "altitude_km", "mach"})
        if set(given) not in valid:
            ctx.fail(path, f"invalid combination ({', '.join(given) or 'nothing'}); give "
                           "mach+altitude_km, speed+density (mach optional) or "
                           "speed+altitude_km (mach optional)")
        if values["speed"] is None and values["mach"] == 0:
            ctx.fail(_join(path, "mach"), "must be > 0 with altitude_km and no speed, got 0.0")
        values["sweep"] = None
        if mapping.get("sweep") is not None:
            spath = _join(path, "sweep")
            sv = _read_fields(SweepSpec, mapping["sweep"], spath, ctx)
            if sv["start"] == sv["stop"]:
                ctx.fail(_join(spath, "stop"),
                         f"must differ from start ({sv['start']:g}), got {sv['stop']:g}")
            p = sv["parameter"]
            bound = _SWEEP_BOUNDS[p]
            for k in ("start", "stop"):
                _check_bounds(bound, sv[k], _join(spath, k), ctx, f" for {p}")
            values["sweep"] = SweepSpec(**sv)

    def _check(self, path, ctx):
        try:
            cond = self.condition()
        except ValueError as exc:  # pragma: no cover - bounds are checked field by field
            ctx.fail(path, str(exc))
        if self.sweep is not None and self.sweep.parameter == "altitude" and cond.mach <= 0:
            ctx.fail(_join(path, "sweep.parameter"),
                     "an altitude sweep is at fixed Mach: give flight.mach > 0")


# sweep values obey the bounds of the flight field of the same name; the dynamic pressure
# those of 0.5 density speed^2
_SWEEP_BOUNDS = {
    "altitude": _decls(FlightSpec)["altitude_km"],
    "speed": _decls(FlightSpec)["speed"],
    "density": _decls(FlightSpec)["density"],
    "dynamic_pressure": Decl("float", ge=1e-9, le=5e9, units="Pa"),
}
assert set(_SWEEP_BOUNDS) == set(FLIGHT_PARAMETERS)


def _read_flight(mapping, path, ctx):
    values = _read_fields(FlightSpec, mapping, path, ctx)
    mapping = _require_mapping(mapping, path, ctx)
    FlightSpec._read_nested(mapping, values, path, ctx)
    spec = FlightSpec(**values)
    spec._check(path, ctx)
    return spec


# ---------------------------------------------------------------------------------------
# Uncertain parameters and correlation
# ---------------------------------------------------------------------------------------

DISTRIBUTIONS = ("normal", "uniform", "interval", "fuzzy")


@_spec
class UncertainSpec(_Spec):
    """One uncertain structural parameter.

    After parsing: ``nominal`` is the structure's value; normal has ``mean`` and ``std``
    (and ``cov`` when the mean is non-zero); uniform/interval have ``lower``/``upper``;
    fuzzy has ``lower <= mode <= upper``. Fields a distribution does not use are None.
    """

    parameter: str = declare("str", desc="a PARAMETER name of the structure")
    distribution: str = declare("choice", choices=DISTRIBUTIONS, desc="kind of uncertainty")
    mean: float | None = declare("float", default=None, desc="normal: mean (default nominal)")
    cov: float | None = declare("float", default=None, ge=0, le=1, units="-",
                                desc="normal: coefficient of variation (or std)")
    std: float | None = declare("float", default=None, ge=0, le=1e12,
                                units="parameter units",
                                desc="normal: standard deviation (or cov)")
    lower: float | None = declare("float", default=None, desc="uniform/interval/fuzzy: lower")
    upper: float | None = declare("float", default=None, desc="uniform/interval/fuzzy: upper")
    mode: float | None = declare("float", default=None,
                                 desc="fuzzy: most plausible value (default nominal)")
    nominal: float = dataclasses.field(default=math.nan)  # filled from the structure


_USES = {
    "normal": ("mean", "cov", "std"),
    "uniform": ("lower", "upper"),
    "interval": ("lower", "upper"),
    "fuzzy": ("lower", "upper", "mode"),
}


def _read_uncertain(items, structure, structure_decls, path, ctx):
    if items is None:
        return ()
    if not isinstance(items, list):
        ctx.fail(path, f"must be a list, got {_show(items)}")
    params = structure.parameters()
    out, seen = [], {}
    for i, item in enumerate(items):
        ipath = _join(path, i)
        v = _read_fields(UncertainSpec, item, ipath, ctx)
        name = v["parameter"]
        if name not in params:
            ctx.fail(_join(ipath, "parameter"),
                     f"unknown parameter {name!r}{_suggest(name, sorted(params))}")
        if name in seen:
            ctx.fail(_join(ipath, "parameter"), f"{name!r} already given in {path}[{seen[name]}]")
        seen[name] = i
        dist = v["distribution"]
        for key in ("mean", "cov", "std", "lower", "upper", "mode"):
            if v[key] is not None and key not in _USES[dist]:
                ctx.fail(_join(ipath, key), f"not used by distribution {dist!r} "
                                            f"(uses {', '.join(_USES[dist])})")
        nominal = params[name]
        bound = structure_decls[name]
        if dist == "normal":
            if (v["cov"] is None) == (v["std"] is None):
                ctx.fail(_join(ipath, "cov"), "give exactly one of cov / std")
            mean = nominal if v["mean"] is None else v["mean"]
            if v["mean"] is not None:
                _check_bounds(bound, mean, _join(ipath, "mean"), ctx, f" (bound of {name})")
            if v["cov"] is not None:
                if mean == 0 and v["cov"] > 0:
                    ctx.fail(_join(ipath, "cov"), "a cov needs a non-zero mean; give std")
                v["std"] = v["cov"] * abs(mean)
            else:
                v["cov"] = v["std"] / abs(mean) if mean != 0 else None
            v["mean"] = mean
        else:
            for key in ("lower", "upper"):
                if v[key] is None:
                    ctx.fail(_join(ipath, key), f"is required for distribution {dist!r}")
                _check_bounds(bound, v[key], _join(ipath, key), ctx, f" (bound of {name})")
            if v["lower"] > v["upper"]:
                ctx.fail(_join(ipath, "upper"),
                         f"must be >= lower ({v['lower']:g}), got {v['upper']:g}")
            if dist == "fuzzy":
                mode = nominal if v["mode"] is None else v["mode"]
                if not (v["lower"] <= mode <= v["upper"]):
                    src = "" if v["mode"] is not None else " (the nominal value: give mode)"
                    ctx.fail(_join(ipath, "mode"), f"must be within [lower, upper] = "
                                                   f"[{v['lower']:g}, {v['upper']:g}], "
                                                   f"got {mode:g}{src}")
                v["mode"] = mode
        out.append(UncertainSpec(**v, nominal=nominal))
    return tuple(out)


def _read_correlation(value, uncertain, path, ctx):
    if value is None:
        return None
    normal = [u.parameter for u in uncertain if u.distribution == "normal"]
    n = len(normal)
    if n == 0:
        ctx.fail(path, "given, but there are no normal uncertain parameters")
    if not isinstance(value, list) or len(value) != n:
        ctx.fail(path, f"must be a {n}x{n} list of lists (one row per normal parameter: "
                       f"{', '.join(normal)})")
    num = Decl("float", ge=-1, le=1)
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != n:
            ctx.fail(_join(path, i), f"must be a list of {n} numbers, got {_show(row)}")
        rows.append(tuple(_check_value(num, x, _join(_join(path, i), j), ctx)
                          for j, x in enumerate(row)))
    c = np.array(rows)
    for i in range(n):
        if abs(c[i, i] - 1.0) > 1e-12:
            ctx.fail(_join(_join(path, i), i), f"diagonal must be 1, got {rows[i][i]!r}")
        for j in range(i):
            if abs(c[i, j] - c[j, i]) > 1e-12:
                ctx.fail(_join(_join(path, i), j),
                         f"not symmetric: {rows[i][j]!r} vs [{j}][{i}] = {rows[j][i]!r}")
    lam = float(np.linalg.eigvalsh(c).min())
    if lam < -1e-10:
        ctx.fail(path, f"not positive semidefinite (smallest eigenvalue {lam:.3g})")
    return tuple(rows)


# ---------------------------------------------------------------------------------------
# Analyses
# ---------------------------------------------------------------------------------------


@_spec
class TrackSpec(_Spec):
    """Mode tracking along the sweep."""

    modes: tuple[int, ...] | None = declare("int_list", default=None, ge=1,
                                            desc="1-based retained modes to track; null = all")
    max_step: float | None = declare("float", default=None, gt=0,
                                     desc="largest continuation step (parameter units)")
    method: str = declare("choice", default="exact", choices=("exact", "chord", "series"),
                          desc="Schur Newton of the track (and of casflutter flutter/uq's "
                               "onset search): exact = one factorisation per iterate; "
                               "series = the modal series, O(1) factorisations per shift "
                               "(3D Euler), exact residual checked at the ends and crossings")


@_spec
class FlutterSpec(_Spec):
    """Direct flutter (Hopf) solve."""

    parameter: str | None = declare("choice", default=None, choices=FLIGHT_PARAMETERS,
                                    desc="flight parameter of the Hopf solves and UQ flutter values; another "
                                         "family than the sweep's is solved from each crossing's "
                                         "flight condition; null = the sweep parameter")


@_spec
class EigenSpec(_Spec):
    """Nonlinear eigen-solver settings."""

    series_terms: int = declare("int", default=2, ge=1, desc="terms K of the shifted series (route 1, chord); modal "
                                 "series start with it and grow from their measured tail")
    refresh_ratio: float = declare("float", default=0.3, gt=0, lt=1, units="-",
                                   desc="refresh the shift when |lambda-lambda0|/d exceeds it")
    tol: float = declare("float", default=1e-10, ge=1e-15, le=1e-2, units="-",
                         desc="Newton residual tolerance")
    maxiter: int = declare("int", default=30, ge=1, le=1000, desc="Newton iteration limit")


@_spec
class UQSpec(_Spec):
    """Uncertainty propagation settings."""

    method: str = declare("choice", default="perturbation",
                          choices=("perturbation", "montecarlo", "interval", "fuzzy", "sobol",
                                   "pce"),
                          desc="propagation method")
    route: str = declare("choice", default="1", choices=("1", "2", "3", "all"),
                         desc='routes: "1", "2" (=1+2), "3" (=1+2+3) or "all"')
    samples: int = declare("int", default=250, ge=1, le=1_000_000, desc="Monte Carlo samples")
    seed: int = declare("int", default=0, ge=0, le=2**32 - 1, desc="random seed")
    sampling: str = declare("choice", default="random", choices=("random", "lhs"),
                            desc="sampling scheme")
    degree: int = declare("int", default=3, ge=1, le=10,
                          desc="pce: total degree of the Hermite polynomial chaos")


@_spec
class OutputSpec(_Spec):
    """Where results go."""

    directory: Path = declare("path", default="out",
                              desc="output folder (relative to the case file)")


@_spec
class AnalysesSpec(_Spec):
    """All analysis settings (every subsection optional)."""

    track: TrackSpec = nested("mode tracking")
    flutter: FlutterSpec = nested("flutter solve")
    eigen: EigenSpec = nested("eigen-solver")
    uq: UQSpec = nested("uncertainty propagation")
    output: OutputSpec = nested("output")


_ANALYSES = {"track": TrackSpec, "flutter": FlutterSpec, "eigen": EigenSpec, "uq": UQSpec,
             "output": OutputSpec}


def _read_analyses(mapping, structure, flight, path, ctx):
    mapping = _require_mapping(mapping, path, ctx, allow_none=True)
    _check_unknown(mapping, set(_ANALYSES), path, ctx)
    parts = {}
    for key, cls in _ANALYSES.items():
        parts[key] = cls(**_read_fields(cls, mapping.get(key), _join(path, key), ctx))
    modes = parts["track"].modes
    if modes is not None:
        for i, m in enumerate(modes):
            if m > structure.modes:
                ctx.fail(_join(path, f"track.modes[{i}]"),
                         f"must be <= retained modes ({structure.modes}), got {m}")
    fp = parts["flutter"].parameter
    if fp is None and flight.sweep is not None:
        parts["flutter"] = FlutterSpec(parameter=flight.sweep.parameter)
    elif fp == "altitude" and flight.condition().mach <= 0:
        ctx.fail(_join(path, "flutter.parameter"),
                 "altitude flutter search is at fixed Mach: give flight.mach > 0")
    return AnalysesSpec(**parts)


# ---------------------------------------------------------------------------------------
# Case
# ---------------------------------------------------------------------------------------


@_spec
class Case(_Spec):
    """A validated case. Build with :func:`load_case` or :func:`parse_case`."""

    name: str = declare("str", desc="case name")
    description: str = declare("str", default="", desc="free text")
    structure: (BeamSpec | TypicalSectionSpec | WingboxSpec | PlateSpec | NastranSpec
                | ModalSpec) = nested("structural model", required=True)
    aero: StripSpec | EulerSpec | Euler3DSpec | DlmSpec = nested("aerodynamic model",
                                                               required=True)
    flight: FlightSpec = nested("flight condition and sweep", required=True)
    uncertain: tuple[UncertainSpec, ...] = dataclasses.field(
        default=(), metadata={"nested": True, "desc": "uncertain structural parameters"})
    correlation: tuple[tuple[float, ...], ...] | None = nested(
        "correlation matrix of the normal parameters")
    analyses: AnalysesSpec = nested("analysis settings")
    source_path: Path | None = None

    def with_parameters(self, values: Mapping[str, float]) -> Case:
        """The case with structural PARAMETER values replaced (e.g. one sample).

        The uncertain-parameter specs are unchanged (they describe the distribution).
        Raises CaseError for unknown names or non-physical values.
        """
        source = str(self.source_path) if self.source_path else "<case>"
        return dataclasses.replace(
            self, structure=self.structure.with_parameters(values, source=source))

    def parameters(self) -> dict[str, float]:
        """Shortcut for ``self.structure.parameters()``."""
        return self.structure.parameters()


_TOP_REQUIRED = ("name", "structure", "aero", "flight")


def parse_case(mapping, source: str = "<string>", *, base_dir=None) -> Case:
    """Validate a mapping (e.g. parsed YAML) into a :class:`Case`.

    Parameters
    ----------
    mapping : Mapping
        The case content.
    source : str
        Name used at the start of every error message.
    base_dir : path-like, optional
        Folder that relative paths resolve against (None: keep them relative).

    Raises
    ------
    CaseError
        One line ``"<source>: <key.path>: <problem>"``.
    """
    ctx = _Ctx(str(source), Path(base_dir) if base_dir is not None else None)
    if mapping is None:
        ctx.fail("", "empty case")
    if not isinstance(mapping, Mapping):
        ctx.fail("", f"the top level must be a mapping, got {_show(mapping)}")
    mapping = _require_mapping(mapping, "", ctx)
    top = {"name", "description", "structure", "aero", "flight", "uncertain",
           "correlation", "analyses"}
    _check_unknown(mapping, top, "", ctx)
    for key in _TOP_REQUIRED:
        if mapping.get(key) is None:
            ctx.fail(key, "is required")
    head = _read_fields(Case, {k: mapping[k] for k in ("name", "description") if k in mapping},
                        "", ctx)
    structure = _read_structure(mapping["structure"], "structure", ctx)
    aero = _read_aero(mapping["aero"], "aero", ctx)
    flight = _read_flight(mapping["flight"], "flight", ctx)
    _check_models(structure, aero, flight, ctx)
    _check_imported(structure, aero, mapping.get("uncertain"), ctx)
    decls = _parameter_decls(structure)
    uncertain = _read_uncertain(mapping.get("uncertain"), structure, decls, "uncertain", ctx)
    correlation = _read_correlation(mapping.get("correlation"), uncertain, "correlation", ctx)
    analyses = _read_analyses(mapping.get("analyses"), structure, flight, "analyses", ctx)
    return Case(**head, structure=structure, aero=aero, flight=flight, uncertain=uncertain,
                correlation=correlation, analyses=analyses, source_path=None)


# strip theory with or without the Prandtl-Glauert factor is subsonic theory; an Euler
# steady state is computed at the case Mach, which must be > 0 (the solver divides by it)
# and is capped at 1.5 as a sanity bound -- docs/validation.md covers M 0.5-0.9 only
_EULER_MACH = (0.0, 1.5)


def _check_models(structure, aero, flight, ctx):
    """Rules that join the structure, aero and flight sections (the solvers' preconditions,
    checked before anything is built)."""
    mach = flight.condition().mach
    if isinstance(structure, WingboxSpec):
        _check_wingbox_models(structure, aero, ctx)
    if isinstance(aero, EulerSpec):
        if not isinstance(structure, TypicalSectionSpec):
            ctx.fail("aero.model", "euler is available for typical_section structures only")
        if flight.mach is None and flight.altitude_km is None:
            ctx.fail("flight.mach", "is required with aero.model euler and speed+density "
                                    "(the steady state is computed at that Mach)")
        lo, hi = _EULER_MACH
        if not lo < mach < hi:
            ctx.fail("flight.mach", f"must be within ({lo:g}, {hi:g}) for aero.model euler, "
                                    f"got {mach:g}")
    elif isinstance(aero, Euler3DSpec):
        if not isinstance(structure, (BeamSpec, WingboxSpec)):
            ctx.fail("aero.model", "euler3d needs a beam or wingbox structure (a wing "
                                   "planform)")
        if flight.mach is None and flight.altitude_km is None:
            ctx.fail("flight.mach", "is required with aero.model euler3d and speed+density "
                                    "(the steady state is computed at that Mach)")
        if not 0 < mach < 1:
            ctx.fail("flight.mach", f"must be within (0, 1) for aero.model euler3d (the "
                                    f"far-field condition is subsonic), got {mach:g}")
    elif isinstance(aero, StripSpec):
        if isinstance(structure, PlateSpec):
            ctx.fail("aero.model", "a plate structure needs aero.model dlm")
        # compressibility 'none' at Mach > 0.3 is accepted: the user asked for
        # incompressible strip theory, which is a (conservative) modelling choice
        if mach >= 1:
            ctx.fail("flight.mach", f"must be < 1 for strip theory (subsonic), got {mach:g}")
        if aero.compressibility == "prandtl_glauert" and not 0 < mach < 1:
            ctx.fail("flight.mach", f"must be within (0, 1) for compressibility "
                                    f"prandtl_glauert, got {mach:g}")
    elif isinstance(aero, DlmSpec):
        if isinstance(structure, PlateSpec):
            _check_plate_dlm(structure, aero, ctx)
        elif not isinstance(structure, (BeamSpec, WingboxSpec, NastranSpec, ModalSpec)):
            ctx.fail("aero.model", "dlm needs a beam or plate structure (a wing planform)")
        if mach >= 1:
            ctx.fail("flight.mach", f"must be < 1 for the doublet lattice (subsonic kernel), "
                                    f"got {mach:g}")


def _check_plate_dlm(structure, aero, ctx):
    """The doublet lattice takes a plate's outline: a straight trapezoid, the same taper and
    sweep when the case gives them, and the image of the plate's centre-plane symmetry."""
    pf = structure.planform
    if pf.kink is not None:
        ctx.fail("structure.planform.kink", "aero.model dlm has a straight trapezoidal "
                                            "planform: give no kink")
    taper = pf.tip_chord / pf.root_chord
    defaults = {f.name: f.metadata["decl"].default for f in dataclasses.fields(DlmSpec)
                if "decl" in f.metadata}
    for key, value in (("taper", taper), ("sweep_deg", pf.sweep_deg)):
        given = getattr(aero, key)
        if given != defaults[key] and abs(given - value) > 1e-9 * max(1.0, abs(value)):
            ctx.fail(f"aero.{key}", f"must match the plate planform ({value:.6g}) or be "
                                    f"omitted, got {given:g}")
    if taper > 1.0:
        ctx.fail("structure.planform.tip_chord", "aero.model dlm needs tip_chord <= "
                                                 "root_chord")
    if structure.symmetry != "none" and aero.symmetry != structure.symmetry:
        ctx.fail("aero.symmetry", f"must be {structure.symmetry} for the {structure.symmetry} "
                                  f"half model (structure.symmetry), got {aero.symmetry}")


def _parameter_decls(structure) -> dict[str, Decl]:
    if isinstance(structure, PlateSpec):
        return structure.parameter_decls()
    out = {n: d for n, d in _decls(type(structure)).items() if d.parameter}
    if isinstance(structure, BeamSpec):
        if structure.store is not None:
            out.update({f"store.{n}": d for n, d in _decls(StoreSpec).items() if d.parameter})
        for sp in structure.springs:
            out[f"springs.{sp.name}.stiffness"] = _decls(SpringSpec)["stiffness"]
    if isinstance(structure, WingboxSpec):
        out.update(_wingbox_parameter_decls(structure))
    if isinstance(structure, NastranSpec):
        out.update({n: _nastran_decl(n) for n, _ in structure.named_parameters})
    return out


# -- YAML 1.2-style loader --------------------------------------------------------------


#: a case file is a few kB; these limits make a wrong file (a log, a binary, a generated
#: bomb) fail fast instead of exhausting memory or the recursion limit
MAX_CASE_BYTES = 1_000_000
MAX_YAML_DEPTH = 32

_YAML_TAG = "tag:yaml.org,2002:"


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 ints (decimal only), floats (``1e5``) and booleans (only
    true/false), a nesting limit and one-line constructor errors."""

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_YAML_DEPTH} levels",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 reads 1:20 as 80 (base 60), 010 as 8 and 1_000 as 1000; YAML 1.2 (and every
# user) reads them as a string, 10 and a string: only plain decimal integers are ints
_Loader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in lst
         if tag not in (_YAML_TAG + "float", _YAML_TAG + "bool", _YAML_TAG + "int")]
    for ch, lst in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(_YAML_TAG + "int", re.compile(r"^[-+]?[0-9]+$"),
                              list("-+0123456789"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?
                  |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float, bool, type(None))):
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain scalar, got {_show(key)}",
                key_node.start_mark)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})",
                key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _construct_number(kind):
    """Constructor of ``!!int``/``!!float`` scalars (implicit or explicit tag) that reports a
    bad literal (``!!float abc``) as a YAML error with its line, not a Python ValueError."""
    def construct(loader, node):
        text = loader.construct_scalar(node)
        try:
            if kind == "int":
                if not re.fullmatch(r"[-+]?[0-9]+", text.strip()):
                    raise ValueError
                if len(text.strip()) > 30:  # beyond every bound (and Python's 4300 digits)
                    raise yaml.constructor.ConstructorError(
                        None, None, f"integer {text.strip()[:12]}... has {len(text.strip())} "
                                    "digits, beyond any value a case accepts", node.start_mark)
                return int(text)
            if text.strip().lower().lstrip("+-") in (".inf", ".nan"):
                return float(text.replace(".", "", 1))
            return float(text)
        except (ValueError, OverflowError):
            raise yaml.constructor.ConstructorError(
                None, None, f"{text!r} is not a YAML {kind}", node.start_mark) from None
    return construct


_Loader.add_constructor(_YAML_TAG + "int", _construct_number("int"))
_Loader.add_constructor(_YAML_TAG + "float", _construct_number("float"))


def _yaml_error(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return f"invalid YAML: {where}{problem}"


def load_case(path) -> Case:
    """Read and validate a YAML case file.

    Relative paths inside the case (``aero.cache_dir``, ``analyses.output.directory``)
    resolve against the folder of the case file.

    Raises
    ------
    CaseError
        File not found, empty file, YAML syntax error (with the line) or any schema
        problem; always one line ``"<file>: <key.path>: <problem>"``.
    """
    p = Path(path)
    case = parse_case(read_case_mapping(p), str(path), base_dir=p.resolve().parent)
    return dataclasses.replace(case, source_path=p.resolve())


def read_case_mapping(path) -> dict:
    """The YAML mapping of a case file, read as :func:`load_case` reads it (numbers such as
    ``9.77e6`` are floats, duplicate keys are refused), not yet validated: for scripts
    that change a section before :func:`parse_case`.

    Raises
    ------
    CaseError
        File not found, not a regular file, empty, or a YAML error (with the line).
    """
    source = str(path)
    p = Path(path)
    ctx = _Ctx(source, None)
    # stat first: opening a FIFO blocks until a writer comes, /dev/zero never ends
    try:
        info = os.stat(p)
    except FileNotFoundError:
        ctx.fail("", "file not found")
    except (OSError, ValueError) as exc:
        ctx.fail("", f"cannot read: {exc}")
    if stat.S_ISDIR(info.st_mode):
        ctx.fail("", "is a folder, not a case file")
    if not stat.S_ISREG(info.st_mode):
        ctx.fail("", "is not a regular file (a device, pipe or socket), not a case file")
    if info.st_size > MAX_CASE_BYTES:
        ctx.fail("", f"is {info.st_size} bytes; a case file is at most {MAX_CASE_BYTES}")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        ctx.fail("", f"cannot read: {exc}")
    if not text.strip():
        ctx.fail("", "empty file")
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        ctx.fail("", _yaml_error(exc))
    except (ValueError, TypeError, AttributeError, RecursionError) as exc:
        # PyYAML's own constructors (e.g. a malformed !!timestamp or !!binary) raise these
        ctx.fail("", f"invalid YAML: {type(exc).__name__}: {exc}")
    if data is None:
        ctx.fail("", "empty file (only comments)")
    return data


_SCHEMA_SECTIONS = (
    ("", "Case"), ("structure (model: beam)", "BeamSpec"), ("structure.store", "StoreSpec"),
    ("structure.springs.<name>", "SpringSpec"),
    ("structure (model: typical_section)", "TypicalSectionSpec"),
    ("structure (model: wingbox)", "WingboxSpec"),
    ("structure.distributed.<name>", "DistributedMassSpec"),
    ("structure.masses.<name>", "LumpedMassSpec"),
    ("structure (model: nastran)", "NastranSpec"), ("structure (model: modal)", "ModalSpec"),
    ("structure (model: plate)", "PlateSpec"), ("structure.planform", "PlanformSpec"),
    ("structure.mesh", "PlateMeshSpec"), ("structure.regions.<name>", "PlateRegionSpec"),
    ("structure.points.<name>", "PlatePointSpec"),
    ("structure.masses.<name> (plate)", "PlateMassSpec"),
    ("structure.links.<name>", "PlateLinkSpec"), ("structure.springs.<name> (plate)", "PlateSpringSpec"),
    ("aero (model: strip)", "StripSpec"), ("aero.section", "SectionSpec"),
    ("aero (model: euler)", "EulerSpec"), ("aero (model: euler3d)", "Euler3DSpec"),
    ("aero (model: dlm)", "DlmSpec"),
    ("flight", "FlightSpec"), ("flight.sweep", "SweepSpec"),
    ("uncertain[i]", "UncertainSpec"), ("analyses", "AnalysesSpec"),
    ("analyses.track", "TrackSpec"), ("analyses.flutter", "FlutterSpec"),
    ("analyses.eigen", "EigenSpec"), ("analyses.uq", "UQSpec"), ("analyses.output", "OutputSpec"),
)


def _section_key(title: str) -> str:
    """``"structure (model: beam)"`` -> ``"structure.beam"``; ``""`` -> ``"top"``."""
    if not title:
        return "top"
    m = re.fullmatch(r"(\S+) \(model: (\w+)\)", title)
    return f"{m.group(1)}.{m.group(2)}" if m else title


def schema_sections() -> tuple[str, ...]:
    """Names accepted by :func:`describe_schema` (e.g. ``"structure.beam"``, ``"flight"``)."""
    return tuple(_section_key(t) for t, _ in _SCHEMA_SECTIONS)


def _schema_rows(cls) -> list[tuple[str, str, str, str, str, str]]:
    """``(key, type, default, bounds, units, description)`` per field of a spec."""
    rows = []
    for key, kind, default, bounds, rest in cls.fields_doc():
        if key == "name" and cls in (SpringSpec, DistributedMassSpec, LumpedMassSpec,
                                     PlateRegionSpec, PlatePointSpec, PlateMassSpec,
                                     PlateLinkSpec, PlateSpringSpec):
            continue
        units, _, desc = rest.partition(" -- ") if kind != "section" else ("", "", rest)
        default = default.replace("default ", "")
        rows.append((key, kind, default, bounds, units.strip() or "-", desc.strip()))
    return rows


def describe_schema(section: str | None = None) -> str:
    """The case schema as a text table per section: key, type, default, bounds, units and
    description of every field (``section``: one of :func:`schema_sections`)."""
    head = ("key", "type", "default", "bounds", "units", "description")
    lines = []
    for title, cls_name in _SCHEMA_SECTIONS:
        if section is not None and _section_key(title) != section:
            continue
        rows = [head] + _schema_rows(globals()[cls_name])
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        lines.append(f"[{title or 'top level'}]")
        for r in rows:
            lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(r[:5], widths)) + "  "
                         + r[5])
        lines.append("")
    return "\n".join(lines).rstrip()


def schema_markdown() -> str:
    """docs/cases.md: the schema as Markdown tables (regenerate with
    ``casflutter schema --markdown > docs/cases.md``)."""
    out = ["# Case files", "",
           "Generated from the schema in `casflutter/case.py` by "
           "`casflutter schema --markdown > docs/cases.md`; do not edit by hand "
           "(`tests/test_schema_docs.py` fails when this file is out of date).", "",
           "Every numeric field has a finite range; cross-field rules (a store within a "
           "chord of the section, retained modes <= free DOFs, the Mach range of each "
           "aerodynamic model, ...) are checked at load time too. Bad input is one line "
           "`<file>: <key.path>: <problem>`, exit code 2.", ""]
    for title, cls_name in _SCHEMA_SECTIONS:
        cls = globals()[cls_name]
        out += [f"## {title or 'top level'}", "", (cls.__doc__ or "").strip().splitlines()[0],
                "", "| key | type | default | bounds | units | description |",
                "|---|---|---|---|---|---|"]
        for row in _schema_rows(cls):
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in row) + " |")
        out.append("")
    return "\n".join(out)
