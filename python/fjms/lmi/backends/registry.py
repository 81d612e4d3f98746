"""The backend registry (moved from lmi.py; clean-up follows)."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from ...errors import ParameterError
from ..formulation import HinfSDP
from . import clarabel_direct
from .base import RawSolution
from .cvxpy import _solve_cvxpy

#: Solve backends: name -> callable(sdp, solver, solver_opts) -> RawSolution. A fast path
#: (issue 6) registers itself here; "cvxpy" is the reference.
BACKENDS: dict[str, Callable[[HinfSDP, str, Mapping[str, Any] | None], RawSolution]] = {"cvxpy": _solve_cvxpy}
BACKENDS.setdefault(clarabel_direct.BACKEND_NAME, clarabel_direct.solve)


def _check_backend(backend: Any) -> str:
    """A key of :data:`BACKENDS` (checked as a str first: an unhashable value is not a TypeError)."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {tuple(BACKENDS)}, got {backend!r}")
    return backend
