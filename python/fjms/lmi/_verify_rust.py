"""The Rust engine of :func:`fjms.lmi.verify`: ``fjms._core.LmiVerifier`` and its Python side.

Owns :func:`_verify_rust` (``verify(..., engine="rust")``, the default), the per-model cache of
Rust verifiers (:func:`_rust_verifier`, rebuilt when one of the model's twelve arrays is replaced)
and the fast argument conversions of the call (:func:`_arr`, :func:`_scalar`, :func:`_state`:
an array that already is float64 of the right shape is passed as it is, anything else converted
and refused as :func:`fjms._validate.shaped_array` does). This is on the hot path (every controller
step): :func:`fjms.lmi.verification.verify` calls :func:`_verify_rust` directly. The checks run in
Rust (``rust/src/verify``) with the tolerances of :mod:`fjms.lmi._verify_common`, on its own
transcription of the LMIs; it shares no code with any solver. Imports :mod:`.checks`,
:mod:`._verify_common` and ``fjms._core``; must not import :mod:`.backends`, :mod:`.conic_form`,
cvxpy or a solver, nor the staged solve or the numpy reference (:mod:`.verification`).
"""

from __future__ import annotations

import weakref
from typing import Any, Mapping, NamedTuple

import numpy as np

from .. import _core
from ..errors import ParameterError
from .._validate import shaped_array
from .checks import X_ABS_MAX, _int_at_least, _nonneg, _state_array, check_problem, check_rho_f, model_matrices
from ._verify_common import Verification, _exact_stacks


class _RustEntry(NamedTuple):
    """A :class:`fjms._core.LmiVerifier` and the model arrays it was built from."""

    verifier: Any
    arrays: tuple[np.ndarray, ...]


#: Per discrete model (held weakly) and grid size: its Rust verifier (the model matrices and the
#: stacked exact discretisations copied into Rust once).
_RUST: "weakref.WeakKeyDictionary[Any, dict[int, _RustEntry]]" = weakref.WeakKeyDictionary()

_NAMES = ("Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd")


def _rust_verifier(dmodel: Any, n_grid: int) -> Any:
    """The cached verifier of ``dmodel`` (rebuilt if any of its twelve arrays was replaced)."""
    try:
        per = _RUST.get(dmodel)
    except TypeError:  # not weakly referenceable / not hashable: no cache, same numbers
        per = None
    hit = None if per is None else per.get(n_grid)
    if hit is not None and all(getattr(dmodel, k, None) is a for k, a in zip(_NAMES, hit.arrays)):
        return hit.verifier
    M = model_matrices(dmodel)  # validates dmodel (the error names the matrix)
    Ad_ex, Bud_ex = _exact_stacks(dmodel, n_grid)
    ver = _core.LmiVerifier(M, np.ascontiguousarray(Ad_ex, dtype=float), np.ascontiguousarray(Bud_ex, dtype=float),
                            X_ABS_MAX)
    try:
        _RUST.setdefault(dmodel, {})[n_grid] = _RustEntry(ver, tuple(getattr(dmodel, k) for k in _NAMES))
    except TypeError:
        pass
    return ver


def _arr(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 array for the Rust call: taken as it is when it already is one of
    ``shape``, else converted (and refused) as :func:`fjms._validate.shaped_array` does."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape:
        return value
    return shaped_array(name, value, shape)


#: The scalar types taken as they are by :func:`_scalar` (exact types, no subclasses: bool and other
#: subclasses go through the full checks).
_FLOATS = (float, np.float64)


def _scalar(name: str, value: Any) -> float:
    """A real number of the candidate (NaN/inf allowed: they fail the check)."""
    if type(value) in _FLOATS:
        return float(value)
    return float(_arr(name, value, ()))


def _is_mapping(value: Any) -> bool:
    return type(value) is dict or isinstance(value, Mapping)


def _state(name: str, x: Any, n: int) -> np.ndarray:
    """x (n,) (or (n, 1), (1, n)), real; finiteness and magnitude are checked in Rust."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        return x
    return _state_array(name, x, n)


def _verify_rust(dmodel: Any, values: Mapping[str, Any], *, kind: str, form: str, with_56: bool,
                 data: Mapping[str, Any], rho_f: float | None, n_grid: int) -> Verification:
    """:func:`verify` by ``fjms._core.LmiVerifier``: the presence of the entries is checked here (the
    messages of :func:`_check_values`), their shapes and ranges in Rust (errors naming
    ``values['N']``, ``data['x']``, ...)."""
    kind, form, with_56 = check_problem(kind, form, with_56)
    for name, mp in (("values", values), ("data", data)):
        if not _is_mapping(mp):
            raise ParameterError(f"{name} must be a mapping, got {type(mp).__name__}")
    need_v = ["N", "R", "lam2", "tc"] + (["vc"] if form == "paper" else []) + (["rho"] if kind == "rcmhhc" else [])
    for key in need_v:
        if key not in values:
            raise ParameterError(f"values is missing {key!r} (needed: {sorted(need_v)})")
    need = ["inv_rho54"] + (["x", "rho_bound"] if kind == "rcmhhc" else []) + (["ck"] if with_56 else [])
    for key in need:
        if key not in data:
            raise ParameterError(f"data is missing {key!r} (needed: {need})")
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    if kind == "rchc":
        rho_f = check_rho_f(rho_f)
    ver = _rust_verifier(dmodel, n_grid)
    n, nu, _, nq, _, ni = ver.dims
    K = values.get("K")
    rcm = kind == "rcmhhc"
    out = ver.check(
        kind, form, with_56,
        _arr("values['N']", values["N"], (n, n)),
        _arr("values['R']", values["R"], (nu, n)),
        _scalar("values['lam2']", values["lam2"]),
        _arr("values['tc']", values["tc"], (nq,)),
        _nonneg("data['inv_rho54']", data["inv_rho54"]),
        vc=_arr("values['vc']", values["vc"], (ni, nq)) if form == "paper" else None,
        rho=_scalar("values['rho']", values["rho"]) if rcm else None,
        k=None if K is None else _arr("values['K']", K, (nu, n)),
        x=_state("data['x']", data["x"], n) if rcm else None,
        rho_bound=_nonneg("data['rho_bound']", data["rho_bound"]) if rcm else None,
        ck=_nonneg("data['ck']", data["ck"]) if with_56 else None,
        rho_f=rho_f,
    )
    passed, min_eig, min_eig_scaled, keys, rels, rho_lft, rho_exact, zinf, reasons = out
    n_exact = ver.n_exact
    if n_exact == 0:  # nothing checked (no continuous model): no radius, not a radius of 0
        rho_exact = float("nan")
    return Verification(passed=passed, min_eig=min_eig, min_eig_scaled=min_eig_scaled,
                        lmi_min_eig=dict(zip(keys, rels)), rho_lft=rho_lft, rho_exact=rho_exact, zinf_bound=zinf,
                        reasons=tuple(reasons), exact_checked=n_exact > 0, exact_points=n_exact)
