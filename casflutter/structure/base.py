"""Parameter-affine structural models: K(theta), M(theta) as CasADi expressions of names.

Every model here writes its matrices as sums ``sum_k c_k(theta) A_k`` of constant sparse
matrices A_k with scalar coefficients c_k that are CasADi expressions of the *named*
parameters. That keeps assembly out of the symbolic graph (only m scalars are symbolic) and
makes any case parameter uncertain without code changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np
import scipy.sparse as sp

__all__ = ["AffineTerm", "ParametricStructure"]


@dataclass(frozen=True)
class AffineTerm:
    """One term ``coefficient(theta) * matrix`` of K or M.

    ``weight`` (mass terms, optional; (n,)): the term's generalised force per unit
    ``coefficient`` when every point of the structure, its clamped nodes included,
    accelerates rigidly upward at 1 m/s^2 -- the free rows of the unconstrained term
    matrix times the rigid translation. The weight at load factor n is then
    ``-n g sum_k c_k(theta) weight_k`` (:meth:`ParametricStructure.weight_function`).
    """

    coefficient: Callable[[dict], object]   # named parameters (SX or float) -> scalar
    matrix: sp.csr_matrix
    weight: np.ndarray | None = None


@dataclass(frozen=True)
class ParametricStructure:
    """A structural model with named parameters and affine K, M.

    Attributes
    ----------
    parameters : dict
        Nominal values of the named parameters, in the order of the packed vector.
    stiffness_terms, mass_terms : tuple of AffineTerm
        K(theta) = sum of stiffness terms, M(theta) = sum of mass terms; (n, n) each.
    dof_labels : tuple of str
        One label per FE DOF, e.g. ``"w@3.05"``, ``"theta@6.10"``.
    """

    parameters: dict
    stiffness_terms: tuple
    mass_terms: tuple
    dof_labels: tuple
    _functions: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    @property
    def ndof(self) -> int:
        return len(self.dof_labels)

    def pack(self, values: dict | None = None) -> np.ndarray:
        """Named values (missing ones take the nominal) -> packed vector (n_theta,)."""
        values = {} if values is None else values
        unknown = set(values) - set(self.parameters)
        if unknown:
            raise KeyError(f"unknown structural parameter(s): {', '.join(sorted(unknown))}")
        return np.array([float(values.get(k, v)) for k, v in self.parameters.items()])

    def unpack(self, vector) -> dict:
        """Packed vector (numeric or CasADi) -> dict name -> entry."""
        return {name: vector[i] for i, name in enumerate(self.parameters)}

    def index(self, name: str) -> int:
        return list(self.parameters).index(name)

    def matrices_function(self) -> ca.Function:
        """CasADi Function ``theta (n_theta,) -> (K, M)`` (dense, n x n)."""
        if "KM" not in self._functions:
            theta = ca.SX.sym("theta", len(self.parameters))
            named = self.unpack(theta)
            K = _affine_sum(self.stiffness_terms, named, self.ndof)
            M = _affine_sum(self.mass_terms, named, self.ndof)
            self._functions["KM"] = ca.Function("KM", [theta], [K, M], ["theta"], ["K", "M"])
        return self._functions["KM"]

    @property
    def has_weight(self) -> bool:
        """Whether every mass term carries its rigid-translation load (``weight``)."""
        return all(t.weight is not None for t in self.mass_terms)

    def weight_function(self) -> ca.Function:
        """CasADi Function ``theta -> (n,)``: the consistent load of a unit upward rigid
        acceleration, sum_k c_k(theta) weight_k (kg; the weight is -n g times it)."""
        if not self.has_weight:
            raise ValueError("this structure's mass terms carry no rigid-translation load")
        if "W" not in self._functions:
            theta = ca.SX.sym("theta", len(self.parameters))
            named = self.unpack(theta)
            total = ca.SX(self.ndof, 1)
            for term in self.mass_terms:
                total = total + term.coefficient(named) * ca.DM(np.asarray(term.weight, float))
            self._functions["W"] = ca.Function("W", [theta], [total], ["theta"], ["W"])
        return self._functions["W"]

    def matrices(self, theta=None):
        """Numeric (K, M) as dense arrays at packed ``theta`` (default nominal)."""
        theta = self.pack() if theta is None else np.asarray(theta, dtype=float)
        named = self.unpack(theta)
        K = sum(float(t.coefficient(named)) * t.matrix for t in self.stiffness_terms)
        M = sum(float(t.coefficient(named)) * t.matrix for t in self.mass_terms)
        return K.toarray(), M.toarray()


def _affine_sum(terms, named, n):
    total = ca.SX(n, n)
    for term in terms:
        total = total + term.coefficient(named) * ca.DM(term.matrix)
    return total
