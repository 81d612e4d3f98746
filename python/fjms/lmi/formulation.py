"""The single source of the formulation: the LMIs of (42), (50), (53)-(56) and the DPP problem.

Owns :func:`lmi_blocks` (every LMI, written once, evaluated either as cvxpy expressions or in
numpy), :class:`HinfSDP` (the DPP-parametrised cvxpy problem of (51) / (59)) and :func:`get_sdp`
(one compiled problem per (kind, form, with_56, sizes) and process). Conventions: the docstring of
:mod:`fjms.lmi` and docs/paper_errata.md, section 2. Imports only :mod:`.checks` of the package:
no backend, no verification, no solve logic.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError, ShapeError, SolverError
from .checks import (FORMS, KINDS, PAPER_DIMS, _MATRIX_NAMES, Dims, _check_choice, _frozen, _nonneg, _still_frozen,
                     check_matrices, check_problem, matrix_shapes, check_state, check_weights)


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
        Model matrices Ad (n, n), Bud (n, m), Bwd (n, nw), E1d (n, nd), F1d (nd, n), F2d (nd, m),
        C2d (nz, n), D2d (nz, m), D2wd (nz, nw), E2d (nz, nd), Cinfd (ni, n), Dinfd (ni, m) (numpy
        arrays, cvxpy parameters, or stacks with a leading axis), in whatever coordinates the values
        ``v`` live in. The sizes are read off Ad, Bud, Bwd, E1d, C2d and Cinfd.
    v : mapping
        Decision values / data: N (n, n), R (m, n), lam2, tc (nd,), vc (ni, nd) [paper form],
        inv_rho54 (the (1,1) entry z²_max/ρ of (54)), and for RCMHHC rho, x (n,), ck [with_56].
    kind : {"rchc", "rcmhhc"}
        The problem: RCHC (42)+(50) or RCMHHC (53)-(56).
    form : {"reduced", "paper"}
        The LMI form; the paper form carries the multipliers vc.
    with_56 : bool
        Include (56) (RCMHHC for k >= 1). In the reduced form it is the linear ``ck - rho >= 0``.
    lib : backend
        :class:`_NumpyLib` (verification) or :class:`_CvxpyLib` (solving).

    Returns
    -------
    dict[str, list]
        Name -> list of symmetric matrices that must be ⪰ 0 ("53" of size 2n + nz + nw + 2nd, with
        blocks n, nz, nd, n, nw, nd; "54" one per constrained output, named "54_1".."54_ni" where
        ni > 1; "55", "56"; scalars are 1×1 matrices).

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
    # the sizes (the last two axes: a stacked lib puts the set first)
    n, nw, nd = M["Ad"].shape[-1], M["Bwd"].shape[-1], M["E1d"].shape[-1]
    nz, ni = M["C2d"].shape[-2], M["Cinfd"].shape[-2]
    Z = getattr(lib, "zeros", np.zeros)  # a lib may mark zero blocks instead of allocating them
    Tc = lib.diag(tc)
    AN = M["Ad"] @ N + M["Bud"] @ R
    CN = M["C2d"] @ N + M["D2d"] @ R
    G = M["F1d"] @ N + M["F2d"] @ R
    lam2I = lam2 * np.eye(nw)
    # rows/columns of (53): [N (n) | I (nz) | Tc (nd) | N (n) | λ²I (nw) | Tc (nd)]
    m53 = lib.bmat(
        [
            [N, Z((n, nz)), Z((n, nd)), AN, -M["Bwd"], M["E1d"] @ Tc],
            [Z((nz, n)), np.eye(nz), Z((nz, nd)), CN, -M["D2wd"], M["E2d"] @ Tc],
            [Z((nd, n)), Z((nd, nz)), Tc, G, Z((nd, nw)), Z((nd, nd))],
            [AN.T, CN.T, G.T, N, Z((n, nw)), Z((n, nd))],
            [-M["Bwd"].T, -M["D2wd"].T, Z((nw, nd)), Z((nw, n)), lam2I, Z((nw, nd))],
            [Tc @ M["E1d"].T, Tc @ M["E2d"].T, Z((nd, nd)), Z((nd, n)), Z((nd, nw)), Tc],
        ]
    )
    out: dict[str, list[Any]] = {"53": [lib.sym(m53)]}
    ZN = M["Cinfd"] @ N + M["Dinfd"] @ R  # (ni, n): rows e_iᵀ(C∞N + D∞R)
    r54 = lib.scalar_block(v["inv_rho54"])
    out54 = []
    for i in range(ni):
        ci = lib.row(ZN, i)
        if form == "reduced":
            m = lib.bmat([[r54, -ci], [-ci.T, N]])
        else:
            Vc = lib.diag(v["vc"][i])
            m = lib.bmat(
                [
                    [r54, Z((1, nd)), -ci, Z((1, nd))],
                    [Z((nd, 1)), Vc, -G, Z((nd, nd))],
                    [-ci.T, -G.T, N, Z((n, nd))],
                    [Z((nd, 1)), Z((nd, nd)), Z((nd, n)), Vc],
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

    Parameters (cvxpy ``Parameter``): the twelve model matrices (in the solve coordinates, shapes
    of :func:`fjms.lmi.checks.matrix_shapes` for ``dims``), ``inv_rho54``; for RCMHHC also ``x``
    (n,), ``rho_bound`` (= ρ_f(1+σ), eq. 60), ``ck`` (56), ``chi1``, ``chi2``. Variables: N (n×n
    symmetric), R (m×n), lam2, tc (nd,), vc (ni×nd) [paper form], rho [RCMHHC]. Objective λ² (51)
    or χ1 ρ + χ2 λ² (59). ``dims`` (:class:`fjms.lmi.checks.Dims`): the system's sizes; None is
    the paper's manipulator (:data:`fjms.lmi.checks.PAPER_DIMS`).

    The compiled problem is reused: only parameter values change between solves, so
    ``self.problem.get_problem_data`` gives the fixed-pattern conic data for a fast path.

    Parameters
    ----------
    kind : {"rchc", "rcmhhc"}
        RCHC (51) or RCMHHC (59).
    form : {"reduced", "paper"}, optional
        The LMI form (:func:`lmi_blocks`).
    with_56 : bool, optional
        Include (56); only for RCMHHC (ignored for RCHC).
    dims : Dims or None, optional
        The system's sizes; None is the paper's manipulator.
    """

    def __init__(self, kind: str, form: str = "reduced", with_56: bool = True, dims: Dims | None = None) -> None:
        import cvxpy as cp

        self.kind, self.form, with_56 = check_problem(kind, form, with_56)
        self.with_56 = with_56 and kind == "rcmhhc"
        self.dims = d = _check_dims(dims)
        P = {k: cp.Parameter(shape, name=k) for k, shape in matrix_shapes(d).items()}
        self.inv_rho54 = cp.Parameter(nonneg=True, name="inv_rho54")
        V: dict[str, Any] = {
            "N": cp.Variable((d.n, d.n), symmetric=True, name="N"),
            "R": cp.Variable((d.m, d.n), name="R"),
            "lam2": cp.Variable(name="lam2"),
            "tc": cp.Variable(d.nd, name="tc"),
            "inv_rho54": self.inv_rho54,
        }
        if self.form == "paper":
            V["vc"] = cp.Variable((d.ni, d.nd), name="vc")
        cons = []
        if self.kind == "rcmhhc":
            self.x = cp.Parameter(d.n, name="x")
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
        # (the arrays given, the values stored) of the last set_data with frozen matrices (_same_matrices)
        self._stored_mt: tuple[tuple[Any, ...], tuple[Any, ...]] | None = None
        self.vars = V
        self.problem = cp.Problem(objective, cons)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - formulation invariant
            raise SolverError("internal: HinfSDP is not DPP")

    def _same_matrices(self, Mt: Any) -> bool:
        """The twelve matrices are the very frozen arrays of the last :meth:`set_data` and the parameters
        still hold what it stored (nothing set them since): their check and store can be skipped (a
        per-step solve in fixed coordinates passes the same transformed matrices at every step)."""
        kept = self._stored_mt
        if kept is None or not isinstance(Mt, Mapping):
            return False
        given, stored = kept
        return _still_frozen(map(Mt.get, self.params), given) and all(
            p.value is v for p, v in zip(self.params.values(), stored))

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

        Parameters
        ----------
        Mt : Mapping[str, ndarray]
            The twelve model matrices in the solve coordinates (shapes of ``dims``).
        inv_rho54 : float
            The (1,1) entry z²_max/ρ of (54), >= 0.
        x : ndarray (n,), optional
            The current state (RCMHHC only, then required).
        rho_bound : float, optional
            The bound ρ_f(1+σ) of eq. (60) (RCMHHC only, then required).
        ck : float, optional
            The right-hand side of (56) (RCMHHC with (56) only, then required).
        chi1 : float, optional
            Weight χ1 of ρ in the objective (59) (RCMHHC only).
        chi2 : float, optional
            Weight χ2 of λ² in the objective (59) (RCMHHC only).
        """
        Mt_in = Mt
        same = self._same_matrices(Mt)
        if not same:
            Mt = check_matrices(Mt, "Mt", self.dims)
        inv_rho54 = _nonneg("inv_rho54", inv_rho54)
        if self.kind == "rcmhhc":
            x = check_state(x, n=self.dims.n)
            rho_bound = _nonneg("rho_bound", rho_bound)
            chi1, chi2 = check_weights(chi1, chi2)
            if self.with_56:
                if ck is None:
                    raise ParameterError("ck must be given for a problem with (56)")
                ck = _nonneg("ck", ck)
        if not same:
            self._stored_mt = None
            for k, p in self.params.items():
                _store(p, Mt[k])
            given = tuple(Mt_in[k] for k in self.params) if isinstance(Mt_in, Mapping) else ()
            if len(given) == len(self.params) and all(_frozen(a) for a in given):
                self._stored_mt = (given, tuple(p.value for p in self.params.values()))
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
    paths bit for bit). The copy is read-only: it cannot be changed in place behind
    :meth:`fjms.lmi.CompiledSDP.conic_data`, which writes a parameter
    whose value is the same read-only array as at its last call only once."""
    if p.shape == ():
        p.save_value(float(value))
        return
    a = np.array(value, dtype=np.float64)
    if a.shape != p.shape:  # cannot happen after the checks above; never store a wrong shape
        raise ShapeError(f"{p.name()} must have shape {p.shape}, got {a.shape}")
    a.setflags(write=False)
    p.save_value(a)


