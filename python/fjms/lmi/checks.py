"""Argument checks of :mod:`fjms.lmi` and the model-matrix dictionary of eq. (27).

Owns the choice tuples (:data:`SOLVERS`, :data:`FORMS`, :data:`CONSTRAINT_MODES`), the checks of
the package's arguments (ρ_f, χ1/χ2, states, solver options, the twelve model matrices) and
:func:`model_matrices`. Generic checks live in :mod:`fjms._validate`. Must not import any other
module of the package.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError, ShapeError
from .._validate import choice, finite_array, flag, int_at_least, nonneg_scalar, real_scalar

SOLVERS: tuple[str, ...] = ("clarabel", "cvxopt")
FORMS: tuple[str, ...] = ("reduced", "paper")
CONSTRAINT_MODES: tuple[str, ...] = ("paper", "consistent")

_MATRIX_NAMES = ("Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd")


_MATRIX_SHAPES: dict[str, tuple[int, int]] = {
    "Ad": (8, 8), "Bud": (8, 2), "Bwd": (8, 2), "E1d": (8, 2), "F1d": (2, 8), "F2d": (2, 2),
    "C2d": (2, 8), "D2d": (2, 2), "D2wd": (2, 2), "E2d": (2, 2), "Cinfd": (4, 8), "Dinfd": (4, 2),
}


# The generic checks live in fjms._validate; these names are the ones the package (and its
# callers: controllers, tests) have always used.
_check_choice = choice
_real = real_scalar
_nonneg = nonneg_scalar
_int_at_least = int_at_least

#: The two problems: (51) and (59).
KINDS: tuple[str, ...] = ("rchc", "rcmhhc")


def check_problem(kind: Any, form: Any, with_56: Any) -> tuple[str, str, bool]:
    """Which problem: ``kind`` in :data:`KINDS`, ``form`` in :data:`FORMS`, ``with_56`` a bool."""
    return choice("kind", kind, KINDS), choice("form", form, FORMS), flag("with_56", with_56)


#: Largest |x_i| the per-step problem accepts: beyond it the quadratic forms xᵀHx of (55)/(56) and of
#: the verification overflow double precision (far outside any physical state of the manipulator).
X_ABS_MAX = 1e100


def _check_x_magnitude(x: np.ndarray, name: str = "x") -> np.ndarray:
    if np.max(np.abs(x)) > X_ABS_MAX:
        raise ParameterError(f"{name} must have |{name}_i| <= {X_ABS_MAX:g} (the LMIs' quadratic forms overflow), "
                             f"got max |{name}_i| = {np.max(np.abs(x)):.3g}")
    return x


def check_state(x: Any, name: str = "x") -> np.ndarray:
    """Validate a state vector: shape (8,) (or (8, 1), (1, 8)), real, finite; returns a float copy."""
    if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
        raise ParameterError(f"{name} must be a real array of shape (8,), got {type(x).__name__}")
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array of shape (8,)") from None
    if arr.shape == (8, 1) or arr.shape == (1, 8):
        arr = arr.reshape(8)
    if arr.shape != (8,):
        raise ShapeError(f"{name} must have shape (8,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite (no NaN/inf), got {arr.tolist()}")
    return arr


def check_rho_f(rho_f: Any) -> float:
    """Validate ρ_f (> 0, finite) and return it as float."""
    r = _real("rho_f", rho_f, " > 0")
    if not np.isfinite(r) or r <= 0.0:
        raise ParameterError(f"rho_f must be finite and > 0, got {rho_f!r}")
    return r


def check_weights(chi1: Any, chi2: Any) -> tuple[float, float]:
    """Validate the objective weights χ1, χ2 of (59): finite, >= 0, not both 0."""
    c1, c2 = _nonneg("chi1", chi1), _nonneg("chi2", chi2)
    if c1 == 0.0 and c2 == 0.0:
        raise ParameterError("chi1 and chi2 must not both be 0")
    return c1, c2


def check_solver_opts(solver_opts: Any) -> dict[str, Any] | None:
    """None, or a mapping with str keys (copied)."""
    if solver_opts is None:
        return None
    if not isinstance(solver_opts, Mapping) or not all(isinstance(k, str) for k in solver_opts):
        raise ParameterError(f"solver_opts must be None or a mapping of option names (str), got {solver_opts!r}")
    return dict(solver_opts)


def check_matrices(M: Any, name: str = "M") -> dict[str, np.ndarray]:
    """The twelve model matrices of eq. (27) from a mapping: present, of the right shape, finite."""
    if not isinstance(M, Mapping):
        raise ParameterError(f"{name} must be a mapping of the matrices {_MATRIX_NAMES}, got {type(M).__name__}")
    missing = [k for k in _MATRIX_NAMES if k not in M]
    if missing:
        raise ParameterError(f"{name} is missing the matrices {missing}")
    return {k: finite_array(f"{name}[{k!r}]", M[k], _MATRIX_SHAPES[k]) for k in _MATRIX_NAMES}


def _dmodel_arrays(dmodel: Any) -> dict[str, np.ndarray]:
    """The twelve matrices of ``dmodel`` as float arrays, each checked like :func:`finite_array`
    (a finite float64 ndarray of the right shape is taken as it is, without a copy)."""
    missing = [k for k in _MATRIX_NAMES if not hasattr(dmodel, k)]
    if missing or not callable(getattr(dmodel, "exact_discrete", None)):
        raise ParameterError(
            f"dmodel must be a fjms.model.DiscreteLFTModel (missing {missing or ['exact_discrete']})"
        )
    out = {}
    for k in _MATRIX_NAMES:
        a = getattr(dmodel, k)
        if not (type(a) is np.ndarray and a.dtype == np.float64 and a.shape == _MATRIX_SHAPES[k]
                and np.isfinite(a).all()):
            finite_array(f"dmodel.{k}", a, _MATRIX_SHAPES[k])  # raises the error that names the matrix
            a = np.asarray(a, dtype=float)
        out[k] = a
    return out


def check_dmodel(dmodel: Any) -> Any:
    """A discrete LFT model: the twelve matrices of eq. (27) (shapes, finite) and ``exact_discrete``."""
    _dmodel_arrays(dmodel)
    return dmodel


def model_matrices(dmodel: Any) -> dict[str, np.ndarray]:
    """The twelve matrices of eq. (27) of a :class:`fjms.model.DiscreteLFTModel` as a dict.

    Raises ParameterError / ShapeError (via :func:`check_dmodel`) for anything else.
    """
    return _dmodel_arrays(dmodel)
