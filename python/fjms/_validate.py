"""Argument checks shared by the package (internal): the facades over the Rust core, the model, the LMI layer
and the closed loop. Lowest layer beside errors and _io: imports only numpy and fjms.errors."""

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


# -- scalar and choice checks of fjms.lmi (and whoever needs the same bounds) -----------------------


def real_scalar(name: str, value: Any, bound: str = "") -> float:
    """A real scalar as float: bool, str, bytes, complex and arrays with ndim > 0 raise
    :class:`ParameterError` ("``name`` must be a real number``bound``, got ..."). NaN/inf are passed
    on: the caller checks finiteness with its own bound."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or (
        isinstance(value, np.ndarray) and (value.ndim != 0 or np.iscomplexobj(value))
    ):
        raise ParameterError(f"{name} must be a real number{bound}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number{bound}, got {value!r}") from None


def nonneg_scalar(name: str, value: Any) -> float:
    """A finite real scalar >= 0 as float, else :class:`ParameterError` naming ``name``."""
    if type(value) in (float, np.float64) and 0.0 <= value < np.inf:  # the per-step case, at once
        return float(value)
    f = real_scalar(name, value, " >= 0")
    if not np.isfinite(f) or f < 0.0:
        raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
    return f


def int_at_least(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """An integer (not bool) in ``[minimum, maximum]`` (no upper bound if None), else
    :class:`ParameterError` ("``name`` must be an integer >= minimum [and <= maximum], got ...")."""
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum
            or (maximum is not None and value > maximum)):
        hi = "" if maximum is None else f" and <= {maximum}"
        raise ParameterError(f"{name} must be an integer >= {minimum}{hi}, got {value!r}")
    return int(value)


def choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of the strings ``choices`` (checked as a str first: an unhashable or
    array value is a ParameterError, not a TypeError), else :class:`ParameterError`."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"{name} must be one of {choices}, got {value!r}")
    return value


def flag(name: str, value: Any) -> bool:
    """A bool (Python or numpy) as bool, else :class:`ParameterError` ("``name`` must be a bool")."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def optional_seconds(name: str, value: Any) -> float | None:
    """None, or a time budget in seconds: a real number (not a bool), finite and > 0, else
    :class:`ParameterError` naming ``name`` (the per-step ``deadline`` of RCMHHC and of campaigns)."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be None or a number of seconds > 0, got {value!r}")
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name} must be None or finite and > 0 [s], got {value!r}")
    return v


def shaped_array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A real float array of exactly ``shape`` (no copy if already one); NaN/inf allowed — for values
    that are checked, not refused (a solver's answer). Strings, complex and non-numeric input raise
    :class:`ParameterError`, another shape :class:`ShapeError`."""
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise ParameterError(f"{name} must be a real array of shape {shape}, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array of shape {shape}") from None
    if arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr
