"""Minimal real-rational transfer functions in s for the frequency-domain checks.

Coefficients are stored in ascending powers of s (numpy.polynomial convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P


def _trim(c: np.ndarray) -> np.ndarray:
    c = np.atleast_1d(np.asarray(c, dtype=float))
    nz = np.flatnonzero(c != 0.0)
    return c[: nz[-1] + 1] if nz.size else np.zeros(1)


@dataclass(frozen=True)
class Rational:
    """num(s) / den(s)."""

    num: np.ndarray
    den: np.ndarray

    @staticmethod
    def poly(*coeffs_ascending: float) -> "Rational":
        """Polynomial c0 + c1 s + c2 s^2 + ..."""
        return Rational(_trim(np.array(coeffs_ascending, dtype=float)), np.ones(1))

    @staticmethod
    def const(c: float) -> "Rational":
        return Rational.poly(c)

    def _lift(self, other: "Rational | float") -> "Rational":
        return other if isinstance(other, Rational) else Rational.const(float(other))

    def __add__(self, other: "Rational | float") -> "Rational":
        o = self._lift(other)
        return Rational(P.polyadd(P.polymul(self.num, o.den), P.polymul(o.num, self.den)),
                        P.polymul(self.den, o.den)).simplify()

    __radd__ = __add__

    def __neg__(self) -> "Rational":
        return Rational(-self.num, self.den)

    def __sub__(self, other: "Rational | float") -> "Rational":
        return self + (-self._lift(other))

    def __rsub__(self, other: "Rational | float") -> "Rational":
        return self._lift(other) - self

    def __mul__(self, other: "Rational | float") -> "Rational":
        o = self._lift(other)
        return Rational(P.polymul(self.num, o.num), P.polymul(self.den, o.den)).simplify()

    __rmul__ = __mul__

    def __truediv__(self, other: "Rational | float") -> "Rational":
        o = self._lift(other)
        return Rational(P.polymul(self.num, o.den), P.polymul(self.den, o.num)).simplify()

    def simplify(self) -> "Rational":
        """Cancel common powers of s and normalise the leading denominator coefficient."""
        num, den = _trim(self.num), _trim(self.den)
        while num.size > 1 and den.size > 1 and num[0] == 0.0 and den[0] == 0.0:
            num, den = num[1:], den[1:]
        scale = den[-1]
        return Rational(num / scale, den / scale)

    def __call__(self, s: complex | np.ndarray) -> np.ndarray:
        return P.polyval(s, self.num) / P.polyval(s, self.den)

    def poles(self) -> np.ndarray:
        return P.polyroots(self.den) if self.den.size > 1 else np.zeros(0, dtype=complex)

    def relative_degree(self) -> int:
        return (_trim(self.den).size - 1) - (_trim(self.num).size - 1)


S = Rational.poly(0.0, 1.0)
"""The Laplace variable s."""
