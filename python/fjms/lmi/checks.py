"""Argument checks of :mod:`fjms.lmi`, the model-matrix dictionary of eq. (27) and its sizes.

Owns the choice tuples (:data:`SOLVERS`, :data:`FORMS`, :data:`CONSTRAINT_MODES`), the checks of
the package's arguments (ρ_f, χ1/χ2, states, solver options, the twelve model matrices),
:class:`Dims` (the sizes n, m, nw, nd, nz, ni of a system, inferred from its matrices),
:func:`model_matrices` and :func:`has_exact` (whether the system carries a continuous model for
the exact-ZOH check). Generic checks live in :mod:`fjms._validate`. Must not import any other
module of the package.

A "discrete LFT system" here is any object with the twelve matrices ``Ad … Dinfd`` as attributes,
of consistent sizes: n states, m inputs, nw disturbances, nd uncertainty channels (Δ = diag(δ),
|δ_i| <= 1), nz performance outputs z2, ni constrained outputs z∞, read off Ad (n, n), Bud (n, m),
Bwd (n, nw), E1d (n, nd), C2d (nz, n), Cinfd (ni, n); every other matrix is checked against them.
"""

from __future__ import annotations

import operator
import weakref
from typing import Any, Mapping, NamedTuple

import numpy as np

from ..errors import ParameterError, ShapeError
from .._validate import choice, finite_array, flag, int_at_least, nonneg_scalar, real_scalar

SOLVERS: tuple[str, ...] = ("clarabel", "cvxopt")
FORMS: tuple[str, ...] = ("reduced", "paper")
CONSTRAINT_MODES: tuple[str, ...] = ("paper", "consistent")

_MATRIX_NAMES = ("Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd")


class Dims(NamedTuple):
    """The sizes of a discrete LFT system (each >= 1).

    n states (Ad), m inputs (Bud), nw disturbances (Bwd), nd uncertainty channels (E1d), nz
    performance outputs z2 (C2d), ni constrained outputs z∞ (Cinfd).

    Attributes
    ----------
    n : int
        Number of states (rows of Ad).
    m : int
        Number of inputs (columns of Bud).
    nw : int
        Number of disturbances (columns of Bwd).
    nd : int
        Number of uncertainty channels (columns of E1d).
    nz : int
        Number of performance outputs z2 (rows of C2d).
    ni : int
        Number of constrained outputs z∞ (rows of Cinfd).
    """

    n: int
    m: int
    nw: int
    nd: int
    nz: int
    ni: int


#: Per matrix: the size symbols of its (rows, columns), as :class:`Dims` fields.
_MATRIX_SYMBOLS: dict[str, tuple[str, str]] = {
    "Ad": ("n", "n"), "Bud": ("n", "m"), "Bwd": ("n", "nw"), "E1d": ("n", "nd"), "F1d": ("nd", "n"),
    "F2d": ("nd", "m"), "C2d": ("nz", "n"), "D2d": ("nz", "m"), "D2wd": ("nz", "nw"), "E2d": ("nz", "nd"),
    "Cinfd": ("ni", "n"), "Dinfd": ("ni", "m"),
}

#: Where each size is read: (matrix, axis).
_DIM_SOURCES: dict[str, tuple[str, int]] = {
    "n": ("Ad", 0), "m": ("Bud", 1), "nw": ("Bwd", 1), "nd": ("E1d", 1), "nz": ("C2d", 0), "ni": ("Cinfd", 0),
}

#: The paper's manipulator (8 states, 2 inputs, 2 disturbances, 2 stiffness channels, 2 outputs z2,
#: 4 constrained outputs): only the default of the calls that predate issue 16 and name no system
#: (:func:`fjms.lmi.get_sdp` with three arguments, ``Coordinates.identity()``, ``check_state(x)``).
PAPER_DIMS = Dims(n=8, m=2, nw=2, nd=2, nz=2, ni=4)


