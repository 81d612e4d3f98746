"""Backend ``"cvxpy"``: the reference path, ``problem.solve`` with Clarabel or CVXOPT.

Owns the reference solve (cvxpy canonicalises the DPP problem at every call), the recovery of
CVXOPT's iteration count, and :func:`route`, which the fast backends use to send a CVXOPT request
here. Imports checks, formulation and the backend contract only; must not import the registry,
the verification or the staged solve.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, Mapping

import numpy as np

from ...errors import ParameterError
from ..checks import SOLVERS
from ..formulation import HinfSDP
from .base import RawSolution, raw_outcome

__all__ = ["NAME", "solve"]

#: Key of this backend in :data:`fjms.lmi.BACKENDS`.
NAME = "cvxpy"


def solve(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution:
    """Backend ``"cvxpy"``: ``sdp.problem.solve`` with Clarabel (``max_threads=1`` unless given) or
    CVXOPT (``kktsolver="robust"`` unless given); a solver error is ``"solver_error"``, never raised.
    """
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


def route(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution | None:
    """For the fast backends: a ``"cvxopt"`` request is solved here (the reference path, recorded
    as CVXOPT: the solver is never switched), ``"clarabel"`` returns None (the backend's own
    solver), anything else is the caller's ParameterError."""
    if solver == "cvxopt":
        return solve(sdp, solver, solver_opts)
    if solver != "clarabel":
        raise ParameterError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return None

