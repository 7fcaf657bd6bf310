"""Checked input values: the numbers and names flexbase reads (TOML files, the command line, the API), one helper per
kind.

Every number passes :func:`as_float_array` (finite, at most :data:`MAX_MAGNITUDE` in magnitude, not true/false or
text, which numpy would read as numbers), with :func:`scalar`, :func:`per_axis`, :func:`square_matrix` and
:func:`check_finite_positive` for its shape and sign; a name passes :func:`choice`.  A bad value is a one-line
:class:`~flexbase.errors.FlexbaseError` naming the field.
"""

from __future__ import annotations

import numpy as np

from .errors import FlexbaseError

#: Largest magnitude of a number flexbase reads, in SI units: no robot, start state, path or setting needs more, and
#: beyond it products in the dynamics overflow (1.8e308 is the largest double) or swamp every other term.
MAX_MAGNITUDE = 1e15


def check_finite_positive(name: str, values, allow_zero: bool = False) -> np.ndarray:
    """Return ``values`` as a float array after checking it is finite and positive (see :func:`as_float_array`).

    Raises
    ------
    FlexbaseError
        Naming ``name`` when a value is NaN, infinite, or not positive.
    """
    arr = as_float_array(name, values)
    if allow_zero:
        if np.any(arr < 0):
            raise FlexbaseError(f"{name}: must be >= 0, got {arr.tolist()}")
    elif np.any(arr <= 0):
        raise FlexbaseError(f"{name}: must be > 0, got {arr.tolist()}")
    return arr


def as_float_array(name: str, values, length: int | None = None, limit: float | None = MAX_MAGNITUDE) -> np.ndarray:
    """Convert ``values`` to a finite float array of magnitudes up to ``limit``, optionally of a given length.

    ``limit=None`` only for a value whose size does not matter (a direction, scaled before it is normalised).

    Raises
    ------
    FlexbaseError
        Naming ``name`` for non-numbers (true/false and strings included, which numpy would read as numbers), NaN,
        inf or magnitudes above ``limit``, or a wrong length.
    """
    if _holds(values, (bool, np.bool_), "b"):
        raise FlexbaseError(f"{name}: must be a number or a list of numbers, not true/false, got {values!r}")
    if _holds(values, (str, bytes), "US"):
        raise FlexbaseError(f"{name}: must be a number or a list of numbers, not text in quotes, got {values!r}")
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise FlexbaseError(f"{name}: must be a number or a list of numbers, got {values!r}") from None
    if not np.all(np.isfinite(arr)):
        raise FlexbaseError(f"{name}: must be finite (no NaN or inf), got {arr.tolist()}")
    if limit is not None and np.any(np.abs(arr) > limit):
        raise FlexbaseError(f"{name}: must be at most {limit:g} in magnitude (SI units), got {arr.tolist()}")
    if length is not None:
        if arr.ndim == 0:
            raise FlexbaseError(f"{name}: must be a list of {length} numbers, got one number")
        if arr.ndim != 1:
            raise FlexbaseError(
                f"{name}: must be a flat list of {length} numbers, got a nested list of shape {arr.shape}"
            )
        if arr.shape != (length,):
            raise FlexbaseError(f"{name}: must have {length} values, got {arr.size}")
    return arr


def _holds(values, types: tuple, kinds: str) -> bool:
    """Whether ``values`` is or holds (in nested lists) an instance of ``types``, or is an array of a dtype kind in
    ``kinds``."""
    if isinstance(values, np.ndarray):
        return values.dtype.kind in kinds or (values.dtype.kind == "O" and _holds(values.tolist(), types, kinds))
    if isinstance(values, types):
        return True
    return isinstance(values, (list, tuple)) and any(_holds(v, types, kinds) for v in values)


def choice(name: str, value, allowed) -> str:
    """``value`` if it is one of the names ``allowed`` (a string; TOML may give a list or a number instead).

    Raises
    ------
    FlexbaseError
        Naming ``name`` and the allowed names otherwise.
    """
    if not isinstance(value, str) or value not in allowed:
        raise FlexbaseError(f"{name}: unknown {value!r}; allowed: {', '.join(allowed)}")
    return value


def scalar(name: str, value) -> float:
    """A single finite number (not a list, not a bool).

    Raises
    ------
    FlexbaseError
        Naming ``name`` otherwise.
    """
    arr = as_float_array(name, value)
    if arr.ndim != 0:
        raise FlexbaseError(f"{name}: must be a single number, got {np.asarray(value).tolist()!r}")
    return float(arr)


def per_axis(name: str, value, length: int) -> np.ndarray:
    """A scalar broadcast to ``length`` values, or a list of exactly ``length`` values."""
    arr = as_float_array(name, value)
    if arr.ndim == 0:
        return np.full(length, float(arr))
    return as_float_array(name, value, length)


def inertia_matrix(name: str, value, definite: bool = True) -> np.ndarray:
    """A rotational inertia (3, 3) [kg m^2] from 3 principal values or a 3x3 list, checked symmetric positive
    definite (``definite=False``: semi-definite, a point mass's zero allowed) and a body's: each principal
    moment at most the sum of the other two.

    Raises
    ------
    FlexbaseError
        Naming ``name`` for another shape, an asymmetric matrix, a negative (or, if ``definite``, zero)
        principal moment, or moments that break the triangle inequality.
    """
    inertia = as_float_array(name, value)
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    if inertia.shape != (3, 3):
        raise FlexbaseError(f"{name}: must be 3 principal values or a 3x3 list [kg m^2], got shape {inertia.shape}")
    principal = np.linalg.eigvalsh((inertia + inertia.T) / 2) if np.allclose(inertia, inertia.T) else None
    if principal is None or np.any(principal <= 0 if definite else principal < 0):
        raise FlexbaseError(f"{name}: must be symmetric positive {'' if definite else 'semi-'}definite, got "
                            f"{inertia.tolist()}")
    if principal[2] > (principal[0] + principal[1]) * (1 + 1e-9):  # ascending: the largest vs the sum of the others
        raise FlexbaseError(
            f"{name}: principal moments {principal.tolist()} kg m^2 break the triangle inequality (the "
            "largest exceeds the sum of the other two), which no body's mass distribution gives; allowed: "
            "moments with each at most the sum of the other two"
        )
    return inertia


def square_matrix(name: str, value, size: int) -> np.ndarray:
    """A scalar (times identity), a list of ``size`` diagonal values, or a size-by-size matrix."""
    arr = as_float_array(name, value)
    if arr.ndim == 0:
        return float(arr) * np.eye(size)
    if arr.shape == (size,):
        return np.diag(arr)
    if arr.shape == (size, size):
        return arr
    raise FlexbaseError(f"{name}: must be a scalar, {size} values or a {size}x{size} matrix, got shape {arr.shape}")