def _check_dims(dims: Any) -> Dims:
    """None (the paper's sizes) or the six sizes (a :class:`Dims` or any sequence of six ints >= 1)."""
    if dims is None:
        return PAPER_DIMS
    if type(dims) is Dims:
        return dims
    try:
        vals = tuple(dims)
    except TypeError:
        raise ParameterError(f"dims must be None or the six sizes {Dims._fields}, got {dims!r}") from None
    if len(vals) != len(Dims._fields) or not all(
            isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and v >= 1 for v in vals):
        raise ParameterError(f"dims must be None or six integers >= 1 {Dims._fields}, got {dims!r}")
    return Dims(*(int(v) for v in vals))


_SDP_CACHE: dict[tuple[str, str, bool, Dims], HinfSDP] = {}


def get_sdp(kind: str, form: str, with_56: bool, dims: Dims | None = None) -> HinfSDP:
    """A compiled :class:`HinfSDP`, cached per process and per (kind, form, with_56, sizes).

    Compile once, only parameters change.

    Parameters
    ----------
    kind : {"rchc", "rcmhhc"}
        RCHC (51) or RCMHHC (59).
    form : {"reduced", "paper"}
        The LMI form (:func:`lmi_blocks`).
    with_56 : bool
        Include (56); only for RCMHHC (ignored for RCHC).
    dims : Dims or None, optional
        The system's sizes (:func:`fjms.lmi.checks.dims_of`); None is the paper's manipulator.

    Returns
    -------
    HinfSDP
        The cached compiled problem.
    """
    kind, form, with_56 = check_problem(kind, form, with_56)
    d = _check_dims(dims)
    key = (kind, form, with_56 and kind == "rcmhhc", d)
    sdp = _SDP_CACHE.get(key)
    if sdp is None:
        sdp = HinfSDP(key[0], key[1], key[2], d)
        _SDP_CACHE[key] = sdp
    return sdp