def matrix_shapes(d: Dims) -> dict[str, tuple[int, int]]:
    """The shape of each of the twelve matrices for the sizes ``d``.

    Parameters
    ----------
    d : Dims
        The system sizes.

    Returns
    -------
    dict[str, tuple[int, int]]
        Matrix name (``"Ad"``, ``"Bud"``, ...) to its (rows, columns).
    """
    return {k: (getattr(d, r), getattr(d, c)) for k, (r, c) in _MATRIX_SYMBOLS.items()}


def shape_text(symbols: tuple[str, ...], shape: tuple[int, ...]) -> str:
    """``"(n, m) = (8, 2)"``: a shape with the names of its sizes, for error messages."""
    return f"({', '.join(symbols)}) = {tuple(shape)}"


def _array_shape(name: str, a: Any) -> tuple[int, ...]:
    """The shape of ``a`` as numpy sees it; a ParameterError naming ``name`` if it is no real array
    (strings, complex, ragged or non-numeric input)."""
    if type(a) is np.ndarray and a.dtype == np.float64:
        return a.shape
    try:
        shape = np.shape(a)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real 2-D array") from None
    finite_array(name, a, shape)  # refuses strings, complex, non-numeric and NaN/inf input by name
    return tuple(shape)


def infer_dims(get: Mapping[str, Any], prefix: str) -> Dims:
    """The sizes read off Ad, Bud, Bwd, E1d, C2d, Cinfd of ``get`` (names in errors: ``prefix + key``).

    Raises
    ------
    ShapeError
        One of those six is not a 2-D array, Ad is not square, or a size is 0.
    """
    sizes: dict[str, int] = {}
    for sym, (key, axis) in _DIM_SOURCES.items():
        shape = _array_shape(prefix + key, get[key])
        if len(shape) != 2:
            raise ShapeError(f"{prefix}{key} must be a 2-D array of shape "
                             f"({', '.join(_MATRIX_SYMBOLS[key])}), got shape {shape}")
        sizes[sym] = int(shape[axis])
    ad = _array_shape(prefix + "Ad", get["Ad"])
    if ad[0] != ad[1]:
        raise ShapeError(f"{prefix}Ad must be square, shape (n, n), got {ad}")
    for sym, size in sizes.items():
        if size < 1:
            key, axis = _DIM_SOURCES[sym]
            raise ShapeError(f"{prefix}{key} must have {sym} >= 1 ({'rows' if axis == 0 else 'columns'}), got "
                             f"shape {_array_shape(prefix + key, get[key])}")
    return Dims(**sizes)


def _check_shape(name: str, symbols: tuple[str, str], arr_shape: tuple[int, ...], want: tuple[int, int]) -> None:
    if arr_shape != want:
        raise ShapeError(f"{name} must have shape {shape_text(symbols, want)}, got {arr_shape}")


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


def _state_array(name: str, x: Any, n: int) -> np.ndarray:
    """``x`` as a float array (a copy), a column or row of n entries reshaped to (n,); strings, complex
    and non-numeric input raise ParameterError. Its shape and values are the caller's to check
    (:func:`check_state`; the Rust verifier's wrapper leaves finiteness and magnitude to Rust)."""
    if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
        raise ParameterError(f"{name} must be a real array of shape ({n},), got {type(x).__name__}")
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array of shape ({n},)") from None
    if arr.shape == (n, 1) or arr.shape == (1, n):
        arr = arr.reshape(n)
    return arr


def check_state(x: Any, name: str = "x", n: int | None = None) -> np.ndarray:
    """Validate a state vector: shape (n,) (or (n, 1), (1, n)), real, finite; returns a float copy.

    ``n`` is the system's number of states (:attr:`Dims.n`); None is the paper's manipulator
    (:data:`PAPER_DIMS`), the default of the callers that predate issue 16.
    """
    if n is None:
        n = PAPER_DIMS.n
    arr = _state_array(name, x, n)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape (n,) = ({n},), got {arr.shape}")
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


