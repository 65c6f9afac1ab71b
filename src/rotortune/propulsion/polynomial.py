"""Polynomial unit models: thrust, torque and current as polynomials in duty and voltage.

A single unit uses orders (duty, voltage), default (3, 1); the coaxial baseline uses orders
(duty_upper, duty_lower, voltage), default (3, 3, 1). Terms are the full tensor product of the
powers, coefficients are in the raw inputs (duty in [0, 1], volts) so they can be read.

Examples
--------
>>> from rotortune.propulsion.model import ValidityBox
>>> exponents((2, 1)).tolist()  # (duty power, voltage power) of each term
[[0, 0], [0, 1], [1, 0], [1, 1], [2, 0], [2, 1]]
>>> design_matrix(np.array([[0.5, 20.0]]), (2, 1))
array([[ 1.  , 20.  ,  0.5 , 10.  ,  0.25,  5.  ]])
>>> coef = {"thrust_n": np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])}  # T = duty² V
>>> m = PolynomialModel("single", ValidityBox((0.0, 21.0), (1.0, 25.2)), {}, (2, 1), coef)
>>> m.thrust([0.5, 1.0], 24.0), m.outputs, m.extrapolated([0.5, 0.5], [24.0, 30.0])
(array([ 6., 24.]), ('thrust_n',), array([False,  True]))
>>> m.torque(0.5, 24.0)
Traceback (most recent call last):
    ...
KeyError: 'this model has no torque_nm (fitted: thrust_n)'
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotortune.propulsion.model import UnitModel


def exponents(orders: tuple[int, ...]) -> np.ndarray:
    """All exponent tuples of the tensor-product basis, shape (n_terms, n_inputs), C order."""
    return np.array(list(itertools.product(*(range(o + 1) for o in orders))), dtype=int)


def design_matrix(x: np.ndarray, orders: tuple[int, ...]) -> np.ndarray:
    """Columns prod_j x_j**p_j for every exponent tuple p; `x` has shape (n, len(orders))."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    e = exponents(orders)
    return np.prod(x[:, None, :] ** e[None, :, :], axis=2)


@dataclass(frozen=True)
class PolynomialModel(UnitModel):
    """Tensor-product polynomial of (duty[, duty_lower], voltage).

    Attributes
    ----------
    orders : tuple of int
        Highest power of every input, e.g. (3, 1) for a single unit.
    coefficients : dict of str -> ndarray
        Per output, an array of shape ``tuple(o + 1 for o in orders)``: element
        ``[i, j]`` multiplies ``duty**i * voltage**j``.
    """

    orders: tuple[int, ...] = (3, 1)
    coefficients: dict[str, np.ndarray] | None = None

    family = "polynomial"

    def _coefficients(self) -> dict[str, np.ndarray]:
        # None is only the dataclass default (fields after `report` need one): a bug
        if self.coefficients is None:
            raise ValueError("PolynomialModel built without coefficients")
        return self.coefficients

    @property
    def outputs(self) -> tuple[str, ...]:
        return tuple(self._coefficients())

    def _evaluate(self, x: np.ndarray, output: str) -> np.ndarray:
        coefficients = self._coefficients()
        if output not in coefficients:
            raise KeyError(f"this model has no {output} (fitted: {', '.join(self.outputs)})")
        return design_matrix(x, self.orders) @ coefficients[output].ravel()

    def to_dict(self) -> dict[str, Any]:
        return {"orders": list(self.orders),
                "coefficients": {k: v.tolist() for k, v in self._coefficients().items()}}

    @classmethod
    def from_dict(cls, kind, validity, report, d: dict[str, Any]) -> PolynomialModel:
        orders = tuple(int(o) for o in d["orders"])
        shape = tuple(o + 1 for o in orders)
        coef = {k: np.asarray(v, dtype=float).reshape(shape) for k, v in d["coefficients"].items()}
        return cls(kind, validity, report, orders, coef)
