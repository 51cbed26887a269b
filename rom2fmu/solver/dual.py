"""Forward-mode dual numbers over numpy arrays: each equation is written once.

Blocks state their residuals with ordinary arithmetic and numpy functions. Evaluated on
plain arrays this gives the residual; evaluated on ``Dual`` unknowns it also gives the exact
derivative with respect to every local unknown, which the assembler scatters into the
Jacobian. Written here rather than taken from a library because the only needs are a
handful of elementwise operations on small arrays with sparse (per-unknown) seeds, where a
general AD package would cost far more per call than the arithmetic itself.

``grad`` maps a seed key (any hashable; the assembler uses ``(unknown_index, is_rate)``)
to the derivative array (or scalar) with respect to that seed.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

Grad = dict[Any, Any]


def _merge(a: Grad, b: Grad, fa: Any, fb: Any) -> Grad:
    """fa * a + fb * b for two gradient dicts (``None`` factor means 1)."""
    out: Grad = {k: (v if fa is None else fa * v) for k, v in a.items()}
    for k, v in b.items():
        term = v if fb is None else fb * v
        out[k] = out[k] + term if k in out else term
    return out


def _scale(a: Grad, f: Any) -> Grad:
    return {k: f * v for k, v in a.items()}


class Dual:
    """A value with derivatives: ``val`` (array or float) and ``grad`` (seed -> derivative)."""

    __slots__ = ("val", "grad")
    __array_priority__ = 1000.0

    def __init__(self, val: Any, grad: Grad | None = None) -> None:
        self.val = val
        self.grad = grad if grad is not None else {}

    # arithmetic ---------------------------------------------------------------------
    def __add__(self, other: Any) -> "Dual":
        if isinstance(other, Dual):
            return Dual(self.val + other.val, _merge(self.grad, other.grad, None, None))
        return Dual(self.val + other, dict(self.grad))

    __radd__ = __add__

    def __sub__(self, other: Any) -> "Dual":
        if isinstance(other, Dual):
            return Dual(self.val - other.val, _merge(self.grad, other.grad, None, -1.0))
        return Dual(self.val - other, dict(self.grad))

    def __rsub__(self, other: Any) -> "Dual":
        return Dual(other - self.val, _scale(self.grad, -1.0))

    def __neg__(self) -> "Dual":
        return Dual(-self.val, _scale(self.grad, -1.0))

    def __pos__(self) -> "Dual":
        return self

    def __mul__(self, other: Any) -> "Dual":
        if isinstance(other, Dual):
            return Dual(self.val * other.val, _merge(self.grad, other.grad, other.val, self.val))
        return Dual(self.val * other, _scale(self.grad, other))

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> "Dual":
        if isinstance(other, Dual):
            inv = 1.0 / other.val
            val = self.val * inv
            return Dual(val, _merge(self.grad, other.grad, inv, -val * inv))
        return Dual(self.val / other, _scale(self.grad, 1.0 / other))

    def __rtruediv__(self, other: Any) -> "Dual":
        val = other / self.val
        return Dual(val, _scale(self.grad, -val / self.val))

    def __pow__(self, exponent: Any) -> "Dual":
        if isinstance(exponent, Dual):
            val = self.val ** exponent.val
            return Dual(val, _merge(self.grad, exponent.grad, exponent.val * self.val ** (exponent.val - 1),
                                    val * np.log(self.val)))
        return Dual(self.val ** exponent, _scale(self.grad, exponent * self.val ** (exponent - 1)))

    def __rpow__(self, base: Any) -> "Dual":
        val = base ** self.val
        return Dual(val, _scale(self.grad, val * np.log(base)))

    def __abs__(self) -> "Dual":
        return Dual(np.abs(self.val), _scale(self.grad, np.sign(self.val)))

    # comparisons act on values (for np.where-style branching) -------------------------
    def __lt__(self, other: Any) -> Any:
        return self.val < value(other)

    def __le__(self, other: Any) -> Any:
        return self.val <= value(other)

    def __gt__(self, other: Any) -> Any:
        return self.val > value(other)

    def __ge__(self, other: Any) -> Any:
        return self.val >= value(other)

    # numpy functions ----------------------------------------------------------------
    def __array_ufunc__(self, ufunc: np.ufunc, method: str, *inputs: Any, **kwargs: Any) -> Any:
        if method != "__call__" or kwargs:
            return NotImplemented
        rule = _UNARY.get(ufunc)
        if rule is not None and len(inputs) == 1:
            x = inputs[0]
            val, deriv = rule(x.val)
            return Dual(val, _scale(x.grad, deriv)) if deriv is not None else Dual(val, {})
        binary = _BINARY.get(ufunc)
        if binary is not None and len(inputs) == 2:
            return binary(*inputs)
        return NotImplemented


def value(x: Any) -> Any:
    """The value of ``x`` without its derivatives: a Dual's ``val``, a traced value's
    ``detach()`` (``trace.py``), anything else unchanged."""
    if isinstance(x, Dual):
        return x.val
    detach = getattr(x, "detach", None)
    return detach() if detach is not None else x


def _sqrt(v: Any) -> tuple[Any, Any]:
    r = np.sqrt(v)
    return r, 0.5 / r


def _tanh(v: Any) -> tuple[Any, Any]:
    r = np.tanh(v)
    return r, 1.0 - r * r


def _exp(v: Any) -> tuple[Any, Any]:
    r = np.exp(v)
    return r, r


_UNARY: dict[np.ufunc, Callable[[Any], tuple[Any, Any]]] = {
    np.sqrt: _sqrt,
    np.tanh: _tanh,
    np.exp: _exp,
    np.log: lambda v: (np.log(v), 1.0 / v),
    np.cos: lambda v: (np.cos(v), -np.sin(v)),
    np.sin: lambda v: (np.sin(v), np.cos(v)),
    np.absolute: lambda v: (np.abs(v), np.sign(v)),
    np.negative: lambda v: (-v, -1.0),
    np.sign: lambda v: (np.sign(v), None),
    np.square: lambda v: (v * v, 2.0 * v),
}


def _maximum(a: Any, b: Any) -> Dual:
    """Elementwise max; the derivative follows the larger argument (the first on ties)."""
    av, bv = value(a), value(b)
    pick_a = av >= bv
    ga = a.grad if isinstance(a, Dual) else {}
    gb = b.grad if isinstance(b, Dual) else {}
    return Dual(np.where(pick_a, av, bv), _merge(ga, gb, np.where(pick_a, 1.0, 0.0), np.where(pick_a, 0.0, 1.0)))


def _minimum(a: Any, b: Any) -> Dual:
    return -_maximum(-a if isinstance(a, Dual) else -np.asarray(a), -b if isinstance(b, Dual) else -np.asarray(b))


_BINARY: dict[np.ufunc, Callable[[Any, Any], Dual]] = {
    np.maximum: _maximum,
    np.minimum: _minimum,
    np.add: lambda a, b: Dual(value(a)) + b if not isinstance(a, Dual) else a + b,
    np.subtract: lambda a, b: (a - b) if isinstance(a, Dual) else (b.__rsub__(a)),
    np.multiply: lambda a, b: a * b if isinstance(a, Dual) else b * a,
    np.true_divide: lambda a, b: a / b if isinstance(a, Dual) else b.__rtruediv__(a),
    np.power: lambda a, b: a ** b if isinstance(a, Dual) else b.__rpow__(a),
}


def where(cond: Any, a: Any, b: Any) -> Any:
    """``np.where`` that keeps derivatives of whichever branch is taken."""
    if not isinstance(a, Dual) and not isinstance(b, Dual):
        return np.where(cond, a, b)
    ga = a.grad if isinstance(a, Dual) else {}
    gb = b.grad if isinstance(b, Dual) else {}
    mask = np.asarray(cond, dtype=float)
    return Dual(np.where(cond, value(a), value(b)), _merge(ga, gb, mask, 1.0 - mask))
