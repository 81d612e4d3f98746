"""The parameter → conic-data map of one :class:`fjms.lmi.HinfSDP` (solver-independent).

Owns :class:`ConicData`, :class:`CompiledSDP`, :func:`compiled`, :func:`conic_data` and
:func:`reference_conic_data`. Must not import a backend, the verification or the staged solve:
every backend that solves the conic form (``clarabel_direct`` today, an interior-point method
later) builds on this module, never the other way round.

The DPP problem is compiled **once** to Clarabel's conic form
``min qᵀx + d  s.t.  A x + s = b,  s ∈ K`` (``K`` = non-negative orthant × PSD cones, upper
triangles stacked column by column with √2 off-diagonals) and, per compiled problem, the map
"parameter values → (q, d, A, b)" that cvxpy itself uses (``ParamConeProg.apply_parameters``)
is kept, so a step costs one sparse tensor product instead of a cvxpy canonicalisation. The data
are therefore *the same numbers* cvxpy would hand to Clarabel (tests/test_fastsdp.py proves it
entry for entry on real closed-loop problems). The sparsity pattern of A is fixed
(``keep_zeros=True``: every entry that any parameter can touch is stored), so a solver object can
be kept per pattern and refreshed (:attr:`CompiledSDP.workspace`). A change of the congruence
coordinates of :class:`fjms.lmi.Coordinates` changes ``A`` (the model matrices are parameters),
not only ``b``.
"""

from __future__ import annotations

import functools
import warnings
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import _frozen
from .formulation import HinfSDP

__all__ = ["ConicData", "CompiledSDP", "compiled", "conic_data", "reference_conic_data"]


@dataclass(frozen=True, eq=False)
class ConicData:
    """Clarabel's standard form ``min qᵀx + d  s.t.  A x + s = b, s ∈ cones``.

    ``A`` is kept as its values on the fixed compressed-column pattern and built as a
    ``scipy.sparse.csc_matrix`` only when first read: the interior-point backend hands the solver
    the values alone, and building the matrix (scipy's format checks) took about half of a
    per-step :meth:`CompiledSDP.conic_data`.

    Attributes
    ----------
    q : ndarray (n,)
        Objective vector.
    d : float
        Constant offset of the objective.
    A_data : ndarray (nnz,)
        The values of ``A`` in the compressed-column order of its pattern.
    A_indices, A_indptr : ndarray
        The pattern of ``A`` (row indices, column pointers; sorted, explicit zeros kept where a
        parameter can act).
    shape : tuple of int
        ``(m, n)``.
    b : ndarray (m,)
        Right-hand side.
    cones : list
        Clarabel cone objects (non-negative orthant, PSD triangle cones) in row order.
    """

    q: np.ndarray
    d: float
    A_data: np.ndarray
    A_indices: np.ndarray
    A_indptr: np.ndarray
    shape: tuple[int, int]
    b: np.ndarray
    cones: list

    @functools.cached_property
    def A(self) -> Any:
        """``scipy.sparse.csc_matrix`` (m, n) of :attr:`A_data` on the pattern (built once, when first read)."""
        import scipy.sparse as sp

        A = sp.csc_matrix((self.A_data, self.A_indices, self.A_indptr), shape=self.shape)
        A.has_sorted_indices = True
        return A

    @classmethod
    def from_matrix(cls, q: np.ndarray, d: float, A: Any, b: np.ndarray, cones: list) -> "ConicData":
        """The data of a built matrix ``A`` (a ``scipy.sparse.csc_matrix`` with sorted indices).

        Parameters
        ----------
        q : ndarray (n,)
            Objective vector.
        d : float
            Constant offset of the objective.
        A : scipy.sparse.csc_matrix (m, n)
            The constraint matrix, indices sorted.
        b : ndarray (m,)
            Right-hand side.
        cones : list
            Clarabel cone objects in row order.

        Returns
        -------
        ConicData
            With ``A`` already built (the given matrix).
        """
        cd = cls(q, d, A.data, A.indices, A.indptr, tuple(A.shape), b, cones)
        cd.__dict__["A"] = A  # functools.cached_property's slot: the matrix is not built again
        return cd


