"""The strictly feasible warm start of backend ``"ipm"`` under a deadline (issue 15): a start with
``A x0 + s0 = b`` exactly and ``s0`` inside the cones, so that every iterate of the homogeneous method,
and the one a deadline cuts short, is a feasible point of the per-step problem (59), not only a near one.

Owns the interior point of the constraints that do not change with x(k) (:func:`interior_point`, one
cold solve per set of A's values, in the controller's untimed warm-up) and the start itself
(:func:`feasible_start`): the blend, ρ's variable placed in the interval that (55), (56) and (60) leave
it and the check that the point is inside the cones run in Rust (:meth:`fjms.conic.ConicSolver.feasible_blend`,
rust/src/conic/start.rs; it was 0.65 ms of Python a warm solve). Knows the conic data and the compiled
problem's primal map (:meth:`fjms.lmi.CompiledSDP.scalar_column`), nothing of the controller. Measured:
``python3 benches/warm_bench.py --quick --budget 2,3,4,6`` (fallbacks with and without it, in one process);
tested in ``tests/test_deadline.py``.
"""

from __future__ import annotations

import functools

import numpy as np

from ... import conic
from ..conic_form import CompiledSDP, ConicData

__all__ = ["FEASIBLE_START_THETAS", "FEASIBLE_START_RHO_FRACTION", "FEASIBLE_START_MIN_MARGIN", "rho_blocks",
           "interior_point", "feasible_start"]

#: Key of the kept interior point in :attr:`fjms.lmi.CompiledSDP.workspace`.
_KEY = "ipm:interior"

#: Weights θ tried, in this order, for the strictly feasible start ``(1 − θ)·x_prev + θ·x_c`` of a
#: warm solve under a deadline (:func:`feasible_start`); the larger weights serve the steps where
#: x_prev is not feasible to rounding. The first is the measured best of 0.001, 0.005, 0.02, 0.1,
#: 0.3, 0.5 on the paper scenario under 4 and 6 iterations a step (``benches/warm_bench.py --quick
#: --budget 4,6``): median gap of the cut-short answers 4.1e-4 / 4.5e-5 at 0.005, 1.8e-3 / 4.1e-4 at
#: 0.02, 2.5e-3 / 5.2e-4 at 0.001 (a start too close to the boundary is badly centred), 9.5e-2 at
#: 0.3 alone; 3 fallbacks of 150 at 0.005 and 0.02.
FEASIBLE_START_THETAS = (0.005, 0.02, 0.1, 0.3)

#: Where ρ's variable is put in its interval (lo, hi) when both ends are finite: ``lo + this·w``, ``w`` the
#: width ``hi − lo`` but at most ``max(|lo|, |ρ_blend − lo|)``, ρ's scale near its lower end
#: (``inside_interval`` in rust/src/conic/start.rs; a loose bound ``hi`` = 1e6 near rest had put ρ at 1e5).
#: ρ is minimised and (55) is active at the optimum, so the start is nearer the lower end; measured
#: as :data:`FEASIBLE_START_THETAS` (θ first 0.005): median gap 1.1e-4 / 7.0e-6 at 4 / 6 iterations
#: a step against 4.1e-4 / 4.5e-5 at the middle (0.5); 0.02 gave 6.2e-5 / 5.4e-5.
FEASIBLE_START_RHO_FRACTION = 0.1

#: A start counts as inside the cones if every PSD block minus this times its Frobenius norm
#: times I has a Cholesky factor and every non-negative row is positive.
FEASIBLE_START_MIN_MARGIN = 1e-9


def _unit(cones: list[tuple[str, int]], m: int) -> np.ndarray:
    """The cones' unit point e (1 on the non-negative rows and on the PSD blocks' diagonals), (m,),
    read-only and kept per cone list (it is needed at every feasible start)."""
    return _unit_of(tuple(cones), m)


