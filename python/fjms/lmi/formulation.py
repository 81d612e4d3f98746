"""The single source of the formulation: the LMIs of (42), (50), (53)-(56) and the DPP problem.

Owns :func:`lmi_blocks` (every LMI, written once, evaluated either as cvxpy expressions or in
numpy), :class:`HinfSDP` (the DPP-parametrised cvxpy problem of (51) / (59)) and :func:`get_sdp`
(one compiled problem per (kind, form, with_56) and process). Conventions: the docstring of
:mod:`fjms.lmi` and docs/paper_errata.md, section 2. Imports only :mod:`.checks` of the package:
no backend, no verification, no solve logic.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError, ShapeError, SolverError
from .checks import (FORMS, KINDS, _MATRIX_NAMES, _check_choice, _nonneg, check_matrices, check_problem, check_state,
                     check_weights)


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
    _check_choice("kind", kind, KINDS)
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
    Z = getattr(lib, "zeros", np.zeros)  # a lib may mark zero blocks instead of allocating them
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

        self.kind, self.form, with_56 = check_problem(kind, form, with_56)
        self.with_56 = with_56 and kind == "rcmhhc"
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
            _store(p, Mt[k])
        _store(self.inv_rho54, inv_rho54)
        if self.kind == "rcmhhc":
            _store(self.x, x)
            _store(self.rho_bound, rho_bound)
            _store(self.chi1, chi1)
            _store(self.chi2, chi2)
            if self.with_56:
                _store(self.ck, ck)


def _store(p: Any, value: Any) -> None:
    """Set a parameter's value as cvxpy's ``value`` setter would store it (a float for a scalar, a
    float64 copy of the array otherwise), without its re-validation: the values were checked above
    (shapes, finiteness, ranges) and these parameters carry no attributes, and the re-validation
    cost 0.5 ms of the 1.25 ms of a per-step ``set_data`` (tests/test_fastsdp.py compares both
    paths bit for bit)."""
    if p.shape == ():
        p.save_value(float(value))
        return
    a = np.array(value, dtype=np.float64)
    if a.shape != p.shape:  # cannot happen after the checks above; never store a wrong shape
        raise ShapeError(f"{p.name()} must have shape {p.shape}, got {a.shape}")
    p.save_value(a)


_SDP_CACHE: dict[tuple[str, str, bool], HinfSDP] = {}


def get_sdp(kind: str, form: str, with_56: bool) -> HinfSDP:
    """A compiled :class:`HinfSDP` (cached per process: compile once, only parameters change)."""
    kind, form, with_56 = check_problem(kind, form, with_56)
    key = (kind, form, with_56 and kind == "rcmhhc")
    sdp = _SDP_CACHE.get(key)
    if sdp is None:
        sdp = HinfSDP(*key)
        _SDP_CACHE[key] = sdp
    return sdp