class CompiledSDP:
    """The conic-data map of one :class:`fjms.lmi.HinfSDP` and its inversion chain.

    Parameters
    ----------
    sdp : fjms.lmi.HinfSDP
        Compiled once here via ``problem.get_problem_data(cp.CLARABEL)``; afterwards only its
        parameter values are read.

    Attributes
    ----------
    n, m : int
        Number of conic variables and rows.
    dims, cones
        cvxpy's cone dimensions and the matching Clarabel cone objects.
    workspace : dict
        Per-backend reusable solver objects (key: backend name), kept as long as this compiled
        problem: the pattern of A never changes, so a backend may build its solver once.
    rebuilds, updates : int
        How often a backend that keeps a solver object (``clarabel_direct`` with
        ``UPDATE_SETTINGS``) had to build a new one, and how often it refreshed the existing one.
    """

    def __init__(self, sdp: HinfSDP) -> None:
        import cvxpy as cp
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        self._sdp_ref = weakref.ref(sdp)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data, chain, inverse_data = sdp.problem.get_problem_data(cp.CLARABEL, solver_opts={})
        self.param_prog = data[cp.settings.PARAM_PROB]
        self.chain = chain
        self.inverse_data = inverse_data
        self.dims = data["dims"]
        self.cones = dims_to_solver_cones(self.dims)
        self.n = int(data["c"].size)
        self.m = int(data["b"].size)
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._map: tuple | bool | None = None
        self.workspace: dict[str, Any] = {}
        self._primal: list | bool | None = None
        # the incremental parameter vector (_param_vec) and the values of A it last gave (conic_data)
        self._pv: tuple | None = None
        self._A_data: np.ndarray | None = None
        self._A_csc: Any = None
        self.rebuilds = 0
        self.updates = 0

    @property
    def sdp(self) -> HinfSDP:
        """The compiled :class:`fjms.lmi.HinfSDP` (held weakly: the cache key keeps it alive)."""
        sdp = self._sdp_ref()
        if sdp is None:  # pragma: no cover - the cache holds the sdp alive as long as needed
            raise RuntimeError("internal: HinfSDP was garbage-collected")
        return sdp

    def conic_data(self) -> ConicData:
        """(q, d, A, b) at the current parameter values of the HinfSDP, fixed pattern.

        One sparse matrix–vector product per part onto the fixed CSC pattern (:meth:`_fast_map`);
        the same numbers as :meth:`conic_data_apply`, cvxpy's own ``apply_parameters``, which is
        used instead where the fast map could not be built. The parameter vector is kept and only
        the parameters that changed are written again (:meth:`_param_vec_changes`); A's values
        (read-only, and one ``csc_matrix`` of them, shared by the ConicData it returns) are
        recomputed only when a parameter acting on A changed. Measured with
        ``python3 benches/verify_bench.py`` (40 per-step problems of the paper scenario, one core,
        CPU time, both maps in one process): median 0.061-0.068 ms against 0.87-0.93 ms for
        apply_parameters (ratio 0.07), machine load 1.6-5 (``uptime``).

        Returns
        -------
        ConicData
            The conic data at the current parameter values.
        """
        if self._map is None:
            self._map = self._fast_map()
        if self._map is False:
            return self.conic_data_apply()
        TA, A_indices, A_indptr, Tb, b_rows, Tq = self._map
        p, A_changed = self._param_vec_changes()
        b = np.zeros(self.m)
        b[b_rows] = Tb @ p
        qd = Tq @ p
        if A_changed or self._A_data is None:
            # A's values change only with a parameter that acts on A (the model matrices); a
            # per-step solve in fixed coordinates sets only x, ρ's bound, c_k and the weights (b, q)
            A_data = TA @ p
            A_data.setflags(write=False)
            self._A_data, self._A_csc = A_data, None
        cd = ConicData(qd[: self.n], float(qd[self.n]), self._A_data, A_indices, A_indptr, (self.m, self.n), b,
                       self.cones)
        if self._A_csc is None:
            self._A_csc = cd.A  # built once per set of A's values; every ConicData of them shares it
        else:
            cd.__dict__["A"] = self._A_csc  # functools.cached_property's slot
        return cd

    def conic_data_apply(self) -> ConicData:
        """The same data through cvxpy's ``ParamConeProg.apply_parameters(keep_zeros=True)``.

        The straightforward map: ≈ 1-2 ms per call; kept as the reference of :meth:`conic_data`.

        Returns
        -------
        ConicData
            The conic data at the current parameter values.
        """
        import scipy.sparse as sp

        q, d, A, b = self.param_prog.apply_parameters(keep_zeros=True)
        A = sp.csc_matrix(-A)  # cvxpy: A x + b ∈ K  →  Clarabel: (−A) x + s = b
        A.has_sorted_indices = False
        A.sort_indices()
        if self._pattern is None:
            self._pattern = (A.indptr.copy(), A.indices.copy())
        return ConicData.from_matrix(np.asarray(q, float), float(d), A, np.asarray(b, float).reshape(-1), self.cones)

    def _param_vec(self) -> np.ndarray:
        """cvxpy's flattened parameter vector (with the constant 1), as apply_parameters builds it."""
        from cvxpy.cvxcore.python import canonInterface

        pp = self.param_prog
        return canonInterface.get_parameter_vector(
            pp.total_param_size, pp.param_id_to_col, pp.param_id_to_size,
            lambda i: np.array(pp.id_to_param[i].value),
        )

    def _param_vec_changes(self) -> tuple[np.ndarray, bool]:
        """The parameter vector of :meth:`_param_vec`, kept and refreshed in place, and whether a
        parameter acting on A changed since the last call.

        Each parameter's entries are written as cvxpy writes them (its value flattened in
        Fortran order), so the vector is :meth:`_param_vec`'s bit for bit. A parameter whose
        value is the very frozen array (:func:`fjms.lmi.checks._frozen`: read-only, owning its
        data) written last time, still read-only, is skipped (the rule of
        :meth:`fjms.lmi.HinfSDP.set_data`, which leaves the twelve model matrices in place when
        it is given the same frozen arrays); any other value is written again. Returns the kept
        vector itself: read it, never change it.
        """
        if self._pv is None:
            from cvxpy.lin_ops.lin_op import CONSTANT_ID

            pp = self.param_prog
            touched = np.zeros(pp.total_param_size + 1, dtype=bool)
            TA = self._map[0]
            touched[np.unique(TA.indices)] = True
            layout = []
            p = np.zeros(pp.total_param_size + 1)
            for pid, col in pp.param_id_to_col.items():
                if pid == CONSTANT_ID:
                    p[col] = 1.0
                    continue
                size = pp.param_id_to_size[pid]
                layout.append((pp.id_to_param[pid], col, size, bool(touched[col:col + size].any())))
            self._pv = (p, layout, [None] * len(layout))
        p, layout, kept = self._pv
        A_changed = False
        for i, (param, col, size, on_A) in enumerate(layout):
            v = param.value
            if v is kept[i] and not v.flags.writeable:
                continue
            kept[i] = None  # until written: a value that fails to convert is tried again next time
            p[col:col + size] = np.array(v).flatten(order="F")
            kept[i] = v if _frozen(v) else None
            A_changed = A_changed or on_A
        return p, A_changed

    def _fast_map(self) -> tuple | bool:
        """The rows of cvxpy's reduced parameter tensor, reordered once onto Clarabel's data.

        cvxpy's ``reduced_A`` (CSR) maps the parameter vector p to the stored entries of the
        matrix [A b] (CSC pattern ``problem_data_index``). Its rows are split here into those of
        −A, sorted into the final CSC order (negated: −Σ = Σ of the negated terms exactly), and
        those of b; q and d come from the objective tensor. Each row keeps its stored order, so
        every entry is summed exactly as cvxpy sums it. Checked once against
        :meth:`conic_data_apply` at the current parameters (pattern and values bit for bit);
        False (use apply_parameters) if that check or the construction fails.
        """
        import scipy.sparse as sp

        try:
            ref = self.conic_data_apply()
            pp = self.param_prog
            red = pp.reduced_A
            red.cache(True)
            if red.problem_data_index is None or pp.lb_tensor is not None or pp.ub_tensor is not None:
                return False
            indices, indptr, shape = red.problem_data_index
            if tuple(shape) != (self.m, self.n + 1):
                return False
            T = sp.csr_matrix(red.reduced_mat)
            cols = np.repeat(np.arange(shape[1]), np.diff(indptr))
            rows = np.asarray(indices)
            kA = np.flatnonzero(cols < self.n)
            kA = kA[np.lexsort((rows[kA], cols[kA]))]
            kb = np.flatnonzero(cols == self.n)
            A_indices = rows[kA].astype(ref.A.indices.dtype)
            A_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols[kA], minlength=self.n))]).astype(
                ref.A.indptr.dtype)
            for a in (A_indices, A_indptr):
                a.setflags(write=False)  # the fixed pattern, the same arrays at every call
            TA = T[kA]
            TA.data = -TA.data
            Tq = sp.csr_matrix(pp.q)
            fast = (TA, A_indices, A_indptr, T[kb], rows[kb], Tq)
            self._map = fast
            got = self.conic_data()
        except Exception:  # noqa: BLE001 - any surprise in cvxpy's internals: use its public map
            return False
        same = (np.array_equal(got.A.indptr, ref.A.indptr) and np.array_equal(got.A.indices, ref.A.indices)
                and np.array_equal(got.A.data, ref.A.data) and np.array_equal(got.b, ref.b)
                and np.array_equal(got.q, ref.q) and got.d == ref.d)
        return fast if same else False

    def same_pattern(self, A: Any) -> bool:
        """True iff the CSC matrix ``A`` has the fixed pattern of this problem's A.

        Parameters
        ----------
        A : scipy.sparse.csc_matrix (m, n)
            The matrix to compare.

        Returns
        -------
        bool
            True iff indptr and indices equal the fixed pattern (False before it is known).
        """
        if self._pattern is None:
            return False
        ip, ix = self._pattern
        return A.indptr.shape == ip.shape and A.indices.shape == ix.shape and bool(
            np.array_equal(A.indptr, ip) and np.array_equal(A.indices, ix)
        )

    def unpack(self, result: Any) -> str:
        """Map a Clarabel-format result back onto the HinfSDP's variables via cvxpy's inversion chain.

        cvxpy's inaccuracy warnings are silenced: the status is recorded by the caller, never
        applied silently.

        Parameters
        ----------
        result : object
            A Clarabel-format result (``status``, ``x``, ``z``, ``s``, ``obj_val``, ...).

        Returns
        -------
        str
            The status word of cvxpy.
        """
        sdp = self.sdp
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sdp.problem.unpack_results(result, self.chain, self.inverse_data)
        return str(sdp.problem.status)

    def unpack_primal(self, x: np.ndarray) -> bool:
        """Set the HinfSDP's variables from the primal solution ``x``, one tensor product per variable.

        The values are those cvxpy's :meth:`unpack` would give for an optimal Clarabel-format
        result with primal solution ``x``.

        cvxpy's inversion maps ``x`` to the variables linearly, by copying entries (slices, reshapes,
        the triangle of a symmetric variable); the map is read off once from one inversion of
        ``x_j = j + 1`` (each output entry then names the x_j it copies) and kept only if it
        reproduces :meth:`unpack` on a random ``x`` bit for bit (three inversions, not n + 2). It skips the dual
        recovery and the re-validation of every value that cost ≈ 1.7 ms of a per-step solve.

        Parameters
        ----------
        x : ndarray (n,)
            Primal solution of the conic problem.

        Returns
        -------
        bool
            False (and nothing set) where that map could not be built exactly, else True.
        """
        return self.primal_values(x) is not None

    def primal_values(self, x: np.ndarray) -> dict[str, np.ndarray] | None:
        """:meth:`unpack_primal`, returning the values it sets.

        Name → a new float64 array (0-d for a scalar variable): what ``np.array(var.value,
        dtype=float)`` would read back from each variable, without reading it back.

        Parameters
        ----------
        x : ndarray (n,)
            Primal solution of the conic problem.

        Returns
        -------
        dict or None
            The HinfSDP's variables (the ``cvxpy.Variable`` entries of ``sdp.vars``, its names) and
            their values; None (and nothing set) where the map could not be built exactly.
        """
        if self._primal is None:
            self._primal = self._primal_map()
        if self._primal is False:
            return None
        out = {}
        for name, var, T in self._primal:
            v = np.asarray(T @ x, dtype=np.float64)
            var.save_value(v.copy() if v.ndim else v[()])
            out[name] = v
        return out

    def scalar_column(self, name: str) -> int | None:
        """The conic variable that the scalar decision variable ``name`` is a copy of.

        Parameters
        ----------
        name : str
            A key of the HinfSDP's ``vars`` (e.g. ``"rho"``, ρ_k of (55)).

        Returns
        -------
        int or None
            The index j with ``value(name) = x[j]`` (cvxpy's primal map, :meth:`primal_values`); None
            where ``name`` is no scalar variable or the map could not be built exactly.
        """
        if self._primal is None:
            self._primal = self._primal_map()
        if self._primal is False:
            return None
        for key, _, T in self._primal:
            if key == name and T.ndim == 1 and T.sum() == 1.0:
                return int(np.argmax(T))
        return None

    def _primal_map(self) -> list | bool:
        import cvxpy as cp
        from types import SimpleNamespace

        sdp = self.sdp
        named = [(k, v) for k, v in sdp.vars.items() if isinstance(v, cp.Variable)]
        variables = [v for _, v in named]

        def values(x: np.ndarray) -> list[np.ndarray] | None:
            res = SimpleNamespace(status="Solved", x=x, z=np.zeros(self.m), s=np.zeros(self.m), obj_val=0.0,
                                  solve_time=0.0, iterations=0)
            self.unpack(res)
            out = [None if v.value is None else np.array(v.value, dtype=float) for v in variables]
            return None if any(o is None for o in out) else out

        try:
            # x_j = j + 1 (exact in float64): in a copy map every output entry is 0 or the 1-based index of
            # the one x_j it copies, so one inversion reads the whole map off
            label = values(np.arange(1.0, self.n + 1.0))
            zero = values(np.zeros(self.n))
            if zero is None or label is None or any(np.any(z != 0.0) for z in zero):
                return False
            maps = []
            for (k, v), lab in zip(named, label):
                idx = np.rint(lab)
                if not (np.array_equal(idx, lab) and np.all((idx >= 0) & (idx <= self.n))):
                    return False  # not an exact copy map (weights other than 1, or sums)
                T = np.zeros(lab.shape + (self.n,))
                hit = idx > 0
                T[hit, idx[hit].astype(np.intp) - 1] = 1.0
                maps.append((k, v, T))
            # the map read off must reproduce the inversion on a random x bit for bit (a sum or a scaling
            # that happened to give an integer label would not)
            xr = np.random.default_rng(0).standard_normal(self.n)
            want = values(xr)
            if want is None or any(not np.array_equal(T @ xr, w) for (_, _, T), w in zip(maps, want)):
                return False
            return maps
        except (ValueError, TypeError, ArithmeticError):  # a cvxpy version whose inversion differs
            return False


