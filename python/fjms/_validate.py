"""Argument conversion shared by the facades over the Rust core (internal)."""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

from .errors import ParameterError, ShapeError


def as_float_array(name: str, value: Any, ndim: int | None = None) -> np.ndarray:
    """``np.asarray(value, float)`` as a C-contiguous float64 array, errors naming ``name``.

    Anything numpy converts is accepted (lists, ints, any memory layout; a strided view is copied,
    never misread). Complex or non-numeric input raises :class:`ParameterError`; a wrong number of
    dimensions raises :class:`ShapeError` (exact shapes are checked by the Rust core).
    """
    if isinstance(value, np.ndarray) and np.iscomplexobj(value):
        raise ParameterError(f"{name} must be real-valued, got dtype {value.dtype}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ParameterError(f"{name} must be an array of real numbers ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise ShapeError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_float(name: str, value: Any) -> float:
    """A real scalar (bool, str, complex and arrays refused); NaN/inf are passed on for the core to
    reject with its bound."""
    if isinstance(value, (bool, np.bool_, complex, str, bytes)) or (isinstance(value, np.ndarray) and value.ndim):
        raise ParameterError(f"{name} must be a real number, got {_short(value)}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a real number, got {_short(value)}") from None


def as_int(name: str, value: Any, *, minimum: int, maximum: int) -> int:
    """An integer in ``[minimum, maximum]`` (bool and non-integral floats refused)."""
    if isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be an integer, got {_short(value)}")
    try:
        ivalue = operator.index(value)
    except TypeError:
        raise ParameterError(f"{name} must be an integer, got {_short(value)}") from None
    if not minimum <= ivalue <= maximum:
        raise ParameterError(f"{name} must be >= {minimum} and <= {maximum}, got {ivalue}")
    return ivalue


def finite_array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A finite, real float64 copy of ``value`` of exactly ``shape``.

    Strings, complex values (``np.array(complex, float)`` would only warn and drop the imaginary
    part) and non-numeric input raise :class:`ParameterError`; another shape raises
    :class:`ShapeError`; NaN/inf raise :class:`ParameterError`. Every message names ``name``.
    """
    if isinstance(value, (str, bytes, complex)) or np.iscomplexobj(value):
        raise ParameterError(f"{name} must be a real array of shape {shape}, got {type(value).__name__}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a real array of shape {shape}") from None
    if arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite (no NaN/inf)")
    return arr


def real_array(name: str, value: Any, context: str = "") -> np.ndarray:
    """``numpy.asarray(value, float)`` for real numeric input, else :class:`ParameterError` naming ``name``.

    Strings, complex values (which numpy would only warn about and truncate) and anything numpy cannot
    convert are refused: "``name`` must be a real array ``context``, got ...". No shape or finiteness
    check (callers add theirs with their own bounds).
    """
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise ParameterError(f"{name} must be a real array{context}, got {_short(value)}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array{context}, got {_short(value)}") from None
