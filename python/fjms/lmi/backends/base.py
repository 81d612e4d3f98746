"""The contract of a solve backend: what it returns (:class:`RawSolution`) and the one mapping
from a cvxpy status to it (:func:`raw_outcome`).

A backend is a callable ``solve(sdp, solver, solver_opts) -> RawSolution`` that solves the
:class:`fjms.lmi.HinfSDP` at its current parameter values (already in the solve coordinates) and
leaves the values on the cvxpy variables. It never verifies and never raises for a solver
failure (that is ``status="unknown"``); bad ``solver``/``solver_opts`` raise ParameterError.
Must not import a backend, the registry, the verification or the staged solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..formulation import HinfSDP

__all__ = ["RawSolution", "raw_outcome", "Backend"]


@dataclass(frozen=True, eq=False)
class RawSolution:
    """What a solver returned, in the solve coordinates.

    status is ``"optimal"``, ``"almost_optimal"`` (a reduced-accuracy answer of the ``ipm`` backend,
    values set, still to be verified), ``"infeasible"`` (a certificate), ``"truncated"`` (the last iterate
    when the time limit of a :class:`fjms.lmi.WarmState` ran out, values set, still to be
    verified) or ``"unknown"`` (error, inaccurate, anything else); raw_status is the solver's own
    word; values is None unless a point came back. warm says the answer came from a warm-started
    solve; gap is the relative duality gap (pobj − dobj)/max(1, |pobj|) where the solver gives one
    (NaN elsewhere).

    Attributes
    ----------
    status : str
        The normalised status, one of the words above.
    raw_status : str
        The solver's own status word.
    solver : str
        Name of the solver that ran.
    values : dict[str, Any] or None
        Variable name to value, None unless a point came back.
    iterations : int
        Solver iterations.
    solve_time : float
        Solve time in seconds.
    message : str
        Free-text note (errors, reasons), empty by default.
    warm : bool
        True if the answer came from a warm-started solve.
    gap : float
        Relative duality gap, NaN where the solver gives none.
    """

    status: str
    raw_status: str
    solver: str
    values: dict[str, Any] | None
    iterations: int
    solve_time: float
    message: str = ""
    warm: bool = False
    gap: float = float("nan")


def raw_outcome(sdp: HinfSDP, raw: str, message: str,
                values: dict[str, np.ndarray] | None = None) -> tuple[str, dict[str, np.ndarray] | None, str]:
    """Map a cvxpy status after a solve of ``sdp`` to (status, values, message) of :class:`RawSolution`.

    ``"optimal"`` only for cvxpy's OPTIMAL with finite values for every variable; ``"infeasible"``
    for INFEASIBLE; anything else (inaccurate statuses, solver errors) is ``"unknown"``. Values are
    read for OPTIMAL and OPTIMAL_INACCURATE (the caller's verification decides), never for others.

    Parameters
    ----------
    sdp : HinfSDP
        The problem just solved; its cvxpy variables are read.
    raw : str
        The cvxpy status string.
    message : str
        The message to pass on; replaced when OPTIMAL comes without finite values.
    values : dict, optional
        The variables' values already read (name → float64 array, as read here), e.g. from the
        primal map of :meth:`fjms.lmi.CompiledSDP.primal_values`; None reads them from ``sdp.vars``.

    Returns
    -------
    status : str
        ``"optimal"``, ``"infeasible"`` or ``"unknown"``.
    values : dict[str, numpy.ndarray] or None
        Variable values, None unless all are finite.
    message : str
        The message, possibly replaced.
    """
    import cvxpy as cp

    if raw == cp.OPTIMAL:
        status = "optimal"
    elif raw == cp.INFEASIBLE:
        status = "infeasible"
    else:
        status = "unknown"
    out = None
    if raw in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        vals = values if values is not None else {
            k: (None if var.value is None else np.array(var.value, dtype=float)) for k, var in sdp.vars.items()
            if isinstance(var, cp.Variable)}
        if all(val is not None and np.isfinite(val).all() for val in vals.values()):
            out = vals
        elif status == "optimal":
            status = "unknown"
            message = "solver reported optimal without finite values"
    return status, out, message


#: The type of a backend: ``solve(sdp, solver, solver_opts) -> RawSolution``.
Backend = Callable[[HinfSDP, str, Mapping[str, Any] | None], RawSolution]