@functools.lru_cache(maxsize=16)
def _unit_of(cones: tuple[tuple[str, int], ...], m: int) -> np.ndarray:
    e = np.zeros(m)
    for kind, k, lo, hi in _blocks(list(cones)):
        if kind == "l":
            e[lo:hi] = 1.0
        else:
            j = np.arange(k)
            e[lo + j * (j + 1) // 2 + j] = 1.0  # svec: diagonal entry j at j(j+1)/2 + j
    e.setflags(write=False)
    return e


def _blend_unit_s(cones: list[tuple[str, int]], b: np.ndarray) -> np.ndarray:
    """The slack part of the unit point the solver blends a warm start with, for the right-hand side
    ``b`` it is given: the identity on the PSD blocks and ``max(1, |b_i|)`` on the non-negative rows
    (1 where ``b_i`` is not finite), as ``Ipm::add_unit_point`` in rust/src/conic/ipm.rs makes it. A new
    array, (m,)."""
    e = np.array(_unit_of(tuple(cones), b.shape[0]))
    for kind, _k, lo, hi in _blocks(cones):
        if kind == "l":
            d = np.abs(b[lo:hi])
            e[lo:hi] = np.where(np.isfinite(d), np.maximum(d, 1.0), 1.0)
    return e


def _blocks(cones: list[tuple[str, int]]) -> list[tuple[str, int, int, int]]:
    """``(kind, k, first row, end row)`` of every cone block."""
    out, off = [], 0
    for kind, k in cones:
        d = k if kind == "l" else k * (k + 1) // 2
        out.append((kind, k, off, off + d))
        off += d
    return out


def rho_blocks(comp: CompiledSDP, cd: ConicData, cones: list[tuple[str, int]]) -> np.ndarray | None:
    """Per cone block, whether ρ_k's conic variable enters it ((55), (56), (60); read-only bool array,
    one entry per block of ``cones``); None where the compiled problem has no scalar ρ. Kept per
    pattern of ``A`` (:meth:`fjms.lmi.CompiledSDP.conic_data` hands out read-only pattern arrays)."""
    key = _KEY + ":rho_blocks"
    kept = comp.workspace.get(key)
    if kept is not None and kept[0] is cd.A_indptr and kept[1] is cd.A_indices and kept[2] == cones \
            and not (cd.A_indptr.flags.writeable or cd.A_indices.flags.writeable):
        return kept[3]
    j = comp.scalar_column("rho")
    out = None
    if j is not None:
        rows = np.sort(cd.A_indices[cd.A_indptr[j]:cd.A_indptr[j + 1]])
        out = np.array([bool(np.any((rows >= lo) & (rows < hi))) for _kind, _k, lo, hi in _blocks(cones)])
        out.setflags(write=False)
    comp.workspace[key] = (cd.A_indptr, cd.A_indices, list(cones), out)
    return out


def interior_point(comp: CompiledSDP, cd: ConicData, cones: list[tuple[str, int]], compute: bool,
                   ws: conic.ConicSolver) -> tuple | None:
    """``(x_c, j)`` for :func:`feasible_start`: ``j`` the conic variable of ρ_k (the variable of (55),
    (56) and (60), the constraints that change with x(k)), ``x_c`` a point with ``b − A x_c`` deep
    inside every cone block that ρ_k does not enter, i.e. (53) and (54), which do not change with
    x(k): found once per set of A's values (one read-only matrix per set, as backend ``"ipm"`` keeps its
    Gram factor), where ``compute``, by one cold solve of ``max t  s.t.  A' x + t e + s = b', s ∈ K', t ≤ 1`` on those
    blocks' rows without ρ's column (``e`` = :func:`_unit`; about 25 iterations, so only outside a
    deadline: the controller's untimed warm-up). None where there is no such ρ, where its interval is not
    in closed form (:meth:`fjms.conic.ConicSolver.supports_feasible_blend` on the solve's work space
    ``ws``), the solve fails or ``t <= 0``. A block that ρ does not enter but that changes
    with x(k) (the paper form's (56) LMI) is held to the state of the warm-up: whether ``x_c`` is inside
    it later is for :func:`feasible_start`'s check to say, at every step."""
    import scipy.sparse as sp

    kept = comp.workspace.get(_KEY)
    A = cd.A
    if kept is not None and kept[0] is A and not A.data.flags.writeable:
        return kept[1]
    if not compute:
        return None
    out = None
    j = comp.scalar_column("rho")
    entered = rho_blocks(comp, cd, cones)
    if j is not None and entered is not None:
        m, n = A.shape
        keep_rows, keep_cones = [], []
        for (kind, k, lo, hi), inside in zip(_blocks(cones), entered):
            if not inside:
                keep_rows.extend(range(lo, hi))
                keep_cones.append((kind, k))
        cols = [c for c in range(n) if c != j]
        Ak = A[keep_rows][:, cols].tocsc()
        e = _unit(keep_cones, len(keep_rows))
        Aa = sp.vstack([sp.hstack([Ak, sp.csc_matrix(e.reshape(-1, 1))]),
                        sp.csc_matrix(([1.0], ([0], [n - 1])), shape=(1, n))]).tocsc()
        Aa.sort_indices()
        qa = np.zeros(n)
        qa[-1] = -1.0
        if keep_cones and np.all(np.diff(Ak.indptr) > 0):  # every variable left is constrained
            sol = conic.solve(qa, Aa, np.concatenate([cd.b[keep_rows], [1.0]]), keep_cones + [("l", 1)])
            if sol.status in ("optimal", "almost_optimal") and np.all(np.isfinite(sol.x)) and sol.x[-1] > 0.0:
                if ws.supports_feasible_blend(cd.A_data, j):
                    x = np.zeros(n)
                    x[cols] = sol.x[:-1]
                    x.setflags(write=False)
                    out = (x, j)
    comp.workspace[_KEY] = (A, out)
    return out


def feasible_start(ws: conic.ConicSolver, cd: ConicData, b: np.ndarray, cones: list[tuple[str, int]],
                   start: conic.WarmPoint, interior: tuple, blend: float) -> tuple[conic.WarmPoint, float] | None:
    """A warm start that is primal feasible for ``A x + s = b`` with ``s`` inside the cones, and the θ
    it took; None where no weight of :data:`FEASIBLE_START_THETAS` gives one.

    ``x0 = (1 − θ)·x_prev + θ·x_c`` (``x_prev`` the kept point's ``x/τ``, ``(x_c, j)`` from
    :func:`interior_point`) with ρ's variable ``x0[j]`` moved to :data:`FEASIBLE_START_RHO_FRACTION` of
    the interval where the blocks it enters are inside their cones, ``s0 = b − A x0`` inside every cone
    by :data:`FEASIBLE_START_MIN_MARGIN` (:meth:`fjms.conic.ConicSolver.feasible_blend`, on the solve's
    work space ``ws``), τ = 1; ``z`` and κ are the kept point's. From such a start every iterate of the
    homogeneous method has ``A x + s = b τ`` to rounding (the Newton steps keep a zero primal residual
    zero), so an iterate cut short by the deadline is a feasible point of the problem, not only a near
    one. The solver blends a start with its unit point by ``blend`` (:class:`fjms.conic.WarmPoint`;
    :func:`_blend_unit_s`); the point handed over is the one whose blend is ``(x0, s0)``."""
    if not (start.tau > 0.0 and np.isfinite(start.tau)):
        return None
    x_c, j = interior
    x_prev = np.asarray(start.x) / start.tau
    if not np.isfinite(x_prev).all():
        return None
    out = ws.feasible_blend(cd.A_data, b, x_prev, x_c, j, FEASIBLE_START_THETAS, FEASIBLE_START_RHO_FRACTION,
                            FEASIBLE_START_MIN_MARGIN)
    if out is None:
        return None
    x0, s0, theta = out
    e = _blend_unit_s(cones, b)
    return conic.WarmPoint(x=x0 / blend, s=(s0 - (1.0 - blend) * e) / blend, z=np.asarray(start.z), tau=1.0,
                           kappa=start.kappa), theta
