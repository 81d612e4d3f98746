"""LMI formulations of RCHC (eq. 51) and RCMHHC (eq. 59), their solution and verification.

This module is the single source of the conic formulation: :func:`lmi_blocks` assembles every
LMI of the paper from a dictionary of model matrices and the decision values, either as cvxpy
expressions (to solve) or as numpy arrays (to verify), so that the solved and the checked
inequalities cannot drift apart. :class:`HinfSDP` wraps it in a DPP-parametrised cvxpy problem.

Conventions (``shared/FACTS.md``)
---------------------------------
* δ = diag(δ1, δ2) has scalar blocks, so the "diagonal T_b with antisymmetric elements" is 0:
  ``T_b = V_b = 0`` is forced, ``T_a = -T_c``, ``V_a = -V_c`` with ``T_c, V_c`` positive diagonal.
  (53)/(42) then is the scaled robust H∞ LMI of size 24 (blocks 8, 2, 2, 8, 2, 2).
* ``form="paper"`` keeps the multipliers V_ci of (50)/(54) and the LMI (56); ``form="reduced"``
  drops V (its limit Vc → ∞, the exact constraint since z∞ carries no δ) and writes (56) as the
  scalar ``ρ <= c_k = x(k)ᵀH_{k-1}x(k) + h0 - h_{k-1}`` — equivalent because ρ is minimised and
  (55) already bounds ``x(k)ᵀN⁻¹x(k) <= ρ``.
* ``constraint_mode="paper"``: (54) with ρ_f as printed; ``"consistent"``: (54) with the bound
  ``ρ_f (1 + σ)`` of (60), which keeps the constraint guarantee when σ > 0.
* The direct term D2ω (ω → z2) sits in the ω column of the z2 row of (53); it is 0 for the
  paper's link-rate channel.

Conditioning
------------
Clarabel fails (NumericalError, or an inaccurate answer that is not robustly stabilising) on
the problem in the physical coordinates. Every problem is therefore solved in coordinates
``x = L x̃`` with ``N ≈ L Lᵀ`` (a Cholesky factor of a near-optimal N: the previous step's, or a
first-stage solve) and with the uncertainty channels balanced by ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
Both are exact congruences: the feasible set, λ and ρ are unchanged, and ``N = L Ñ Lᵀ``,
``R = R̃ Lᵀ``, ``T_c = S T̃_c S`` map the answer back. Verification is done in the physical
coordinates and again in the chol(N) coordinates of the answer itself.

Measured (2-core machine, shared load; scripts /tmp/control/measure_channels.py and
scenario_run.py of the issue-3 report): with the LQR seed (q, r) = (1, 1) Clarabel solves
RCHC for all four channels in one stage (21-28 iterations) and agrees with CVXOPT to <= 1.1e-5
in λ²; along the 150-step paper scenario every σ = 0 problem that is infeasible made Clarabel
report NumericalError / infeasible_inaccurate (never a false "optimal"), CVXOPT then certified
infeasibility, and the σ_fb re-solve in the previous step's coordinates was accepted.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import FjmsError, ParameterError, ShapeError, SolverError
from .._validate import finite_array

__all__ = [
    "SOLVERS",
    "FORMS",
    "CONSTRAINT_MODES",
    "BACKENDS",
    "raw_outcome",
    "MIN_EIG_REL_TOL",
    "Coordinates",
    "RawSolution",
    "LMISolution",
    "Verification",
    "HinfSDP",
    "model_matrices",
    "transform_matrices",
    "lmi_blocks",
    "solve_rchc",
    "solve_rcmhhc",
    "verify",
    "schur_checks",
    "ellipsoid_bounds",
]

SOLVERS: tuple[str, ...] = ("clarabel", "cvxopt")
FORMS: tuple[str, ...] = ("reduced", "paper")
CONSTRAINT_MODES: tuple[str, ...] = ("paper", "consistent")
#: Relative tolerance of the LMI check: min eig(M) >= -MIN_EIG_REL_TOL * ||M||_2.
MIN_EIG_REL_TOL = 1e-7
#: Spectral-radius bound for the Schur checks (strictly inside the unit circle).
SCHUR_TOL = 1.0 - 1e-9

_MATRIX_NAMES = ("Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd")


_MATRIX_SHAPES: dict[str, tuple[int, int]] = {
    "Ad": (8, 8), "Bud": (8, 2), "Bwd": (8, 2), "E1d": (8, 2), "F1d": (2, 8), "F2d": (2, 2),
    "C2d": (2, 8), "D2d": (2, 2), "D2wd": (2, 2), "E2d": (2, 2), "Cinfd": (4, 8), "Dinfd": (4, 2),
}


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"{name} must be one of {choices}, got {value!r}")
    return value


def _check_backend(backend: Any) -> str:
    """A key of :data:`BACKENDS` (checked as a str first: an unhashable value is not a TypeError)."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {tuple(BACKENDS)}, got {backend!r}")
    return backend


#: Largest |x_i| the per-step problem accepts: beyond it the quadratic forms xᵀHx of (55)/(56) and of
#: the verification overflow double precision (far outside any physical state of the manipulator).
X_ABS_MAX = 1e100