_COMPILED: "weakref.WeakKeyDictionary[HinfSDP, CompiledSDP]" = weakref.WeakKeyDictionary()


def compiled(sdp: HinfSDP) -> CompiledSDP:
    """The (cached) :class:`CompiledSDP` of ``sdp``.

    Parameters
    ----------
    sdp : HinfSDP
        The problem; the cache holds it weakly.

    Returns
    -------
    CompiledSDP
        Its compiled conic-data map.
    """
    c = _COMPILED.get(sdp)
    if c is None:
        c = CompiledSDP(sdp)
        _COMPILED[sdp] = c
    return c


def conic_data(sdp: HinfSDP) -> ConicData:
    """Fast-path conic data of ``sdp`` at its current parameter values.

    Parameters
    ----------
    sdp : HinfSDP
        The problem.

    Returns
    -------
    ConicData
        Its conic data (:meth:`CompiledSDP.conic_data`).
    """
    return compiled(sdp).conic_data()


def reference_conic_data(sdp: HinfSDP) -> ConicData:
    """The conic data cvxpy builds from scratch (full ``get_problem_data``), for comparison.

    Parameters
    ----------
    sdp : HinfSDP
        The problem.

    Returns
    -------
    ConicData
        Its conic data, compiled anew.
    """
    import cvxpy as cp
    import scipy.sparse as sp
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data, _, inv = sdp.problem.get_problem_data(cp.CLARABEL, solver_opts={})
    A = sp.csc_matrix(data["A"])
    A.sort_indices()
    return ConicData.from_matrix(np.asarray(data["c"], float), float(inv[-1][cp.settings.OFFSET]) if cp.settings.OFFSET in inv[-1]
                     else 0.0, A, np.asarray(data["b"], float), dims_to_solver_cones(data["dims"]))