def _frozen(a: Any) -> bool:
    """A float64 ndarray that owns its data and is read-only (the matrices of a :mod:`fjms.lft`
    system): its values cannot change while it is the same object."""
    return type(a) is np.ndarray and a.dtype == np.float64 and a.flags.owndata and not a.flags.writeable


def _still_frozen(given: Any, kept: tuple[Any, ...]) -> bool:
    """``given`` (an iterable) holds the very objects ``kept`` (frozen arrays, :func:`_frozen`, kept by a
    cache), in the same order, and none has been made writeable again since (its owner could then
    have changed it in place): the cached result computed from them still holds. The one test behind
    the per-step caches of :func:`transform_matrices`, :meth:`HinfSDP.set_data` and
    :func:`model_matrices`."""
    n = 0
    for a, b in zip(given, kept):
        if a is not b or a.flags.writeable:
            return False
        n += 1
    return n == len(kept)


def check_matrices(M: Any, name: str = "M", dims: Dims | None = None) -> dict[str, np.ndarray]:
    """The twelve model matrices of eq. (27) from a mapping: present, of consistent shapes, finite.

    The sizes are read off the matrices (:func:`infer_dims`) unless ``dims`` is given (then every
    matrix must have the shape those sizes ask for).
    """
    if not isinstance(M, Mapping):
        raise ParameterError(f"{name} must be a mapping of the matrices {_MATRIX_NAMES}, got {type(M).__name__}")
    missing = [k for k in _MATRIX_NAMES if k not in M]
    if missing:
        raise ParameterError(f"{name} is missing the matrices {missing}")
    d = infer_dims(M, f"{name}[") if dims is None else dims
    shapes = matrix_shapes(d)
    out = {}
    for k in _MATRIX_NAMES:
        a = M[k]
        if not (type(a) is np.ndarray and a.dtype == np.float64 and a.shape == shapes[k] and np.isfinite(a).all()):
            key = f"{name}[{k!r}]"
            _check_shape(key, _MATRIX_SYMBOLS[k], _array_shape(key, a), shapes[k])
            a = finite_array(key, a, shapes[k])
        else:
            a = np.array(a, dtype=float)
        out[k] = a
    return out


#: Per discrete system (held weakly): the twelve array objects its sizes were last read from, the
#: sizes, the shapes they ask for and whether all twelve are frozen (read-only, owning their data,
#: as an fjms.lft system holds them). A hit (the very same arrays) skips :func:`infer_dims` and
#: :func:`matrix_shapes` (≈ 40 µs of a per-step call on the manipulator); the arrays are checked
#: again (type, shape, finite) unless they are frozen, whose values cannot have changed.
_SIZES: "weakref.WeakKeyDictionary[Any, tuple[tuple[Any, ...], Dims, tuple[tuple[int, int], ...], bool]]" = (
    weakref.WeakKeyDictionary()
)


#: The twelve matrices of a system as a tuple, in :data:`_MATRIX_NAMES` order (one C call).
_GET_MATRICES = operator.attrgetter(*_MATRIX_NAMES)


def _check_exact(dmodel: Any) -> None:
    if has_exact(dmodel) and not callable(getattr(dmodel, "exact_discrete", None)):
        raise ParameterError("dmodel.exact_discrete must be callable when dmodel.continuous is not None "
                             "(the exact-ZOH check of the verification)")