def _real(name: str, value: Any, bound: str = "") -> float:
    """A real scalar (bool, str, complex and arrays with ndim > 0 refused), as float; finiteness is
    checked by the caller."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or (
        isinstance(value, np.ndarray) and (value.ndim != 0 or np.iscomplexobj(value))
    ):
        raise ParameterError(f"{name} must be a real number{bound}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number{bound}, got {value!r}") from None


def _nonneg(name: str, value: Any) -> float:
    f = _real(name, value, " >= 0")
    if not np.isfinite(f) or f < 0.0:
        raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
    return f


def _int_at_least(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum
            or (maximum is not None and value > maximum)):
        hi = "" if maximum is None else f" and <= {maximum}"
        raise ParameterError(f"{name} must be an integer >= {minimum}{hi}, got {value!r}")
    return int(value)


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


def check_dmodel(dmodel: Any) -> Any:
    """A discrete LFT model: the twelve matrices of eq. (27) (shapes, finite) and ``exact_discrete``."""
    missing = [k for k in _MATRIX_NAMES if not hasattr(dmodel, k)]
    if missing or not callable(getattr(dmodel, "exact_discrete", None)):
        raise ParameterError(
            f"dmodel must be a fjms.model.DiscreteLFTModel (missing {missing or ['exact_discrete']})"
        )
    for k in _MATRIX_NAMES:
        finite_array(f"dmodel.{k}", getattr(dmodel, k), _MATRIX_SHAPES[k])
    return dmodel


# --------------------------------------------------------------------------------------------
# model data and coordinates
# --------------------------------------------------------------------------------------------


def model_matrices(dmodel: Any) -> dict[str, np.ndarray]:
    """The twelve matrices of eq. (27) of a :class:`fjms.model.DiscreteLFTModel` as a dict.

    Raises ParameterError / ShapeError (via :func:`check_dmodel`) for anything else.
    """
    check_dmodel(dmodel)
    return {k: np.asarray(getattr(dmodel, k), dtype=float) for k in _MATRIX_NAMES}


@dataclass(frozen=True, eq=False)
class Coordinates:
    """Exact change of variables ``x = L x̃`` and uncertainty-channel scaling ``S = diag(s)``.

    Attributes
    ----------
    L : ndarray (8, 8)
        Invertible (lower triangular from a Cholesky factor, or identity).
    s : ndarray (2,)
        Positive channel scales: ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
    source : str
        Where L came from (``"identity"``, ``"previous"``, ``"first_stage"``, ...), for records.
    """

    L: np.ndarray
    s: np.ndarray
    source: str = "identity"

    def __post_init__(self) -> None:
        L = finite_array("L", self.L, (8, 8))
        s = finite_array("s", self.s, (2,))
        if np.any(s <= 0.0):
            raise ParameterError(f"s must be > 0, got {s.tolist()}")
        with np.errstate(all="ignore"):  # a near-singular or huge L: refused below, never a warning
            sign, _ = np.linalg.slogdet(L)
            try:
                Linv = np.linalg.inv(L) if sign != 0.0 else None
            except np.linalg.LinAlgError:
                Linv = None
            cond = np.inf if Linv is None else float(np.linalg.norm(L, 1) * np.linalg.norm(Linv, 1))
        if not cond <= 1e14:
            raise ParameterError(f"L must be invertible with 1-norm condition number <= 1e14 (x = L x̃), got {cond:.3g}")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "source", str(self.source))

    @classmethod
    def identity(cls) -> "Coordinates":
        return cls(np.eye(8), np.ones(2), "identity")

    @classmethod
    def from_N(cls, N: np.ndarray, M: Mapping[str, np.ndarray], source: str = "N") -> "Coordinates":
        """L = chol(N) (after symmetrising and a tiny relative floor), s balancing ‖L⁻¹E1‖ and ‖F1 L‖.

        Raises
        ------
        ParameterError, ShapeError
            N not a finite (8, 8) array; M without finite E1d (8, 2), F1d (2, 8).
        SolverError
            N has no positive eigenvalue (not a usable solver answer).
        """
        N = finite_array("N", N, (8, 8))
        if not isinstance(M, Mapping):
            raise ParameterError(f"M must be a mapping of model matrices, got {type(M).__name__}")
        for key in ("E1d", "F1d"):
            if key not in M:
                raise ParameterError(f"M is missing the matrix {key!r}")
        E1d = finite_array("M['E1d']", M["E1d"], (8, 2))
        F1d = finite_array("M['F1d']", M["F1d"], (2, 8))
        with np.errstate(all="ignore"):  # an N of extreme scale fails the finiteness checks, never warns
            N = 0.5 * (N + N.T)
            try:
                w, V = np.linalg.eigh(N)
            except np.linalg.LinAlgError as exc:
                raise SolverError(f"cannot build coordinates from N: {exc}") from None
            if not np.all(np.isfinite(w)) or w[-1] <= 0.0:
                raise SolverError("cannot build coordinates from a non-positive N")
            w = np.maximum(w, w[-1] * 1e-12)
            try:
                L = np.linalg.cholesky((V * w) @ V.T)
                Linv = np.linalg.inv(L)
            except np.linalg.LinAlgError as exc:
                raise SolverError(f"cannot build coordinates from N: {exc}") from None
            e = np.linalg.norm(Linv @ E1d, axis=0)
            f = np.linalg.norm(F1d @ L, axis=1)
            s = np.sqrt(np.where((e > 0) & (f > 0), f / np.where(e > 0, e, 1.0), 1.0))
        if not (np.all(np.isfinite(L)) and np.all(np.isfinite(s)) and np.all(s > 0)):
            raise SolverError("cannot build coordinates from N: its Cholesky factor or channel scales are not finite")
        try:
            return cls(L, s, source)
        except ParameterError as exc:  # ill-conditioned beyond the floor: not usable coordinates
            raise SolverError(f"cannot build coordinates from N: {exc}") from None


def transform_matrices(M: Mapping[str, np.ndarray], c: Coordinates) -> dict[str, np.ndarray]:
    """Model matrices in the coordinates ``x = L x̃`` with channel scaling S (exact congruence)."""
    if not isinstance(c, Coordinates):
        raise ParameterError(f"c must be a fjms.lmi.Coordinates, got {type(c).__name__}")
    M = check_matrices(M)
    L = c.L
    with np.errstate(all="ignore"):  # checked below
        out = _transform(M, L, np.linalg.inv(L), np.diag(c.s), np.diag(1.0 / c.s))
    if not all(np.all(np.isfinite(v)) for v in out.values()):
        raise ParameterError("c: the model matrices overflow in these coordinates (L or s too large)")
    return out


def _transform(M: Mapping[str, np.ndarray], L: np.ndarray, Linv: np.ndarray, S: np.ndarray,
               Sinv: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "Ad": Linv @ M["Ad"] @ L,
        "Bud": Linv @ M["Bud"],
        "Bwd": Linv @ M["Bwd"],
        "E1d": Linv @ M["E1d"] @ S,
        "F1d": Sinv @ M["F1d"] @ L,
        "F2d": Sinv @ M["F2d"],
        "C2d": M["C2d"] @ L,
        "D2d": M["D2d"].copy(),
        "D2wd": M["D2wd"].copy(),
        "E2d": M["E2d"] @ S,
        "Cinfd": M["Cinfd"] @ L,
        "Dinfd": M["Dinfd"].copy(),
    }


# --------------------------------------------------------------------------------------------
# the formulation (single source)
# --------------------------------------------------------------------------------------------


class _NumpyLib:
    @staticmethod
    def bmat(rows):
        return np.block(rows)

    @staticmethod
    def diag(v):
        return np.diag(np.asarray(v).reshape(-1))

    @staticmethod
    def sym(X):
        return 0.5 * (X + X.T)

    @staticmethod
    def scalar_block(v):
        return np.array([[float(v)]])

    @staticmethod
    def row(X, i):
        return X[i : i + 1, :]

    @staticmethod
    def col(x):
        return np.asarray(x, dtype=float).reshape(-1, 1)


class _CvxpyLib:
    @staticmethod
    def bmat(rows):
        import cvxpy as cp

        return cp.bmat(rows)

    @staticmethod
    def diag(v):
        import cvxpy as cp

        return cp.diag(v)

    @staticmethod
    def sym(X):
        return 0.5 * (X + X.T)

    @staticmethod
    def scalar_block(v):
        import cvxpy as cp

        return cp.reshape(v, (1, 1), order="F")

    @staticmethod
    def row(X, i):
        return X[i : i + 1, :]

    @staticmethod
    def col(x):
        import cvxpy as cp

        return cp.reshape(x, (x.shape[0], 1), order="F")


def lmi_blocks(
    M: Mapping[str, Any],
    v: Mapping[str, Any],
    *,
    kind: str,
    form: str,
    with_56: bool,
    lib: Any = _NumpyLib,
) -> dict[str, list[Any]]:
    """Assemble the LMIs of (42)+(50) [kind="rchc"] or (53)-(56) [kind="rcmhhc"] as matrices ⪰ 0.

    Parameters
    ----------
    M : mapping
        Model matrices Ad, Bud, Bwd, E1d, F1d, F2d, C2d, D2d, D2wd, E2d, Cinfd, Dinfd (numpy arrays
        or cvxpy parameters), in whatever coordinates the values ``v`` live in.
    v : mapping
        Decision values / data: N (8, 8), R (2, 8), lam2, tc (2,), vc (4, 2) [paper form],
        inv_rho54 (the (1,1) entry z²_max/ρ of (54)), and for RCMHHC rho, x (8,), ck [with_56].
    kind : {"rchc", "rcmhhc"}
    form : {"reduced", "paper"}
    with_56 : bool
        Include (56) (RCMHHC for k >= 1). In the reduced form it is the linear ``ck - rho >= 0``.
    lib : backend
        :class:`_NumpyLib` (verification) or :class:`_CvxpyLib` (solving).

    Returns
    -------
    dict name -> list of symmetric matrices that must be ⪰ 0 ("53", "54_1".."54_4", "55", "56";
    scalars are 1×1 matrices).

    Raises
    ------
    ParameterError
        Unknown kind/form, or a matrix of ``M`` or an entry of ``v`` that the requested LMIs need is missing.
    """
    _check_choice("kind", kind, ("rchc", "rcmhhc"))
    _check_choice("form", form, FORMS)
    if not isinstance(M, Mapping) or not isinstance(v, Mapping):
        raise ParameterError("M and v must be mappings (model matrices, decision values)")
    need = ["N", "R", "lam2", "tc", "inv_rho54"] + (["vc"] if form == "paper" else [])
    if kind == "rcmhhc":
        need += ["rho", "x"] + (["ck"] if with_56 else [])
    missing_M = [k for k in _MATRIX_NAMES if k not in M]
    missing_v = [k for k in need if k not in v]
    if missing_M or missing_v:
        raise ParameterError(f"lmi_blocks: M is missing {missing_M}, v is missing {missing_v}")
    N, R, lam2, tc = v["N"], v["R"], v["lam2"], v["tc"]
    Z = np.zeros
    I2 = np.eye(2)
    Tc = lib.diag(tc)
    AN = M["Ad"] @ N + M["Bud"] @ R
    CN = M["C2d"] @ N + M["D2d"] @ R
    G = M["F1d"] @ N + M["F2d"] @ R
    lam2I = lam2 * I2
    m53 = lib.bmat(
        [
            [N, Z((8, 2)), Z((8, 2)), AN, -M["Bwd"], M["E1d"] @ Tc],
            [Z((2, 8)), I2, Z((2, 2)), CN, -M["D2wd"], M["E2d"] @ Tc],
            [Z((2, 8)), Z((2, 2)), Tc, G, Z((2, 2)), Z((2, 2))],
            [AN.T, CN.T, G.T, N, Z((8, 2)), Z((8, 2))],
            [-M["Bwd"].T, -M["D2wd"].T, Z((2, 2)), Z((2, 8)), lam2I, Z((2, 2))],
            [Tc @ M["E1d"].T, Tc @ M["E2d"].T, Z((2, 2)), Z((2, 8)), Z((2, 2)), Tc],
        ]
    )
    out: dict[str, list[Any]] = {"53": [lib.sym(m53)]}
    ZN = M["Cinfd"] @ N + M["Dinfd"] @ R  # (4, 8): rows e_iᵀ(C∞N + D∞R)
    r54 = lib.scalar_block(v["inv_rho54"])
    out54 = []
    for i in range(4):
        ci = lib.row(ZN, i)
        if form == "reduced":
            m = lib.bmat([[r54, -ci], [-ci.T, N]])
        else:
            Vc = lib.diag(v["vc"][i])
            m = lib.bmat(
                [
                    [r54, Z((1, 2)), -ci, Z((1, 2))],
                    [Z((2, 1)), Vc, -G, Z((2, 2))],
                    [-ci.T, -G.T, N, Z((8, 2))],
                    [Z((2, 1)), Z((2, 2)), Z((2, 8)), Vc],
                ]
            )
        out54.append(lib.sym(m))
    out["54"] = out54
    if kind == "rcmhhc":
        xc = lib.col(v["x"])
        out["55"] = [lib.sym(lib.bmat([[lib.scalar_block(v["rho"]), xc.T], [xc, N]]))]
        if with_56:
            if form == "reduced":
                out["56"] = [lib.scalar_block(v["ck"] - v["rho"])]
            else:
                out["56"] = [lib.sym(lib.bmat([[lib.scalar_block(v["ck"]), xc.T], [xc, N]]))]
    return out


class HinfSDP:
    """DPP-parametrised cvxpy problem of (51) [kind="rchc"] or (59) [kind="rcmhhc"].

    Parameters (cvxpy ``Parameter``): the twelve model matrices (in the solve coordinates),
    ``inv_rho54``; for RCMHHC also ``x`` (8,), ``rho_bound`` (= ρ_f(1+σ), eq. 60), ``ck`` (56),
    ``chi1``, ``chi2``. Variables: N (8×8 symmetric), R (2×8), lam2, tc (2,), vc (4×2) [paper form],
    rho [RCMHHC]. Objective λ² (51) or χ1 ρ + χ2 λ² (59).

    The compiled problem is reused: only parameter values change between solves, so
    ``self.problem.get_problem_data`` gives the fixed-pattern conic data for a fast path.
    """

    def __init__(self, kind: str, form: str = "reduced", with_56: bool = True) -> None:
        import cvxpy as cp

        self.kind = _check_choice("kind", kind, ("rchc", "rcmhhc"))
        self.form = _check_choice("form", form, FORMS)
        if not isinstance(with_56, (bool, np.bool_)):
            raise ParameterError(f"with_56 must be a bool, got {with_56!r}")
        self.with_56 = bool(with_56) and kind == "rcmhhc"
        P = {
            "Ad": cp.Parameter((8, 8), name="Ad"),
            "Bud": cp.Parameter((8, 2), name="Bud"),
            "Bwd": cp.Parameter((8, 2), name="Bwd"),
            "E1d": cp.Parameter((8, 2), name="E1d"),
            "F1d": cp.Parameter((2, 8), name="F1d"),
            "F2d": cp.Parameter((2, 2), name="F2d"),
            "C2d": cp.Parameter((2, 8), name="C2d"),
            "D2d": cp.Parameter((2, 2), name="D2d"),
            "D2wd": cp.Parameter((2, 2), name="D2wd"),
            "E2d": cp.Parameter((2, 2), name="E2d"),
            "Cinfd": cp.Parameter((4, 8), name="Cinfd"),
            "Dinfd": cp.Parameter((4, 2), name="Dinfd"),
        }
        self.inv_rho54 = cp.Parameter(nonneg=True, name="inv_rho54")
        V: dict[str, Any] = {
            "N": cp.Variable((8, 8), symmetric=True, name="N"),
            "R": cp.Variable((2, 8), name="R"),
            "lam2": cp.Variable(name="lam2"),
            "tc": cp.Variable(2, name="tc"),
            "inv_rho54": self.inv_rho54,
        }
        if self.form == "paper":
            V["vc"] = cp.Variable((4, 2), name="vc")
        cons = []
        if self.kind == "rcmhhc":
            self.x = cp.Parameter(8, name="x")
            self.rho_bound = cp.Parameter(nonneg=True, name="rho_bound")
            self.chi1 = cp.Parameter(nonneg=True, name="chi1")
            self.chi2 = cp.Parameter(nonneg=True, name="chi2")
            V["rho"] = cp.Variable(name="rho")
            V["x"] = self.x
            if self.with_56:
                self.ck = cp.Parameter(nonneg=True, name="ck")
                V["ck"] = self.ck
            cons.append(V["rho"] <= self.rho_bound)  # (60)
            objective = cp.Minimize(self.chi1 * V["rho"] + self.chi2 * V["lam2"])
        else:
            objective = cp.Minimize(V["lam2"])
        blocks = lmi_blocks(P, V, kind=self.kind, form=self.form, with_56=self.with_56, lib=_CvxpyLib)
        self.constraint_groups: dict[str, list[Any]] = {}
        for name, mats in blocks.items():
            group = []
            for m in mats:
                group.append(m >= 0 if m.shape == (1, 1) else m >> 0)
            self.constraint_groups[name] = group
            cons.extend(group)
        self.params = P
        self.vars = V
        self.problem = cp.Problem(objective, cons)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - formulation invariant
            raise SolverError("internal: HinfSDP is not DPP")

    def set_data(
        self,
        Mt: Mapping[str, np.ndarray],
        *,
        inv_rho54: float,
        x: np.ndarray | None = None,
        rho_bound: float | None = None,
        ck: float | None = None,
        chi1: float = 0.1,
        chi2: float = 1.0,
    ) -> None:
        """Set all parameter values (model matrices already in the solve coordinates).

        Raises ParameterError / ShapeError for a missing, malformed or non-finite value (the
        nonnegative scalars inv_rho54, rho_bound, ck, chi1, chi2 must be >= 0).
        """
        Mt = check_matrices(Mt, "Mt")
        inv_rho54 = _nonneg("inv_rho54", inv_rho54)
        if self.kind == "rcmhhc":
            x = check_state(x)
            rho_bound = _nonneg("rho_bound", rho_bound)
            chi1, chi2 = check_weights(chi1, chi2)
            if self.with_56:
                if ck is None:
                    raise ParameterError("ck must be given for a problem with (56)")
                ck = _nonneg("ck", ck)
        for k, p in self.params.items():
            p.value = Mt[k]
        self.inv_rho54.value = inv_rho54
        if self.kind == "rcmhhc":
            self.x.value = x
            self.rho_bound.value = rho_bound
            self.chi1.value = chi1
            self.chi2.value = chi2
            if self.with_56:
                self.ck.value = ck


# --------------------------------------------------------------------------------------------
# solving
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RawSolution:
    """What a solver returned, in the solve coordinates.

    status is ``"optimal"``, ``"infeasible"`` (a certificate) or ``"unknown"`` (error, inaccurate,
    anything else); raw_status is the solver's own word; values is None unless a point came back.
    """

    status: str
    raw_status: str
    solver: str
    values: dict[str, Any] | None
    iterations: int
    solve_time: float
    message: str = ""


def _solve_cvxpy(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution:
    import cvxpy as cp

    opts = dict(solver_opts or {})
    if solver == "clarabel":
        name = cp.CLARABEL
        opts.setdefault("max_threads", 1)
    else:
        name = cp.CVXOPT
        opts.setdefault("kktsolver", "robust")
    captured: dict[str, Any] = {}
    restore = None
    if solver == "cvxopt":
        # cvxpy drops CVXOPT's iteration count; read it from conelp's result (restored below).
        import cvxopt.solvers as _cs

        _orig = _cs.conelp

        def _conelp(*a: Any, **kw: Any) -> Any:
            res = _orig(*a, **kw)
            captured["iterations"] = res.get("iterations") if isinstance(res, dict) else None
            return res

        _cs.conelp = _conelp

        def restore() -> None:
            _cs.conelp = _orig

    t0 = time.perf_counter()
    message = ""
    try:
        with warnings.catch_warnings():
            # cvxpy warns on inaccurate answers; the status is recorded and never applied silently
            warnings.simplefilter("ignore")
            sdp.problem.solve(solver=name, **opts)
        raw = str(sdp.problem.status)
    except cp.error.SolverError as exc:  # solver crash / numerical error
        raw = "solver_error"
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raw = "solver_error"
        message = f"{type(exc).__name__}: {exc}"
    finally:
        if restore is not None:
            restore()
    dt = time.perf_counter() - t0
    iters = -1
    stats = getattr(sdp.problem, "solver_stats", None) if raw != "solver_error" else None
    if stats is not None and stats.num_iters is not None:
        iters = int(stats.num_iters)
    elif captured.get("iterations") is not None:
        iters = int(captured["iterations"])
    status, values, message = raw_outcome(sdp, raw, message)
    return RawSolution(status, raw, solver, values, iters, dt, message)


def raw_outcome(sdp: HinfSDP, raw: str, message: str) -> tuple[str, dict[str, np.ndarray] | None, str]:
    """Map a cvxpy status after a solve of ``sdp`` to (status, values, message) of :class:`RawSolution`.

    ``"optimal"`` only for cvxpy's OPTIMAL with finite values for every variable; ``"infeasible"``
    for INFEASIBLE; anything else (inaccurate statuses, solver errors) is ``"unknown"``. Values are
    read for OPTIMAL and OPTIMAL_INACCURATE (the caller's verification decides), never for others.
    """
    import cvxpy as cp

    if raw == cp.OPTIMAL:
        status = "optimal"
    elif raw == cp.INFEASIBLE:
        status = "infeasible"
    else:
        status = "unknown"
    values = None
    if raw in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        vals = {k: (None if var.value is None else np.array(var.value, dtype=float)) for k, var in sdp.vars.items()
                if isinstance(var, cp.Variable)}
        if all(val is not None and np.all(np.isfinite(val)) for val in vals.values()):
            values = vals
        elif status == "optimal":
            status = "unknown"
            message = "solver reported optimal without finite values"
    return status, values, message


#: Solve backends: name -> callable(sdp, solver, solver_opts) -> RawSolution. A fast path
#: (issue 6) registers itself here; "cvxpy" is the reference.
BACKENDS: dict[str, Callable[[HinfSDP, str, Mapping[str, Any] | None], RawSolution]] = {"cvxpy": _solve_cvxpy}


def _back_transform(vals: Mapping[str, np.ndarray], c: Coordinates) -> dict[str, Any]:
    L = c.L
    out = dict(vals)
    Nt = 0.5 * (vals["N"] + vals["N"].T)
    out["N"] = L @ Nt @ L.T
    out["R"] = vals["R"] @ L.T
    out["tc"] = vals["tc"] * c.s**2  # T_c = S T̃_c S
    if "vc" in vals:
        out["vc"] = vals["vc"] * (c.s**2)[None, :]
    return out


# --------------------------------------------------------------------------------------------
# verification
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Verification:
    """Result of checking one candidate solution in the physical coordinates.

    Attributes
    ----------
    passed : bool
        All checks passed (LMIs, positivity, Schur on the LFT and on the exact discretisation,
        and for RCHC the ellipsoid bound).
    min_eig : float
        min over all LMIs of λ_min(M)/‖M‖₂ in physical coordinates (>= -MIN_EIG_REL_TOL required).
    min_eig_scaled : float
        The same after the congruence x = L x̃ with L = chol(N) (Ñ = I); also required >= -1e-7.
    lmi_min_eig : dict
        Per LMI name the worst λ_min(M)/‖M‖₂ (physical coordinates).
    rho_lft : float
        Largest spectral radius of Ad + Bud K + E1d δ(F1d + F2d K) over the δ vertices.
    rho_exact : float
        Largest spectral radius of the exact-ZOH closed loop over the vertices and a 5×5 δ grid.
    zinf_bound : ndarray (4,) or None
        RCHC: max over {xᵀN⁻¹x <= ρ_f} of |z∞,i| (must be <= 1).
    reasons : tuple of str
        Why it failed (empty if passed).
    """

    passed: bool
    min_eig: float
    min_eig_scaled: float
    lmi_min_eig: dict[str, float]
    rho_lft: float
    rho_exact: float
    zinf_bound: np.ndarray | None
    reasons: tuple[str, ...]


def _delta_points(n_grid: int = 5) -> np.ndarray:
    verts = np.array([[a, b] for a in (-1.0, 1.0) for b in (-1.0, 1.0)])
    if n_grid < 2:
        return verts
    g = np.linspace(-1.0, 1.0, n_grid)
    grid = np.array([[a, b] for a in g for b in g])
    return np.vstack([verts, grid])


def schur_checks(dmodel: Any, K: np.ndarray, n_grid: int = 5) -> tuple[float, float]:
    """Spectral radii of the closed loop u = K x (item 2 of the verification).

    Returns
    -------
    rho_lft : float
        max over the four δ vertices of ρ(Ad + Bud K + E1d δ (F1d + F2d K)) (eq. 28).
    rho_exact : float
        max over the vertices and an n_grid × n_grid grid of ρ(e^{A(δ)Ts} + Bud(δ) K), exact ZOH.
    """
    K = finite_array("K", K, (2, 8))
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    M = model_matrices(dmodel)
    with np.errstate(over="ignore", invalid="ignore"):  # a huge finite K: radius inf, see _spectral_radius
        Acl = M["Ad"] + M["Bud"] @ K
        Fk = M["F1d"] + M["F2d"] @ K
        r_lft = 0.0
        for d in _delta_points(0)[:4]:
            r_lft = max(r_lft, _spectral_radius(Acl + M["E1d"] @ np.diag(d) @ Fk))
        r_ex = 0.0
        for d in _delta_points(n_grid):
            ex = dmodel.exact_discrete(d)
            r_ex = max(r_ex, _spectral_radius(ex.Ad + ex.Bud @ K))
    return r_lft, r_ex


def _spectral_radius(A: np.ndarray) -> float:
    """max |eig(A)|; inf if A is not finite (overflow) or the eigenvalue iteration fails (never stable)."""
    if not np.all(np.isfinite(A)):
        return float("inf")
    try:
        return float(np.max(np.abs(np.linalg.eigvals(A))))
    except np.linalg.LinAlgError:
        return float("inf")


def ellipsoid_bounds(dmodel: Any, N: np.ndarray, K: np.ndarray, rho: float) -> np.ndarray:
    """max over {xᵀN⁻¹x <= ρ} of |z∞,i| = sqrt(ρ · c_i N c_iᵀ), c_i = e_iᵀ(C∞d + D∞d K); shape (4,).

    N (8, 8), K (2, 8) finite; ρ finite >= 0. Overflow gives inf (an unbounded output), never a warning.
    """
    M = model_matrices(dmodel)
    N = finite_array("N", N, (8, 8))
    K = finite_array("K", K, (2, 8))
    rho = _nonneg("rho", rho)
    with np.errstate(over="ignore", invalid="ignore"):
        Kc = M["Cinfd"] + M["Dinfd"] @ K
        q = np.einsum("ij,jk,ik->i", Kc, N, Kc)
        out = np.sqrt(np.maximum(q, 0.0) * rho)
    return np.where(np.isnan(out), np.inf, out)


def _lmi_min_eigs(M: Mapping[str, np.ndarray], v: Mapping[str, Any], *, kind: str, form: str,
                  with_56: bool) -> tuple[dict[str, float], float]:
    """λ_min(M)/‖M‖₂ for every LMI of :func:`lmi_blocks` at numeric values (-inf if not finite)."""
    per: dict[str, float] = {}
    blocks = lmi_blocks(M, v, kind=kind, form=form, with_56=with_56, lib=_NumpyLib)
    for name, mats in blocks.items():
        for j, m in enumerate(mats):
            m = np.asarray(m, dtype=float)
            if not np.all(np.isfinite(m)):
                rel = -np.inf
            else:
                nrm = float(np.linalg.norm(m, 2))
                if m.shape == (1, 1):  # scalar (56) of the reduced form: c_k − ρ, relative to c_k
                    nrm = max(abs(float(v.get("ck", 0.0))), abs(float(v.get("rho", 0.0))))
                try:
                    rel = float(np.linalg.eigvalsh(m)[0]) / nrm if nrm > 0 else 0.0
                except np.linalg.LinAlgError:  # no convergence: not verified
                    rel = -np.inf
            per[name if len(mats) == 1 else f"{name}_{j + 1}"] = rel
    return per, min(per.values())


def _shaped(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A real float array of ``shape`` (NaN/inf allowed: a solver's answer is checked, not refused)."""
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise ParameterError(f"{name} must be a real array of shape {shape}, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array of shape {shape}") from None
    if arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def _check_values(values: Any, data: Any, *, kind: str, form: str, with_56: Any) -> None:
    """Presence and shapes of the candidate ``values`` and the problem ``data`` of :func:`verify`."""
    _check_choice("kind", kind, ("rchc", "rcmhhc"))
    _check_choice("form", form, FORMS)
    if not isinstance(with_56, (bool, np.bool_)):
        raise ParameterError(f"with_56 must be a bool, got {with_56!r}")
    for name, mp in (("values", values), ("data", data)):
        if not isinstance(mp, Mapping):
            raise ParameterError(f"{name} must be a mapping, got {type(mp).__name__}")
    shapes: dict[str, tuple[int, ...]] = {"N": (8, 8), "R": (2, 8), "lam2": (), "tc": (2,)}
    if form == "paper":
        shapes["vc"] = (4, 2)
    if kind == "rcmhhc":
        shapes["rho"] = ()
    for key, shape in shapes.items():
        if key not in values:
            raise ParameterError(f"values is missing {key!r} (needed: {sorted(shapes)})")
        _shaped(f"values[{key!r}]", values[key], shape)
    if "K" in values and values["K"] is not None:
        _shaped("values['K']", values["K"], (2, 8))
    need = ["inv_rho54"] + (["x", "rho_bound"] if kind == "rcmhhc" else []) + (["ck"] if with_56 else [])
    for key in need:
        if key not in data:
            raise ParameterError(f"data is missing {key!r} (needed: {need})")
    _nonneg("data['inv_rho54']", data["inv_rho54"])
    if kind == "rcmhhc":
        _check_x_magnitude(check_state(data["x"], "data['x']"), "data['x']")
        _nonneg("data['rho_bound']", data["rho_bound"])
    if with_56:
        _nonneg("data['ck']", data["ck"])


def verify(
    dmodel: Any,
    values: Mapping[str, Any],
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    rho_f: float | None = None,
    n_grid: int = 5,
) -> Verification:
    """Check a candidate (physical coordinates) as required before it may be applied.

    1. Every LMI of :func:`lmi_blocks` evaluated in numpy: λ_min >= -1e-7·‖M‖₂, in the physical
       coordinates and again after the congruence with chol(N); N ≻ 0, T_c > 0 (and V_c > 0 in the
       paper form); for RCMHHC ρ <= ρ_f(1+σ) (60) and, directly, x'N⁻¹x <= ρ (55), <= c_k (56).
    2. Schur stability on the LFT vertices and on the exact discretisation (vertices + grid).
    3. RCHC only: the ellipsoid bound on |z∞,i| <= 1 (with 1e-6 relative slack).

    ``data`` holds inv_rho54 and, for RCMHHC, x, ck, rho_bound.

    Raises
    ------
    ParameterError, ShapeError
        Unknown kind/form, a missing or malformed entry of ``values`` or ``data``, RCHC without
        ``rho_f``. Numerical trouble in the candidate (NaN, overflow) is never raised: it fails the check.
    """
    _check_values(values, data, kind=kind, form=form, with_56=with_56)
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    if kind == "rchc":
        rho_f = check_rho_f(rho_f)
    # A candidate of extreme scale (a broken solver answer) must fail the checks, not raise or warn:
    # every test below is written so that NaN/inf fails it.
    with np.errstate(all="ignore"):
        return _verify(dmodel, values, kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f,
                       n_grid=n_grid)


def _verify(dmodel: Any, values: Mapping[str, Any], *, kind: str, form: str, with_56: bool,
            data: Mapping[str, Any], rho_f: float | None, n_grid: int) -> Verification:
    reasons: list[str] = []
    v = dict(values)
    v.update({k: data[k] for k in ("inv_rho54", "x", "ck") if k in data})
    N = 0.5 * (np.asarray(v["N"]) + np.asarray(v["N"]).T)
    v["N"] = N
    M = model_matrices(dmodel)
    n_pd = True
    try:
        np.linalg.cholesky(N)
    except np.linalg.LinAlgError:
        n_pd = False
        reasons.append("N not positive definite")
    if np.any(np.asarray(v["tc"]) <= 0.0):
        reasons.append("T_c not positive")
    if form == "paper" and np.any(np.asarray(v["vc"]) <= 0.0):
        reasons.append("V_c not positive")
    per, worst = _lmi_min_eigs(M, v, kind=kind, form=form, with_56=with_56)
    for key, rel in per.items():
        if not rel >= -MIN_EIG_REL_TOL:
            reasons.append(f"LMI ({key}) min eig/norm = {rel:.3e} < -{MIN_EIG_REL_TOL:g}")
    worst_scaled = -np.inf
    if n_pd and np.all(np.isfinite(N)):
        # The same LMIs after the congruence x = L x̃, L = chol(N) (Ñ = I): congruence preserves
        # inertia, and in these coordinates the relative test is not blunted by N's spread.
        c = Coordinates.from_N(N, M, source="check")
        Li = np.linalg.inv(c.L)
        vs = dict(v)
        vs["N"] = Li @ N @ Li.T
        vs["R"] = np.asarray(v["R"]) @ Li.T
        vs["tc"] = np.asarray(v["tc"]) / c.s**2
        if "vc" in v:
            vs["vc"] = np.asarray(v["vc"]) / (c.s**2)[None, :]
        if "x" in v:
            vs["x"] = Li @ np.asarray(v["x"], dtype=float)
        per_s, worst_scaled = _lmi_min_eigs(transform_matrices(M, c), vs, kind=kind, form=form, with_56=with_56)
        for key, rel in per_s.items():
            if not rel >= -MIN_EIG_REL_TOL:
                reasons.append(f"LMI ({key}) in N-scaled coordinates: min eig/norm = {rel:.3e}")
    if kind == "rcmhhc":
        rb = float(data["rho_bound"])
        rho = float(v["rho"])
        if not rho <= rb * (1.0 + 1e-9):
            reasons.append(f"rho = {rho:.6g} > rho_f(1+sigma) = {rb:.6g} (60)")
        if n_pd:
            x = np.asarray(v["x"], dtype=float)
            xNx = float(x @ np.linalg.solve(N, x))
            slack = 1e-9 * rb  # absolute slack on the scale of the ρ bound (interior-point answers at x = 0)
            if not xNx <= rho + 1e-6 * max(abs(rho), xNx) + slack:
                reasons.append(f"(55): x'N^-1x = {xNx:.6g} > rho = {rho:.6g}")
            if with_56 and not xNx <= float(v["ck"]) * (1.0 + 1e-6) + slack:
                reasons.append(f"(56): x'N^-1x = {xNx:.6g} > c_k = {float(v['ck']):.6g}")
    K = v.get("K")
    if K is None:
        K = np.linalg.solve(N, np.asarray(v["R"]).T).T if n_pd else np.full((2, 8), np.nan)
    zb = None
    if np.all(np.isfinite(K)):
        r_lft, r_ex = schur_checks(dmodel, K, n_grid)
        if not r_lft < SCHUR_TOL:
            reasons.append(f"LFT closed loop not Schur stable at a δ vertex (spectral radius {r_lft:.9f})")
        if not r_ex < SCHUR_TOL:
            reasons.append(f"exact-ZOH closed loop not Schur stable on the δ grid (spectral radius {r_ex:.9f})")
        if kind == "rchc":
            zb = ellipsoid_bounds(dmodel, N, K, float(rho_f))
            if np.any(zb > 1.0 + 1e-6):
                reasons.append(f"ellipsoid bound max|z_inf| = {zb.max():.6g} > 1")
    else:
        r_lft = r_ex = np.inf
        reasons.append("gain not finite")
    return Verification(
        passed=not reasons,
        min_eig=float(worst),
        min_eig_scaled=float(worst_scaled),
        lmi_min_eig=per,
        rho_lft=float(r_lft),
        rho_exact=float(r_ex),
        zinf_bound=zb,
        reasons=tuple(reasons),
    )


# --------------------------------------------------------------------------------------------
# solution object and drivers
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LMISolution:
    """A solved (or failed) instance of (51) or (59), physical coordinates.

    Attributes
    ----------
    status : str
        ``"optimal"`` (solver optimal AND verification passed), ``"infeasible"`` (certificate),
        ``"unverified"`` (solver optimal, verification failed) or ``"unknown"``.
    raw_status : str
        The solver's own status word (cvxpy status or "solver_error").
    solver : str
    K : ndarray (2, 8) or None
        ``R N⁻¹``; None unless a point came back.
    N, R : ndarray or None
    lam2, lam : float
        λ² and λ (nan if none).
    rho : float
        RCMHHC ρ_k (nan for RCHC).
    tc, vc : ndarray or None
        Multipliers T_c (2,), V_c (4, 2) [paper form].
    objective : float
    iterations : int
        Interior-point iterations summed over all stages (-1: the solver reported none).
    solve_time : float
        Wall time [s] of all stages including cvxpy canonicalisation.
    coordinates : Coordinates
        Coordinates of the final stage.
    stages : int
        Number of solves performed.
    verification : Verification or None
    message : str
    """

    status: str
    raw_status: str
    solver: str
    K: np.ndarray | None
    N: np.ndarray | None
    R: np.ndarray | None
    lam2: float
    lam: float
    rho: float
    tc: np.ndarray | None
    vc: np.ndarray | None
    objective: float
    iterations: int
    solve_time: float
    coordinates: Coordinates
    stages: int
    verification: Verification | None
    message: str = ""

    @property
    def accepted(self) -> bool:
        """True iff the solver said optimal and every verification check passed."""
        return self.status == "optimal" and self.verification is not None and self.verification.passed


_SDP_CACHE: dict[tuple[str, str, bool], HinfSDP] = {}


def get_sdp(kind: str, form: str, with_56: bool) -> HinfSDP:
    """A compiled :class:`HinfSDP` (cached per process: compile once, only parameters change)."""
    _check_choice("kind", kind, ("rchc", "rcmhhc"))
    _check_choice("form", form, FORMS)
    if not isinstance(with_56, (bool, np.bool_)):
        raise ParameterError(f"with_56 must be a bool, got {with_56!r}")
    key = (kind, form, bool(with_56) and kind == "rcmhhc")
    sdp = _SDP_CACHE.get(key)
    if sdp is None:
        sdp = HinfSDP(*key)
        _SDP_CACHE[key] = sdp
    return sdp


#: raw_status of a backend call that raised (recorded as "unknown", see :func:`_call_backend`).
EXCEPTION_STATUS = "exception"


def _call_backend(backend: str, sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution:
    """Run one backend solve; a crash of the backend or the solver is "unknown", never a solution.

    This is the only broad ``except`` around solver code: it covers just the backend call (cvxpy,
    Clarabel, CVXOPT or a registered fast path), records the exception type and message, and lets
    errors of our own formulation/verification code (outside this call) propagate. A Rust panic in
    a solver (pyo3 ``PanicException``, a BaseException) is treated the same way; KeyboardInterrupt
    and SystemExit propagate.
    """
    t0 = time.perf_counter()
    try:
        raw = BACKENDS[backend](sdp, solver, solver_opts)
    except FjmsError:
        raise
    except Exception as exc:
        msg = f"{type(exc).__name__}: {exc}"
    except BaseException as exc:
        if type(exc).__name__ != "PanicException":
            raise
        msg = f"{type(exc).__name__}: {exc}"
    else:
        if not isinstance(raw, RawSolution):
            raise SolverError(f"backend {backend!r} returned {type(raw).__name__}, not a RawSolution")
        return raw
    return RawSolution("unknown", EXCEPTION_STATUS, solver, None, -1, time.perf_counter() - t0, msg)


def _one_stage(
    dmodel: Any,
    M: Mapping[str, np.ndarray],
    coords: Coordinates,
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    solver: str,
    backend: str,
    solver_opts: Mapping[str, Any] | None,
    rho_f: float | None,
) -> tuple[RawSolution, dict[str, Any] | None, Verification | None]:
    sdp = get_sdp(kind, form, with_56)
    Mt = transform_matrices(M, coords)
    d = dict(data)
    if kind == "rcmhhc":
        with np.errstate(all="ignore"):
            d["x"] = np.linalg.solve(coords.L, np.asarray(data["x"], dtype=float))
        if not np.all(np.isfinite(d["x"])):
            return (RawSolution("unknown", "not_solved", solver, None, -1, 0.0,
                                "x is not representable in the solve coordinates (overflow)"), None, None)
    sdp.set_data(
        Mt,
        inv_rho54=d["inv_rho54"],
        x=d.get("x"),
        rho_bound=d.get("rho_bound"),
        ck=d.get("ck"),
        chi1=d.get("chi1", 0.1),
        chi2=d.get("chi2", 1.0),
    )
    raw = _call_backend(backend, sdp, solver, solver_opts)
    if raw.values is None:
        return raw, None, None
    if not all(np.all(np.isfinite(np.asarray(val, dtype=float))) for val in raw.values.values()):
        # a point with NaN/inf is no point: never verified, never used to build coordinates
        raw = RawSolution("unknown", raw.raw_status, raw.solver, None, raw.iterations, raw.solve_time,
                          (raw.message + "; " if raw.message else "") + "solver returned non-finite values")
        return raw, None, None
    vals = _back_transform(raw.values, coords)
    try:
        vals["K"] = np.linalg.solve(vals["N"], vals["R"].T).T
    except np.linalg.LinAlgError:
        vals["K"] = np.full((2, 8), np.nan)
    ver = verify(dmodel, vals, kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f)
    return raw, vals, ver


def _solve(
    dmodel: Any,
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    solver: str,
    backend: str,
    solver_opts: Mapping[str, Any] | None,
    coords: Coordinates | None,
    max_stages: int,
    rho_f: float | None,
    retry_seeds: bool = False,
    max_total: int = 8,
) -> LMISolution:
    """Solve with re-conditioning: each stage's N (if any) seeds the next stage's coordinates.

    Starting points: the given ``coords`` and (if none, or ``retry_seeds``) the
    :func:`seed_coordinates`; from each start up to ``max_stages`` stages. Stops at the first
    verified optimal answer, at an infeasibility certificate, or after ``max_total`` solves.
    """
    _check_choice("solver", solver, SOLVERS)
    _check_backend(backend)
    max_stages = _int_at_least("max_stages", max_stages, 1, 100)  # >= 1: at least one solve happens
    if coords is not None and not isinstance(coords, Coordinates):
        raise ParameterError(f"coords must be None or a fjms.lmi.Coordinates, got {type(coords).__name__}")
    if not isinstance(retry_seeds, (bool, np.bool_)):
        raise ParameterError(f"retry_seeds must be a bool, got {retry_seeds!r}")
    solver_opts = check_solver_opts(solver_opts)
    M = model_matrices(dmodel)
    starts = [coords] if coords is not None else []
    if coords is None or retry_seeds:
        starts += seed_coordinates(dmodel)
    total_it, total_t, it_known = 0, 0.0, False
    raw = vals = ver = None
    stages = 0
    c = starts[0]
    for c0 in starts:
        c = c0
        for stage in range(max_stages):
            stages += 1
            raw, vals, ver = _one_stage(
                dmodel, M, c, kind=kind, form=form, with_56=with_56, data=data, solver=solver,
                backend=backend, solver_opts=solver_opts, rho_f=rho_f,
            )
            if raw.iterations >= 0:
                total_it += raw.iterations
                it_known = True
            total_t += raw.solve_time
            if raw.raw_status == EXCEPTION_STATUS:
                break  # a crash is not a conditioning problem: other coordinates would not help
            if raw.status == "infeasible" or vals is None:
                break
            if raw.status == "optimal" and ver is not None and ver.passed:
                break
            try:
                c = Coordinates.from_N(vals["N"], M, source=f"{c0.source}+stage{stage + 1}")
            except (SolverError, np.linalg.LinAlgError):
                break
        if raw.status == "infeasible" or (raw.status == "optimal" and ver is not None and ver.passed):
            break
        if raw.raw_status == EXCEPTION_STATUS or stages >= max_total:
            break
    if raw is None:  # cannot happen: starts is never empty and max_stages >= 1
        raise SolverError("internal: no solve was attempted")
    if raw.status == "infeasible":
        status = "infeasible"
    elif raw.status == "optimal" and ver is not None:
        status = "optimal" if ver.passed else "unverified"
    else:
        status = "unknown"
    nan = float("nan")
    if not it_known:
        total_it = -1
    if vals is None:
        return LMISolution(status, raw.raw_status, solver, None, None, None, nan, nan, nan, None, None, nan,
                           total_it, total_t, c, stages, None, raw.message)
    lam2 = float(vals["lam2"])
    rho = float(vals["rho"]) if "rho" in vals else nan
    if kind == "rcmhhc":
        obj = float(data.get("chi1", 0.1)) * rho + float(data.get("chi2", 1.0)) * lam2
    else:
        obj = lam2
    return LMISolution(
        status=status,
        raw_status=raw.raw_status,
        solver=solver,
        K=vals["K"],
        N=vals["N"],
        R=vals["R"],
        lam2=lam2,
        lam=float(np.sqrt(max(lam2, 0.0))),
        rho=rho,
        tc=vals["tc"],
        vc=vals.get("vc"),
        objective=obj,
        iterations=total_it,
        solve_time=total_t,
        coordinates=c,
        stages=stages,
        verification=ver,
        message=raw.message if ver is None or ver.passed else "; ".join(ver.reasons),
    )


#: (state weight, input weight) pairs of the nominal DLQR seeds, tried in this order.
_SEED_WEIGHTS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (1.0, 1e-6), (1.0, 1e-3), (1e-3, 1.0))


def seed_coordinates(dmodel: Any) -> list[Coordinates]:
    """First-stage coordinates when no previous N exists, best first.

    ``L = chol(N0)``, ``N0 = P⁻¹`` with P the nominal discrete LQR Riccati solution for state
    weight q·I and input weight r·I (a stabilising ellipsoid of roughly the right shape), then
    channel balancing; identity last. These are exact congruences: only the solver's
    conditioning depends on them (measured: (q, r) = (1, 1) lets Clarabel solve RCHC for all
    four channels in one stage; (1, 1e-6) fails for the link-rate channel).
    """
    import scipy.linalg as sla

    M = model_matrices(dmodel)
    out: list[Coordinates] = []
    for q, r in _SEED_WEIGHTS:
        try:
            P = sla.solve_discrete_are(M["Ad"], M["Bud"], q * np.eye(8), r * np.eye(2))
            out.append(Coordinates.from_N(np.linalg.inv(0.5 * (P + P.T)), M, source=f"lqr(q={q:g},r={r:g})"))
        except (np.linalg.LinAlgError, ValueError, SolverError):
            continue
    out.append(Coordinates.identity())
    return out


def initial_coordinates(dmodel: Any) -> Coordinates:
    """The first of :func:`seed_coordinates`."""
    return seed_coordinates(dmodel)[0]


def solve_rchc(
    dmodel: Any,
    rho_f: float = 10.0,
    *,
    form: str = "reduced",
    solver: str = "clarabel",
    backend: str = "cvxpy",
    solver_opts: Mapping[str, Any] | None = None,
    coords: Coordinates | None = None,
    max_stages: int = 4,
    retry_seeds: bool = False,
) -> LMISolution:
    """Solve RCHC, eq. (51): min λ² s.t. (42) and (50) for a given ρ_f (T_b = V_b = 0).

    Parameters
    ----------
    dmodel : DiscreteLFTModel
    rho_f : float
        Ellipsoid level ρ_f > 0 of Ω(H, ρ_f).
    form : {"reduced", "paper"}
    solver : {"clarabel", "cvxopt"}
    backend : str
        Key of :data:`BACKENDS`.
    solver_opts : mapping, optional
        Passed to the solver (Clarabel: max_threads=1 by default; CVXOPT: kktsolver="robust").
    coords : Coordinates, optional
        Starting coordinates (default :func:`initial_coordinates`).
    max_stages : int
        Re-conditioning stages per start (each seeds the next with its N).
    retry_seeds : bool
        Also try the :func:`seed_coordinates` after ``coords`` fails.

    Returns
    -------
    LMISolution
        ``accepted`` only if the solver said optimal and :func:`verify` passed.
    """
    rho_f = check_rho_f(rho_f)
    _check_choice("form", form, FORMS)
    check_dmodel(dmodel)
    data = {"inv_rho54": 1.0 / rho_f}
    return _solve(dmodel, kind="rchc", form=form, with_56=False, data=data, solver=solver, backend=backend,
                  solver_opts=solver_opts, coords=coords, max_stages=max_stages, rho_f=rho_f,
                  retry_seeds=retry_seeds)


def solve_rcmhhc(
    dmodel: Any,
    x: np.ndarray,
    *,
    rho_f: float = 10.0,
    sigma: float = 0.0,
    ck: float | None = None,
    chi1: float = 0.1,
    chi2: float = 1.0,
    constraint_mode: str = "paper",
    form: str = "reduced",
    solver: str = "clarabel",
    backend: str = "cvxpy",
    solver_opts: Mapping[str, Any] | None = None,
    coords: Coordinates | None = None,
    max_stages: int = 3,
    retry_seeds: bool = False,
) -> LMISolution:
    """Solve one RCMHHC step, eq. (59): min χ1 ρ + χ2 λ² s.t. (53)-(56), (60).

    Parameters
    ----------
    x : ndarray (8,)
        Measured state x(k).
    rho_f, sigma : float
        (60): ρ_k <= ρ_f (1 + σ); σ >= 0.
    ck : float or None
        ``x(k)ᵀH_{k-1}x(k) + h0 - h_{k-1}`` of (56); None at k = 0 (no (56)).
    chi1, chi2 : float
        Objective weights.
    constraint_mode : {"paper", "consistent"}
        (54) with 1/ρ_f, or with 1/(ρ_f(1+σ)).
    Other parameters as in :func:`solve_rchc`.
    """
    rho_f = check_rho_f(rho_f)
    _check_choice("form", form, FORMS)
    _check_choice("constraint_mode", constraint_mode, CONSTRAINT_MODES)
    check_dmodel(dmodel)
    x = _check_x_magnitude(check_state(x))
    sigma = _nonneg("sigma", sigma)
    chi1, chi2 = check_weights(chi1, chi2)
    if ck is not None:
        ck = _nonneg("ck", ck)
    rho_bound = rho_f * (1.0 + sigma)
    if not np.isfinite(rho_bound):
        raise ParameterError(f"sigma must keep rho_f(1 + sigma) finite, got sigma={sigma!r}")
    data: dict[str, Any] = {
        "x": x,
        "rho_bound": rho_bound,
        "inv_rho54": 1.0 / (rho_f if constraint_mode == "paper" else rho_bound),
        "chi1": chi1,
        "chi2": chi2,
    }
    with_56 = ck is not None
    if with_56:
        data["ck"] = float(ck)
    return _solve(dmodel, kind="rcmhhc", form=form, with_56=with_56, data=data, solver=solver, backend=backend,
                  solver_opts=solver_opts, coords=coords, max_stages=max_stages, rho_f=rho_f,
                  retry_seeds=retry_seeds)