def _dmodel_arrays(dmodel: Any) -> tuple[dict[str, np.ndarray], Dims]:
    """The twelve matrices of ``dmodel`` as float arrays, each checked like :func:`finite_array`
    (a finite float64 ndarray of the right shape is taken as it is, without a copy), and its sizes."""
    try:
        objs = _GET_MATRICES(dmodel)
    except AttributeError:
        missing = [k for k in _MATRIX_NAMES if not hasattr(dmodel, k)]
        if not missing:  # an attribute that raised AttributeError itself: report it as it is
            raise
        raise ParameterError(
            f"dmodel must be a discrete LFT system such as fjms.model.DiscreteLFTModel (missing {missing})"
        ) from None
    try:
        hit = _SIZES.get(dmodel)
    except TypeError:  # not weakly referenceable: no cache, same checks
        hit = None
    if hit is not None and hit[3] and _still_frozen(objs, hit[0]):
        # the very arrays checked when cached, all frozen (read-only, owning their data: the matrices
        # of an fjms.lft system), so still finite and of their shapes: no check again
        out = dict(zip(_MATRIX_NAMES, objs))
        _check_exact(dmodel)
        return out, hit[1]
    cached = hit is not None and all(map(operator.is_, hit[0], objs))  # the same arrays, not all frozen
    if cached:
        d, shape_list = hit[1], hit[2]
    else:
        d = infer_dims(dict(zip(_MATRIX_NAMES, objs)), "dmodel.")
        shape_list = tuple(matrix_shapes(d)[k] for k in _MATRIX_NAMES)
    out = {}
    ok = True
    for k, a, shape in zip(_MATRIX_NAMES, objs, shape_list):
        if not (type(a) is np.ndarray and a.dtype == np.float64 and a.shape == shape and np.isfinite(a).all()):
            _check_shape(f"dmodel.{k}", _MATRIX_SYMBOLS[k], _array_shape(f"dmodel.{k}", a), shape)
            finite_array(f"dmodel.{k}", a, shape)  # raises the error that names the matrix
            a = np.asarray(a, dtype=float)
            ok = False
        out[k] = a
    _check_exact(dmodel)
    if ok and not cached:
        try:
            _SIZES[dmodel] = (objs, d, shape_list, all(_frozen(a) for a in objs))
        except TypeError:
            pass
    return out, d


def has_exact(dmodel: Any) -> bool:
    """Whether the verification checks ``dmodel`` on its exact discretisation (the δ grid).

    True iff ``dmodel.continuous`` is not None; an object without a ``continuous`` attribute (the
    protocol before issue 16) is checked iff it has a callable ``exact_discrete``.

    Parameters
    ----------
    dmodel : object
        A discrete LFT system.

    Returns
    -------
    bool
        True if the exact discretisation is checked.
    """
    if hasattr(dmodel, "continuous"):
        return dmodel.continuous is not None
    return callable(getattr(dmodel, "exact_discrete", None))


def check_dmodel(dmodel: Any) -> Any:
    """A discrete LFT system: the twelve matrices of eq. (27) (consistent shapes, finite) and, where
    it carries a continuous model, ``exact_discrete``."""
    _dmodel_arrays(dmodel)
    return dmodel


def model_matrices(dmodel: Any) -> dict[str, np.ndarray]:
    """The twelve matrices of eq. (27) of a discrete LFT system as a dict.

    Raises ParameterError / ShapeError (via :func:`check_dmodel`) for anything else.

    Parameters
    ----------
    dmodel : object
        A discrete LFT system.

    Returns
    -------
    dict[str, numpy.ndarray]
        Matrix name (``"Ad"``, ``"Bud"``, ...) to the checked matrix.
    """
    return _dmodel_arrays(dmodel)[0]


def model_dims(dmodel: Any) -> Dims:
    """The sizes (:class:`Dims`) of a discrete LFT system (checked as :func:`check_dmodel` does).

    Parameters
    ----------
    dmodel : object
        A discrete LFT system.

    Returns
    -------
    Dims
        Its sizes.
    """
    return _dmodel_arrays(dmodel)[1]


def dims_of(M: Mapping[str, Any]) -> Dims:
    """The sizes of a mapping of (already checked) model matrices, read off their shapes."""
    return Dims(*(int(np.shape(M[key])[axis]) for key, axis in _DIM_SOURCES.values()))
